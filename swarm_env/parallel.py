"""When the kernels use threads.

Results never depend on it (randomness is counter-based, every agent's row is
computed on its own); speed does. Below ``PARALLEL_MIN_AGENTS`` agents a step
is too short for threads to pay for their barriers (the sensing kernel shares out
chunks of 1,024 observers: below 2,048 agents there is one), and on a busy machine
they make it slower, so the serial variants run. On an idle 2-core AMD EPYC (Zen 3, AVX2,
no AVX-512; ``imperfect`` as it comes, coverage on), two threads took ``Swarm.step`` to
0.775 x its serial time at 2,000 agents, 0.776 x at 10,000 and 0.64 x at 1,000,000, and to
1.08 x and 1.04 x at 350 and 1,000 (forced; alternating in one process, 21 to 31 rounds).
"""

from __future__ import annotations

import os
import types
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numba

PARALLEL_MIN_AGENTS: int = int(os.environ.get("SWARM_PARALLEL_MIN_AGENTS", "2000"))
"""Smallest N for which the threaded kernels run (env SWARM_PARALLEL_MIN_AGENTS)."""


def use_parallel(n_agents: int, min_agents: int = 0) -> bool:
    """Whether a step over ``n_agents`` should use the threaded kernels (a kernel that pays for
    its threads only from a larger N: from ``min_agents`` too)."""
    return (n_agents >= min_agents and n_agents >= PARALLEL_MIN_AGENTS
            and numba.get_num_threads() > 1)


def set_num_threads(n: int) -> None:
    """Set the number of threads the kernels may use (numba's, process-wide)."""
    if not isinstance(n, int) or not 1 <= n <= numba.config.NUMBA_NUM_THREADS:
        raise ValueError(f"--threads={n!r} is invalid: allowed an int in "
                         f"1..{numba.config.NUMBA_NUM_THREADS}")
    numba.set_num_threads(n)


THREADED_SUFFIX = "_threaded"
"""Added to the qualified name of a function's threaded copy (``threaded_njit``)."""


def threaded_njit(py_func: Callable[..., Any], **options: Any) -> Any:
    """``njit(cache=True, parallel=True, **options)`` of a copy of ``py_func`` whose
    qualified name ends in ``THREADED_SUFFIX``, so that it is cached apart from the serial
    ``njit(cache=True)(py_func)``.

    Numba's cache names its files by the module, qualified name and first line of the
    function, and keys their entries by its bytecode and signature, not by its compile
    options: a serial and a threaded dispatcher of one function share an entry, and
    whichever compiled first is loaded for both (until this, the threaded kernels ran the
    serial code in every process after the first, or the serial ones the threaded code)."""
    copy = types.FunctionType(py_func.__code__, py_func.__globals__, py_func.__name__,
                              py_func.__defaults__, py_func.__closure__)
    copy.__qualname__ = py_func.__qualname__ + THREADED_SUFFIX
    copy.__module__ = py_func.__module__
    copy.__doc__ = py_func.__doc__
    copy.__kwdefaults__ = py_func.__kwdefaults__
    return numba.njit(cache=True, parallel=True, **options)(copy)


@dataclass(frozen=True)
class KernelPair:
    """One kernel compiled twice, ``serial`` and ``threaded`` (its ``prange`` loops shared
    out over numba's threads), which give the same results (``serial_and_threaded``)."""

    serial: Any
    """``njit(cache=True)`` of the function: ``prange`` runs as ``range``."""
    threaded: Any
    """``threaded_njit`` of it."""
    min_agents: int = 0
    """The fewest agents the threaded copy runs for, beyond ``use_parallel``'s (a short pass
    over memory pays for its threads only at larger N)."""

    def for_agents(self, n_agents: int) -> Any:
        """The variant a step over ``n_agents`` runs: ``threaded`` where
        ``use_parallel(n_agents, min_agents)``."""
        return self.threaded if use_parallel(n_agents, self.min_agents) else self.serial


def serial_and_threaded(py_func: Callable[..., Any], min_agents: int = 0,
                        **options: Any) -> KernelPair:
    """The ``KernelPair`` of ``py_func``: ``njit(cache=True, **options)`` and
    ``threaded_njit(py_func, **options)``, cached apart; ``min_agents``: its field."""
    return KernelPair(serial=numba.njit(cache=True, **options)(py_func),
                      threaded=threaded_njit(py_func, **options), min_agents=min_agents)
