"""Training callbacks: entropy schedule, held-out evaluation, checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from swarm_env import SwarmConfig
from training.callbacks import EntropyScheduleCallback, HeldOutEvalCallback, SaveCallback
from training.hparams import HyperParams
from training.model_policy import ModelPolicy
from training.train import make_env, make_model

N = 20
CONFIG = SwarmConfig.preset("imperfect", n_agents=N, max_steps=12, side=120,
                            track_coverage=False)
HP = HyperParams(n_steps=4, batch_size=80, n_swarms=1, net_arch="8", stagger=False,
                 ent_coef=0.02)


def test_entropy_decays_linearly_eval_logs_and_checkpoints_load(tmp_path):
    torch.set_num_threads(1)
    env = make_env(CONFIG, HP, seed=0)
    model = make_model(env, HP, seed=0)
    schedule = EntropyScheduleCallback(HP.ent_coef)
    evaluator = HeldOutEvalCallback(CONFIG, HP, every=3 * 4 * N, seeds=(5, 6),
                                    best_path=tmp_path / "best.zip", min_easterly=-100.0)
    never = HeldOutEvalCallback(CONFIG, HP, every=3 * 4 * N, seeds=(5,),
                                best_path=tmp_path / "never.zip", min_easterly=1e9)
    saver = SaveCallback(tmp_path, every=5 * 4 * N, config=CONFIG, hparams=HP)
    model.learn(10 * 4 * N, callback=[schedule, evaluator, never, saver])
    assert 0 < model.ent_coef < 0.2 * HP.ent_coef, "decayed towards 0 by the last rollout"
    assert len(evaluator.history) == 3
    assert [row["timesteps"] for row in evaluator.history] == [3 * 4 * N, 6 * 4 * N, 9 * 4 * N]
    row = evaluator.history[-1]
    assert 0 <= row["spacing_in_tolerance"] <= 1 and row["alive"] == N
    assert row["covered_area"] > 0, "the evaluation world tracks coverage"
    best = max(evaluator.history, key=lambda r: (r["spacing_in_tolerance"], r["easterly"]))
    assert evaluator.best == best
    assert ModelPolicy(tmp_path / "best.zip").name == f"model:{tmp_path.name}/best"
    assert never.best is None and not (tmp_path / "never.zip").exists()
    assert [p.name for p in saver.saved] == ["step_00000000400.zip", "step_00000000800.zip"]
    policy = ModelPolicy(saver.saved[-1])
    assert policy.hparams == HP and policy.config == CONFIG


def test_progress_weight_follows_the_easterly_target():
    from training.callbacks import ProgressWeightCallback, SwarmMetricsCallback

    torch.set_num_threads(1)
    hp = HP.replace(n_swarms=2)
    env = make_env(CONFIG, hp, seed=0)
    model = make_model(env, hp, seed=0)
    metrics = SwarmMetricsCallback()
    # 12-step episodes cannot go 1000 inches east: the weight must only grow.
    up = ProgressWeightCallback(metrics, target=1000.0, rate=0.5)
    model.learn(6 * 4 * 2 * N, callback=[metrics, up])
    assert up.weight > CONFIG.rewards.progress
    assert env.reward_weights["progress"] == up.weight
    # The update rule on known episodes: 30 inches east against a target of 20.
    from types import SimpleNamespace

    down = ProgressWeightCallback(metrics, target=20.0, rate=0.5, low=0.05)
    down.init_callback(model)
    down.on_training_start(locals(), globals())
    assert down.weight == up.weight
    metrics.last_ended = [SimpleNamespace(easterly=30.0), SimpleNamespace(easterly=30.0)]
    down.on_rollout_end()
    assert down.weight == pytest.approx(up.weight * np.exp(0.5 * (20.0 - 30.0) / 20.0))
    assert env.reward_weights["progress"] == down.weight
    # The linear schedule: the rate times the fraction of training left (a quarter here).
    slow = ProgressWeightCallback(metrics, target=20.0, rate=0.5, low=0.05, schedule="linear")
    slow.init_callback(model)
    slow.on_training_start(locals(), globals())
    before = slow.weight
    model._current_progress_remaining = 0.25
    slow.on_rollout_end()
    assert slow.weight == pytest.approx(before * np.exp(0.25 * 0.5 * (20.0 - 30.0) / 20.0))
    model._current_progress_remaining = 0.0
    frozen = slow.weight
    slow.on_rollout_end()
    assert slow.weight == frozen, "no rate left at the last timestep"
    with pytest.raises(ValueError, match="schedule='cosine' is invalid"):
        ProgressWeightCallback(metrics, target=20.0, schedule="cosine")


def test_a_resumed_run_starts_from_the_adapted_progress_weight(tmp_path):
    """The checkpoint records the training env's reward weights; a resume puts back the
    progress weight ProgressWeightCallback had reached (it restarted from the config's)."""
    import json

    from training.callbacks import ProgressWeightCallback, SwarmMetricsCallback, save_model
    from training.train import restore_progress_weight

    torch.set_num_threads(1)
    env = make_env(CONFIG, HP, seed=0)
    model = make_model(env, HP, seed=0)
    metrics = SwarmMetricsCallback()
    adapt = ProgressWeightCallback(metrics, target=1000.0, rate=0.5)
    model.learn(6 * 4 * N, callback=[metrics, adapt])
    assert adapt.weight > CONFIG.rewards.progress
    path = save_model(model, tmp_path / "ckpt.zip", CONFIG, HP)
    saved = json.loads((tmp_path / "ckpt.json").read_text())["reward_weights"]
    assert saved["progress"] == adapt.weight and saved["spacing"] == CONFIG.rewards.spacing
    fresh = make_env(CONFIG, HP, seed=1)
    assert fresh.reward_weights["progress"] == CONFIG.rewards.progress
    assert restore_progress_weight(fresh, path) == adapt.weight
    assert fresh.reward_weights["progress"] == adapt.weight
    resumed = ProgressWeightCallback(metrics, target=1000.0, rate=0.5)
    resumed.init_callback(make_model(fresh, HP, seed=1))
    resumed.on_training_start(locals(), globals())
    assert resumed.weight == adapt.weight
    meta = json.loads((tmp_path / "ckpt.json").read_text())
    del meta["reward_weights"]  # a checkpoint written before weights were recorded
    (tmp_path / "ckpt.json").write_text(json.dumps(meta))
    assert restore_progress_weight(fresh, path) is None


def test_resume_seeds_never_meet_validation_or_test_seeds():
    """seed + timesteps (the old rule) gave 1001 for seed 1 resumed at 1000 timesteps, one
    of swarm compare's test seeds; resume_seed keeps apart from them and from run seeds."""
    from training.callbacks import EVAL_SEEDS
    from training.compare import DEFAULT_SEEDS
    from training.train import RESUME_SEED_BASE, resume_seed

    reserved = set(EVAL_SEEDS) | set(DEFAULT_SEEDS)
    seeds = {resume_seed(seed, steps) + k for seed in range(50) for steps in
             [*range(0, 3000, 7), 999_998, 4_000_000, 36_000_000] for k in range(8)}
    assert not seeds & reserved
    assert min(seeds) >= RESUME_SEED_BASE and max(seeds) < 2 * RESUME_SEED_BASE + 8
    assert resume_seed(1, 1000) != resume_seed(1, 2000) != resume_seed(2, 2000)


@pytest.mark.parametrize(("preset", "metric", "bar"), [
    ("imperfect", "spacing_in_tolerance", 300.0),
    ("obstacles", "cohesion", 300.0),
    ("retask", "command_efficiency", None),
    ("perimeter", "on_contour", None),
    ("mapping", "mapped_fraction", None),
])
def test_each_world_selects_by_its_own_metric(preset, metric, bar):
    from training.callbacks import default_selection, eval_metrics

    config = SwarmConfig.preset(preset)
    assert default_selection(config) == (metric, bar)
    assert metric in eval_metrics(config.replace(track_coverage=True))


def test_a_mission_run_keeps_the_best_by_its_metric_and_resumes_from_it(tmp_path):
    """On retask best.zip is the validation with the highest command efficiency (no
    easterly bar), its sidecar names the metric, and previous_best reads it back only for
    the same metric."""
    from training.callbacks import previous_best

    torch.set_num_threads(1)
    config = SwarmConfig.preset("retask", n_agents=N, max_steps=12, side=120,
                                track_coverage=False)
    env = make_env(config, HP, seed=0)
    model = make_model(env, HP, seed=0)
    evaluator = HeldOutEvalCallback(config, HP, every=2 * 4 * N, seeds=(5,),
                                    best_path=tmp_path / "best.zip", min_easterly=None)
    assert evaluator.select_by == "command_efficiency"
    model.learn(8 * 4 * N, callback=[evaluator])
    assert len(evaluator.history) == 4
    best = max(evaluator.history, key=lambda r: (r["command_efficiency"], r["easterly"]))
    assert evaluator.best == best
    again = previous_best(tmp_path / "best.zip", (5,), None, "command_efficiency")
    assert again == best
    assert previous_best(tmp_path / "best.zip", (5,), None, "spacing_in_tolerance") is None
    with pytest.raises(ValueError, match="select_by='cohesion' is invalid"):
        HeldOutEvalCallback(config, HP, every=10, select_by="cohesion")
