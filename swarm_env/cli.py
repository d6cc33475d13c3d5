"""The ``swarm`` command line: one sub-command per task.

Each sub-command lives in its own module, which exposes ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. Modules keep their heavy
imports (torch, matplotlib) inside ``run`` so that ``swarm --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

COMMANDS: dict[str, str] = {
    "bench": "swarm_env.bench",
    "bench-stages": "swarm_env.kernel_stages",
    "bench-versions": "swarm_env.bench_versions",
    "table1": "baselines.table1",
    "figures": "baselines.figures",
    "remedies": "baselines.remedies",
    "spread": "baselines.spread",
    "fingerprint": "baselines.fingerprint",
    "train": "training.train",
    "train-rllib": "training.rllib",
    "train-benchmarl": "training.benchmarl_cli",
    "compare": "training.compare",
    "imitate": "training.imitation",
}
"""Sub-command -> module implementing it."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="swarm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:  # a sub-command whose module is not there yet
            if err.name != module_name:
                raise
            continue
        command = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        command.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args._run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
