"""The learning curve of a run: swarm metrics of the training episodes against timesteps.

Reads the ``progress.csv`` that SB3's CSV logger writes in a run directory
(columns ``time/total_timesteps`` and ``swarm/...``, see
:mod:`training.callbacks`) and draws spacing within tolerance, motion
efficiency and easterly motion, one panel each.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

CURVE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("swarm/spacing_in_tolerance", "spacing within tolerance (fraction)"),
    ("swarm/efficiency", "motion efficiency"),
    ("swarm/easterly", "easterly motion (inches)"),
)


def read_curve(csv_path: str | Path) -> dict[str, np.ndarray]:
    """Column -> (T,) float array of the rows that have swarm metrics (timesteps first)."""
    with open(csv_path, newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r.get(CURVE_COLUMNS[0][0])]
    names = ["time/total_timesteps", "time/time_elapsed"] + [c for c, _ in CURVE_COLUMNS]
    return {name: np.array([float(r[name]) if r.get(name) else np.nan for r in rows])
            for name in names}


def plot_learning_curve(csv_path: str | Path, out_path: str | Path) -> Path:
    """Draw the learning curve of ``csv_path`` into ``out_path`` (PNG); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curve = read_curve(csv_path)
    steps = curve["time/total_timesteps"] / 1e6
    fig, axes = plt.subplots(1, len(CURVE_COLUMNS), figsize=(4.2 * len(CURVE_COLUMNS), 3.2))
    for ax, (column, label) in zip(axes, CURVE_COLUMNS):
        ax.plot(steps, curve[column], lw=1.2)
        ax.set_xlabel("agent-samples (millions)")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(out_path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
