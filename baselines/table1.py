"""``swarm table1``: the paper's Table 1, reproduced with its own controller.

Runs the four configurations (``perfect``, ``death``, ``imperfect``,
``death+imperfect``: 350 agents, batch drop, 500 steps), or any missions
(``--configs obstacles retask perimeter mapping``), each with its scripted baseline
(``paper_controller`` for the paper's four) over several seeds and prints, per configuration, the
mean +/- standard deviation (sample, over seeds) of the paper's columns plus
motion efficiency, the fraction of agents within the spacing tolerance and the
number alive, beside the paper's own numbers. ``--json PATH`` (``-``: stdout)
writes ``{"rows": [{"config", "seeds", <column>: mean over seeds, ...,
"std": {<column>: std}, "per_seed": {<column>: [value per seed]}}, ...],
(the columns: ``COLUMNS`` and each mission's own metrics, e.g. ``cohesion``)
"controller_options": {<option>: value}}``.

``--set residual_decay=0.9`` / ``--set angle_gain=0.5`` (``CONTROLLER_OPTIONS``)
run the controller with those remedies for imperfect sensing.

Seeds: ``--seeds 0 1 2`` runs exactly those; ``--n-seeds K`` runs 0..K-1
(default 5).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from swarm_env.config import METRIC_NAMES, PRESETS, SwarmConfig
from swarm_env.metrics import TABLE1_COLUMNS, SwarmMetrics
from swarm_env.missions import mission

from .cli_common import (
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
from .mission_baselines import baseline_for
from .rollout import run_episode

HELP = "Reproduce the paper's Table 1 (four runs, mean +/- std over seeds, beside the paper's)."

COLUMNS: tuple[str, ...] = (*TABLE1_COLUMNS, "spacing_in_tolerance", "alive")
"""Numbers of each row, in order."""

HEADERS: dict[str, str] = {
    "easterly": "easterly", "x_dist": "X dist", "x_motion": "X motion", "y_dist": "Y dist",
    "y_motion": "Y motion", "total_dist": "total dist", "efficiency": "efficiency",
    "spacing_in_tolerance": "spacing ok", "alive": "alive",
}

_PAPER_RAW: dict[str, tuple[float, ...]] = {
    # easterly, X dist, X motion, Y dist, Y motion, total dist (inches): the paper's Table 1.
    "perfect": (392.07, 392.07, 465.07, 11.94, 90.25, 392.41),
    "death": (364.95, 364.95, 448.06, 25.36, 134.52, 366.45),
    "imperfect": (53.22, 53.95, 367.27, 22.83, 310.55, 60.69),
    "death+imperfect": (61.51, 61.74, 366.35, 17.67, 306.38, 70.46),
}
PAPER_TABLE1: dict[str, dict[str, float]] = {
    name: {**dict(zip(TABLE1_COLUMNS[:6], raw)), "efficiency": raw[0] / raw[2]}
    for name, raw in _PAPER_RAW.items()
}
"""The paper's numbers per configuration; efficiency = easterly / X motion."""


