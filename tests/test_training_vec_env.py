"""SwarmVecEnv: the SB3 VecEnv contract over the array core (one robot = one slot).

A shadow ``Swarm`` stepped with the same seed and actions is the reference for
what each slot must see.
"""

from __future__ import annotations

import numpy as np
import pytest

from swarm_env import Swarm, SwarmConfig
from training.features import FeaturePipeline, FeatureSpec
from training.vec_env import SwarmVecEnv

N = 24


def small(preset: str = "imperfect", **overrides) -> SwarmConfig:
    base = {"n_agents": N, "max_steps": 12, "side": 120}
    base.update(overrides)
    return SwarmConfig.preset(preset, **base)


def shadow_features(config: SwarmConfig, spec: FeatureSpec) -> FeaturePipeline:
    swarm = Swarm(config)
    return FeaturePipeline(spec, swarm.obs_columns, config.sensing.max_range, config.n_types, N)


def random_actions(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.integers(0, 9, size=n, dtype=np.int64)


def test_spaces_and_slots():
    env = SwarmVecEnv(small(), n_swarms=3)
    assert env.num_envs == 3 * N
    assert env.action_space.n == 9
    obs = env.reset()
    assert obs.shape == (3 * N, env.observation_space.shape[0])
    assert obs.dtype == np.float32
    assert env.observation_space.contains(obs[0])


def test_seed_gives_swarm_k_seed_plus_k_and_matches_the_core():
    config = small()
    spec = FeatureSpec()
    env = SwarmVecEnv(config, n_swarms=2, features=spec)
    seeds = env.seed(7)
    assert seeds[0] == 7 and seeds[N] == 8 and len(seeds) == 2 * N
    obs = env.reset()
    rng = np.random.default_rng(0)
    shadows = [Swarm(config) for _ in range(2)]
    pipes = [shadow_features(config, spec) for _ in range(2)]
    expected = [p.push(s.reset(seed=7 + k)) for k, (s, p) in enumerate(zip(shadows, pipes))]
    np.testing.assert_array_equal(obs[:N], expected[0])
    np.testing.assert_array_equal(obs[N:], expected[1])
    for _ in range(5):
        actions = random_actions(rng, 2 * N)
        obs, rewards, _, _ = env.step(actions)
        for k, (s, p) in enumerate(zip(shadows, pipes)):
            raw, r, *_ = s.step(actions[k * N:(k + 1) * N])
            np.testing.assert_array_equal(obs[k * N:(k + 1) * N], p.push(raw))
            np.testing.assert_array_equal(rewards[k * N:(k + 1) * N], r)


def rollout(seed: int | None, steps: int = 30) -> tuple[np.ndarray, np.ndarray]:
    env = SwarmVecEnv(small(), n_swarms=2)
    if seed is not None:
        env.seed(seed)
    obs = [env.reset()]
    rewards = []
    rng = np.random.default_rng(1)
    for _ in range(steps):
        o, r, _, _ = env.step(random_actions(rng, env.num_envs))
        obs.append(o)
        rewards.append(r)
    return np.stack(obs), np.stack(rewards)


def test_same_seed_same_run_across_episode_ends():
    a_obs, a_rew = rollout(3)
    b_obs, b_rew = rollout(3)
    np.testing.assert_array_equal(a_obs, b_obs)
    np.testing.assert_array_equal(a_rew, b_rew)
    c_obs, _ = rollout(4)
    assert not np.array_equal(a_obs, c_obs)


def test_time_limit_is_a_truncation_with_terminal_observation_and_no_extra_step():
    config = small(max_steps=12)
    spec = FeatureSpec(n_stack=2)
    env = SwarmVecEnv(config, n_swarms=1, features=spec)
    env.seed(5)
    env.reset()
    shadow = Swarm(config)
    pipe = shadow_features(config, spec)
    pipe.push(shadow.reset(seed=5))
    rng = np.random.default_rng(2)
    for t in range(1, 13):
        actions = random_actions(rng, N)
        obs, _, dones, infos = env.step(actions)
        raw, *_ = shadow.step(actions)
        last = pipe.push(raw)
        if t < 12:
            assert not dones.any(), f"done before the limit at step {t}"
    assert dones.all(), "every robot alive at max_steps must be done, at that very step"
    for i in range(N):
        assert infos[i]["TimeLimit.truncated"] is True
        np.testing.assert_array_equal(infos[i]["terminal_observation"], last[i])
        assert infos[i]["episode"]["l"] == 12
    # The returned observation is the new episode's first: the shadow's next reset.
    pipe.clear()
    np.testing.assert_array_equal(obs, pipe.push(shadow.reset()))
    obs, _, dones, _ = env.step(random_actions(rng, N))
    assert not dones.any()


def test_death_is_a_termination_then_the_slot_is_dead_until_the_reset():
    config = small("death", mean_lifetime=6.0, max_steps=20)
    env = SwarmVecEnv(config, n_swarms=2)
    env.seed(11)
    env.reset()
    rng = np.random.default_rng(3)
    dead = np.zeros(env.num_envs, dtype=bool)
    deaths = 0
    for t in range(1, 20):
        obs, rewards, dones, infos = env.step(random_actions(rng, env.num_envs))
        acted = env.acted_slots
        assert not (acted & dead).any(), "a dead robot's slot must not act"
        assert not (dones & dead).any(), "a dead slot must not report done again"
        assert (obs[dead] == 0).all() and (rewards[dead] == 0).all()
        for i in np.flatnonzero(dones):
            assert infos[i]["TimeLimit.truncated"] is False
            assert np.abs(infos[i]["terminal_observation"]).sum() > 0
            assert (obs[i] == 0).all(), "the slot of a robot that just died shows zeros"
        deaths += int(dones.sum())
        dead |= dones
        np.testing.assert_array_equal(env.live_slots, ~dead)
    assert deaths > N // 2, "the short lifetime should kill many robots"
    obs, _, dones, infos = env.step(random_actions(rng, env.num_envs))  # step 20: the limit
    assert (dones == ~dead).all(), "only the robots alive at the limit end by truncation"
    assert all(infos[i]["TimeLimit.truncated"] for i in np.flatnonzero(dones))
    assert env.live_slots.all(), "the reset brings every slot back"
    assert (np.abs(obs).sum(axis=1) > 0).all()


def test_stagger_cuts_first_episodes_at_different_steps():
    env = SwarmVecEnv(small(max_steps=12), n_swarms=3, stagger=True)
    env.seed(0)
    env.reset()
    first_done = {}
    for t in range(1, 25):
        _, _, dones, infos = env.step(np.zeros(env.num_envs, dtype=np.int64))
        for k in range(3):
            if dones[k * N] and k not in first_done:
                first_done[k] = t
                assert infos[k * N]["TimeLimit.truncated"] is True
    assert first_done == {0: 4, 1: 8, 2: 12}
    # Full-length episodes only feed the metrics.
    assert len(env.pop_episode_metrics()) >= 1


def test_action_masks_per_slot_through_env_method():
    from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported

    env = SwarmVecEnv(small(side=8, n_agents=N), n_swarms=2)  # dense: many blocked moves
    env.seed(1)
    env.reset()
    assert is_masking_supported(env)
    masks = get_action_masks(env)
    expected = np.concatenate([s.action_mask for s in env.swarms])
    assert masks.shape == (2 * N, 9)
    np.testing.assert_array_equal(masks, expected)
    np.testing.assert_array_equal(env.action_masks(), expected)
    assert not masks.all(), "a dense drop must have some illegal moves"
    rows = env.env_method("action_masks", indices=[N + 3, 2])
    np.testing.assert_array_equal(rows[0], expected[N + 3])
    np.testing.assert_array_equal(rows[1], expected[2])


def test_get_attr_set_attr_env_method_env_is_wrapped():
    import gymnasium as gym

    config = small()
    env = SwarmVecEnv(config, n_swarms=2)
    env.reset()
    assert env.get_attr("config") == [config] * (2 * N)
    assert env.get_attr("index", indices=[0, N]) == [0, 1]
    env.set_attr("tag", "b", indices=[N + 1])
    assert env.get_attr("tag", indices=[N]) == ["b"]
    with pytest.raises(AttributeError):
        env.get_attr("tag", indices=[0])
    metrics = env.env_method("metrics", indices=[0, 1, N])
    assert metrics[0] is metrics[1] and metrics[0].alive == N
    assert env.env_is_wrapped(gym.Wrapper) == [False] * (2 * N)
    assert env.has_attr("action_masks") and not env.has_attr("no_such_thing")
    with pytest.raises(ValueError, match="indices"):
        env.get_attr("config", indices=[2 * N])


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="n_swarms"):
        SwarmVecEnv(small(), n_swarms=0)
    with pytest.raises(ValueError, match="render_mode"):
        SwarmVecEnv(small(), render_mode="human")
    env = SwarmVecEnv(small())
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(N, dtype=np.int64))
    env.reset()
    with pytest.raises(ValueError, match="actions"):
        env.step(np.zeros(N + 1, dtype=np.int64))
    with pytest.raises(ValueError, match=r"actions\[3\]=9"):
        env.step(np.array([0, 0, 0, 9] + [0] * (N - 4)))
    with pytest.raises(ValueError, match="seed"):
        env.seed(-1)
    with pytest.raises(ValueError, match="features='world' is invalid"):
        SwarmVecEnv(small(), features="world")


