"""ModelPolicy: a saved model acts on raw observations exactly as training fed it."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from swarm_env import Swarm, SwarmConfig
from swarm_env.policies import Policy
from training.callbacks import save_model
from training.hparams import HyperParams
from training.model_policy import ModelPolicy
from training.train import make_env, make_model

N = 30
CONFIG = SwarmConfig.preset("imperfect", n_agents=N, max_steps=16, side=140)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    torch.set_num_threads(1)
    out = {}
    for masked in (False, True):
        hparams = HyperParams(n_steps=8, batch_size=120, n_swarms=1, net_arch="16",
                              masked=masked, normalize_obs=not masked, stagger=False)
        env = make_env(CONFIG, hparams, seed=0)
        model = make_model(env, hparams, seed=0)
        model.learn(8 * N)
        out[masked] = (save_model(model, tmp_path_factory.mktemp(f"m{masked}") / "model.zip",
                                  CONFIG, hparams), model, env)
    return out


def test_same_actions_as_the_model_on_the_training_features(saved):
    path, model, env = saved[False]
    policy = ModelPolicy(path, deterministic=True)
    assert isinstance(policy, Policy)
    swarm = Swarm(CONFIG)
    raw = swarm.reset(seed=3)
    policy.reset(3)
    venv = env.venv  # under VecNormalize
    venv.seed(3)
    feats = env.normalize_obs(venv.reset())
    for _ in range(6):
        ours = policy(raw)
        expected, _ = model.predict(feats, deterministic=True)
        np.testing.assert_array_equal(ours, expected)
        raw, *_ = swarm.step(ours)
        feats = env.normalize_obs(venv.step(ours)[0])


def test_sampling_is_seeded(saved):
    path, _, _ = saved[False]
    policy = ModelPolicy(path, deterministic=False)
    obs = Swarm(CONFIG).reset(seed=0)
    runs = []
    for seed in (5, 5, 6):
        policy.reset(seed)
        runs.append(np.stack([policy(obs) for _ in range(4)]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_masked_model_never_moves_into_an_occupied_cell(saved):
    path, _, _ = saved[True]
    dense = CONFIG.replace(side=7)
    policy = ModelPolicy(path, config=dense)
    swarm = Swarm(dense)
    obs = swarm.reset(seed=1)
    policy.reset(1)
    assert not swarm.action_mask.all()
    for _ in range(5):
        actions = policy(obs)
        mask = swarm.action_mask
        assert mask[np.arange(N), actions].all()
        obs, *_ = swarm.step(actions)


def test_normalizer_is_loaded_as_the_run_says_not_as_files_lie(saved, tmp_path):
    """A run without VecNormalize saved where a normalized one was: the old statistics are
    deleted and never applied; a normalized run whose statistics are missing is refused."""
    normalized_path, _, _ = saved[False]  # trained with normalize_obs
    norm_file = normalized_path.with_name("model.vecnormalize.pkl")
    assert norm_file.exists() and ModelPolicy(normalized_path)._norm is not None
    plain_hparams = HyperParams(n_steps=8, batch_size=120, n_swarms=1, net_arch="16",
                                stagger=False)
    plain_env = make_env(CONFIG, plain_hparams, seed=0)
    plain = make_model(plain_env, plain_hparams, seed=0)
    target = tmp_path / "model.zip"
    target.with_name("model.vecnormalize.pkl").write_bytes(norm_file.read_bytes())  # stale
    save_model(plain, target, CONFIG, plain_hparams)
    assert not target.with_name("model.vecnormalize.pkl").exists()
    assert ModelPolicy(target)._norm is None
    copied = tmp_path / "normalized" / "model.zip"
    copied.parent.mkdir()
    for suffix in (".zip", ".json"):
        copied.with_suffix(suffix).write_bytes(normalized_path.with_suffix(suffix).read_bytes())
    with pytest.raises(FileNotFoundError, match="vecnormalize.pkl not found"):
        ModelPolicy(copied)


def test_resume_refuses_settings_the_checkpoint_was_not_trained_with(saved):
    from training.train import load_for_resume

    path, _, _ = saved[False]  # normalize_obs=True, frame "world"
    trained = HyperParams(n_steps=8, batch_size=120, n_swarms=1, net_arch="16",
                          normalize_obs=True, stagger=False)
    assert load_for_resume(path, CONFIG, trained).num_timesteps >= 8 * N
    for change, field in (({"normalize_obs": False}, "normalize_obs"),
                          ({"frame": "relative"}, "frame"), ({"net_arch": "32"}, "net_arch")):
        with pytest.raises(ValueError, match=f"resume: {field}=.* is invalid"):
            load_for_resume(path, CONFIG, trained.replace(**change))


def test_errors_name_the_problem(saved, tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        ModelPolicy(tmp_path / "nothing.zip")
    path, _, _ = saved[False]
    other = CONFIG.replace(n_sectors=3, sector_width_deg=60.0)
    with pytest.raises(ValueError, match="features per agent"):
        ModelPolicy(path, config=other)
