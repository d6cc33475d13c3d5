"""The comparison figure: the swarms side by side, and the metrics over time.

Top row: each policy's agents at the end of the first seed's episode (same
axes limits for all, inches, north up). Bottom row: spacing within tolerance,
motion efficiency and easterly motion against the step, mean over seeds with
a band of +/- one standard deviation, one line per policy.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .evaluation import CURVE_METRICS, PolicyRuns

_LABELS = {"spacing_in_tolerance": "spacing within tolerance", "efficiency": "motion efficiency",
           "easterly": "easterly motion (in)"}


def draw_comparison(preset: str, runs: Sequence[PolicyRuns], out_path: str | Path) -> Path:
    """Draw and save the figure (PNG); returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(runs)
    cols = max(n, len(CURVE_METRICS))
    fig = plt.figure(figsize=(3.4 * cols, 7.0))
    grid = fig.add_gridspec(2, cols, height_ratios=[1.1, 1.0])
    positions = [r.final_positions[0] for r in runs]
    every = np.concatenate([p for p in positions if len(p)]) if any(len(p) for p in positions) \
        else np.zeros((1, 2))
    lo, hi = every.min(axis=0) - 20, every.max(axis=0) + 20
    for i, (run, pos) in enumerate(zip(runs, positions)):
        ax = fig.add_subplot(grid[0, i])
        ax.scatter(pos[:, 0], pos[:, 1], s=2, c="tab:blue")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        final = run.finals[0]
        ax.set_title(f"{run.policy}\nspacing {final.spacing_in_tolerance:.2f}, "
                     f"east {final.easterly:.0f} in", fontsize=9)
        ax.tick_params(labelsize=7)
    for j, metric in enumerate(CURVE_METRICS):
        ax = fig.add_subplot(grid[1, j])
        for run in runs:
            values = run.curves[metric]
            mean, std = values.mean(axis=0), values.std(axis=0)
            ax.plot(run.steps, mean, lw=1.3, label=run.policy)
            ax.fill_between(run.steps, mean - std, mean + std, alpha=0.2)
        ax.set_xlabel("step")
        ax.set_title(_LABELS[metric], fontsize=10)
        ax.grid(alpha=0.3)
        if j == 0:
            ax.legend(fontsize=8)
    fig.suptitle(f"{preset}: {len(runs[0].seeds)} seeds, swarms at the end of seed "
                 f"{runs[0].seeds[0]}", fontsize=11)
    return save_figure(fig, out_path, dpi=100)


def save_figure(fig, out_path: str | Path, dpi: int) -> Path:
    """Lay out ``fig``, write it as a PNG at ``out_path`` (its folder made if need be), close
    it; returns the path."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
