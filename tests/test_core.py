"""Swarm semantics: headings, death, dormancy, time limit, determinism, bad input, metrics,
rewards."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import pytest
import reference as ref
from conftest import SLOW, check_swarm_obs, recording_swarm
from hypothesis import given
from hypothesis import strategies as st

from swarm_env import MOVES, TABLE1_COLUMNS, PositionsError, Swarm, SwarmConfig

pytestmark = pytest.mark.usefixtures("one_numba_thread")

Step = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]


def assert_steps_equal(a: Step, b: Step) -> None:
    """Two step results are identical, info included."""
    for name, u, v in zip(("obs", "rewards", "terminated", "truncated"), a[:4], b[:4]):
        np.testing.assert_array_equal(u, v, err_msg=name)
        assert u.dtype == v.dtype
    assert a[4].keys() == b[4].keys()
    for key in a[4]:
        if key == "reward_terms":
            assert a[4][key].keys() == b[4][key].keys()
            for term in a[4][key]:
                np.testing.assert_array_equal(a[4][key][term], b[4][key][term], err_msg=term)
        else:
            np.testing.assert_array_equal(a[4][key], b[4][key], err_msg=key)


def random_actions(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.integers(0, 9, n)


# -- headings ------------------------------------------------------------------------------
@SLOW
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_headings_follow_successful_moves_only(seed: int, walled: bool) -> None:
    n = 40
    cfg = SwarmConfig(n_agents=n, max_steps=30, arena=(12, 12) if walled else None).replace(
        side=12)
    swarm = Swarm(cfg)
    swarm.reset(seed=seed)
    assert (swarm.headings == 0).all(), "every agent faces east at reset"
    rng = np.random.default_rng(seed)
    while not swarm.done:
        before, heading_before = swarm.positions, swarm.headings
        actions = random_actions(rng, n)
        *_, info = swarm.step(actions)
        delta = swarm.positions - before
        moved = (delta != 0).any(axis=1)
        assert (moved == info["moved"]).all()
        assert (delta[moved] == MOVES[actions[moved]]).all()
        expected = np.where(moved, actions - 1, heading_before)
        assert (swarm.headings == expected).all()
        assert (swarm.state()[:, 2] == expected).all()
    assert swarm.metrics().blocked_moves > 0, "the scenario must exercise blocked moves"


# -- death --------------------------------------------------------------------------------
def test_death_rollout() -> None:
    n = 40
    cfg = SwarmConfig(n_agents=n, max_steps=120).replace(
        enabled=True, mean_lifetime=40.0, imperfect=True, side=40)
    swarm, sensors = recording_swarm(cfg)
    swarm.reset(seed=5)
    rng = np.random.default_rng(5)
    dead = np.zeros(n, bool)
    deaths = 0
    while not swarm.done:
        life_before = swarm.state()[:, 5]
        alive_before = swarm.alive
        obs, rewards, terminated, truncated, info = swarm.step(random_actions(rng, n))
        # Terminated once, only agents alive before the step, exactly when their life runs out.
        assert not (terminated & dead).any()
        assert (terminated <= alive_before).all()
        assert (life_before[terminated] <= 1 + 1e-3).all()
        assert (life_before[alive_before & ~terminated] > 1 - 1e-3).all()
        assert (terminated == info["died"]).all()
        # The just-died get their last observation (their heading at least is non-zero).
        assert (np.abs(obs[terminated, -2:]).sum(axis=1) > 0).all()
        dead |= terminated
        deaths += int(terminated.sum())
        assert not (info["alive"] & dead).any() and not (swarm.alive & dead).any()
        gone = dead & ~terminated
        assert (obs[gone] == 0).all() and (rewards[gone] == 0).all()
        assert not truncated[dead].any()
        assert (swarm.state()[dead] == 0).all()
        assert not info["action_mask"][dead, 1:].any()
        # Dead agents vanish from the others' sensors and from the occupancy.
        check_swarm_obs(swarm, sensors, obs, info["alive"] | terminated)
        assert swarm.metrics().deaths == deaths
        assert swarm.metrics().alive == int(swarm.alive.sum())
    assert 0 < deaths < n, "the scenario must have deaths and survivors"


def test_just_died_agent_and_vanishing() -> None:
    """B dies at step 1 (tiny lifetime); A, dormant until step 1, does not age before.

    B's last observation sees A ahead; afterwards A's object detector no longer sees
    B's cell, and A may move into it.
    """
    cfg = SwarmConfig(n_agents=2, max_steps=10).replace(enabled=True, mean_lifetime=1e-9)
    swarm = Swarm(cfg)
    # A (index 0) at (1, 0), dormant until t=1; B (index 1) at (0, 0), facing east.
    obs0 = swarm.reset(seed=0, options={"positions": [[1, 0], [0, 0]],
                                        "activation_step": [1, 0]})
    assert swarm.dormant.tolist() == [True, False]
    assert obs0[1, 20] == 1.0, "B's E cell holds dormant A"
    assert obs0[1, 0:20:4].sum() == 0, "dormant A is not seen by a neighbour detector"
    obs, _, terminated, _, info = swarm.step(np.array([0, 0]))
    assert terminated.tolist() == [False, True]
    assert info["alive"].tolist() == [True, False]
    # B's last observation: A (active now) straight ahead at range 1.
    assert obs[1, 8:12].tolist() == [1.0, 1.0, 0.0, 0.0]
    assert obs[1, 20] == 1.0
    # A: B's cell (west of A) is free now, and A does not see B.
    assert obs[0, 24] == 0.0 and obs[0, 0:20:4].sum() == 0
    assert info["action_mask"][0].all()
    _, _, terminated, _, info = swarm.step(np.array([5, 3]))
    assert info["moved"].tolist() == [True, False] and swarm.positions[0].tolist() == [0, 0]
    assert terminated.tolist() == [True, False], "A's own tiny lifetime runs from t=1"
    assert swarm.done
    with pytest.raises(RuntimeError, match="over"):
        swarm.step(np.array([0, 0]))


# -- dormancy -----------------------------------------------------------------------------
def test_dormant_activation() -> None:
    positions = [[0, 0], [1, 0], [0, 5], [10, 10]]
    activation = [0, 3, 3, 0]
    cfg = SwarmConfig(n_agents=4, max_steps=8).replace(enabled=True, mean_lifetime=1e6)
    swarm, sensors = recording_swarm(cfg)
    obs = swarm.reset(seed=1, options={"positions": positions, "activation_step": activation})
    life0 = swarm.state()[:, 5]
    sleeping = np.array([False, True, True, False])
    assert (swarm.dormant == sleeping).all() and (swarm.alive == ~sleeping).all()
    assert (obs[sleeping] == 0).all()
    for t in range(1, 4):
        before = swarm.positions
        obs, rewards, *_, info = swarm.step(np.array([1, 5, 7, 0]))
        check_swarm_obs(swarm, sensors, obs, info["alive"])
        if t < 3:
            assert (info["dormant"] == sleeping).all()
            assert (swarm.positions[sleeping] == before[sleeping]).all()
            assert not info["moved"][sleeping].any() and not info["blocked"][sleeping].any()
            assert (obs[sleeping] == 0).all() and (rewards[sleeping] == 0).all()
            assert info["blocked"][0], "a dormant agent's cell is occupied"
            assert not info["action_mask"][sleeping, 1:].any()
        else:
            assert not info["dormant"].any() and info["alive"].all()
            assert (obs[sleeping, -2:] != 0).any(axis=1).all()
            assert (rewards[sleeping] == 0).all(), "they have not acted yet"
    assert (swarm.state()[sleeping, 5] == life0[sleeping]).all(), "dormant agents do not age"
    assert swarm.state()[~sleeping, 5] == pytest.approx(life0[~sleeping] - 3, abs=1e-3)
    *_, info = swarm.step(np.array([0, 1, 1, 0]))
    assert info["moved"][1] and info["moved"][2]
    # Net displacement of a woken agent counts from where it woke.
    assert swarm.metrics().easterly == pytest.approx(2 / 4)


def test_done_follows_deaths_and_wakings() -> None:
    """``done`` (kept from counts of active and dormant agents) equals its definition over
    the arrays at every step: staggered wakings, short lifetimes, everyone dead at the end."""
    cfg = SwarmConfig(n_agents=40, max_steps=400).replace(enabled=True, mean_lifetime=6.0)
    swarm = Swarm(cfg)
    swarm.reset(seed=3, options={"activation_step": np.arange(40) % 7 * 4})
    rng = np.random.default_rng(0)
    steps = 0
    while True:
        expected = swarm.t >= cfg.max_steps or not (swarm.alive.any() or swarm.dormant.any())
        assert swarm.done == expected, swarm.t
        if expected:
            break
        swarm.step(rng.integers(0, 9, 40))
        steps += 1
    assert swarm.t < cfg.max_steps and not swarm.alive.any() and steps > 24


def test_activation_step_scalar_and_all_dormant() -> None:
    swarm = Swarm(SwarmConfig(n_agents=3, max_steps=5))
    obs = swarm.reset(seed=0, options={"activation_step": 2})
    assert swarm.dormant.all() and (obs == 0).all() and not swarm.done
    swarm.step(np.ones(3, np.int64))
    obs, *_, info = swarm.step(np.ones(3, np.int64))
    assert info["alive"].all() and (np.abs(obs[:, -2:]).sum(axis=1) > 0).all()


# -- time limit ---------------------------------------------------------------------------
def test_truncation_and_end() -> None:
    swarm = Swarm(SwarmConfig(n_agents=5, max_steps=4))
    with pytest.raises(RuntimeError, match="reset"):
        swarm.step(np.zeros(5, np.int64))
    swarm.reset(seed=0)
    for t in range(1, 5):
        assert not swarm.done
        _, _, terminated, truncated, info = swarm.step(np.zeros(5, np.int64))
        assert info["t"] == t == swarm.t
        assert not terminated.any()
        assert truncated.tolist() == [t == 4] * 5
    assert swarm.done
    with pytest.raises(RuntimeError, match="over"):
        swarm.step(np.zeros(5, np.int64))
    swarm.reset(seed=0)
    assert swarm.t == 0 and not swarm.done


# -- determinism --------------------------------------------------------------------------
def rollout(cfg: SwarmConfig, seed: int, steps: int | None = None) -> list[Step]:
    swarm = Swarm(cfg)
    obs = swarm.reset(seed=seed)
    out: list[Step] = [(obs, np.zeros(0), np.zeros(0), np.zeros(0), {"state": swarm.state()})]
    rng = np.random.default_rng(seed + 1)
    while not swarm.done and (steps is None or len(out) <= steps):
        step = swarm.step(random_actions(rng, cfg.n_agents))
        step[4]["state"] = swarm.state()
        step[4]["metrics"] = np.array(list(swarm.metrics().as_dict().values()))
        out.append(step)
    return out


def test_whole_episode_determinism() -> None:
    cfg = SwarmConfig.preset("death+imperfect", n_agents=60, side=60, mean_lifetime=300.0)
    a, b = rollout(cfg, 11), rollout(cfg, 11)
    assert len(a) == len(b) == 501
    for u, v in zip(a, b):
        assert_steps_equal(u, v)
    assert a[-1][4]["alive"].sum() < 60, "deaths must happen"
    c = rollout(cfg, 12, steps=3)
    assert not np.array_equal(a[0][0], c[0][0])
    assert not np.array_equal(a[3][0], c[3][0])


def test_same_results_with_one_and_two_threads() -> None:
    cfg = SwarmConfig.preset("death+imperfect", n_agents=400, max_steps=30, mean_lifetime=60.0)
    saved = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = rollout(cfg, 3)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = rollout(cfg, 3)
    finally:
        numba.set_num_threads(saved)
    for u, v in zip(one, two):
        assert_steps_equal(u, v)


def test_unseeded_reset_carries_the_stream_on() -> None:
    cfg = SwarmConfig(n_agents=20).replace(imperfect=True)
    a, b = Swarm(cfg), Swarm(cfg)
    first = a.reset(seed=4)
    b.reset(seed=4)
    second = a.reset()
    np.testing.assert_array_equal(second, b.reset())
    assert not np.array_equal(first, second)


# -- bad input ----------------------------------------------------------------------------
def twin_swarms(steps: int = 3) -> tuple[Swarm, Swarm, np.random.Generator]:
    """Two identical imperfect-sensing swarms with deaths, a few steps in."""
    cfg = SwarmConfig.preset("death+imperfect", n_agents=30, side=20, mean_lifetime=50.0)
    a, b = Swarm(cfg), Swarm(cfg)
    a.reset(seed=9)
    b.reset(seed=9)
    rng = np.random.default_rng(9)
    for _ in range(steps):
        acts = random_actions(rng, 30)
        a.step(acts)
        b.step(acts)
    return a, b, rng


def assert_twins_continue_alike(a: Swarm, b: Swarm, rng: np.random.Generator) -> None:
    for _ in range(3):
        acts = random_actions(rng, a.n_agents)
        assert_steps_equal(a.step(acts), b.step(acts))
    assert a.metrics() == b.metrics()


N = 30
BAD_OPTIONS: list[tuple[dict[str, Any], str]] = [
    ({"positions": np.zeros((N - 1, 2), np.int64)}, r"options\['positions'\] has shape"),
    ({"positions": np.zeros((N, 3), np.int64)}, r"options\['positions'\] has shape"),
    ({"positions": np.arange(2 * N).reshape(N, 2) + 0.5}, r"options\['positions'\].*whole"),
    ({"positions": np.full((N, 2), "a")}, r"options\['positions'\] has dtype"),
    ({"positions": np.stack([np.arange(N), np.zeros(N)], 1).astype(np.int64) * 0},
     r"options\['positions'\]: agent 1 shares cell"),
    ({"positions": np.stack([np.arange(N), np.arange(N)], 1) + 2**30},
     r"options\['positions'\] out of range"),
    ({"positions": np.stack([np.arange(N), np.arange(N)], 1) - 2**62},
     r"options\['positions'\] out of range"),
    ({"positions": np.stack([np.arange(N), np.arange(N)], 1) * (np.arange(N) > 0)[:, None]
      + np.array([[np.iinfo(np.int64).min, 0]] + [[0, 0]] * (N - 1))},
     r"options\['positions'\] out of range"),
    ({"activation_step": -1}, r"options\['activation_step'\]"),
    ({"activation_step": 1.5}, r"options\['activation_step'\]"),
    ({"activation_step": [0] * (N - 1)}, r"options\['activation_step'\]"),
    ({"types": [1] * N}, r"options\['types'\].*n_types=1"),
    ({"types": [0] * (N + 1)}, r"options\['types'\]"),
    ({"colour": 1}, r"unknown reset option.*colour"),
]


@pytest.mark.parametrize("options,pattern", BAD_OPTIONS)
@pytest.mark.parametrize("seed", [None, 99])
def test_bad_reset_options_raise_and_change_nothing(options: dict, pattern: str,
                                                    seed: int | None) -> None:
    a, b, rng = twin_swarms()
    with pytest.raises(ValueError, match=pattern):
        a.reset(seed=seed, options=options)
    assert_twins_continue_alike(a, b, rng)


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3"])
def test_bad_seed(seed: Any) -> None:
    a, b, rng = twin_swarms()
    with pytest.raises(ValueError, match="seed"):
        a.reset(seed=seed)
    assert_twins_continue_alike(a, b, rng)


def test_positions_error_is_a_value_error_and_arena_checked() -> None:
    swarm = Swarm(SwarmConfig(n_agents=2, arena=(5, 5)))
    with pytest.raises(PositionsError, match=r"agent 1 at \(5, 0\) is outside the arena"):
        swarm.reset(options={"positions": [[0, 0], [5, 0]]})
    assert issubclass(PositionsError, ValueError)
    swarm.reset(options={"positions": [[0, 0], [4, 4]]})
    assert swarm.positions.tolist() == [[0, 0], [4, 4]]


BAD_ACTIONS: list[tuple[Callable[[np.ndarray], Any], str]] = [
    (lambda a: a[:-1], r"actions has shape \(29,\)"),
    (lambda a: a[:, None], r"actions has shape \(30, 1\)"),
    (lambda a: a.astype(np.float64), "actions has dtype float64"),
    (lambda a: a.astype(bool), "actions has dtype bool"),
    (lambda a: a.astype(str), "actions has dtype"),
    (lambda a: np.where(np.arange(N) == 7, 9, a), r"actions\[7\]=9 is invalid: allowed 0..8"),
    (lambda a: np.where(np.arange(N) == 3, -1, a), r"actions\[3\]=-1 is invalid"),
    (lambda a: np.where(np.arange(N) >= 12, 2**40, a), r"actions\[12\]=1099511627776"),
    (lambda a: list(a) + [0], "actions has shape"),
]


@pytest.mark.parametrize("make,pattern", BAD_ACTIONS)
def test_bad_actions_raise_and_change_nothing(make: Callable, pattern: str) -> None:
    a, b, rng = twin_swarms()
    with pytest.raises(ValueError, match=pattern):
        a.step(make(np.ones(N, np.int64)))
    assert_twins_continue_alike(a, b, rng)


def test_actions_of_dead_agents_are_ignored() -> None:
    cfg = SwarmConfig(n_agents=2, max_steps=5).replace(enabled=True, mean_lifetime=1e-9)
    swarm = Swarm(cfg)
    swarm.reset(seed=0, options={"positions": [[0, 0], [3, 0]], "activation_step": [0, 2]})
    swarm.step(np.array([1, 1]))
    assert not swarm.alive[0]
    *_, info = swarm.step(np.array([1, 1]))
    assert not info["moved"][0] and not info["blocked"][0]


def test_python_list_actions_accepted() -> None:
    swarm = Swarm(SwarmConfig(n_agents=2, max_steps=3))
    swarm.reset(seed=0, options={"positions": [[0, 0], [5, 5]]})
    swarm.step([1, 3])
    assert swarm.positions.tolist() == [[1, 0], [5, 6]]


# -- metrics ------------------------------------------------------------------------------
def test_metrics_scripted_by_hand() -> None:
    """Three agents, four steps, one bump into the arena's wall: every figure by hand."""
    positions = [[0, 0], [30, 0], [100, 100]]
    script = [[1, 1, 3], [1, 5, 3], [2, 7, 1], [5, 0, 7]]
    cfg = SwarmConfig(n_agents=3, max_steps=10, arena=(200, 200)).replace(coverage_radius=1.0)
    swarm = Swarm(cfg)
    swarm.reset(seed=0, options={"positions": positions})
    for acts in script:
        swarm.step(np.array(acts))
    m = swarm.metrics()
    # Agent 0: E, E, NE, W -> (2, 1); x motion 4, y motion 1.
    # Agent 1: E, W, S (into the wall: blocked), stay -> (30, 0); x motion 2.
    # Agent 2: N, N, E, S -> (101, 101); x motion 1, y motion 3.
    assert swarm.positions.tolist() == [[2, 1], [30, 0], [101, 101]]
    assert m.easterly == pytest.approx((2 + 0 + 1) / 3)
    assert m.x_dist == pytest.approx((2 + 0 + 1) / 3)
    assert m.x_motion == pytest.approx((4 + 2 + 1) / 3)
    assert m.y_dist == pytest.approx((1 + 0 + 1) / 3)
    assert m.y_motion == pytest.approx((1 + 0 + 3) / 3)
    assert m.total_dist == pytest.approx((math.hypot(2, 1) + 0 + math.hypot(1, 1)) / 3)
    assert m.efficiency == pytest.approx(3 / 7)
    # Nearest neighbours: 0-1 at hypot(28, 1) ~ 28.02 (in 24..36); 2 is alone.
    assert m.spacing_in_tolerance == pytest.approx(2 / 3)
    assert m.blocked_moves == 1 and m.deaths == 0 and m.alive == 3 and m.step == 4
    # Radius 1: a plus of 5 cells per agent, no overlap now; (30, -1) is outside the arena.
    assert m.covered_area == 14
    swept = ref.covered_cells([(0, 0), (30, 0), (100, 100)], 1.0)
    for cells_t in ([(1, 0), (31, 0), (100, 101)], [(2, 0), (30, 0), (100, 102)],
                    [(3, 1), (30, 0), (101, 102)], [(2, 1), (30, 0), (101, 101)]):
        swept |= ref.covered_cells(cells_t, 1.0)
    assert m.swept_area == len(ref.covered_cells(swept, 0.0, (200, 200)))
    assert set(m.as_dict()) >= set(TABLE1_COLUMNS)


