"""``swarm spread``: the paper's question, the effect of the initial spread.

Runs the ``perfect`` configuration (batch drop, ``paper_controller``) with the
batch square's side (``DispersionConfig.side``, inches) set to each of
``--sides`` (default 200 400 600 800), over several seeds, and reports per side
the mean +/- standard deviation (sample, over seeds) of:

- ``efficiency``: easterly / X motion at the end of the run;
- ``spacing_in_tolerance``: the fraction of agents whose nearest neighbour is
  within ``spacing_target +/- spacing_tolerance`` inches, at the end;
- ``step_90``: the first step at which that fraction reaches 90 % (None when it
  never does; the mean and std are over the seeds that reach it, and the table
  says how many did).

``easterly`` (mean net motion east, inches) is kept beside them. ``--json PATH``
(``-``: stdout) writes ``{"preset", "n_agents", "steps", "seeds", "threshold",
"spacing_target", "spacing_tolerance", "rows": [{"side", "seeds", <column>:
mean, "std": {<column>: std}, "per_seed": {<column>: [value per seed]},
"step_90_reached": k, "spacing_curve": {"step", "mean", "std"}}, ...]}``;
``--figure PATH`` draws the spacing curves and efficiency against the side.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from swarm_env.config import SwarmConfig

from .cli_common import (
    Progress,
    add_output_arguments,
    add_seed_arguments,
    fail,
    seeds_of,
    set_threads,
    write_outputs,
)
from .controller import paper_controller
from .rollout import run_episode

HELP = ("The effect of the initial spread: the perfect run with the batch square's side "
        "varied (efficiency, spacing, the step at which 90 % are in tolerance).")

PRESET = "perfect"
"""The configuration every side is run with."""

DEFAULT_SIDES: tuple[int, ...] = (200, 400, 600, 800)
"""The paper's sides of the batch square, inches."""

THRESHOLD = 0.9
"""Fraction of agents within the spacing tolerance that ``step_90`` waits for."""

COLUMNS: tuple[str, ...] = ("efficiency", "spacing_in_tolerance", "easterly", "step_90")
"""Numbers of each row, in order (``step_90`` may be None per seed)."""

HEADERS: dict[str, str] = {
    "efficiency": "efficiency", "spacing_in_tolerance": "spacing ok (end)",
    "easterly": "easterly (in)", "step_90": "first step ≥ 90 % ok",
}

FIGURE_FORMATS: tuple[str, ...] = (".png", ".pdf", ".svg")
"""File suffixes ``--figure`` accepts."""


def first_step_at_least(steps: np.ndarray, fraction: np.ndarray,
                        threshold: float = THRESHOLD) -> int | None:
    """The first of ``steps`` (T,) at which ``fraction`` (T,) >= ``threshold``; None if never.

    A tolerance of 1e-9 absorbs rounding (315 of 350 agents is exactly 90 %).
    """
    steps, fraction = np.asarray(steps), np.asarray(fraction, dtype=np.float64)
    if steps.shape != fraction.shape or steps.ndim != 1:
        raise ValueError(f"steps {steps.shape} and fraction {fraction.shape} must be equal "
                         f"1-d shapes")
    hits = np.flatnonzero(fraction >= threshold - 1e-9)
    return int(steps[hits[0]]) if hits.size else None


def min_side(n_agents: int) -> int:
    """The smallest side (inches) whose square holds ``n_agents`` distinct cells."""
    return max(1, math.isqrt(n_agents - 1) + 1) if n_agents > 0 else 1


