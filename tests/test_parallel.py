"""``parallel.KernelPair``: which copy a step over N agents runs."""

from __future__ import annotations

import numba
import pytest

from swarm_env import parallel


def test_for_agents_takes_threads_from_both_thresholds(monkeypatch: pytest.MonkeyPatch) -> None:
    """The threaded copy from ``PARALLEL_MIN_AGENTS`` and the pair's ``min_agents`` on, with
    more than one numba thread; the serial one otherwise."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")
    monkeypatch.setattr(parallel, "PARALLEL_MIN_AGENTS", 50)
    plain = parallel.KernelPair(serial="serial", threaded="threaded")
    late = parallel.KernelPair(serial="serial", threaded="threaded", min_agents=1000)
    saved = numba.get_num_threads()
    try:
        numba.set_num_threads(2)
        assert [plain.for_agents(n) for n in (49, 50, 5000)] == ["serial", "threaded", "threaded"]
        assert [late.for_agents(n) for n in (50, 999, 1000)] == ["serial", "serial", "threaded"]
        numba.set_num_threads(1)
        assert plain.for_agents(5000) == late.for_agents(5000) == "serial"
    finally:
        numba.set_num_threads(saved)
