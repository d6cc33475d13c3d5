"""``swarm train-benchmarl``: a BenchMARL experiment (IPPO, MAPPO, ...) on a swarm preset.

The task is :class:`training.benchmarl_task.SwarmTask` over the batched TorchRL env
(:class:`swarm_env.torchrl_env.SwarmTorchRLEnv`); the algorithm, the MLP and the
experiment loop are BenchMARL's own, from their yaml defaults with the few settings below
changed. Writes BenchMARL's run folder (its json log and checkpoints) under ``--out``.
"""

from __future__ import annotations

import argparse
import sys

from baselines.cli_common import check_output_folder, fail
from swarm_env.config import PRESETS

HELP = "Train with BenchMARL (IPPO, MAPPO, ...) on a swarm preset (the torchrl extra)."

ALGORITHMS: dict[str, str] = {"ippo": "IppoConfig", "mappo": "MappoConfig",
                              "iql": "IqlConfig", "qmix": "QmixConfig", "vdn": "VdnConfig"}
"""``--algorithm`` -> BenchMARL's config class (discrete-action algorithms)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=PRESETS, default="imperfect",
                        help="The world (a swarm_env preset).")
    parser.add_argument("--algorithm", choices=sorted(ALGORITHMS), default="ippo",
                        help="BenchMARL's algorithm.")
    parser.add_argument("--n-agents", type=int, default=50, help="Robots per swarm.")
    parser.add_argument("--max-steps", type=int, default=100, help="Episode length, steps.")
    parser.add_argument("--n-swarms", type=int, default=4,
                        help="Swarms stepped side by side (BenchMARL's envs per worker).")
    parser.add_argument("--iterations", type=int, default=10, help="Collect-and-train rounds.")
    parser.add_argument("--frames-per-batch", type=int, default=2000,
                        help="Swarm steps collected per round (each steps N robots).")
    parser.add_argument("--hidden", type=int, nargs="+", default=[128, 128],
                        help="MLP hidden sizes.")
    parser.add_argument("--seed", type=int, default=0, help="Seed of BenchMARL and the swarms.")
    parser.add_argument("--out", default="runs/benchmarl", help="BenchMARL's save folder.")


def _check(args: argparse.Namespace) -> None:
    for name in ("n_agents", "max_steps", "n_swarms", "iterations", "frames_per_batch"):
        value = getattr(args, name)
        if value < 1:
            raise ValueError(f"--{name.replace('_', '-')}={value!r} is invalid: allowed an "
                             "int >= 1")
    if any(h < 1 for h in args.hidden):
        raise ValueError(f"--hidden={args.hidden!r} is invalid: allowed ints >= 1")
    if args.seed < 0:
        raise ValueError(f"--seed={args.seed!r} is invalid: allowed an int >= 0")


def run(args: argparse.Namespace) -> int:
    try:
        _check(args)
        check_output_folder(args.out, "--out")
    except ValueError as err:
        return fail("train-benchmarl", err)
    try:
        from benchmarl import algorithms
        from benchmarl.experiment import Experiment, ExperimentConfig
        from benchmarl.models.mlp import MlpConfig
    except ImportError:
        print("swarm train-benchmarl: benchmarl is not installed: pip install -e '.[torchrl]'",
              file=sys.stderr)
        return 2
    from pathlib import Path

    from .benchmarl_task import SwarmTask

    task = getattr(SwarmTask, args.preset.upper().replace("+", "_")).get_task(
        {"n_agents": args.n_agents, "max_steps": args.max_steps})
    config = ExperimentConfig.get_from_yaml()
    config.max_n_iters = args.iterations
    config.max_n_frames = None
    config.on_policy_n_envs_per_worker = args.n_swarms
    config.off_policy_n_envs_per_worker = args.n_swarms
    config.on_policy_collected_frames_per_batch = args.frames_per_batch
    config.off_policy_collected_frames_per_batch = args.frames_per_batch
    config.evaluation = False
    config.render = False
    config.loggers = ["csv"]
    config.create_json = True
    Path(args.out).mkdir(parents=True, exist_ok=True)
    config.save_folder = args.out
    config.checkpoint_at_end = True
    model = MlpConfig.get_from_yaml()
    model.num_cells = list(args.hidden)
    algorithm = getattr(algorithms, ALGORITHMS[args.algorithm]).get_from_yaml()
    experiment = Experiment(task=task, algorithm_config=algorithm, model_config=model,
                            seed=args.seed, config=config)
    experiment.run()
    print(f"{args.algorithm} on {args.preset}: {experiment.n_iters_performed} iterations, "
          f"{experiment.total_frames:,} swarm steps ({experiment.total_frames * args.n_agents:,}"
          f" agent-steps), mean return {experiment.mean_return:.3f}; run folder "
          f"{experiment.folder_name}")
    return 0
