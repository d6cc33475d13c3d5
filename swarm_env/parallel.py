"""When the kernels use threads.

Results never depend on it (randomness is counter-based, every agent's row is
computed on its own); speed does. Below ``PARALLEL_MIN_AGENTS`` agents a step
is too short for threads to pay for their barriers, and on a busy machine they
make it much slower, so the serial variants run.
"""

from __future__ import annotations

import os

import numba

PARALLEL_MIN_AGENTS: int = int(os.environ.get("SWARM_PARALLEL_MIN_AGENTS", "20000"))
"""Smallest N for which the threaded kernels run (env SWARM_PARALLEL_MIN_AGENTS)."""


def use_parallel(n_agents: int) -> bool:
    """Whether a step over ``n_agents`` should use the threaded kernels."""
    return n_agents >= PARALLEL_MIN_AGENTS and numba.get_num_threads() > 1


def set_num_threads(n: int) -> None:
    """Set the number of threads the kernels may use (numba's, process-wide)."""
    if not isinstance(n, int) or not 1 <= n <= numba.config.NUMBA_NUM_THREADS:
        raise ValueError(f"--threads={n!r} is invalid: allowed an int in "
                         f"1..{numba.config.NUMBA_NUM_THREADS}")
    numba.set_num_threads(n)
