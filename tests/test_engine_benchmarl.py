"""The BenchMARL task: its specs and config, and short IPPO / MAPPO runs with BenchMARL's own
algorithms and experiment loop (frames, iterations, finite losses, a checkpoint)."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("torchrl", reason="the torchrl extra is not installed: pip install -e '.[torchrl]'")
pytest.importorskip("benchmarl",
                    reason="the torchrl extra is not installed: pip install -e '.[torchrl]'")

import torch
from benchmarl.algorithms import IppoConfig, MappoConfig
from benchmarl.experiment import Experiment, ExperimentConfig
from benchmarl.experiment.callback import Callback
from benchmarl.models.mlp import MlpConfig

from swarm_env.config import PRESETS
from training.benchmarl_task import SwarmTask, SwarmTaskClass

SMALL = {"n_agents": 20, "max_steps": 25, "overrides": {"mean_lifetime": 50.0}}
N_ENVS, FRAMES, ITERS = 4, 100, 3


def test_every_preset_is_a_task_and_the_config_is_checked():
    assert sorted(t.get_from_yaml().preset for t in SwarmTask) == sorted(PRESETS)
    task = SwarmTask.DEATH_IMPERFECT.get_task({"n_agents": 30})
    assert task.preset == "death+imperfect"
    assert task.config["n_agents"] == 30 and task.config["max_steps"] == 100  # the default
    with pytest.raises(ValueError, match="n_agent"):
        SwarmTask.PERFECT.get_task({"n_agent": 30})
    with pytest.raises(ValueError, match="task 'NOPE'"):
        SwarmTaskClass("NOPE", {})


def test_specs_seed_and_log_info():
    task = SwarmTask.DEATH_IMPERFECT.get_task({**SMALL, "features": {"n_stack": 2}})
    env = task.get_env_fun(num_envs=3, continuous_actions=False, seed=7, device="cpu")()
    assert env.batch_size == (3,)
    assert task.group_map(env) == {"robots": [f"robot_{i}" for i in range(20)]}
    obs = task.observation_spec(env)
    assert set(obs.keys(True, True)) == {("robots", "observation")}
    assert obs["robots", "observation"].shape == (20, env.obs_dim)
    assert set(task.action_mask_spec(env).keys(True, True)) == {("robots", "action_mask")}
    assert task.action_spec(env)["robots", "action"].shape == (20,)
    assert task.max_steps(env) == 25
    with pytest.raises(ValueError, match="discrete"):
        task.get_env_fun(1, True, None, "cpu")
    # The seed reached the swarms: swarm k of seed 7 is swarm 0 of seed 7 + k.
    other = task.get_env_fun(num_envs=1, continuous_actions=False, seed=9, device="cpu")()
    assert torch.equal(env.reset()["robots", "observation"][2],
                       other.reset()["robots", "observation"][0])
    batch = env.rollout(25, break_when_any_done=False)
    info = task.log_info(batch)
    died = batch["next", "robots", "terminated"][..., 0] & ~batch["robots", "terminated"][..., 0]
    assert info["collection/robots/deaths_per_frame"] == died.sum().item() / batch.numel()
    assert 0 < info["collection/robots/acting_fraction"] <= 1


class _Record(Callback):
    """Keeps every training TensorDict (losses) BenchMARL hands to callbacks."""

    def __init__(self) -> None:
        super().__init__()
        self.training: list = []

    def on_train_end(self, training_td, group: str) -> None:
        self.training.append((group, training_td))


@pytest.mark.parametrize("algorithm", [IppoConfig, MappoConfig], ids=["ippo", "mappo"])
def test_a_short_run_with_benchmarls_own_loop(algorithm, tmp_path):
    task = SwarmTask.DEATH_IMPERFECT.get_task(dict(SMALL))
    config = ExperimentConfig.get_from_yaml()
    config.max_n_iters = ITERS
    config.max_n_frames = None
    config.on_policy_n_envs_per_worker = N_ENVS
    config.on_policy_collected_frames_per_batch = FRAMES
    config.on_policy_n_minibatch_iters = 2
    config.on_policy_minibatch_size = 50
    config.evaluation_episodes = 2
    config.render = False
    config.loggers = []
    config.create_json = True
    config.save_folder = str(tmp_path)
    config.checkpoint_at_end = True
    config.lr = 3e-4
    model = MlpConfig.get_from_yaml()
    model.num_cells = [32, 32]
    record = _Record()
    experiment = Experiment(task=task, algorithm_config=algorithm.get_from_yaml(),
                            model_config=model, seed=0, config=config, callbacks=[record])
    before = [p.detach().clone() for p in experiment.policy.parameters()]
    experiment.run()
    assert experiment.n_iters_performed == ITERS
    assert experiment.total_frames == ITERS * FRAMES
    assert [group for group, _ in record.training] == ["robots"] * ITERS
    for _, td in record.training:
        for key in ("loss_objective", "loss_critic", "loss_entropy"):
            assert torch.isfinite(td[key]).all(), key
    assert math.isfinite(experiment.mean_return)
    after = list(experiment.policy.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after)), "the policy did not move"
    checkpoints = list(tmp_path.glob(f"*/checkpoints/checkpoint_{ITERS * FRAMES}.pt"))
    assert len(checkpoints) == 1


def test_the_cli_trains_and_refuses_bad_options(tmp_path, capsys):
    from swarm_env.cli import main

    assert main(["train-benchmarl", "--n-agents", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--n-agents=0 is invalid: allowed an int >= 1" in capsys.readouterr().err
    assert main(["train-benchmarl", "--hidden", "16", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--hidden=[16, 0] is invalid" in capsys.readouterr().err
    out = tmp_path / "run"
    assert main(["train-benchmarl", "--preset", "death+imperfect", "--algorithm", "ippo",
                 "--n-agents", "20", "--max-steps", "25", "--n-swarms", "2",
                 "--iterations", "2", "--frames-per-batch", "100", "--hidden", "16",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "ippo on death+imperfect: 2 iterations, 200 swarm steps (4,000 agent-steps)" in printed
    assert list(out.glob("*/checkpoints/checkpoint_200.pt"))
