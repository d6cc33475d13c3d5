"""``swarm figures``: the paper's figures, from runs of its own controller, and the missions'.

Writes into ``--out DIR``, for the paper's runs among ``--configs`` (all four by default):

- ``fig3_initial_dispersion.png``: the batch drop (Figure 3);
- ``fig4_force_function.png``: f(d) with the critical-force band (Figure 4);
- ``fig5_perfect.png`` .. ``fig8_death_imperfect.png``: the swarm after the
  run for each configuration (Figures 5-8), dead agents left out;
- ``motion_over_time.png``: easterly motion and the fraction within the spacing
  tolerance over time, the four configurations together;

for each other mission among ``--configs`` (run with its own scripted baseline,
``swarm_env.missions.mission(name).baseline_factory()``):

- ``mission_<name>.png``: its end state over its layers (obstacles dark grey, terrain
  light brown, the contamination field as a heat map where c >= its threshold), the
  agents' start (grey) and end (black), the mission's headline metrics in the title;
  ``retask`` adds the path of the swarm's centroid coloured by command phase,
  ``perimeter`` the target contour, ``mapping`` the contaminated region's outline and
  the area swept;

and ``animation_<config>.gif``: the run ``--animate`` names (paper run or mission, when
it is among ``--configs``), frame by frame (``--no-animation`` skips it).

The paper's swarm plots share one frame, grid lines every 100 inches, y pointing north;
a mission's frame holds its whole field, its swarm and its path.
``--set residual_decay=...`` / ``--set angle_gain=...`` run the controller with
those remedies (the force-function plot stays the paper's f(d)).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarm_env import mission_metrics
from swarm_env.config import PAPER_RUNS, PRESETS, SwarmConfig
from swarm_env.core import Swarm
from swarm_env.layers import World
from swarm_env.metrics import SwarmMetrics
from swarm_env.missions import mission
from swarm_env.render import (
    HEAT_COLOURS,
    OBSTACLE_COLOUR,
    TERRAIN_COLOURS,
    concentration_image,
    heat_top,
    terrain_level,
)

from .cli_common import (
    Progress,
    add_world_arguments,
    build_configs,
    build_controller_options,
    check_output_folder,
    fail,
)
from .forces import ForceFunction
from .rollout import EpisodeResult, run_episode

HELP = ("Draw the paper's figures (dispersions, force function, the four runs), the missions' "
        "end states over their layers, and an animation.")

FIGURE_FILES: dict[str, str] = {
    "perfect": "fig5_perfect.png", "death": "fig6_death.png",
    "imperfect": "fig7_imperfect.png", "death+imperfect": "fig8_death_imperfect.png",
}
TITLES: dict[str, str] = {
    "perfect": "Perfect sensing (Figure 5)", "death": "Agent death (Figure 6)",
    "imperfect": "Imperfect sensors (Figure 7)",
    "death+imperfect": "Death and imperfect sensors (Figure 8)",
}
MISSION_TITLES: dict[str, str] = {
    "obstacles": "Obstacles: the perfect run through obstacles and terrain",
    "retask": "Retask: commanded E, then N, then SW",
    "perimeter": "Perimeter: run-and-tumble to a plume's contour",
    "mapping": "Mapping (HAZMAT): the swarm sweeps the contamination",
}
GRID = 100
"""Inches between grid lines (the paper's display)."""
PHASE_COLOURS: tuple[str, ...] = ("tab:green", "tab:purple", "tab:cyan", "tab:olive",
                                  "tab:pink", "tab:brown")
"""The centroid path's colour in each command phase (cycled)."""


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
                    title: str, fps: int, world: World | None = None) -> int:
    """A GIF of the run's snapshots (over ``world``'s layers, if any); returns the number
    of frames."""
    import imageio.v3 as iio
    import matplotlib.pyplot as plt

    frames = []
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=80)
    step, positions = result.snapshots[0]
    dots = draw_swarm(ax, positions, extent, f"{title}, step {step}")
    if world is not None:
        _ticks(ax, extent)
        draw_layers(ax, world, extent)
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