@SLOW
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_metrics_match_reference(seed: int, death: bool) -> None:
    n = 25
    cfg = SwarmConfig(n_agents=n, max_steps=40, arena=(30, 30)).replace(
        side=30, enabled=death, mean_lifetime=30.0, coverage_radius=4.0)
    swarm = Swarm(cfg)
    swarm.reset(seed=seed)
    start = [tuple(p) for p in swarm.positions.tolist()]
    x_motion, y_motion = [0] * n, [0] * n
    blocked = deaths = 0
    swept = ref.covered_cells(start, 4.0, (30, 30))
    rng = np.random.default_rng(seed)
    while not swarm.done:
        before = swarm.positions
        _, _, terminated, _, info = swarm.step(random_actions(rng, n))
        delta = np.abs(swarm.positions - before)
        for i in range(n):
            x_motion[i] += int(delta[i, 0])
            y_motion[i] += int(delta[i, 1])
        blocked += int(info["blocked"].sum())
        deaths += int(terminated.sum())
        alive = swarm.alive
        swept |= ref.covered_cells([tuple(p) for p in swarm.positions[alive].tolist()], 4.0,
                                   (30, 30))
        m = swarm.metrics()
        live = np.flatnonzero(alive)
        end = [tuple(p) for p in swarm.positions.tolist()]
        want = ref.motion_columns([start[i] for i in live], [end[i] for i in live],
                                  [x_motion[i] for i in live], [y_motion[i] for i in live])
        for name in TABLE1_COLUMNS:
            assert getattr(m, name) == pytest.approx(want[name], abs=1e-12), name
        pos = swarm.positions
        ok = ref.spacing_ok(pos[:, 0], pos[:, 1], alive, 30.0, 6.0)
        assert m.spacing_in_tolerance == pytest.approx(sum(ok) / max(len(live), 1))
        assert m.blocked_moves == blocked and m.deaths == deaths and m.alive == len(live)
        assert m.covered_area == len(ref.covered_cells([end[i] for i in live], 4.0, (30, 30)))
        assert m.swept_area == len(swept)


