"""The plain-user route (ParallelEnv -> SuperSuit -> SB3) runs once, and its known
defects are what our VecEnv documents them to be."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from swarm_env import SwarmConfig
from training.features import FeatureSpec
from training.hparams import HyperParams
from training.supersuit_route import (
    compare_throughput,
    format_throughput,
    make_supersuit_vec_env,
    supersuit_model,
)

N = 20
CONFIG = SwarmConfig.preset("imperfect", n_agents=N, max_steps=10, side=100)


def test_ppo_trains_through_black_death_and_concat_vec_envs():
    torch.set_num_threads(1)
    venv = make_supersuit_vec_env(CONFIG, 2, FeatureSpec(n_stack=2))
    assert venv.num_envs == 2 * N
    model = supersuit_model(venv, HyperParams(n_steps=8, batch_size=80, net_arch="8"), seed=0)
    model.learn(2 * 8 * 2 * N)
    assert model.num_timesteps == 2 * 8 * 2 * N
    venv.close()


def test_supersuit_defects_that_ours_avoids():
    from stable_baselines3 import PPO

    venv = make_supersuit_vec_env(CONFIG, 1, FeatureSpec(n_stack=1))
    with pytest.raises(AttributeError):
        PPO("MlpPolicy", venv, seed=0)  # PPO(seed=...) crashes: no seed() on its VecEnv
    venv.reset()
    first_done = None
    for t in range(1, 13):
        _, rewards, dones, infos = venv.step(np.ones(N, dtype=np.int64))
        if dones.any() and first_done is None:
            first_done = t
            assert not any("TimeLimit.truncated" in info for info in infos)
            assert (rewards == 0).all()
    assert first_done == CONFIG.max_steps + 1, "black_death's empty step after the time limit"


def test_throughput_comparison_reports_both_routes():
    torch.set_num_threads(1)
    result = compare_throughput(CONFIG, HyperParams(n_steps=8, batch_size=80, net_arch="8"),
                                timesteps=2 * 8 * 2 * N, seed=0)
    assert result.ours > 0 and result.supersuit > 0 and result.n_slots == 2 * N
    assert "SuperSuit route" in format_throughput(result)
