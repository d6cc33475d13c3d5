"""``swarm remedies``: the paper's four runs under the remedies for imperfect sensing.

Runs ``perfect``, ``death``, ``imperfect`` and ``death+imperfect`` (350 agents,
batch drop, 500 steps) with ``paper_controller`` under four remedies:

- ``paper``: the paper's controller;
- ``residual``: residual forces, ``residual_decay`` lambda (``--residual-decay``,
  default 0.9): the force acted on is F_used(t) = (1 - lambda) F(t) + lambda F_used(t - 1);
- ``angle``: angle-dependent forces, ``angle_gain`` k (``--angle-gain``, default
  -0.5: neighbours ahead weigh less than those to the side): f(d, theta) =
  f(d) (1 + k cos theta);
- ``both``: the two together.

Prints a Markdown table, one row per (configuration, remedy): easterly motion
(inches), motion efficiency, the fraction within the spacing tolerance and Y
motion (inches), mean +/- sample std over seeds (``--n-seeds K``: 0..K-1,
default 5; or ``--seeds``). ``--json PATH`` (``-``: stdout) writes
``{"n_agents", "steps", "seeds", "remedies": {remedy: options}, "rows": [{"config",
"remedy", "controller_options", <table1 row>}, ...]}`` (each row as in
``swarm table1 --json``).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from swarm_env.config import SwarmConfig

from .cli_common import (
    CONTROLLER_OPTIONS,
    Progress,
    add_output_arguments,
    add_seed_arguments,
    add_world_arguments,
    build_configs,
    build_controller_options,
    check_output_path,
    fail,
    seeds_of,
    write_outputs,
)
from .controller import paper_controller
from .table1 import HEADERS, _fmt, run_table1

HELP = ("The paper's four runs under the remedies for imperfect sensing (residual and "
        "angle-dependent forces), mean +/- std over seeds.")

REMEDIES: tuple[str, ...] = ("paper", "residual", "angle", "both")
"""The remedies, in the table's order."""

COLUMNS: tuple[str, ...] = ("easterly", "efficiency", "spacing_in_tolerance", "y_motion")
"""Numbers of each row of the printed table, in order."""

DEFAULT_RESIDUAL_DECAY = 0.9
DEFAULT_ANGLE_GAIN = -0.5
"""k of the ``angle`` remedy. Measured at 350 agents, seeds 0 and 1: -0.5 raised the
efficiency of ``imperfect`` (0.06 -> 0.11 alone, 0.61 -> 0.76 with lambda = 0.9) at a
moderate cost in the spacing of ``perfect`` (0.87-0.91 -> 0.76-0.78); -1 raises it more
but halves that spacing; positive k tightens it (0.97 at 0.5) but lowers every efficiency."""


def remedy_options(residual_decay: float = DEFAULT_RESIDUAL_DECAY,
                   angle_gain: float = DEFAULT_ANGLE_GAIN) -> dict[str, dict[str, float]]:
    """Remedy name -> the ``paper_controller`` options that make it (``paper``: none)."""
    return {
        "paper": {},
        "residual": {"residual_decay": residual_decay},
        "angle": {"angle_gain": angle_gain},
        "both": {"residual_decay": residual_decay, "angle_gain": angle_gain},
    }


class _LabelledProgress(Progress):
    """Progress whose run labels start with the current remedy."""

    prefix = ""

    def start(self, label: str) -> None:
        super().start(f"{self.prefix} {label}" if self.prefix else label)


def run_remedies(configs: Mapping[str, SwarmConfig], seeds: Sequence[int],
                 remedies: Mapping[str, Mapping[str, Any]], progress: Progress | None = None,
                 controller: Callable[..., Any] = paper_controller) -> list[dict[str, Any]]:
    """One row per (configuration, remedy), configuration-major: run_table1's row plus
    "remedy" and "controller_options"; each remedy's runs are
    ``run_table1(configs, seeds, progress, controller, options)``."""
    by_remedy: dict[str, list[dict[str, Any]]] = {}
    for remedy, options in remedies.items():
        if isinstance(progress, _LabelledProgress):
            progress.prefix = remedy
        by_remedy[remedy] = run_table1(configs, seeds, progress, controller=controller,
                                       controller_options=options)
    rows = []
    for i, name in enumerate(configs):
        for remedy, options in remedies.items():
            row = by_remedy[remedy][i]
            if row["config"] != name:  # run_table1 keeps the configurations' order
                raise RuntimeError(f"run_table1 returned {row['config']!r} for {name!r}")
            rows.append({"config": name, "remedy": remedy,
                         "controller_options": dict(options), **row})
    return rows


def _describe(options: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v:g}" for k, v in options.items()) or "paper's controller"


def format_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """A Markdown table: per (configuration, remedy), each column's mean +/- std."""
    head = ["configuration", "remedy", "options", "seeds", *(HEADERS[c] for c in COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        several = len(row["seeds"]) > 1
        cells = [row["config"], row["remedy"], _describe(row["controller_options"]),
                 str(len(row["seeds"]))]
        for c in COLUMNS:
            cells.append(_fmt(c, row[c]) + (f" ± {_fmt(c, row['std'][c])}" if several else ""))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_seed_arguments(parser)
    add_world_arguments(parser)
    parser.add_argument("--remedies", nargs="+", choices=REMEDIES, default=list(REMEDIES),
                        metavar="NAME",
                        help=f"which remedies (default all: {', '.join(REMEDIES)})")
    parser.add_argument("--residual-decay", type=float, default=DEFAULT_RESIDUAL_DECAY,
                        metavar="LAMBDA",
                        help=f"lambda of the residual remedies, in [0, 1) (default "
                             f"{DEFAULT_RESIDUAL_DECAY})")
    parser.add_argument("--angle-gain", type=float, default=DEFAULT_ANGLE_GAIN, metavar="K",
                        help=f"k of the angle remedies, in [-1, 1] (default "
                             f"{DEFAULT_ANGLE_GAIN})")
    add_output_arguments(parser)


def run(args: argparse.Namespace) -> int:
    try:
        seeds = seeds_of(args)
        configs = build_configs(args)
        if build_controller_options(args):
            raise ValueError(f"--set {'/'.join(CONTROLLER_OPTIONS)} is invalid here: allowed "
                             f"--residual-decay and --angle-gain (each remedy sets its own)")
        every = remedy_options(args.residual_decay, args.angle_gain)
        remedies = {name: every[name] for name in REMEDIES if name in args.remedies}
        for options in remedies.values():  # bad values fail here, before any run
            for config in configs.values():
                paper_controller(config, **options)
        check_output_path(args.json)
    except ValueError as err:
        return fail("remedies", err)
    total = len(configs) * len(remedies) * len(seeds)
    progress = _LabelledProgress(total, enabled=not args.quiet)
    t0 = time.perf_counter()
    rows = run_remedies(configs, seeds, remedies, progress)
    if not args.quiet:
        print(f"remedies: {total} runs in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    any_config = next(iter(configs.values()))
    title = (f"Remedies for imperfect sensing: {any_config.n_agents} agents, "
             f"{any_config.max_steps} steps, seeds {seeds}; mean ± std over seeds")
    table = f"{title}\n\n{format_table(rows)}"
    document = {"n_agents": any_config.n_agents, "steps": any_config.max_steps,
                "seeds": [int(s) for s in seeds], "remedies": remedies, "rows": rows}
    write_outputs(table, document, args.json)
    return 0
