"""``swarm figures``: the paper's figures, from runs of its own controller.

Writes into ``--out DIR``:

- ``fig3_initial_dispersion.png``: the batch drop (Figure 3);
- ``fig4_force_function.png``: f(d) with the critical-force band (Figure 4);
- ``fig5_perfect.png`` .. ``fig8_death_imperfect.png``: the swarm after the
  run for each configuration (Figures 5-8), dead agents left out;
- ``motion_over_time.png``: easterly motion and the fraction within the spacing
  tolerance over time, the four configurations together;
- ``animation_<config>.gif``: one run, frame by frame (``--no-animation`` skips it).

Swarm plots share one frame, grid lines every 100 inches, y pointing north.
``--set residual_decay=...`` / ``--set angle_gain=...`` run the controller with
those remedies (the force-function plot stays the paper's f(d)).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

import numpy as np

from swarm_env.config import PRESETS

from .cli_common import (
    Progress,
    add_world_arguments,
    build_configs,
    build_controller_options,
    fail,
)
from .controller import paper_controller
from .forces import ForceFunction
from .rollout import EpisodeResult, run_episode

HELP = "Draw the paper's figures (dispersions, force function, the four runs) and an animation."

FIGURE_FILES: dict[str, str] = {
    "perfect": "fig5_perfect.png", "death": "fig6_death.png",
    "imperfect": "fig7_imperfect.png", "death+imperfect": "fig8_death_imperfect.png",
}
TITLES: dict[str, str] = {
    "perfect": "Perfect sensing (Figure 5)", "death": "Agent death (Figure 6)",
    "imperfect": "Imperfect sensors (Figure 7)",
    "death+imperfect": "Death and imperfect sensors (Figure 8)",
}
GRID = 100
"""Inches between grid lines (the paper's display)."""


def frame_extent(point_sets: list[np.ndarray], margin: int = 50) -> tuple[int, int, int, int]:
    """(x0, x1, y0, y1) covering every (M, 2) set with ``margin``, rounded out to GRID."""
    points = np.concatenate([p for p in point_sets if len(p)] or [np.zeros((1, 2))])
    lo = np.floor((points.min(axis=0) - margin) / GRID) * GRID
    hi = np.ceil((points.max(axis=0) + margin) / GRID) * GRID
    return int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1])


def draw_swarm(ax: Any, positions: np.ndarray, extent: tuple[int, int, int, int],
               title: str) -> Any:
    """Agents as dots on the paper's 100-inch grid; returns the scatter artist."""
    x0, x1, y0, y1 = extent
    dots = ax.scatter(positions[:, 0], positions[:, 1], s=5, c="black", marker="o", linewidths=0)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xticks(np.arange(x0, x1 + 1, GRID))
    ax.set_yticks(np.arange(y0, y1 + 1, GRID))
    ax.tick_params(labelsize=7)
    ax.grid(True, color="0.8", linewidth=0.6)
    ax.set_axisbelow(True)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (inches, east)", fontsize=8)
    ax.set_ylabel("y (inches, north)", fontsize=8)
    return dots


def neutral_intervals(force: ForceFunction, critical: float, d: np.ndarray
                      ) -> list[tuple[float, float]]:
    """Distance intervals (from the grid ``d``) where one neighbour's |f(d)| <= critical."""
    inside = np.abs(force(d)) <= critical
    edges = np.flatnonzero(np.diff(inside.astype(np.int8)))
    bounds = np.concatenate([[0] if inside[0] else [], edges + 1, [len(d)] if inside[-1] else []])
    return [(float(d[int(a)]), float(d[int(b) - 1])) for a, b in zip(bounds[::2], bounds[1::2])]


def plot_force_function(path: str, force: ForceFunction, critical: float,
                        max_range: float) -> None:
    """Figure 4: f(d) over 0..max_range with the +/- critical band and the neutral zone."""
    import matplotlib.pyplot as plt

    d = np.linspace(max(1.0, max_range / 200), max_range, 2000)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.axhspan(-critical, critical, color="tab:green", alpha=0.15,
               label=f"|f| <= critical force {critical:g}")
    for i, (a, b) in enumerate(neutral_intervals(force, critical, d)):
        ax.axvspan(a, b, color="tab:green", alpha=0.25,
                   label="neutral zone (one neighbour)" if i == 0 else None)
    ax.plot(d, force(d), color="black", linewidth=1.5,
            label=f"f(d) = -{force.c1:g}/d^{force.a1:g} + {force.c2:g}/d^{force.a2:g}")
    ax.axhline(0, color="0.4", linewidth=0.8)
    ax.axvline(force.equilibrium, color="tab:red", linestyle="--", linewidth=1,
               label=f"equilibrium {force.equilibrium:.0f} in")
    ax.set_ylim(-4 * max(critical, 1) * 5, 4 * max(critical, 1))
    ax.set_xlim(0, max_range)
    ax.set_xlabel("distance to neighbour d (inches)")
    ax.set_ylabel("force f(d)  (< 0 repels, > 0 attracts)")
    ax.set_title("Social potential force function (Figure 4)", fontsize=10)
    ax.grid(True, color="0.85")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_over_time(path: str, results: dict[str, EpisodeResult]) -> None:
    """Easterly motion and spacing-in-tolerance against step, one line per configuration."""
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for name, result in results.items():
        steps = result.series["step"]
        top.plot(steps, result.series["easterly"], label=name)
        bottom.plot(steps, result.series["spacing_in_tolerance"], label=name)
    top.set_ylabel("easterly motion (inches)")
    bottom.set_ylabel("fraction within spacing tolerance")
    bottom.set_xlabel("step (seconds)")
    bottom.set_ylim(0, 1)
    for ax in (top, bottom):
        ax.grid(True, color="0.85")
        ax.legend(fontsize=8)
    top.set_title("Easterly motion and spacing over time", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_animation(path: str, result: EpisodeResult, extent: tuple[int, int, int, int],
                    title: str, fps: int) -> int:
    """A GIF of the run's snapshots; returns the number of frames."""
    import imageio.v3 as iio
    import matplotlib.pyplot as plt

    frames = []
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=80)
    step, positions = result.snapshots[0]
    dots = draw_swarm(ax, positions, extent, f"{title}, step {step}")
    fig.tight_layout()
    for step, positions in result.snapshots:
        dots.set_offsets(positions)
        ax.set_title(f"{title}, step {step}", fontsize=9)
        fig.canvas.draw()
        frames.append(np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy())
    plt.close(fig)
    iio.imwrite(path, np.stack(frames), extension=".gif", duration=round(1000 / fps), loop=0)
    return len(frames)