def run_table1(configs: Mapping[str, SwarmConfig], seeds: Sequence[int],
               progress: Progress | None = None,
               controller: Callable[..., Any] | None = None,
               controller_options: Mapping[str, Any] | None = None
               ) -> list[dict[str, Any]]:
    """One row per configuration: {"config", "seeds", column: mean, "std": {column: std},
    "per_seed": {column: [value per seed]}}; std is the sample std (0 for one seed).
    The columns are ``COLUMNS`` and the mission metrics the config asks for.

    Each episode's policy is a fresh ``controller(config, **controller_options)``; by
    default each configuration's own scripted baseline (``Mission.baseline`` of the preset
    of that name, else ``mission_baselines.baseline_for``).
    """
    options = dict(controller_options or {})
    rows = []
    for name, config in configs.items():
        finals: list[SwarmMetrics] = []
        for seed in seeds:
            if progress is not None:
                progress.start(f"{name} seed {seed}")
            t0 = time.perf_counter()
            factory = controller if controller is not None else _baseline_factory(name)
            final, _, _ = run_episode(config, factory(config, **options), seed,
                                      progress=progress.step if progress else None)
            finals.append(final)
            if progress is not None:
                progress.finish(f"easterly {final.easterly:.1f}, efficiency "
                                f"{final.efficiency:.2f} ({time.perf_counter() - t0:.1f} s)")
        columns = (*COLUMNS, *config.task.metrics)
        values = {c: np.array([float(getattr(m, c)) for m in finals]) for c in columns}
        rows.append({
            "config": name, "seeds": [int(s) for s in seeds],
            **{c: float(v.mean()) for c, v in values.items()},
            "std": {c: float(v.std(ddof=1)) if len(v) > 1 else 0.0 for c, v in values.items()},
            "per_seed": {c: [float(x) for x in v] for c, v in values.items()},
        })
    return rows


def _baseline_factory(name: str) -> Callable[..., Any]:
    """The scripted baseline of the preset called ``name``, or the one a config implies."""
    if name in PRESETS:
        return mission(name).baseline_factory()
    return baseline_for


def _fmt(column: str, value: float) -> str:
    fractions = ("efficiency", "spacing_in_tolerance", *METRIC_NAMES)
    return f"{value:.2f}" if column in fractions else f"{value:.1f}"


def format_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """A Markdown table: each configuration's mean +/- std, then the paper's row."""
    extra = [m for m in METRIC_NAMES if any(m in row for row in rows)]
    columns = (*COLUMNS, *extra)
    head = ["configuration", "seeds", *(HEADERS.get(c, c) for c in columns)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        cells = [f"{row['config']} (ours)", str(len(row["seeds"]))]
        for c in columns:
            if c not in row:
                cells.append("–")
                continue
            std = row["std"][c]
            cells.append(_fmt(c, row[c]) + (f" ± {_fmt(c, std)}" if len(row["seeds"]) > 1 else ""))
        lines.append("| " + " | ".join(cells) + " |")
        paper = PAPER_TABLE1.get(row["config"])
        if paper is not None:
            cells = [f"{row['config']} (paper)", "1",
                     *(_fmt(c, paper[c]) if c in paper else "–" for c in columns)]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_seed_arguments(parser)
    add_world_arguments(parser)
    add_output_arguments(parser)


def run(args: argparse.Namespace) -> int:
    try:
        seeds = seeds_of(args)
        configs = build_configs(args)
        options = build_controller_options(args)
        for name, config in configs.items():  # bad option values fail here, before a run
            _baseline_factory(name)(config, **options)
        check_output_path(args.json)
    except ValueError as err:
        return fail("table1", err)
    progress = Progress(len(configs) * len(seeds), enabled=not args.quiet)
    t0 = time.perf_counter()
    rows = run_table1(configs, seeds, progress, controller_options=options)
    if not args.quiet:
        print(f"table1: {len(configs) * len(seeds)} runs in {time.perf_counter() - t0:.1f} s",
              file=sys.stderr)
    any_config = next(iter(configs.values()))
    sizes = {(c.n_agents, c.max_steps) for c in configs.values()}
    size = (f"{any_config.n_agents} agents, {any_config.max_steps} steps" if len(sizes) == 1
            else "; ".join(f"{n}: {c.n_agents} agents, {c.max_steps} steps"
                           for n, c in configs.items()))
    title = f"Table 1: {size}, seeds {seeds}; mean ± std over seeds"
    if options:
        title += "; controller " + ", ".join(f"{k}={v}" for k, v in options.items())
    table = f"{title}\n\n{format_table(rows)}"
    document = {"n_agents": any_config.n_agents, "steps": any_config.max_steps,
                "controller_options": options, "rows": rows}
    write_outputs(table, document, args.json)
    return 0