def test_images_per_swarm_and_video_recorder(tmp_path, monkeypatch):
    import sys
    import types

    from stable_baselines3.common.vec_env import VecVideoRecorder

    env = SwarmVecEnv(small(), n_swarms=2, render_mode="rgb_array")
    env.reset()
    images = env.get_images()
    assert len(images) == 2 and images[0].ndim == 3 and images[0].dtype == np.uint8
    tiled = env.render()
    assert tiled.ndim == 3 and tiled.shape[2] == 3 and tiled.size >= 2 * images[0].size

    # moviepy is not a dependency: stand in for its clip writer to see what VecVideoRecorder
    # would encode.
    written: list[tuple[int, int]] = []

    class Clip:
        def __init__(self, frames, fps):
            assert all(f.shape == frames[0].shape for f in frames)
            written.append((len(frames), fps))

        def write_videofile(self, path):
            open(path, "wb").close()

    fake = types.ModuleType("moviepy")
    sub = types.ModuleType("moviepy.video.io.ImageSequenceClip")
    sub.ImageSequenceClip = Clip
    for name, module in [("moviepy", fake), ("moviepy.video", types.ModuleType("v")),
                         ("moviepy.video.io", types.ModuleType("io")),
                         ("moviepy.video.io.ImageSequenceClip", sub)]:
        monkeypatch.setitem(sys.modules, name, module)
    recorder = VecVideoRecorder(env, str(tmp_path), lambda step: step == 0, video_length=5)
    recorder.reset()
    for _ in range(6):
        recorder.step(np.zeros(env.num_envs, dtype=np.int64))
    recorder.close()
    assert written == [(6, env.metadata["render_fps"])]
    assert list(tmp_path.glob("*.mp4"))