# -- missions -------------------------------------------------------------------------------
@dataclass
class MissionTrace:
    """What a mission's figure needs beyond its EpisodeResult; ``record`` is the run's
    ``on_step``."""

    mapping_box: tuple[int, int, int, int] | None = None
    """(x0, y0, x1, y1) cells whose swept area to keep at the end (None: none kept)."""
    world: World | None = None
    """The episode's layers (recorded at the reset)."""
    centroids: list[tuple[float, float]] = field(default_factory=list)
    """The centroid (x, y) of the agents present after the reset and every step, inches."""
    swept: np.ndarray | None = None
    """(y1 - y0 + 1, x1 - x0 + 1) bool over ``mapping_box``: cells swept by the end."""

    def record(self, swarm: Swarm) -> None:
        if self.world is None:
            self.world = swarm.world
        present = swarm.alive | swarm.dormant
        if present.any():
            centre = swarm.positions[present].mean(axis=0)
            self.centroids.append((float(centre[0]), float(centre[1])))
        elif self.centroids:
            self.centroids.append(self.centroids[-1])
        if swarm.done and self.mapping_box is not None and swarm.config.track_coverage:
            self.swept = swarm.snapshot().swept.swept(*self.mapping_box)


def _rgba(colours: np.ndarray, level: np.ndarray, alpha: int = 255) -> np.ndarray:
    """(H, W, 4) uint8: ``colours`` (L, 3) uint8 at ``level`` (H, W), transparent where < 0."""
    out = np.zeros((*level.shape, 4), dtype=np.uint8)
    on = level >= 0
    out[on, :3] = colours[level[on]]
    out[on, 3] = alpha
    return out


def _cells_extent(origin: tuple[int, int], shape: tuple[int, ...]) -> tuple[float, ...]:
    """imshow's extent of a grid (H, W) over cells ``origin``.. (cell c covers c +/- 0.5)."""
    return (origin[0] - 0.5, origin[0] + shape[1] - 0.5, origin[1] - 0.5,
            origin[1] + shape[0] - 0.5)


