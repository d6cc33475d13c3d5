"""The subsumption controller: priority, variants, obs-only decisions, dict observations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import (
    CollisionAvoidance,
    DictPolicy,
    SubsumptionController,
    Wandering,
    act_on_dict,
    paper_controller,
    run_episode,
)
from baselines.layout import ObsLayout
from swarm_env import (
    ACTION_NAMES,
    HeadingSensor,
    NeighbourDetector,
    ObjectDetector,
    Swarm,
    SwarmConfig,
)
from swarm_env.policies import Policy

CONFIG = SwarmConfig()
LAYOUT = ObsLayout.from_config(CONFIG)
A = {name: i for i, name in enumerate(ACTION_NAMES)}


def row(neighbours: tuple = (), occupied: tuple = (), heading_deg: float = 0.0) -> np.ndarray:
    obs = np.zeros(LAYOUT.obs_dim, dtype=np.float32)
    for sector, dist, bearing_deg in neighbours:
        obs[LAYOUT.detected[sector]] = 1
        obs[LAYOUT.range[sector]] = dist
        obs[LAYOUT.bearing[sector]] = math.radians(bearing_deg)
    for name in occupied:
        obs[LAYOUT.occupied[A[name] - 1]] = 1
    obs[LAYOUT.heading_cos] = math.cos(math.radians(heading_deg))
    obs[LAYOUT.heading_sin] = math.sin(math.radians(heading_deg))
    return obs


def reference_decision(obs: np.ndarray) -> int:
    """The paper's controller for one agent, written out plainly (SPEC.md)."""
    heading = math.atan2(obs[LAYOUT.heading_sin], obs[LAYOUT.heading_cos])
    fx = fy = 0.0
    for s in range(LAYOUT.n_sectors):
        if obs[LAYOUT.detected[s]] > 0.5:
            d = float(obs[LAYOUT.range[s]])
            f = -30000.0 / d**2 + 1000.0 / d
            angle = heading + float(obs[LAYOUT.bearing[s]])
            fx += f * math.cos(angle)
            fy += f * math.sin(angle)
    if math.hypot(fx, fy) > 5.0:
        octant = round(math.atan2(fy, fx) / (math.pi / 4)) % 8
    else:
        octant = 0                       # wander east
    for turn in range(4):                # look ahead, turning right 90 degrees each time
        k = (octant - 2 * turn) % 8
        if obs[LAYOUT.occupied[k]] < 0.5:
            return k + 1
    return 0


def test_is_a_policy_and_decides_by_priority() -> None:
    policy = paper_controller(CONFIG)
    assert isinstance(policy, Policy) and policy.name == "paper"
    assert policy.names == ("collision_avoidance", "group_formation", "wandering")
    obs = np.stack([
        row(),                                            # nothing seen: wander east
        row(neighbours=[(2, 32.0, 0.0)]),                 # neutral zone: wander east
        row(neighbours=[(2, 15.0, 0.0)]),                 # too close ahead: group formation, W
        row(neighbours=[(2, 15.0, 0.0)], occupied=["W"]),  # ... blocked: turn right, N
        row(occupied=["E", "S", "W", "N"]),               # boxed in: stay
    ])
    assert [ACTION_NAMES[a] for a in policy(obs)] == ["E", "E", "W", "N", "stay"]


def test_vectorised_controller_equals_the_per_agent_reference() -> None:
    config = SwarmConfig.preset("death+imperfect", n_agents=150, side=150)
    swarm = Swarm(config)
    policy = paper_controller(config)
    obs = swarm.reset(seed=4)
    checked = 0
    for _ in range(25):
        actions = policy(obs)
        live = swarm.alive
        want = np.array([reference_decision(o) for o in obs[live]])
        np.testing.assert_array_equal(actions[live], want)
        checked += int(live.sum())
        obs, *_ = swarm.step(actions)
    assert checked > 3000


