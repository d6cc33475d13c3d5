"""The PettingZoo layer: conformance tests, determinism, bad input, dead and dormant agents."""

from __future__ import annotations

import pickle
import re
import warnings
from collections.abc import Callable
from typing import Any

import cloudpickle
import numpy as np
import pettingzoo
import pytest
from gymnasium import spaces
from pettingzoo import test as pz_test

from swarm_env import STATE_COLUMNS, ConfigError, Swarm, SwarmConfig
from swarm_env import pettingzoo_env as pz_env
from swarm_env.pettingzoo_env import SwarmParallelEnv, env, parallel_env

N = 20
SMALL: dict[str, Any] = {"n_agents": N, "imperfect": True, "enabled": True,
                         "mean_lifetime": 25.0, "side": 120}
"""20 agents close together, imperfect sensing, death with a short mean lifetime."""

OPTIONS_WARNING = r"reset options \['options'\]"
"""PettingZoo's API tests pass options={'options': 1}; the env warns and ignores it."""


def small(**kw: Any) -> SwarmParallelEnv:
    return parallel_env(**{**SMALL, **kw})


def random_actions(e: SwarmParallelEnv, rng: np.random.Generator) -> dict[str, int]:
    return dict(zip(e.agents, rng.integers(0, 9, size=len(e.agents)).tolist()))