def contamination_grid(world: World, extent: tuple[int, int, int, int], resolution: int = 800
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(px (W,), py (H,), c (H, W)): the field at ~``resolution`` points along the longer
    side of ``extent`` (x0, x1, y0, y1), inches; row = py increasing."""
    x0, x1, y0, y1 = extent
    step = max(1.0, max(x1 - x0, y1 - y0) / resolution)
    px = np.arange(x0 + step / 2, x1, step)
    py = np.arange(y0 + step / 2, y1, step)
    return px, py, concentration_image(world, px, py)


def draw_layers(ax: Any, world: World, extent: tuple[int, int, int, int]) -> Any:
    """The layers of ``world`` under the agents, the renderer's colours: heat map and terrain
    below the grid lines, obstacles above them. Returns the heat map's image (None without
    plumes), for a colour bar."""
    from matplotlib.colors import ListedColormap

    heat = None
    if len(world.plumes):
        px, py, c = contamination_grid(world, extent)
        threshold = world.contamination_threshold
        x0, x1, y0, y1 = extent
        heat = ax.imshow(np.ma.masked_less(c, threshold), cmap=ListedColormap(HEAT_COLOURS / 255),
                         vmin=threshold, vmax=heat_top(world), origin="lower",
                         extent=(px[0] - (px[1] - px[0]) / 2, px[-1] + (px[1] - px[0]) / 2,
                                 py[0] - (py[1] - py[0]) / 2, py[-1] + (py[1] - py[0]) / 2)
                         if len(px) > 1 and len(py) > 1 else (x0, x1, y0, y1),
                         interpolation="nearest", zorder=0)
    if world.has_terrain:
        ax.imshow(_rgba(TERRAIN_COLOURS, terrain_level(world.terrain)), origin="lower",
                  extent=_cells_extent(world.terrain_origin, world.terrain.shape),
                  interpolation="nearest", zorder=0.1)
    if world.has_obstacles:
        level = np.where(world.obstacles != 0, 0, -1)
        ax.imshow(_rgba(OBSTACLE_COLOUR[None, :], level), origin="lower",
                  extent=_cells_extent(world.obstacles_origin, world.obstacles.shape),
                  interpolation="nearest", zorder=0.6)  # above the grid (0.5)
    ax.set_xlim(extent[0], extent[1])  # imshow widens the limits to each image
    ax.set_ylim(extent[2], extent[3])
    return heat


def mission_extent(config: SwarmConfig, result: EpisodeResult, trace: MissionTrace,
                   margin: int = 50) -> tuple[int, int, int, int]:
    """(x0, x1, y0, y1) holding the start and end positions, the obstacle and terrain
    rectangles, every plume's contaminated disc, the centroid path and the swept area."""
    points = [result.snapshots[0][1], result.snapshots[-1][1]]
    world = trace.world
    if world is not None:
        for grid, origin in ((world.obstacles, world.obstacles_origin),
                             (world.terrain, world.terrain_origin)):
            if grid.size:
                points.append(np.array([origin, (origin[0] + grid.shape[1] - 1,
                                                 origin[1] + grid.shape[0] - 1)]))
        for px, py, sigma, amplitude in world.plumes:
            level = world.contamination_threshold
            r = mission_metrics.contour_radius(sigma, amplitude, level) if amplitude > level else 0
            points.append(np.array([(px - r, py - r), (px + r, py + r)]))
    if trace.centroids:
        points.append(np.array(trace.centroids))
    if trace.swept is not None and trace.swept.any() and trace.mapping_box is not None:
        rows = np.flatnonzero(trace.swept.any(axis=1))
        cols = np.flatnonzero(trace.swept.any(axis=0))
        bx, by = trace.mapping_box[0], trace.mapping_box[1]
        points.append(np.array([(bx + cols[0], by + rows[0]), (bx + cols[-1], by + rows[-1])]))
    del config
    return frame_extent(points, margin)


def headline_text(final: SwarmMetrics, names: tuple[str, ...]) -> str:
    """``name value, ...`` of the metrics ``names`` (floats to 3 digits, or whole above 100)."""
    parts = []
    for name in names:
        value = getattr(final, name)
        if isinstance(value, float):
            text = f"{value:.0f}" if abs(value) >= 100 else f"{value:.3f}"
        else:
            text = str(value)
        parts.append(f"{name} {text}")
    return ", ".join(parts)


def _ticks(ax: Any, extent: tuple[int, int, int, int]) -> None:
    """Grid lines every GRID inches (minor ticks), labels every 100, 200, 500, 1000 ...
    so that at most ~12 labels share an axis."""
    x0, x1, y0, y1 = extent
    span = max(x1 - x0, y1 - y0)
    label = next(v for v in (100, 200, 500, 1000, 2000, 5000, 10**4, 10**5, 10**6, 10**9)
                 if span / v <= 12)
    for setter, lo, hi in ((ax.set_xticks, x0, x1), (ax.set_yticks, y0, y1)):
        setter(np.arange(lo, hi + 1, GRID), minor=True)
        setter(np.arange(np.ceil(lo / label) * label, hi + 1, label))
    ax.grid(True, which="both", color="0.8", linewidth=0.6)