# -- rewards ------------------------------------------------------------------------------
@SLOW
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_reward_terms_match_reference(seed: int, dormant: bool) -> None:
    n = 30
    weights = {"progress": 0.3, "spacing": 0.7, "blocked": -0.5, "coverage": 0.01}
    cfg = SwarmConfig(n_agents=n, max_steps=25).replace(
        side=25, enabled=True, mean_lifetime=40.0, **weights)
    swarm = Swarm(cfg)
    rng = np.random.default_rng(seed)
    activation = rng.integers(0, 5, n) * (rng.random(n) < 0.3) if dormant else 0
    swarm.reset(seed=seed, options={"activation_step": activation})
    swept = ref.covered_cells([tuple(p) for p in swarm.positions[swarm.alive].tolist()], 15.0)
    while not swarm.done:
        acted = swarm.alive
        before = swarm.positions
        _, rewards, _, _, info = swarm.step(random_actions(rng, n))
        pos = swarm.positions
        terms = info["reward_terms"]
        dx = pos[:, 0] - before[:, 0]
        assert terms["progress"].tolist() == np.where(acted, dx, 0).tolist()
        # Spacing of each acting agent (the just-died too) against those alive after the step.
        d2 = ref.nearest_sq(pos[:, 0], pos[:, 1], acted, info["alive"])
        spacing = np.array([bool(acted[i]) and 24**2 <= d2[i] <= 36**2 for i in range(n)])
        assert terms["spacing"].tolist() == spacing.astype(np.float32).tolist()
        assert terms["blocked"].tolist() == (info["blocked"] & acted).tolist()
        new = ref.covered_cells([tuple(p) for p in pos[info["alive"]].tolist()], 15.0) - swept
        swept |= new
        share = len(new) / max(int(acted.sum()), 1)
        assert np.allclose(terms["coverage"], np.where(acted, share, 0.0), rtol=1e-6)
        want = sum(w * terms[k].astype(np.float64) for k, w in weights.items())
        np.testing.assert_allclose(rewards, want, rtol=1e-5, atol=1e-6)
        assert rewards.dtype == np.float32 and (rewards[~acted] == 0).all()


