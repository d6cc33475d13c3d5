"""Guards of the core: use before reset, swarms spread too far for coverage, numpy config values."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_env import Swarm, SwarmConfig


@pytest.mark.parametrize("name", ["positions", "headings", "alive", "dormant", "types", "done",
                                  "action_mask"])
def test_properties_before_reset_raise_runtime_error(name: str) -> None:
    with pytest.raises(RuntimeError, match="call reset"):
        getattr(Swarm(SwarmConfig(n_agents=3)), name)


@pytest.mark.parametrize("method", ["state", "metrics"])
def test_methods_before_reset_raise_runtime_error(method: str) -> None:
    with pytest.raises(RuntimeError, match="call reset"):
        getattr(Swarm(SwarmConfig(n_agents=3)), method)()


def test_too_spread_for_coverage_raises_before_changing_anything() -> None:
    swarm = Swarm(SwarmConfig(n_agents=2))
    first = swarm.reset(seed=0, options={"positions": [[0, 0], [40, 0]]})
    before = swarm.state()
    with pytest.raises(MemoryError, match="track_coverage=False"):
        swarm.reset(seed=1, options={"positions": [[0, 0], [10**6, 10**6]]})
    np.testing.assert_array_equal(swarm.state(), before)
    assert swarm.t == 0 and first.shape == (2, 30)
    swarm.step(np.zeros(2, dtype=np.int64))  # the old episode goes on


def test_spread_swarm_runs_without_coverage() -> None:
    swarm = Swarm(SwarmConfig(n_agents=2, track_coverage=False))
    swarm.reset(seed=1, options={"positions": [[0, 0], [10**6, 10**6]]})
    swarm.step(np.array([1, 5]))
    metrics = swarm.metrics()
    assert metrics.swept_area == 0 and metrics.x_motion == 1.0


def test_numpy_numbers_and_lists_are_accepted_in_config() -> None:
    config = SwarmConfig(n_agents=np.int64(7)).replace(max_range=np.float32(50.0), origin=[3, 4])
    assert config.n_agents == 7 and config.sensing.max_range == 50.0
    assert config.dispersion.origin == (3, 4)
    with pytest.raises(ValueError, match="n_agents"):
        SwarmConfig(n_agents=np.bool_(True))