def test_decides_from_observations_only() -> None:
    # Two worlds that differ in their true state (a shifted origin, an extra agent behind
    # agent 0, out of its sensors' view) but give agent 0 the same perception.
    a = np.array([[0, 0], [20, 3], [5, 40]])
    b = np.array([[1000, -500], [1020, -497], [1005, -460], [960, -500]])
    config_a = SwarmConfig(n_agents=3)
    config_b = SwarmConfig(n_agents=4)
    obs_a = Swarm(config_a).reset(seed=0, options={"positions": a})
    obs_b = Swarm(config_b).reset(seed=1, options={"positions": b})
    np.testing.assert_array_equal(obs_a[0], obs_b[0])
    policy = paper_controller(config_a)
    assert policy(obs_a)[0] == policy(obs_b)[0]
    # ... and a perception that differs from the truth is acted on as perceived.
    fooled = obs_a.copy()
    fooled[0, LAYOUT.bearing[2]] += math.pi / 2   # the neighbour "seen" 90 degrees left
    assert policy(fooled)[0] != policy(obs_a)[0]


def test_variants_remove_reorder_replace_add() -> None:
    policy = paper_controller(CONFIG)
    blocked_east = row(occupied=["E"])[None]
    close_ahead = row(neighbours=[(2, 15.0, 0.0)])[None]
    assert policy(blocked_east)[0] == A["S"]
    marching = policy.without("group_formation")
    assert marching.names == ("collision_avoidance", "wandering")
    assert marching(close_ahead)[0] == A["E"]
    reckless = policy.reordered(["wandering", "group_formation", "collision_avoidance"])
    assert reckless(blocked_east)[0] == A["E"]        # avoidance below wandering: ignored
    northward = policy.replaced("wandering", Wandering("N"))
    assert northward(row()[None])[0] == A["N"]
    lefty = policy.replaced("collision_avoidance", CollisionAvoidance(clockwise=False))
    assert lefty(blocked_east)[0] == A["N"]

    class Freeze:
        name = "freeze"

        def reset(self, seed: int | None = None) -> None:
            return None

        def __call__(self, obs: np.ndarray, layout: ObsLayout, proposed: np.ndarray
                     ) -> np.ndarray:
            return np.zeros_like(proposed)

    frozen = policy.with_behaviour(Freeze(), priority=0)
    assert frozen.names[0] == "freeze" and frozen(close_ahead)[0] == 0
    assert policy.names == ("collision_avoidance", "group_formation", "wandering")
    with pytest.raises(ValueError, match="not in the stack"):
        policy.without("flocking")
    with pytest.raises(ValueError, match="permutation"):
        policy.reordered(["wandering"])
    with pytest.raises(ValueError, match="repeated names"):
        SubsumptionController(LAYOUT, [Wandering(), Wandering("N")])


def test_options_and_bad_input() -> None:
    slow = paper_controller(CONFIG, critical_force=100.0)
    assert slow(row(neighbours=[(2, 15.0, 0.0)])[None])[0] == A["E"]   # |F| = 66 < 100
    with pytest.raises(ValueError, match=r"unknown paper_controller option\(s\) \['critcal'\]"):
        paper_controller(CONFIG, critcal=4)
    with pytest.raises(ValueError, match="critical_force"):
        paper_controller(CONFIG, critical_force=-1)
    with pytest.raises(ValueError, match="direction"):
        paper_controller(CONFIG, wander="up")
    with pytest.raises(ValueError, match=r"allowed \(N, 30\)"):
        paper_controller(CONFIG)(np.zeros((4, 12), dtype=np.float32))


def test_finds_its_columns_whatever_the_sensor_order() -> None:
    config = SwarmConfig.preset("perfect", n_agents=80, side=200, max_steps=30)
    shuffled = (HeadingSensor(), ObjectDetector(), NeighbourDetector(config.sensing))
    columns = Swarm(config, sensors=shuffled).obs_columns
    assert columns != Swarm(config).obs_columns
    plain = run_episode(config, paper_controller(config), seed=2, snapshot_every=10)
    other = run_episode(config, paper_controller(config, columns=columns), seed=2,
                        snapshot_every=10, sensors=shuffled)
    assert plain.final == other.final
    for (t1, p1), (t2, p2) in zip(plain.snapshots, other.snapshots):
        assert t1 == t2
        np.testing.assert_array_equal(p1, p2)


