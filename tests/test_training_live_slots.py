"""The live-slot rollout buffer: dead robots' transitions never reach PPO's loss."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

from swarm_env import SwarmConfig
from training.live_slots import LiveSlotCallback, LiveSlotRolloutBuffer
from training.vec_env import SwarmVecEnv


def filled_buffer(live: np.ndarray) -> LiveSlotRolloutBuffer:
    steps, envs = live.shape
    buf = LiveSlotRolloutBuffer(steps, spaces.Box(-1e9, 1e9, (1,), np.float32),
                                spaces.Discrete(9), device="cpu", n_envs=envs)
    for t in range(steps):
        buf.mark_live(live[t])
        # Observation = a unique id of the entry (t, env).
        obs = (t * envs + np.arange(envs)).astype(np.float32)[:, None]
        buf.add(obs, np.zeros(envs), np.zeros(envs), np.zeros(envs), torch.zeros(envs),
                torch.zeros(envs))
    buf.compute_returns_and_advantage(torch.zeros(envs), np.zeros(envs, dtype=bool))
    return buf


def test_only_live_entries_are_sampled_each_exactly_once():
    rng = np.random.default_rng(0)
    live = rng.random((6, 10)) < 0.6
    buf = filled_buffer(live)
    seen = np.concatenate([b.observations[:, 0].numpy() for b in buf.get(batch_size=7)])
    expected = np.flatnonzero(live.reshape(-1))  # id = t * envs + env
    np.testing.assert_array_equal(np.sort(seen), expected)
    assert buf.n_live == live.sum()


def test_all_live_by_default_and_mark_live_checks_shape():
    buf = filled_buffer(np.ones((3, 4), dtype=bool))
    assert sum(len(b.observations) for b in buf.get(batch_size=5)) == 12
    fresh = LiveSlotRolloutBuffer(2, spaces.Box(-1, 1, (1,), np.float32), spaces.Discrete(9),
                                  device="cpu", n_envs=4)
    with pytest.raises(ValueError, match="live has shape"):
        fresh.mark_live(np.ones(3, dtype=bool))


def test_ppo_on_a_dying_swarm_trains_on_live_entries_only():
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    n = 30
    config = SwarmConfig.preset("death", n_agents=n, max_steps=40, side=150, mean_lifetime=8.0)
    env = SwarmVecEnv(config, n_swarms=2)
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=64, n_epochs=1, seed=0,
                rollout_buffer_class=LiveSlotRolloutBuffer, device="cpu",
                policy_kwargs={"net_arch": [8]})
    model.learn(16 * 2 * n, callback=LiveSlotCallback())
    buf = model.rollout_buffer
    assert 0 < buf.n_live < buf.live.size, "deaths must leave dead entries"
    # Dead entries hold the all-zero observation; live ones never do (the heading is a unit
    # vector), so counting zero rows among the samples checks the filter.
    batches = list(buf.get(batch_size=64))
    sampled = torch.cat([b.observations for b in batches])
    assert len(sampled) == buf.n_live
    assert (sampled.abs().sum(dim=1) > 0).all()
    flat_obs = buf.observations.reshape(buf.live.size, -1)
    assert (np.abs(flat_obs).sum(axis=1) == 0).sum() == buf.live.size - buf.n_live