def test_vec_normalize_and_terminal_observation():
    from stable_baselines3.common.vec_env import VecNormalize

    env = VecNormalize(SwarmVecEnv(small(max_steps=5), n_swarms=2), gamma=0.9)
    env.seed(0)
    obs = env.reset()
    assert obs.shape == (2 * N, env.observation_space.shape[0])
    for _ in range(5):
        obs, _, dones, infos = env.step(np.ones(2 * N, dtype=np.int64))
    assert dones.all()
    term = infos[0]["terminal_observation"]
    assert term.shape == obs[0].shape
    assert np.abs(term).max() <= env.clip_obs
    assert env.acted_slots.all(), "attributes of the SwarmVecEnv pass through VecNormalize"


def test_ppo_seed_reproducible_and_masked_ppo_trains():
    import torch
    from sb3_contrib import MaskablePPO
    from stable_baselines3 import PPO

    from training.live_slots import (
        LiveSlotCallback,
        LiveSlotRolloutBuffer,
        MaskableLiveSlotRolloutBuffer,
    )

    torch.set_num_threads(1)

    def params(seed: int) -> np.ndarray:
        env = SwarmVecEnv(small(max_steps=8), n_swarms=2)
        model = PPO("MlpPolicy", env, n_steps=8, batch_size=96, n_epochs=1, seed=seed,
                    rollout_buffer_class=LiveSlotRolloutBuffer, device="cpu",
                    policy_kwargs={"net_arch": [16]})
        model.learn(2 * 8 * 2 * N, callback=LiveSlotCallback())
        return torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach().numpy()

    np.testing.assert_array_equal(params(0), params(0))
    assert not np.array_equal(params(0), params(1))

    env = SwarmVecEnv(small(side=10, max_steps=8), n_swarms=2)
    model = MaskablePPO("MlpPolicy", env, n_steps=8, batch_size=96, n_epochs=1, seed=0,
                        rollout_buffer_class=MaskableLiveSlotRolloutBuffer, device="cpu",
                        policy_kwargs={"net_arch": [16]})
    model.learn(8 * 2 * N, callback=LiveSlotCallback())
    masks = model.rollout_buffer.action_masks.reshape(-1, 9)
    actions = model.rollout_buffer.actions.reshape(-1).astype(int)
    assert (masks < 1).any(), "the dense drop must mask some moves"
    assert masks[np.arange(len(actions)), actions].all(), "no masked action is ever taken"