def test_dict_observations() -> None:
    config = SwarmConfig.preset("imperfect", n_agents=60, side=120)
    swarm = Swarm(config)
    obs = swarm.reset(seed=0)
    policy = paper_controller(config)
    by_name = {f"robot_{i}": obs[i] for i in range(0, 60, 3)}
    got = act_on_dict(policy, by_name)
    assert list(got) == list(by_name)
    assert all(type(a) is int for a in got.values())
    full = policy(obs)
    assert got == {f"robot_{i}": int(full[i]) for i in range(0, 60, 3)}
    assert DictPolicy(policy)(by_name) == got
    assert act_on_dict(policy, {}) == {}
    with pytest.raises(ValueError, match="1-D observation row"):
        act_on_dict(policy, {"a": obs[:2]})


def test_drives_the_pettingzoo_env_like_the_array_core() -> None:
    from swarm_env.pettingzoo_env import parallel_env

    env = parallel_env("death+imperfect", n_agents=70, side=150, max_cycles=40)
    observations, _ = env.reset(seed=5)
    policy = DictPolicy(paper_controller(env.config))
    policy.reset(5)
    while env.agents:
        observations, *_ = env.step(policy(observations))
    array = run_episode(SwarmConfig.preset("death+imperfect", n_agents=70, side=150,
                                           max_steps=40), paper_controller(env.config), seed=5)
    assert env.metrics() == array.final
    assert array.final.deaths > 0


def test_run_episode_is_reproducible_and_records() -> None:
    config = SwarmConfig.preset("death+imperfect", n_agents=50, side=120, max_steps=23)
    first = run_episode(config, paper_controller(config), seed=9, record_every=5,
                        snapshot_every=10)
    again = run_episode(config, paper_controller(config), seed=9, record_every=5,
                        snapshot_every=10)
    other = run_episode(config, paper_controller(config), seed=10)
    assert first.final == again.final and first.final != other.final
    assert list(first.series["step"]) == [0, 5, 10, 15, 20, 23]
    for key, values in first.series.items():
        np.testing.assert_array_equal(values, again.series[key])
    assert first.series["easterly"][-1] == first.final.easterly
    assert [t for t, _ in first.snapshots] == [0, 10, 20, 23]
    assert len(first.snapshots[-1][1]) == first.final.alive
    with pytest.raises(ValueError, match="record_every"):
        run_episode(config, paper_controller(config), seed=0, record_every=-1)


def test_random_walk_controller_is_reproducible() -> None:
    obs = np.stack([row()] * 300)
    walker = paper_controller(CONFIG, wander="random")
    walker.reset(11)
    first = walker(obs)
    walker.reset(11)
    np.testing.assert_array_equal(walker(obs), first)
    walker.reset(12)
    assert not np.array_equal(walker(obs), first)
    assert len(set(first.tolist())) == 8 and 0 not in first


@pytest.mark.parametrize("columns", [[0, 4, 8, 12, 16], [3, 7, 11], [5], [9, 2, 14], [1, 2, 6],
                                     [6, 6, 6]])
def test_layout_column_reads_equal_fancy_indexing(columns: list[int]) -> None:
    """Evenly spaced increasing columns are read as a strided view, others by gathering:
    the same values either way."""
    from baselines.layout import _as_slice

    obs = np.random.default_rng(0).random((50, 20)).astype(np.float32)
    index = np.array(columns, dtype=np.int64)
    np.testing.assert_array_equal(obs[:, _as_slice(index)], obs[:, index])


def test_controller_reads_a_permuted_layout_alike() -> None:
    """The same observations with their columns shuffled (no column set evenly spaced any
    more): the same actions."""
    swarm = Swarm(CONFIG)
    obs = swarm.reset(seed=3)
    for _ in range(5):
        obs = swarm.step(np.full(CONFIG.n_agents, 1))[0]
    perm = np.random.default_rng(1).permutation(len(swarm.obs_columns))
    shuffled = [swarm.obs_columns[i] for i in perm]
    plain = paper_controller(CONFIG)
    permuted = paper_controller(CONFIG, columns=shuffled)
    plain.reset(seed=0)
    permuted.reset(seed=0)
    np.testing.assert_array_equal(plain(obs), permuted(obs[:, perm]))
