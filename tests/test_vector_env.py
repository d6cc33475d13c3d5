"""SwarmVectorEnv: the Gymnasium vector face over the array core (one robot = one slot).

Shadow ``Swarm`` worlds stepped with the same seeds and actions, and the SB3 face
(``SwarmVecEnv``, the same slot logic), are the references.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from swarm_env import VECTOR_ENV_ID, DeathConfig, Swarm, SwarmConfig, SwarmVectorEnv, vector_env
from swarm_env.features import FeaturePipeline, FeatureSpec

N = 20


def small(preset: str = "death+imperfect", **overrides) -> SwarmConfig:
    base = {"n_agents": N, "max_steps": 9, "side": 100}
    base.update(overrides)
    return SwarmConfig.preset(preset, **base)


def deadly(**overrides) -> SwarmConfig:
    """A world where robots die every few steps (so deaths meet every path)."""
    return small(death=DeathConfig(enabled=True, mean_lifetime=40.0), **overrides)


def actions_for(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.integers(0, 9, size=n, dtype=np.int64)


def test_spaces_and_registration():
    env = gymnasium.make_vec(VECTOR_ENV_ID, num_envs=3 * N, config=small())
    base = env.unwrapped
    assert isinstance(base, SwarmVectorEnv) and base.n_swarms == 3 and env.num_envs == 3 * N
    assert env.single_action_space == gymnasium.spaces.Discrete(9)
    assert env.action_space.shape == (3 * N,)
    obs, infos = env.reset(seed=0)
    assert obs.shape == (3 * N, env.single_observation_space.shape[0]) == env.observation_space.shape
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert infos == {}
    assert env.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    raw = vector_env(small(), features=FeatureSpec(frame="raw", n_stack=1))
    assert raw.single_observation_space.shape == (len(raw.swarms[0].obs_columns),)


def test_make_of_a_single_robot_is_refused_with_the_routes():
    with pytest.raises(gymnasium.error.Error, match="make_vec.*parallel_env"):
        gymnasium.make(VECTOR_ENV_ID)


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_each_swarm_is_its_shadow_swarm_to_the_bit(mode):
    """Swarm k seeded s + k; rewards, terminations and the live slots' observations are the
    core's through the feature pipeline, over several episodes (automatic resets)."""
    config = deadly()
    spec = FeatureSpec()
    env = vector_env(config, n_swarms=2, autoreset_mode=mode)
    obs, _ = env.reset(seed=5)
    shadows = [Swarm(config) for _ in range(2)]
    pipes = [FeaturePipeline(spec, shadows[0].obs_columns, config.sensing.max_range,
                             config.n_types, N) for _ in range(2)]
    expected = [p.push(s.reset(seed=5 + k)) for k, (s, p) in enumerate(zip(shadows, pipes))]
    np.testing.assert_array_equal(obs, np.concatenate(expected))
    rng = np.random.default_rng(1)
    deaths = 0
    pending = [False, False]
    for _ in range(40):
        actions = actions_for(rng, env.num_envs)
        obs, rewards, term, trunc, _ = env.step(actions)
        for k, (swarm, pipe) in enumerate(zip(shadows, pipes)):
            sl = slice(k * N, (k + 1) * N)
            if pending[k]:  # NEXT_STEP: this step resets swarm k, its actions are ignored
                pipe.clear()
                np.testing.assert_array_equal(obs[sl], pipe.push(swarm.reset()))
                assert not rewards[sl].any() and not term[sl].any() and not trunc[sl].any()
                pending[k] = False
                continue
            raw, reward, terminated, _, _ = swarm.step(actions[sl])
            feats = pipe.push(raw)
            pipe.clear(terminated)
            deaths += int(terminated.sum())
            np.testing.assert_array_equal(rewards[sl], reward)
            np.testing.assert_array_equal(term[sl], terminated)
            ended = swarm.t >= config.max_steps or swarm.done
            if ended and mode == "same_step":
                pipe.clear()
                np.testing.assert_array_equal(obs[sl], pipe.push(swarm.reset()))
            else:
                live = swarm.alive
                np.testing.assert_array_equal(obs[sl][live], feats[live])
                pending[k] = ended
    assert deaths > 0, "the world must kill some robots for this test to mean anything"