def strict(fn: Callable[[], Any]) -> Any:
    """Run fn with every warning an error, except the documented, expected one (no column's
    low equals its high, so api_test's equal-bounds warning is an error too)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=OPTIONS_WARNING)
        return fn()


def assert_same_step(a: tuple, b: tuple) -> None:
    """Two step (or reset) results are equal, to the bit."""
    assert len(a) == len(b)
    for da, db in zip(a, b):
        assert list(da) == list(db)
        for key in da:
            va, vb = da[key], db[key]
            if isinstance(va, dict):
                assert va.keys() == vb.keys()
                for k in va:
                    np.testing.assert_array_equal(va[k], vb[k])
            else:
                np.testing.assert_array_equal(va, vb)


# -- PettingZoo's own conformance tests ------------------------------------------------------
def test_parallel_api_test() -> None:
    e = small()
    strict(lambda: pz_test.parallel_api_test(e, num_cycles=1000))
    assert e.swarm.metrics().deaths > 0  # the run did exercise deaths


def test_aec_api_test() -> None:
    strict(lambda: pz_test.api_test(env(**SMALL), num_cycles=1000))


def test_parallel_seed_test() -> None:
    strict(lambda: pz_test.parallel_seed_test(lambda: small()))


def test_aec_seed_test() -> None:
    strict(lambda: pz_test.seed_test(lambda: env(**SMALL), num_cycles=50))


def test_max_cycles_test() -> None:
    pz_test.max_cycles_test(pz_env)


def test_state_test() -> None:
    strict(lambda: pz_test.state_test(env(**SMALL), small(), num_cycles=10))


# -- determinism ----------------------------------------------------------------------------
def rollout(seed: int, action_seed: int) -> list[tuple]:
    e = small(max_cycles=120)
    rng = np.random.default_rng(action_seed)
    steps = [e.reset(seed=seed)]
    while e.agents:
        steps.append(e.step(random_actions(e, rng)))
    return steps


def test_same_seed_same_episode_to_the_bit() -> None:
    a, b = rollout(3, 7), rollout(3, 7)
    assert len(a) == len(b) > 2
    for sa, sb in zip(a, b):
        assert_same_step(sa, sb)
    assert any(any(s[2].values()) for s in a[1:])  # someone died on the way


def test_different_seed_differs() -> None:
    a, b = rollout(3, 7), rollout(4, 7)
    obs_a = np.stack(list(a[0][0].values()))
    obs_b = np.stack(list(b[0][0].values()))
    assert not np.array_equal(obs_a, obs_b)


def test_reset_seed_matches_the_core() -> None:
    e = small()
    obs, _ = e.reset(seed=11)
    core = Swarm(e.config)
    core_obs = core.reset(seed=11)
    np.testing.assert_array_equal(np.stack([obs[a] for a in e.agents]), core_obs)


# -- spaces ---------------------------------------------------------------------------------
def test_spaces_are_cached_and_match_the_core() -> None:
    e = small()
    for agent in e.possible_agents[:3] + e.possible_agents[-1:]:
        assert e.observation_space(agent) is e.observation_space(agent)
        assert e.action_space(agent) is e.action_space(agent)
    box = e.observation_space("robot_0")
    assert isinstance(box, spaces.Box) and box.dtype == np.float32
    assert box.shape == (e.swarm.obs_dim,)
    np.testing.assert_array_equal(box.low, e.swarm.obs_low)
    np.testing.assert_array_equal(box.high, e.swarm.obs_high)
    assert e.action_space("robot_5") == spaces.Discrete(9)
    assert e.possible_agents == [f"robot_{i}" for i in range(N)]
    assert e.state_space is e.state_space
    assert e.state_space.shape == (N * len(STATE_COLUMNS),)


@pytest.mark.parametrize("method", ["observation_space", "action_space", "observe"])
@pytest.mark.parametrize("agent", ["robot_20", "robot_-1", "player_0", 3, None])
def test_unknown_agent_is_a_value_error(method: str, agent: Any) -> None:
    e = small()
    e.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape(f"unknown agent {agent!r}")):
        getattr(e, method)(agent)


# -- bad actions ----------------------------------------------------------------------------
BAD_ACTIONS = [1.0, np.float32(2.0), "1", True, np.bool_(True), None, np.array([1]),
               np.array(1.0), np.array([[2]]), [1], 9, -1, np.int64(9), np.uint8(200),
               2**70, np.uint64(2**64 - 1), np.array(-3)]


@pytest.mark.parametrize("value", BAD_ACTIONS, ids=repr)
def test_bad_action_raises_naming_agent_and_value_and_changes_nothing(value: Any) -> None:
    e, fresh = small(), small()
    e.reset(seed=5)
    fresh.reset(seed=5)
    rng = np.random.default_rng(0)
    actions = random_actions(e, rng)
    bad = dict(actions)
    bad["robot_7"] = value
    with pytest.raises(ValueError, match=r"agent 'robot_7'.*invalid") as err:
        e.step(bad)
    assert repr(value)[:20] in str(err.value)
    assert_same_step(e.step(actions), fresh.step(actions))


@pytest.mark.parametrize("name", ["robot_99", "robot_x", 7, ("robot_1",)])
def test_unknown_agent_in_actions_raises_and_changes_nothing(name: Any) -> None:
    e, fresh = small(), small()
    e.reset(seed=5)
    fresh.reset(seed=5)
    actions = random_actions(e, np.random.default_rng(1))
    with pytest.raises(ValueError, match=re.escape(f"unknown agent {name!r}")):
        e.step({**actions, name: 1})
    assert_same_step(e.step(actions), fresh.step(actions))


def test_actions_must_be_a_dict() -> None:
    e = small()
    e.reset(seed=0)
    with pytest.raises(TypeError, match="allowed a dict"):
        e.step([1] * N)


@pytest.mark.parametrize("convert", [int, np.int8, np.uint8, np.int32, np.int64, np.uint64,
                                     np.array], ids=lambda c: c.__name__)
def test_accepted_integer_types_act_like_ints(convert: Callable[[int], Any]) -> None:
    e, ref = small(), small()
    e.reset(seed=2)
    ref.reset(seed=2)
    actions = random_actions(e, np.random.default_rng(3))
    converted = {a: convert(v) for a, v in actions.items()}
    assert_same_step(e.step(converted), ref.step(actions))


def test_step_before_reset_is_a_runtime_error() -> None:
    with pytest.raises(RuntimeError, match="before reset"):
        small().step({})


# -- missing, dead and dormant agents -------------------------------------------------------
def test_missing_action_means_stay() -> None:
    e, ref = small(enabled=False), small(enabled=False)
    e.reset(seed=4)
    ref.reset(seed=4)
    actions = dict.fromkeys(e.agents, 1)  # everyone east
    before = e.swarm.positions
    partial = {a: v for a, v in actions.items() if a not in ("robot_0", "robot_13")}
    explicit = {**actions, "robot_0": 0, "robot_13": 0}
    out = e.step(partial)
    assert_same_step(out, ref.step(explicit))
    after = e.swarm.positions
    np.testing.assert_array_equal(after[[0, 13]], before[[0, 13]])
    assert out[4]["robot_0"]["moved"] is False
    assert set(out[0]) == set(actions)  # an agent without an action still gets its dicts


def run_until_death(e: SwarmParallelEnv, rng: np.random.Generator) -> tuple[tuple, list[str]]:
    """Step with random actions until a step in which someone dies; (result, the dead)."""
    for _ in range(400):
        out = e.step(random_actions(e, rng))
        dead = [a for a, t in out[2].items() if t]
        if dead:
            return out, dead
    raise AssertionError("nobody died in 400 steps")


def test_death_gives_termination_with_last_observation_then_gone() -> None:
    e = small()
    e.reset(seed=9)
    rng = np.random.default_rng(9)
    live_before = list(e.agents)
    out, dead = run_until_death(e, rng)
    obs, rewards, terms, truncs, infos = out
    assert set(obs) == set(live_before)
    for a in dead:
        assert terms[a] is True and truncs[a] is False
        assert type(rewards[a]) is float and infos[a]["action_mask"].shape == (9,)
        assert e.observation_space(a).contains(obs[a])
        assert np.any(obs[a] != 0)  # a real observation, not a zeroed row
        np.testing.assert_array_equal(obs[a], e.observe(a))
        assert a not in e.agents
    nxt = e.step(random_actions(e, rng))
    for a in dead:
        assert all(a not in d for d in nxt)
    assert e.agents == [a for a in live_before if a not in dead
                        and not (a in nxt[2] and nxt[2][a])]


def test_a_dead_agents_action_is_ignored() -> None:
    e, twin = small(), small()
    e.reset(seed=9)
    twin.reset(seed=9)
    rng = np.random.default_rng(9)
    for _ in range(400):
        actions = random_actions(e, rng)
        out = e.step(actions)
        twin.step(actions)
        dead = [a for a, t in out[2].items() if t]
        if dead:
            break
    actions = random_actions(e, rng)
    with_dead = {**actions, **dict.fromkeys(dead, "garbage"), dead[0]: 8}
    assert_same_step(e.step(with_dead), twin.step(actions))


def test_max_cycles_truncates_everyone() -> None:
    e = small(enabled=False, max_cycles=5)
    e.reset(seed=0)
    rng = np.random.default_rng(0)
    for t in range(1, 6):
        agents = list(e.agents)
        _, _, terms, truncs, _ = e.step(random_actions(e, rng))
        assert list(truncs) == agents
        assert all(truncs.values()) == (t == 5) and any(truncs.values()) == (t == 5)
        assert not any(terms.values())
    assert e.agents == []
    with pytest.warns(UserWarning, match="episode ended"):
        assert e.step({"robot_0": 1}) == ({}, {}, {}, {}, {})


def test_max_cycles_defaults_to_max_steps_and_can_be_set() -> None:
    assert small().max_cycles == 500
    assert small(max_steps=7).max_cycles == 7
    e = small(enabled=False)
    e.max_cycles = 3
    e.reset(seed=0)
    assert e.config.max_steps == 3
    for _ in range(3):
        e.step({})
    assert e.agents == []
    with pytest.raises(ValueError, match="max_cycles"):
        small(max_cycles=0)
    with pytest.raises(ValueError, match="max_cycles"):
        e.max_cycles = 2.5


def test_changing_max_cycles_keeps_unseeded_resets_deterministic() -> None:
    a, b = small(), small()
    for e in (a, b):
        e.reset(seed=1)
        e.max_cycles = 9
    assert_same_step(a.reset(), b.reset())
    assert a.config.max_steps == 9


def test_dormant_agents_join_when_they_wake() -> None:
    e = small(enabled=False, max_cycles=10)
    activation = np.zeros(N, dtype=np.int64)
    activation[[2, 5]] = 3
    obs, infos = e.reset(seed=1, options={"activation_step": activation})
    assert "robot_2" not in e.agents and "robot_5" not in e.agents
    assert set(obs) == set(infos) == set(e.agents) and len(e.agents) == N - 2
    for t in (1, 2):
        out = e.step({**dict.fromkeys(e.agents, 1), "robot_2": "ignored while dormant"})
        assert "robot_2" not in out[0] and "robot_2" not in e.agents
    obs, rewards, terms, truncs, infos = e.step(dict.fromkeys(e.agents, 1))
    for a in ("robot_2", "robot_5"):
        assert a in obs and rewards[a] == 0.0 and terms[a] is False and truncs[a] is False
        assert infos[a]["moved"] is False
        assert e.observation_space(a).contains(obs[a])
        assert a in e.agents
    assert e.agents == sorted(e.agents, key=lambda a: int(a.split("_")[1]))


def test_stepping_goes_on_while_only_dormant_agents_remain() -> None:
    e = parallel_env(n_agents=3, enabled=True, mean_lifetime=1.0, max_cycles=200)
    e.reset(seed=0, options={"activation_step": np.array([0, 0, 40])})
    t = 0
    while e.agents:
        e.step({})
        t += 1
    assert t < 40 and not e.swarm.done  # everyone active died; robot_2 still to wake
    while "robot_2" not in e.agents:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            obs = e.step({})[0]
        t += 1
    assert t == 40 and list(obs) == ["robot_2"]


# -- infos, state, observe, metrics ---------------------------------------------------------
def test_infos_hold_the_action_mask_and_what_each_agent_did() -> None:
    e = small(side=6)  # 20 agents in 36 cells: many occupied neighbour cells
    obs, infos = e.reset(seed=3)
    occ = e.swarm.obs_slices["ObjectDetector"]
    for a in e.agents:
        mask = infos[a]["action_mask"]
        assert mask.dtype == np.int8 and mask.shape == (9,) and mask[0] == 1
        np.testing.assert_array_equal(mask[1:], 1 - obs[a][occ].astype(np.int8))
    assert any(infos[a]["action_mask"].min() == 0 for a in e.agents)
    out = e.step(random_actions(e, np.random.default_rng(0)))
    core = e.last_step_info
    for a in out[0]:
        i = int(a.split("_")[1])
        assert out[4][a]["moved"] is bool(core["moved"][i])
        assert out[4][a]["blocked"] is bool(core["blocked"][i])
        np.testing.assert_array_equal(out[4][a]["action_mask"], core["action_mask"][i])
    assert any(i["blocked"] for i in out[4].values()) and any(i["moved"] for i in out[4].values())
    first, second = list(out[4].values())[:2]
    assert first["action_mask"].flags.writeable  # torch.as_tensor takes it without warning
    before, core_before = second["action_mask"].copy(), core["action_mask"].copy()
    first["action_mask"][:] = 7  # each agent's own copy: writing one changes no other
    np.testing.assert_array_equal(second["action_mask"], before)
    np.testing.assert_array_equal(core["action_mask"], core_before)


def test_state_observe_and_metrics_pass_through() -> None:
    e = small()
    obs, _ = e.reset(seed=2)
    s = e.state()
    assert s.dtype == np.float32 and s.shape == e.state_space.shape
    np.testing.assert_array_equal(s, e.swarm.state().ravel())
    assert e.state_space.contains(s)
    np.testing.assert_array_equal(e.observe("robot_4"), obs["robot_4"])
    out = e.step(dict.fromkeys(e.agents, 1))
    np.testing.assert_array_equal(e.observe("robot_4"), out[0]["robot_4"])
    assert e.metrics() == e.swarm.metrics()
    assert e.unwrapped.swarm is e.swarm


def test_rewards_and_flags_are_python_scalars_matching_the_core() -> None:
    e = small()
    e.reset(seed=6)
    core = Swarm(e.config)
    core.reset(seed=6)
    rng = np.random.default_rng(6)
    for _ in range(40):
        actions = random_actions(e, rng)
        array = np.zeros(N, dtype=np.int64)
        for a, v in actions.items():
            array[int(a.split("_")[1])] = v
        obs, rewards, terms, truncs, _ = e.step(actions)
        c_obs, c_rewards, c_terms, c_truncs, _ = core.step(array)
        for a in obs:
            i = int(a.split("_")[1])
            assert type(rewards[a]) is float and rewards[a] == float(c_rewards[i])
            assert type(terms[a]) is bool and terms[a] == bool(c_terms[i])
            assert type(truncs[a]) is bool and truncs[a] == bool(c_truncs[i])
            np.testing.assert_array_equal(obs[a], c_obs[i])


# -- construction, options, registry --------------------------------------------------------
def test_config_presets_and_overrides() -> None:
    e = parallel_env("imperfect", n_agents=12)
    assert e.config.sensing.imperfect and e.config.n_agents == 12 and not e.config.death.enabled
    base = SwarmConfig.preset("death", n_agents=9)
    e = parallel_env(base, imperfect=True)
    assert e.config.death.enabled and e.config.sensing.imperfect and e.num_agents == 0
    assert e.max_num_agents == 9
    with pytest.raises(ConfigError, match="unknown configuration field 'bogus'"):
        parallel_env(bogus=1)
    with pytest.raises(ValueError, match="preset='nope'"):
        parallel_env("nope")
    with pytest.raises(TypeError, match="config="):
        parallel_env(42)
    with pytest.raises(ValueError, match="render_mode='ansi'"):
        parallel_env(render_mode="ansi")


def test_reset_options_are_forwarded_and_unknown_ones_warned() -> None:
    e = parallel_env(n_agents=3)
    positions = np.array([[0, 0], [10, 0], [20, 5]])
    with pytest.warns(UserWarning, match=r"reset options \['colour'\]"):
        e.reset(seed=0, options={"positions": positions, "colour": "red"})
    np.testing.assert_array_equal(e.swarm.positions, positions)
    with pytest.raises(ValueError, match="positions"):
        e.reset(seed=0, options={"positions": np.array([[0, 0], [0, 0], [1, 1]])})


def test_registered_in_pettingzoo() -> None:
    par = pettingzoo.make("parallel", "swarm_v0", n_agents=7, max_cycles=4)
    assert isinstance(par, SwarmParallelEnv) and par.max_num_agents == 7 and par.max_cycles == 4
    aec = pettingzoo.make("aec", "swarm_v0", n_agents=5)
    assert isinstance(aec, pettingzoo.AECEnv) and isinstance(aec.unwrapped, SwarmParallelEnv)
    aec.reset(seed=0)
    assert aec.agent_selection == "robot_0"


def test_metadata() -> None:
    meta = SwarmParallelEnv.metadata
    assert meta["name"] == "swarm_v0" and meta["is_parallelizable"] is True
    assert meta["render_modes"] == ["human", "rgb_array"] and meta["render_fps"] > 0
    assert "Version History" in (SwarmParallelEnv.__doc__ or "")


# -- pickling -------------------------------------------------------------------------------
@pytest.mark.parametrize("dumps", [cloudpickle.dumps, pickle.dumps], ids=["cloudpickle", "pickle"])
def test_pickled_copy_continues_exactly_and_independently(dumps: Callable) -> None:
    e = small()
    e.reset()  # unseeded: the copy must carry the RNG state itself
    rng = np.random.default_rng(0)
    for _ in range(5):
        e.step(random_actions(e, rng))
    copy = pickle.loads(dumps(e))
    state_before = e.state()
    copy_rng = np.random.default_rng(1)
    for _ in range(3):  # stepping the copy does not touch the original
        copy.step(random_actions(copy, copy_rng))
    np.testing.assert_array_equal(e.state(), state_before)
    twin = pickle.loads(dumps(e))
    for _ in range(30):
        actions = random_actions(e, rng)
        assert_same_step(e.step(actions), twin.step(actions))
        if not e.agents:
            break
