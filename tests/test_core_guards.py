"""Guards of the core: use before reset, swarms spread too far for coverage, numpy config values."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_env import PositionsError, Swarm, SwarmConfig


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


def test_dispersion_outside_the_arena_fails_for_every_seed_and_keeps_the_generator() -> None:
    swarm = Swarm(SwarmConfig(n_agents=1, arena=(100, 100)))  # batch square of side 400
    for seed in (0, 14, 27):
        with pytest.raises(PositionsError, match="outside the arena"):
            swarm.reset(seed=seed)
    state = swarm.np_random.bit_generator.state
    with pytest.raises(PositionsError, match="outside the arena"):
        swarm.reset()
    assert swarm.np_random.bit_generator.state == state
    assert Swarm(SwarmConfig(n_agents=1, arena=(100, 100)).replace(side=100)).reset(seed=0).shape


@pytest.mark.parametrize("overrides,pattern", [
    ({"origin": (0, 2**30 - 100), "kind": "line"}, "origin"),  # the line runs past 2**30
    ({"side": 10}, "side=10 is too small"),
    ({"kind": "uniform", "spread_side": 3}, "spread_side=3 is too small"),
])
def test_bad_dispersions_are_refused_at_reset(overrides: dict, pattern: str) -> None:
    with pytest.raises(PositionsError, match=pattern):
        Swarm(SwarmConfig(n_agents=350).replace(**overrides)).reset(seed=0)


def test_activation_step_beyond_int64_is_refused() -> None:
    swarm = Swarm(SwarmConfig(n_agents=3))
    with pytest.raises(ValueError, match="activation_step"):
        swarm.reset(seed=0, options={"activation_step": np.full(3, 2**63, dtype=np.uint64)})


def test_options_must_be_a_mapping() -> None:
    with pytest.raises(ValueError, match="options=.* is invalid"):
        Swarm(SwarmConfig(n_agents=3)).reset(seed=0, options=[("positions", [[0, 0]])])


def test_died_in_info_is_not_the_terminated_array() -> None:
    swarm = Swarm(SwarmConfig.preset("death", n_agents=20, mean_lifetime=1.0))
    swarm.reset(seed=0)
    _, _, terminated, _, info = swarm.step(np.zeros(20, dtype=np.int64))
    assert terminated.any() and info["died"] is not terminated
    np.testing.assert_array_equal(info["died"], terminated)


@pytest.mark.parametrize("kind", ["batch", "uniform"])
def test_random_dispersions_number_agents_in_row_major_order(kind: str) -> None:
    """Ids follow the cells south to north, then west to east (memory follows space),
    and the positions are still a uniform draw of distinct cells."""
    n = 500
    swarm = Swarm(SwarmConfig.preset("perfect", n_agents=n, kind=kind, side=60))
    swarm.reset(seed=4)
    pos = swarm.positions
    rank = (pos[:, 1] - pos[:, 1].min()) * 10**6 + pos[:, 0]
    assert (np.diff(rank) > 0).all()
    assert len({tuple(p) for p in pos}) == n
    other = Swarm(swarm.config)
    other.reset(seed=5)
    assert not np.array_equal(other.positions, pos), "another seed, another draw"
