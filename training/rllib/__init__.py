"""``swarm train-rllib``: one PPO policy shared by every robot, trained with RLlib through
the Gymnasium vector face, locally or on a Ray cluster.

One robot = one sub-env of ``swarm_env.vector_env``; each RLlib env runner (a Ray actor,
or the driver with ``--num-env-runners 0``) steps ``--n-swarms`` whole swarms as arrays
(:mod:`training.rllib.recipe`, :mod:`training.rllib.env_runner`,
:mod:`training.rllib.connectors`). The loop
(:mod:`training.rllib.loop`) writes ``progress.csv`` and RLlib checkpoints into ``--out``;
``swarm compare --policies rllib:RUN_DIR`` evaluates them
(:class:`training.rllib.policy.RllibPolicy`). ``--address auto`` runs the same recipe on
the Ray cluster this machine has joined. ``--bench`` measures agent-samples/s of this route
(``--bench-routes``: also through RLlib's own env runner and learner pipeline) against
RLlib's ``ParallelPettingZooEnv`` route instead of training
(:mod:`training.rllib.bench`).

This module imports neither ray nor torch (``swarm --help`` stays fast).
"""

from __future__ import annotations

import argparse
import sys

from baselines.cli_common import check_output_folder, fail
from swarm_env.features import FRAMES

from ..hparams import ACTIVATIONS, add_field_arguments, fields_from_args
from .recipe import RllibRecipe

HELP = ("Train one PPO policy shared by all robots with RLlib (vector env over the array "
        "core; --address auto: on a Ray cluster).")

_CHOICES = {"activation": ACTIVATIONS, "frame": FRAMES}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The world flags of ``swarm train``, one flag per :class:`RllibRecipe` field, the run's."""
    from ..train import add_world_arguments

    add_world_arguments(parser)
    group = parser.add_argument_group("RLlib PPO recipe")
    add_field_arguments(group, RllibRecipe, _CHOICES)
    run = parser.add_argument_group("the run")
    run.add_argument("--iterations", type=int, default=10,
                     help="PPO iterations (default: 10).")
    run.add_argument("--timesteps", type=int, default=None,
                     help="Agent-samples to train on instead: as many iterations as reach "
                          "it (overrides --iterations).")
    run.add_argument("--seed", type=int, default=0, help="Seed of RLlib and of the swarms "
                                                        "(default: 0).")
    run.add_argument("--out", default=None, help="Run directory (default: "
                                                 "runs/rllib-<preset>-seed<seed>).")
    run.add_argument("--checkpoint-every", type=int, default=0,
                     help="Also save a checkpoint every this many iterations (0: only the "
                          "final one; default: 0).")
    run.add_argument("--address", default=None,
                     help="Ray address: none starts a local Ray; 'auto' joins this "
                          "machine's cluster; or HOST:PORT, ray://HOST:10001.")
    run.add_argument("--bench", action="store_true",
                     help="Measure agent-samples/s (this route with --bench-runners env "
                          "runners, and RLlib's ParallelPettingZooEnv route) instead of "
                          "training; one process per figure.")
    run.add_argument("--bench-runners", default="0,1,2",
                     help="Env-runner counts to measure with --bench (default: 0,1,2).")
    run.add_argument("--bench-iterations", type=int, default=3,
                     help="Timed PPO iterations per figure, after one untimed (default: 3).")
    run.add_argument("--bench-routes", default="vector,pettingzoo",
                     help="Routes to measure with --bench: vector (this recipe), "
                          "vector-rllib (the same through RLlib's own env runner and "
                          "learner pipeline), pettingzoo (default: vector,pettingzoo).")
    run.add_argument("--no-pettingzoo", dest="pettingzoo", action="store_false",
                     help="--bench without the ParallelPettingZooEnv route.")


def recipe_from_args(args: argparse.Namespace) -> RllibRecipe:
    """The :class:`RllibRecipe` of parsed arguments (ValueError naming a bad flag)."""
    return fields_from_args(RllibRecipe, args)


def run(args: argparse.Namespace) -> int:
    from ..train import config_from_args

    try:
        config = config_from_args(args)
        recipe = recipe_from_args(args)
    except ValueError as err:
        return fail("train-rllib", err)
    try:
        import ray.rllib  # noqa: F401
    except ImportError:
        print("swarm train-rllib: ray[rllib] is not installed: pip install -e '.[rllib]'",
              file=sys.stderr)
        return 2
    if args.bench:
        from .bench import bench, format_bench, parse_routes, parse_runners

        try:
            runners = parse_runners(args.bench_runners)
            routes = parse_routes(args.bench_routes)
            if args.bench_iterations < 1:
                raise ValueError(f"--bench-iterations={args.bench_iterations!r} is invalid: "
                                 "allowed an int >= 1")
        except ValueError as err:
            return fail("train-rllib", err)
        print(format_bench(bench(config, recipe, runners, args.bench_iterations,
                                 pettingzoo=args.pettingzoo, seed=args.seed, routes=routes)))
        return 0
    from .loop import iterations_for, train

    out = args.out if args.out is not None else f"runs/rllib-{args.preset}-seed{args.seed}"
    try:
        iterations = (iterations_for(args.timesteps, config, recipe)
                      if args.timesteps is not None else args.iterations)
        if isinstance(iterations, bool) or iterations < 1:
            raise ValueError(f"--iterations={iterations!r} is invalid: allowed an int >= 1")
        if args.checkpoint_every < 0:
            raise ValueError(f"--checkpoint-every={args.checkpoint_every!r} is invalid: "
                             "allowed an int >= 0 (0: final checkpoint only)")
        check_output_folder(out, "--out")
    except ValueError as err:
        return fail("train-rllib", err)
    result = train(config, recipe, iterations, out, seed=args.seed, address=args.address,
                   checkpoint_every=args.checkpoint_every)
    print(f"trained {result.env_steps:,} agent-samples in {result.seconds:.1f} s: "
          f"{result.samples_per_second:,.0f} agent-samples/s (sampling and learning)")
    print(f"checkpoint: {result.checkpoint} (swarm compare --policies rllib:{out})")
    return 0