def test_same_step_face_is_the_sb3_face():
    """One slot logic: SAME_STEP's observations, rewards and ends are SwarmVecEnv's; a slot
    dead before its swarm's end is truncated there too (SB3's face leaves it silent)."""
    pytest.importorskip("stable_baselines3", reason="the SB3 face needs the train extra")
    from training.vec_env import SwarmVecEnv

    config = deadly()
    gym_env = vector_env(config, n_swarms=2, autoreset_mode="same_step", stagger=True)
    sb3_env = SwarmVecEnv(config, n_swarms=2, stagger=True)
    sb3_env.seed(3)
    np.testing.assert_array_equal(gym_env.reset(seed=3)[0], sb3_env.reset())
    rng = np.random.default_rng(0)
    dead_before = np.zeros(gym_env.num_envs, dtype=bool)
    for _ in range(30):
        actions = actions_for(rng, gym_env.num_envs)
        obs, rewards, term, trunc, infos = gym_env.step(actions)
        obs2, rewards2, dones, infos2 = sb3_env.step(actions)
        np.testing.assert_array_equal(obs, obs2)
        np.testing.assert_array_equal(rewards, rewards2)
        np.testing.assert_array_equal(infos["acted"], sb3_env.acted_slots)
        np.testing.assert_array_equal(term | (trunc & ~dead_before), dones)
        for i in np.flatnonzero(dones):
            np.testing.assert_array_equal(infos["final_obs"][i],
                                          infos2[i]["terminal_observation"])
        if dones.any():
            assert infos["_final_obs"][dones].all()
        else:
            assert "final_obs" not in infos
        swarm_ended = np.repeat([bool(trunc[k * N:(k + 1) * N].any() or
                                      term[k * N:(k + 1) * N].all())
                                 for k in range(2)], N)
        dead_before = np.where(swarm_ended, False, dead_before | term)


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_every_slot_follows_the_gymnasium_episode_protocol(mode):
    """Per slot: an episode ends (terminated or truncated) before the slot's next one; in
    NEXT_STEP the step after an end is a reset step (reward 0, no flags); a dead slot's
    observation is zeros and its reward 0 until its swarm's episode ends."""
    config = deadly()
    env = vector_env(config, n_swarms=3, autoreset_mode=mode)
    env.reset(seed=0)
    rng = np.random.default_rng(2)
    just_ended = np.zeros(env.num_envs, dtype=bool)
    dead = np.zeros(env.num_envs, dtype=bool)
    truncations = 0
    for _ in range(60):
        obs, rewards, term, trunc, infos = env.step(actions_for(rng, env.num_envs))
        assert not (term & trunc).any()
        if mode == "next_step":
            assert not (just_ended & (term | trunc)).any(), "a reset step carries no flag"
            assert not rewards[just_ended].any()
        # a swarm whose slots were truncated ended: its robots live again afterwards
        ended = np.zeros(env.num_envs, dtype=bool)
        for k in range(3):
            sl = slice(k * N, (k + 1) * N)
            ended[sl] = trunc[sl].any() or term[sl].all()
        reborn = ended if mode == "same_step" else np.zeros_like(ended)  # new first obs
        quiet = dead & ~just_ended & ~reborn
        assert not obs[quiet].any() and not rewards[quiet].any()
        assert not infos["acted"][dead].any()
        truncations += int(trunc[dead].sum())
        dead = (dead | term) & ~ended
        just_ended = (term | trunc) if mode == "next_step" else np.zeros_like(term)
    assert truncations > 0, "dead slots must be truncated at their swarm's end"