def test_reward_weights_can_change_during_training():
    config = small()
    env = SwarmVecEnv(config, n_swarms=1)
    env.seed(2)
    env.reset()
    shadow = Swarm(config)
    shadow.reset(seed=2)
    assert env.reward_weights == {"progress": 0.1, "spacing": 1.0, "blocked": -0.2,
                                  "coverage": 0.0, "command": 0.0, "contour": 0.0,
                                  "contour_approach": 0.0}
    env.set_reward_weight("progress", 0.5)
    actions = np.ones(N, dtype=np.int64)
    _, rewards, _, _ = env.step(actions)
    _, core_rewards, _, _, info = shadow.step(actions)
    terms = info["reward_terms"]
    np.testing.assert_allclose(rewards, 0.5 * terms["progress"] + terms["spacing"]
                               - 0.2 * terms["blocked"], rtol=1e-6)
    assert (terms["progress"] > 0).any() and not np.allclose(rewards, core_rewards)
    assert config.rewards.progress == 0.1, "the world's RewardConfig is untouched"
    with pytest.raises(ValueError, match="reward term"):
        env.set_reward_weight("speed", 1.0)
    with pytest.raises(ValueError, match="command weight=1.0 is invalid: allowed 0 when"):
        env.set_reward_weight("command", 1.0)  # the core does not compute it here


def test_a_seed_set_mid_episode_applies_to_the_next_reset_only():
    """SB3's contract: seed() (and set_options) apply once; later automatic resets carry
    the swarm's own stream on instead of replaying the same episode start."""
    config = small(max_steps=4)
    env = SwarmVecEnv(config, n_swarms=1)
    env.seed(1)
    env.reset()
    rng = np.random.default_rng(0)
    env.step(random_actions(rng, env.num_envs))
    env.seed(9)  # mid-episode: for the next reset
    starts = []
    while len(starts) < 2:
        env.step(random_actions(rng, env.num_envs))
        if env.swarms[0].t == 0:
            starts.append(env.swarms[0].positions)
    reference = Swarm(config)
    reference.reset(seed=9)
    np.testing.assert_array_equal(starts[0], reference.positions)
    assert not np.array_equal(starts[1], starts[0]), "the seed must not stick"


def test_a_coverage_weight_needs_coverage_tracking() -> None:
    """set_reward_weight('coverage', w != 0) on swarms that do not track coverage would do
    nothing: a clear error instead; with tracking it applies."""
    env = SwarmVecEnv(small(track_coverage=False), n_swarms=1)
    with pytest.raises(ValueError, match="coverage weight=0.5 is invalid.*track_coverage"):
        env.set_reward_weight("coverage", 0.5)
    env.set_reward_weight("coverage", 0.0)
    tracked = SwarmVecEnv(small(track_coverage=True), n_swarms=1)
    tracked.set_reward_weight("coverage", 0.5)
    assert tracked.reward_weights["coverage"] == 0.5