def save_mission(path: str, name: str, config: SwarmConfig, result: EpisodeResult,
                 trace: MissionTrace) -> None:
    """``mission_<name>.png``: the end state over the layers, with the mission's extras."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch

    spec = mission(name)
    world = trace.world if trace.world is not None else World()
    extent = mission_extent(config, result, trace)
    x0, x1, y0, y1 = extent
    width = 10.0
    fig, ax = plt.subplots(figsize=(width, max(3.5, 0.8 * width * (y1 - y0) / (x1 - x0) + 1.2)))
    step, positions = result.snapshots[-1]
    title = (f"{MISSION_TITLES.get(name, spec.description)}: step {step}, "
             f"{len(positions)} present\n{headline_text(result.final, spec.headline)}")
    draw_swarm(ax, positions, extent, title)
    _ticks(ax, extent)
    handles: list[Any] = [Line2D([], [], marker="o", linestyle="", color="black", markersize=3,
                                 label=f"agents at step {step}")]
    if name != "mapping":  # the swept area shows where the mapping swarm went
        start = result.snapshots[0][1]
        ax.scatter(start[:, 0], start[:, 1], s=4, c="0.6", marker="o", linewidths=0, zorder=0.9)
        handles.append(Line2D([], [], marker="o", linestyle="", color="0.6", markersize=3,
                              label="agents at step 0"))
    heat = draw_layers(ax, world, extent)
    if world.has_obstacles:
        handles.append(Patch(color=OBSTACLE_COLOUR / 255, label="obstacle"))
    if world.has_terrain:
        costs = 1.0 / world.terrain[world.terrain < 1]
        if costs.size:
            shade = TERRAIN_COLOURS[max(int(terrain_level(1.0 / costs.max())), 0)] / 255
            handles.append(Patch(color=shade, label=f"terrain (cost up to {costs.max():g})"))
    if heat is not None:
        bar = fig.colorbar(heat, ax=ax, shrink=0.8, pad=0.02)
        bar.set_label(f"contamination c (shown where c >= {world.contamination_threshold:g})",
                      fontsize=8)
        bar.ax.tick_params(labelsize=7)
    if config.task.commands and len(trace.centroids) > 1:
        track = np.array(trace.centroids)
        starts = [int(s) for s, _ in config.task.commands] + [len(track) - 1]
        for k, (first, direction) in enumerate(config.task.commands):
            lo, hi = int(first), min(starts[k + 1], len(track) - 1)
            if lo >= len(track) - 1:
                break
            colour = PHASE_COLOURS[k % len(PHASE_COLOURS)]
            ax.plot(track[lo:hi + 1, 0], track[lo:hi + 1, 1], color=colour, linewidth=2.2,
                    zorder=2, label=f"centroid, command {direction} (steps {lo}-{hi})")
            ax.plot(*track[lo], marker="o", color=colour, markersize=5, zorder=2)
        ax.plot(*track[-1], marker=">", color="black", markersize=6, zorder=2)
        handles += ax.get_legend_handles_labels()[0]
    if {"on_contour", "contour_coverage"} & set(config.task.metrics) and len(world.plumes):
        px, py, sigma, amplitude = world.plumes[0]
        level = config.task.contour_level
        radius = mission_metrics.contour_radius(sigma, amplitude, level)
        ax.add_patch(Circle((px, py), radius, fill=False, linestyle="--", linewidth=1.6,
                            color="tab:blue", zorder=1.5))
        ax.plot(px, py, marker="x", color="tab:blue", markersize=7, zorder=1.5)
        handles.append(Line2D([], [], linestyle="--", color="tab:blue",
                              label=f"target contour c = {level:g} (r = {radius:.0f} in)"))
    if trace.swept is not None and trace.mapping_box is not None:
        bx, by = trace.mapping_box[0], trace.mapping_box[1]
        k = max(1, int(np.ceil(max(trace.swept.shape) / 1600)))  # at most ~1600 px a side
        swept = trace.swept[::k, ::k]
        ax.imshow(_rgba(np.array([[31, 119, 180]], np.uint8), np.where(swept, 0, -1), alpha=70),
                  origin="lower", interpolation="nearest", zorder=0.2,
                  extent=(bx - 0.5, bx + swept.shape[1] * k - 0.5, by - 0.5,
                          by + swept.shape[0] * k - 0.5))
        handles.append(Patch(color=(31 / 255, 119 / 255, 180 / 255, 70 / 255),
                             label="swept by the sensor net"))
    if len(world.plumes) and "mapped_fraction" in config.task.metrics:
        px, py, c = contamination_grid(world, extent)
        ax.contour(px, py, c, levels=[world.contamination_threshold], colors="black",
                   linewidths=0.9, zorder=1.2)
        handles.append(Line2D([], [], color="black", linewidth=0.9,
                              label=f"contaminated region (c >= "
                                    f"{world.contamination_threshold:g})"))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.legend(handles=handles, fontsize=7, loc="upper left", framealpha=0.9)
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
                        help="the run or mission to animate, if among --configs (default "
                             "perfect)")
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
        factories: dict[str, Callable[..., Any]] = {
            name: mission(name).baseline_factory() for name in configs}
        for name, config in configs.items():
            factories[name](config, **options)  # bad option values fail here, before a run
        for name in ("seed", "record_every", "frame_every", "fps"):
            value = getattr(args, name)
            if value < (0 if name == "seed" else 1):
                raise ValueError(f"--{name.replace('_', '-')}={value} is invalid: allowed an int "
                                 f">= {0 if name == 'seed' else 1}")
        check_output_folder(args.out, "--out")  # made and writable, before any episode
    except ValueError as err:
        return fail("figures", err)
    progress = Progress(len(configs), enabled=not args.quiet)
    results: dict[str, EpisodeResult] = {}
    traces: dict[str, MissionTrace] = {}
    t0 = time.perf_counter()
    for name, config in configs.items():
        progress.start(f"{name} seed {args.seed}")
        animate = name == args.animate and not args.no_animation
        if name not in PAPER_RUNS:
            traces[name] = MissionTrace(
                mapping_box=config.task.mapping_box
                if "mapped_fraction" in config.task.metrics else None)
        results[name] = run_episode(config, factories[name](config, **options), args.seed,
                                    record_every=args.record_every,
                                    snapshot_every=args.frame_every if animate else 0,
                                    progress=progress.step,
                                    on_step=traces[name].record if name in traces else None)
        final = results[name].final
        if name in traces:
            progress.finish(headline_text(final, mission(name).headline))
        else:
            progress.finish(f"easterly {final.easterly:.1f}, alive {final.alive}")
    written = write_paper_figures(args, configs, {n: r for n, r in results.items()
                                                  if n in PAPER_RUNS})
    for name, trace in traces.items():
        written.append(os.path.join(args.out, f"mission_{name.replace('+', '_')}.png"))
        save_mission(written[-1], name, configs[name], results[name], trace)
    if args.animate in traces and not args.no_animation:
        name = args.animate
        written.append(os.path.join(args.out, f"animation_{name.replace('+', '_')}.gif"))
        n = write_animation(written[-1], results[name],
                            mission_extent(configs[name], results[name], traces[name]),
                            MISSION_TITLES.get(name, name), args.fps, world=traces[name].world)
        if not args.quiet:
            print(f"figures: animation of {n} frames", file=sys.stderr)
    for path in written:
        print(path)
    if not args.quiet:
        print(f"figures: {len(written)} files in {time.perf_counter() - t0:.1f} s",
              file=sys.stderr)
    return 0


def write_paper_figures(args: argparse.Namespace, configs: dict[str, SwarmConfig],
                        results: dict[str, EpisodeResult]) -> list[str]:
    """Figures 3-8, the over-time plot and (if ``--animate`` names one) the animation of
    the paper's runs in ``results`` (none: nothing); returns the paths written."""
    written: list[str] = []
    if not results:
        return written
    extent = frame_extent([p for r in results.values() for _, p in (r.snapshots[0],
                                                                     r.snapshots[-1])])
    first = next(iter(results.values()))
    written.append(os.path.join(args.out, "fig3_initial_dispersion.png"))
    save_swarm(written[-1], first.snapshots[0][1], extent,
               f"Initial dispersion: {len(first.snapshots[0][1])} agents (Figure 3)")
    any_config = configs[next(iter(results))]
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
    return written