def test_same_seed_same_run_and_the_seed_applies_once():
    config = deadly()

    def run(seed: int) -> list[np.ndarray]:
        env = vector_env(config, n_swarms=2)
        out = [env.reset(seed=seed)[0]]
        rng = np.random.default_rng(9)
        for _ in range(25):
            obs, rewards, term, trunc, _ = env.step(actions_for(rng, env.num_envs))
            out += [obs, rewards, term, trunc]
        return out

    a, b, c = run(4), run(4), run(5)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))
    env = vector_env(config, n_swarms=1)
    env.reset(seed=[7] * N)
    first = env.swarms[0].positions
    for _ in range(config.max_steps + 1):  # the automatic reset continues the stream
        env.step(np.zeros(N, dtype=np.int64))
    assert env.swarms[0].t == 0 and not np.array_equal(env.swarms[0].positions, first)
    reference = Swarm(config)
    reference.reset(seed=7)
    np.testing.assert_array_equal(first, reference.positions)


def test_bad_input_is_refused_naming_the_field_and_nothing_changes():
    env = vector_env(small(), n_swarms=2)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.zeros(env.num_envs, dtype=np.int64))
    env.reset(seed=0)
    before = [s.positions.copy() for s in env.swarms]
    bad = np.zeros(env.num_envs, dtype=np.int64)
    bad[N + 3] = 9
    with pytest.raises(ValueError, match=rf"actions\[{N + 3}\]=9 is invalid: allowed 0..8"):
        env.step(bad)
    with pytest.raises(ValueError, match="allowed \\(40,\\) integers"):
        env.step(np.zeros(7, dtype=np.int64))
    with pytest.raises(ValueError, match="allowed \\(40,\\) integers"):
        env.step(np.zeros(env.num_envs, dtype=np.float32))
    assert all(s.t == 0 and np.array_equal(s.positions, p) for s, p in zip(env.swarms, before))
    with pytest.raises(ValueError, match="share one seed"):
        env.reset(seed=list(range(env.num_envs)))
    with pytest.raises(ValueError, match="seed=-1 is invalid"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": np.ones(env.num_envs, dtype=bool)})
    with pytest.raises(ValueError, match="autoreset_mode=.*DISABLED"):
        vector_env(small(), autoreset_mode=AutoresetMode.DISABLED)
    with pytest.raises(ValueError, match="num_envs=30 is invalid: allowed a multiple of "
                                         "n_agents=20"):
        vector_env(small(), num_envs=30)
    with pytest.raises(ValueError, match="allowed one of them"):
        vector_env(small(), n_swarms=2, num_envs=40)
    with pytest.raises(ValueError, match="n_swarms=0 is invalid"):
        vector_env(small(), n_swarms=0)
    with pytest.raises(ValueError, match="render_mode='human' is invalid"):
        vector_env(small(), render_mode="human")


def test_gymnasium_vector_wrappers_run_over_it():
    from gymnasium.wrappers.vector import NormalizeObservation, RecordEpisodeStatistics

    env = RecordEpisodeStatistics(NormalizeObservation(vector_env(deadly(), n_swarms=2)))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(25):
        obs, _, term, trunc, infos = env.step(actions_for(rng, env.num_envs))
        assert np.isfinite(obs).all()
        if "episode" in infos:
            ended += int(infos["_episode"].sum())
            np.testing.assert_array_equal(infos["_episode"], term | trunc)
    assert ended >= env.num_envs, "every slot ends at least one episode"


def test_render_tiles_one_frame_per_swarm():
    env = vector_env(small(), n_swarms=2, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    single = vector_env(small(), n_swarms=1, render_mode="rgb_array")
    single.reset(seed=0)
    one = single.render()
    assert frame.dtype == np.uint8 and frame.shape == (one.shape[0], 2 * one.shape[1], 3)
    np.testing.assert_array_equal(frame[:, :one.shape[1]], one)
    assert vector_env(small()).render() is None


def test_a_preset_and_overrides_build_the_config():
    env = vector_env("imperfect", n_agents=30, max_steps=5)
    assert env.config == SwarmConfig.preset("imperfect", n_agents=30, max_steps=5)
    assert env.num_envs == 30
