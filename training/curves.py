"""The learning curve of a run: swarm metrics against agent-samples trained on.

Reads the ``progress.csv`` that SB3's CSV logger writes in a run directory
(see :mod:`training.callbacks`) and draws spacing within tolerance, motion
efficiency and easterly motion, one panel each, with two lines: the mean
over the training episodes that ended (``swarm/...``: sampled actions, the
training swarms) and the held-out evaluation episode (``eval/...``: most
likely actions, a seed training never uses), when the run logged one.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

CURVE_METRICS: tuple[tuple[str, str], ...] = (
    ("spacing_in_tolerance", "spacing within tolerance (fraction)"),
    ("efficiency", "motion efficiency"),
    ("easterly", "easterly motion (inches)"),
)
SOURCES: tuple[tuple[str, str], ...] = (
    ("swarm", "training episodes ({training})"),
    ("eval", "validation episodes ({eval_seeds} seed{s}, most likely actions)"),
)
"""The curves' sources (progress.csv's column prefix) and their legends' templates."""


def read_curve(csv_path: str | Path, source: str = "swarm") -> dict[str, np.ndarray]:
    """``time/total_timesteps``, ``time/time_elapsed`` (seconds of training) and
    ``<source>/<metric>`` -> (T,) float arrays, over the rows
    that have that source's metrics (``source``: "swarm" or "eval"). Where a resumed run's
    rows go back in timesteps (it went on from a checkpoint older than the last rows),
    the curve follows the resumed run: the earlier rows past that point are left out of
    the curve (the file keeps them)."""
    key = f"{source}/{CURVE_METRICS[0][0]}"
    rows: list[dict[str, str]] = []
    with open(csv_path, newline="") as handle:
        for row in csv.DictReader(handle):
            if not row.get(key):
                continue
            steps = float(row["time/total_timesteps"])
            while rows and float(rows[-1]["time/total_timesteps"]) >= steps:
                rows.pop()  # a resumed run went on from an earlier checkpoint: its rows win
            rows.append(row)
    names = (["time/total_timesteps", "time/time_elapsed"]
             + [f"{source}/{m}" for m, _ in CURVE_METRICS])
    return {name: np.array([float(r[name]) if r.get(name) else np.nan for r in rows])
            for name in names}


X_AXES: dict[str, tuple[str, float, str]] = {
    "samples": ("time/total_timesteps", 1e6, "agent-samples (millions)"),
    "minutes": ("time/time_elapsed", 60.0, "wall-clock minutes of training"),
}
"""``plot_learning_curve``'s ``x``: (column, divisor, axis label)."""


def plot_learning_curve(csv_path: str | Path, out_path: str | Path,
                        x: str = "samples", eval_seeds: int = 2,
                        training: str = "sampled actions") -> Path:
    """Draw the learning curve of ``csv_path`` into ``out_path`` (PNG) against agent-samples
    (``x="samples"``) or wall-clock minutes (``x="minutes"``); returns the path. The
    legends say how many seeds each validation took and how the training episodes acted."""
    if x not in X_AXES:
        raise ValueError(f"x={x!r} is invalid: allowed one of {tuple(X_AXES)}")
    column, scale, xlabel = X_AXES[x]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = {source: read_curve(csv_path, source) for source, _ in SOURCES}
    fig, axes = plt.subplots(1, len(CURVE_METRICS), figsize=(4.4 * len(CURVE_METRICS), 3.8))
    for ax, (metric, label) in zip(axes, CURVE_METRICS):
        for (source, template), style in zip(SOURCES, ("-", "o-")):
            legend = template.format(training=training, eval_seeds=eval_seeds,
                                     s="s" if eval_seeds != 1 else "")
            curve = curves[source]
            if len(curve["time/total_timesteps"]) == 0:
                continue
            ax.plot(curve[column] / scale, curve[f"{source}/{metric}"], style,
                    lw=1.2, ms=3, label=legend)
        ax.set_xlabel(xlabel)
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0.0, 0.07, 1.0, 1.0))  # the legend's row below the panels
    out = Path(out_path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