def save_swarm(path: str, positions: np.ndarray, extent: tuple[int, int, int, int],
               title: str) -> None:
    import matplotlib.pyplot as plt

    x0, x1, y0, y1 = extent
    width = 9.0
    fig, ax = plt.subplots(figsize=(width, max(3.0, width * (y1 - y0) / (x1 - x0) + 0.8)))
    draw_swarm(ax, positions, extent, title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, metavar="DIR", help="where to write the files")
    parser.add_argument("--seed", type=int, default=0, help="the seed of every run (default 0)")
    add_world_arguments(parser)
    parser.add_argument("--record-every", type=int, default=5, metavar="K",
                        help="steps between points of the over-time plot (default 5)")
    parser.add_argument("--animate", choices=PRESETS, default="perfect",
                        help="the run to animate (default perfect)")
    parser.add_argument("--frame-every", type=int, default=5, metavar="K",
                        help="steps between animation frames (default 5)")
    parser.add_argument("--fps", type=int, default=20, help="animation frames per second")
    parser.add_argument("--no-animation", action="store_true", help="skip the GIF")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    try:
        configs = build_configs(args)
        options = build_controller_options(args)
        for config in configs.values():
            paper_controller(config, **options)  # bad option values fail here, before a run
        for name in ("seed", "record_every", "frame_every", "fps"):
            value = getattr(args, name)
            if value < (0 if name == "seed" else 1):
                raise ValueError(f"--{name.replace('_', '-')}={value} is invalid: allowed an int "
                                 f">= {0 if name == 'seed' else 1}")
    except ValueError as err:
        return fail("figures", err)
    os.makedirs(args.out, exist_ok=True)
    progress = Progress(len(configs), enabled=not args.quiet)
    results: dict[str, EpisodeResult] = {}
    t0 = time.perf_counter()
    for name, config in configs.items():
        progress.start(f"{name} seed {args.seed}")
        animate = name == args.animate and not args.no_animation
        results[name] = run_episode(config, paper_controller(config, **options), args.seed,
                                    record_every=args.record_every,
                                    snapshot_every=args.frame_every if animate else 0,
                                    progress=progress.step)
        final = results[name].final
        progress.finish(f"easterly {final.easterly:.1f}, alive {final.alive}")
    extent = frame_extent([p for r in results.values() for _, p in (r.snapshots[0],
                                                                     r.snapshots[-1])])
    written = []
    first = next(iter(results.values()))
    written.append(os.path.join(args.out, "fig3_initial_dispersion.png"))
    save_swarm(written[-1], first.snapshots[0][1], extent,
               f"Initial dispersion: {len(first.snapshots[0][1])} agents (Figure 3)")
    any_config = next(iter(configs.values()))
    written.append(os.path.join(args.out, "fig4_force_function.png"))
    plot_force_function(written[-1], ForceFunction(), 5.0, any_config.sensing.max_range)
    for name, result in results.items():
        step, positions = result.snapshots[-1]
        written.append(os.path.join(args.out, FIGURE_FILES[name]))
        save_swarm(written[-1], positions, extent,
                   f"{TITLES[name]}: step {step}, {len(positions)} alive")
    written.append(os.path.join(args.out, "motion_over_time.png"))
    plot_over_time(written[-1], results)
    if args.animate in results and not args.no_animation:
        written.append(os.path.join(args.out, f"animation_{args.animate.replace('+', '_')}.gif"))
        n = write_animation(written[-1], results[args.animate], extent, TITLES[args.animate],
                            args.fps)
        if not args.quiet:
            print(f"figures: animation of {n} frames", file=sys.stderr)
    for path in written:
        print(path)
    if not args.quiet:
        print(f"figures: {len(written)} files in {time.perf_counter() - t0:.1f} s",
              file=sys.stderr)
    return 0