def check_sides(sides: Sequence[int], n_agents: int) -> list[int]:
    """``sides`` as a list of ints; ValueError naming ``--sides`` unless each is an int whose
    square holds ``n_agents`` cells (and there is at least one)."""
    low = min_side(n_agents)
    ok = len(sides) > 0 and all(isinstance(s, (int, np.integer)) and not isinstance(s, bool)
                                and s >= low for s in sides)
    if not ok:
        raise ValueError(f"--sides={list(sides)} is invalid: allowed one or more ints >= {low} "
                         f"(inches; {n_agents} agents need side * side >= {n_agents} cells)")
    return [int(s) for s in sides]


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    v = np.asarray(values, dtype=np.float64)
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def run_spread(sides: Sequence[int], seeds: Sequence[int], n_agents: int = 350,
               steps: int = 500, progress: Progress | None = None,
               controller: Callable[[SwarmConfig], Any] = paper_controller
               ) -> list[dict[str, Any]]:
    """One row per side (inches) of the ``perfect`` run, ``steps`` steps, ``n_agents`` agents.

    Row: {"side", "seeds", column: mean over seeds, "std": {column: sample std (0 for one
    seed)}, "per_seed": {column: [value per seed]}, "step_90_reached": seeds that reach 90 %,
    "spacing_curve": {"step": (T,), "mean": (T,), "std": (T,)} of spacing_in_tolerance at
    every step 0..steps}. ``step_90``'s mean and std are over the seeds that reach it (None
    when none does).
    """
    sides = check_sides(sides, n_agents)
    seeds = [int(s) for s in seeds]
    if not seeds or any(s < 0 for s in seeds):
        raise ValueError(f"seeds={seeds} is invalid: allowed one or more ints >= 0")
    configs = {side: SwarmConfig.preset(PRESET, n_agents=n_agents, max_steps=steps, side=side)
               for side in sides}  # every config is built (and validated) before any run
    rows = []
    for side, config in configs.items():
        per_seed: dict[str, list[Any]] = {c: [] for c in COLUMNS}
        curves = []
        step_axis = None
        for seed in seeds:
            if progress is not None:
                progress.start(f"side {side} seed {seed}")
            t0 = time.perf_counter()
            result = run_episode(config, controller(config), seed, record_every=1,
                                 progress=progress.step if progress else None)
            step_axis = result.series["step"]
            curve = result.series["spacing_in_tolerance"].astype(np.float64)
            curves.append(curve)
            per_seed["efficiency"].append(float(result.final.efficiency))
            per_seed["spacing_in_tolerance"].append(float(result.final.spacing_in_tolerance))
            per_seed["easterly"].append(float(result.final.easterly))
            per_seed["step_90"].append(first_step_at_least(step_axis, curve))
            if progress is not None:
                step_90 = per_seed["step_90"][-1]
                progress.finish(f"efficiency {result.final.efficiency:.2f}, spacing ok "
                                f"{result.final.spacing_in_tolerance:.2f}, 90 % at "
                                f"{'never' if step_90 is None else step_90} "
                                f"({time.perf_counter() - t0:.1f} s)")
        stack = np.stack(curves)  # (seeds, T): every perfect run lasts exactly `steps` steps
        row: dict[str, Any] = {"side": side, "seeds": seeds, "std": {}, "per_seed": per_seed}
        for c in COLUMNS:
            values = [v for v in per_seed[c] if v is not None]
            mean, std = _mean_std(values) if values else (None, None)
            row[c] = mean
            row["std"][c] = std
        row["step_90_reached"] = len([v for v in per_seed["step_90"] if v is not None])
        row["spacing_curve"] = {
            "step": [int(t) for t in step_axis],
            "mean": [float(x) for x in stack.mean(axis=0)],
            "std": [float(x) for x in (stack.std(axis=0, ddof=1) if len(seeds) > 1
                                       else np.zeros(stack.shape[1]))],
        }
        rows.append(row)
    return rows


