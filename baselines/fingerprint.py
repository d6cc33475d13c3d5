"""``swarm fingerprint``: hashes of whole rollouts, to compare their bits across machines.

Each world of ``WORLDS`` (the paper's four runs and the four missions, as they come, at
``--n-agents`` robots for ``--steps`` steps from ``--seed``) runs its scripted baseline
(``baselines.mission_baselines.baseline_for``). Its fingerprint is the SHA-256 of every
step's observations, actions, rewards and world-frame features (the learned policies'
input, ``swarm_env.features``) and of the final metrics. Two machines that print the same
fingerprints ran the same rollouts to the bit, whatever their CPU's vector extensions.

``--json PATH`` writes them with the machine they came from; ``--check PATH`` compares
with such a file (exit 1 when any differs, naming it). ``docs/fingerprints.json`` holds
this project's. A change to the world's rules changes them: write them again.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from typing import Any

from swarm_env.bench import write_json
from swarm_env.config import PRESETS

from .cli_common import check_output_path, fail

HELP = "Hash whole scripted rollouts of every preset, to compare their bits across machines."

WORLDS: tuple[str, ...] = PRESETS
"""The worlds fingerprinted, in order: every preset (the paper's runs, then the missions)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--n-agents", type=int, default=300,
                        help="robots in every world (default: %(default)s)")
    parser.add_argument("--steps", type=int, default=120,
                        help="steps of every rollout (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=7, help="reset seed (default: %(default)s)")
    parser.add_argument("--worlds", nargs="+", default=list(WORLDS), choices=WORLDS,
                        metavar="WORLD", help=f"worlds to run (default: all of {', '.join(WORLDS)})")
    parser.add_argument("--json", metavar="PATH",
                        help="write the fingerprints as JSON ('-': stdout)")
    parser.add_argument("--check", metavar="PATH",
                        help="compare with fingerprints written by --json (exit 1 if any differs)")


def fingerprint(world: str, n_agents: int, steps: int, seed: int) -> str:
    """The SHA-256 (hex) of one scripted rollout of ``world`` (see the module docstring)."""
    import numpy as np

    from swarm_env import Swarm, SwarmConfig
    from swarm_env.features import FeaturePipeline, FeatureSpec

    from .mission_baselines import baseline_for

    config = SwarmConfig.preset(world, n_agents=n_agents, max_steps=steps)
    swarm = Swarm(config)
    obs = swarm.reset(seed=seed)
    policy = baseline_for(config)
    policy.reset(seed=seed)
    features = FeaturePipeline.for_config(FeatureSpec(frame="world", band=True), config,
                                          swarm.obs_columns, config.n_agents)
    digest = hashlib.sha256()
    while not swarm.done:
        actions = np.asarray(policy(obs), dtype=np.int64)
        for part in (obs, actions, features.frame(obs)):
            digest.update(np.ascontiguousarray(part).tobytes())
        obs, rewards, _, _, _ = swarm.step(actions)
        digest.update(rewards.tobytes())
    digest.update(repr(swarm.metrics()).encode())
    return digest.hexdigest()


def _check_args(args: argparse.Namespace) -> str | None:
    if args.n_agents < 2:
        return f"--n-agents={args.n_agents} is invalid: allowed an int >= 2"
    if args.steps < 1:
        return f"--steps={args.steps} is invalid: allowed an int >= 1"
    if args.check is not None and not os.path.isfile(args.check):
        return f"--check {args.check!r} is invalid: allowed a file written by --json"
    try:
        check_output_path(args.json)
    except ValueError as err:
        return str(err)
    return None


def _read_check(path: str) -> dict[str, Any] | str:
    """The fingerprints in ``path``, or why they cannot be read (a message)."""
    try:
        with open(path) as handle:
            data = json.load(handle)
    except (OSError, json.JSONDecodeError) as err:
        return f"--check {path!r} is invalid: {err}"
    if not isinstance(data, dict) or not isinstance(data.get("worlds"), dict):
        return f"--check {path!r} is invalid: no 'worlds' mapping (write it with --json)"
    return data


def run(args: argparse.Namespace) -> int:
    problem = _check_args(args)
    expected: dict[str, Any] = {}
    if problem is None and args.check is not None:
        read = _read_check(args.check)
        if isinstance(read, str):
            problem = read
        else:
            expected = read
    if problem:
        return fail("fingerprint", ValueError(problem))
    import numpy as np

    from swarm_env import machine
    from swarm_env.sensors import sensing_path

    description = {**machine.describe(None), "sensing_path": sensing_path(),
                   "numpy": np.__version__}
    print(f"scripted rollouts, {args.n_agents} robots, {args.steps} steps, seed {args.seed}, "
          f"on {machine.summary(description)}")
    prints = {world: fingerprint(world, args.n_agents, args.steps, args.seed)
              for world in args.worlds}
    settings = {"n_agents": args.n_agents, "steps": args.steps, "seed": args.seed}
    differs = []
    for world, value in prints.items():
        verdict = ""
        if args.check is not None:
            theirs = expected["worlds"].get(world)
            same_run = all(expected.get(k) == v for k, v in settings.items())
            if theirs is None or not same_run:
                verdict = "  (not in --check's file for these settings)"
            elif theirs == value:
                verdict = "  same"
            else:
                verdict = "  DIFFERS"
                differs.append(world)
        print(f"{world:>16} {value}{verdict}")
    if args.json:
        write_json({"machine": description, **settings, "worlds": prints}, args.json)
    if differs:
        other = expected.get("machine", {})
        print(f"swarm fingerprint: {', '.join(differs)} differ from {args.check} (made on "
              f"{other.get('cpu', '?')} {other.get('llvm_cpu', '')})", file=sys.stderr)
        return 1
    return 0