@pytest.mark.parametrize("preset", ["death+imperfect", "perimeter"])
def test_threaded_kernels_give_the_serial_results(preset: str,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """The threaded variants of every kernel (from SWARM_PARALLEL_MIN_AGENTS; here forced,
    at 2,500 agents: the sensing kernel shares out three chunks of observers), the sensing
    one's vector steps, the chemical sensor's and the banded coverage stamps (from
    coverage.BANDS_MIN_AGENTS; forced too) included, give the serial bits."""
    from swarm_env import coverage, parallel

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")
    cfg = SwarmConfig.preset(preset, n_agents=2500, max_steps=20, mean_lifetime=60.0)
    banded = []
    add_step_bands = coverage.SweptArea.add_step_bands
    monkeypatch.setattr(coverage.SweptArea, "add_step_bands",
                        lambda self, *args: banded.append(1) or add_step_bands(self, *args))
    chosen: list[tuple[int, bool]] = []  # (pair, threaded?) of every for_agents call
    for_agents = parallel.KernelPair.for_agents

    def spy(pair: parallel.KernelPair, n_agents: int) -> object:
        kernel = for_agents(pair, n_agents)
        if pair.min_agents <= n_agents:  # (the row copies thread from 100,000 agents)
            chosen.append((id(pair), kernel is pair.threaded))
        return kernel

    monkeypatch.setattr(parallel.KernelPair, "for_agents", spy)
    saved = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        serial = rollout(cfg, 4)
        assert not banded and chosen and not any(threaded for _, threaded in chosen)
        pairs = {pair for pair, _ in chosen}
        chosen.clear()
        numba.set_num_threads(2)
        monkeypatch.setattr(parallel, "PARALLEL_MIN_AGENTS", 0)
        monkeypatch.setattr(coverage, "BANDS_MIN_AGENTS", 0)
        assert parallel.use_parallel(cfg.n_agents) and coverage.stamps_in_bands(cfg.n_agents)
        threaded = rollout(cfg, 4)
    finally:
        numba.set_num_threads(saved)
    for u, v in zip(serial, threaded):
        assert_steps_equal(u, v)
    assert len(banded) == cfg.max_steps  # every threaded step stamped in bands
    assert all(threaded for _, threaded in chosen)  # every kernel pair ran its threaded copy
    assert {pair for pair, _ in chosen} == pairs  # ... the same pairs as the serial run


def test_threaded_hashed_kernels_give_the_serial_results(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A swarm too spread out for any dense grid (``cell_grid.fitting_shape`` None: one agent
    10**9 inches away) senses, moves and finds nearest neighbours on the hashed kernels;
    their threaded copies (forced) give the serial bits."""
    from swarm_env import cell_grid, kernels, parallel

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")
    n = 2500
    cfg = SwarmConfig.preset("death+imperfect", n_agents=n, max_steps=4, mean_lifetime=60.0,
                             track_coverage=False)
    rng = np.random.default_rng(7)
    cells = rng.choice(500 * 500, size=n, replace=False)
    positions = np.stack([cells % 500, cells // 500], axis=1)
    positions[0] = (10**9, 10**9)
    bounds = cell_grid.bounding_cells(positions[:, 0].copy(), positions[:, 1].copy(),
                                      np.ones(n, bool), np.int64(0), np.int64(0))
    assert cell_grid.fitting_shape(bounds, (4, 7)) is None
    threaded_calls = []
    threaded = kernels.sense_neighbours.threaded
    monkeypatch.setattr(kernels, "sense_neighbours", parallel.KernelPair(
        serial=kernels.sense_neighbours.serial,
        threaded=lambda *a: threaded_calls.append(1) or threaded(*a)))

    def run() -> list[Step]:
        swarm = Swarm(cfg)
        out = [(swarm.reset(seed=3, options={"positions": positions}), np.zeros(0),
                np.zeros(0), np.zeros(0), {"state": swarm.state()})]
        actions = np.random.default_rng(4)
        while not swarm.done:
            step = swarm.step(actions.integers(0, 9, n))
            assert swarm._state.move_grid is None  # the hash-table moves too
            step[4]["state"] = swarm.state()
            step[4]["spacing"] = swarm.nearest_neighbour_sq()
            out.append(step)
        return out

    saved = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        serial = run()
        assert not threaded_calls
        numba.set_num_threads(2)
        monkeypatch.setattr(parallel, "PARALLEL_MIN_AGENTS", 0)
        threaded_run = run()
    finally:
        numba.set_num_threads(saved)
    assert len(threaded_calls) == cfg.max_steps + 1  # the reset's observation and each step's
    for u, v in zip(serial, threaded_run):
        assert_steps_equal(u, v)


@pytest.mark.parametrize("bit_generator", [np.random.PCG64, np.random.PCG64DXSM,
                                           np.random.Philox, np.random.SFC64,
                                           np.random.MT19937])
def test_step_keys_are_the_generators_uint64_draws(bit_generator: type) -> None:
    """The fast raw read gives integers(0, 2**64 - 1, endpoint=True)'s values and leaves
    the generator where it would be (MT19937, 32-bit raw output, takes integers itself)."""
    swarm = Swarm(SwarmConfig(n_agents=4))
    swarm._rng = np.random.Generator(bit_generator(8))
    expected = np.random.Generator(bit_generator(8))
    keys = [swarm._next_key() for _ in range(4)]
    want = [expected.integers(0, 2**64 - 1, dtype=np.uint64, endpoint=True) for _ in range(4)]
    assert keys == want and all(type(k) is np.uint64 for k in keys)
    assert swarm.np_random.random() == expected.random()