def _cell(row: dict[str, Any], column: str) -> str:
    n = len(row["seeds"])
    if column == "step_90":
        k = row["step_90_reached"]
        if k == 0:
            return "never" + (f" (0/{n})" if n > 1 else "")
        text = f"{row[column]:.0f}" + (f" ± {row['std'][column]:.0f}" if k > 1 else "")
        return text + (f" ({k}/{n}; {n - k} never)" if k < n else "")
    digits = 1 if column == "easterly" else 2
    return f"{row[column]:.{digits}f}" + (f" ± {row['std'][column]:.{digits}f}" if n > 1 else "")


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """A Markdown table: per side, each column's mean ± std over seeds."""
    head = ["side (in)", "seeds", *(HEADERS[c] for c in COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        cells = [str(row["side"]), str(len(row["seeds"])), *(_cell(row, c) for c in COLUMNS)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_spread(path: str, rows: Sequence[dict[str, Any]], title: str = "") -> None:
    """Left: spacing-in-tolerance against step, one curve per side (mean over seeds, band
    +/- one std), the 90 % line; right: final efficiency against side (mean +/- std)."""
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2),
                                      gridspec_kw={"width_ratios": [1.7, 1]})
    colours = plt.cm.viridis(np.linspace(0.0, 0.85, len(rows)))
    for row, colour in zip(rows, colours):
        curve = row["spacing_curve"]
        t = np.asarray(curve["step"])
        mean, std = np.asarray(curve["mean"]), np.asarray(curve["std"])
        k, n = row["step_90_reached"], len(row["seeds"])
        label = f"side {row['side']} in: " + (
            "never 90 %" if k == 0 else f"90 % at step {row['step_90']:.0f}"
            + (f" ({k}/{n} seeds; {n - k} never)" if k < n else ""))
        left.fill_between(t, np.clip(mean - std, 0, 1), np.clip(mean + std, 0, 1),
                          color=colour, alpha=0.2, linewidth=0)
        left.plot(t, mean, color=colour, linewidth=1.5, label=label)
    left.axhline(THRESHOLD, color="tab:red", linestyle="--", linewidth=1, label="90 %")
    left.set_ylim(0, 1)
    left.set_xlim(0, max(max(r["spacing_curve"]["step"]) for r in rows))
    left.set_xlabel("step (seconds)")
    left.set_ylabel("fraction within spacing tolerance")
    left.set_title("Spacing over time (mean over seeds, band ± 1 std)", fontsize=10)
    left.legend(fontsize=7, loc="lower right", framealpha=0.9)
    sides = np.array([r["side"] for r in rows])
    right.errorbar(sides, [r["efficiency"] for r in rows],
                   yerr=[r["std"]["efficiency"] for r in rows], color="black", marker="o",
                   capsize=4, linewidth=1.2)
    right.set_xticks(sides)
    right.set_ylim(0, 1)
    right.set_xlabel("side of the batch square (inches)")
    right.set_ylabel("motion efficiency (easterly / X motion)")
    right.set_title("Efficiency at the end (mean ± std)", fontsize=10)
    for ax in (left, right):
        ax.grid(True, color="0.85")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def check_output_path(path: str | None, option: str, suffixes: Sequence[str] = ()) -> None:
    """ValueError naming ``option`` unless ``path`` is None, '-' (for --json), or a file path
    (with one of ``suffixes``, if given) whose folder exists and is writable."""
    if path is None or (path == "-" and not suffixes):
        return
    folder = os.path.dirname(os.path.abspath(path))
    allowed = ("a file path" + (f" ending in {'/'.join(suffixes)}" if suffixes else "")
               + " in an existing, writable folder" + ("" if suffixes else ", or '-' (stdout)"))
    problem = None
    if suffixes and os.path.splitext(path)[1].lower() not in suffixes:
        problem = "has no allowed suffix"
    elif os.path.isdir(path):
        problem = "is a folder"
    elif not os.path.isdir(folder):
        problem = f"is in a missing folder {folder}"
    elif not os.access(folder, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        problem = "is not writable"
    if problem:
        raise ValueError(f"{option}={path} is invalid ({problem}): allowed {allowed}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sides", type=int, nargs="+", default=list(DEFAULT_SIDES),
                        metavar="SIDE", help="sides of the batch square, inches (default "
                        f"{' '.join(map(str, DEFAULT_SIDES))})")
    add_seed_arguments(parser)
    parser.add_argument("--n-agents", type=int, default=350, help="agents per run (default 350)")
    parser.add_argument("--steps", type=int, default=500, help="steps per run (default 500)")
    parser.add_argument("--figure", metavar="PATH", default=None,
                        help="also draw the spacing curves and efficiency against side to PATH "
                             f"({'/'.join(FIGURE_FORMATS)}; default: no figure)")
    parser.add_argument("--threads", type=int, default=None, metavar="N",
                        help="numba threads for the world's kernels (default: numba's own; "
                             "results do not depend on it)")
    add_output_arguments(parser)


def run(args: argparse.Namespace) -> int:
    try:  # every argument is checked before the first episode
        seeds = seeds_of(args)
        if args.n_agents < 1:
            raise ValueError(f"--n-agents={args.n_agents} is invalid: allowed an int >= 1")
        if args.steps < 1:
            raise ValueError(f"--steps={args.steps} is invalid: allowed an int >= 1")
        sides = check_sides(args.sides, args.n_agents)
        check_output_path(args.json, "--json")
        check_output_path(args.figure, "--figure", FIGURE_FORMATS)
        set_threads(args.threads)
        config = SwarmConfig.preset(PRESET, n_agents=args.n_agents, max_steps=args.steps)
    except ValueError as err:
        return fail("spread", err)
    progress = Progress(len(sides) * len(seeds), enabled=not args.quiet)
    t0 = time.perf_counter()
    rows = run_spread(sides, seeds, args.n_agents, args.steps, progress)
    if not args.quiet:
        print(f"spread: {len(sides) * len(seeds)} runs in {time.perf_counter() - t0:.1f} s",
              file=sys.stderr)
    target, tolerance = config.rewards.spacing_target, config.rewards.spacing_tolerance
    title = (f"Initial spread: {PRESET}, {args.n_agents} agents, {args.steps} steps, seeds "
             f"{seeds}; spacing ok = nearest neighbour within {target:g} ± {tolerance:g} in")
    table = f"{title}; mean ± std over seeds\n\n{format_table(rows)}"
    document = {"preset": PRESET, "n_agents": args.n_agents, "steps": args.steps,
                "seeds": seeds, "threshold": THRESHOLD, "spacing_target": target,
                "spacing_tolerance": tolerance, "rows": rows}
    write_outputs(table, document, args.json, indent=1)
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        plot_spread(args.figure, rows, title)
        if not args.quiet:
            print(f"spread: figure {args.figure}", file=sys.stderr)
    return 0
