"""The trade-off figure: what each policy buys, as bars.

One panel per metric (motion efficiency, spacing within tolerance, the sensor net's covered
area now and swept area at the end of the episode), one bar per policy: the mean over
seeds with a +/- one standard deviation whisker. ``swarm compare --bars PATH`` draws it for
the first preset compared (README, "What each reward buys").
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from .compare_figure import save_figure
from .evaluation import PolicyRuns

TRADEOFF_METRICS: tuple[str, ...] = ("efficiency", "spacing_in_tolerance", "covered_area",
                                     "swept_area")
"""The panels, left to right (SwarmMetrics fields)."""

_TITLES = {"efficiency": "motion efficiency", "spacing_in_tolerance": "spacing within tolerance",
           "covered_area": "covered area now (1000 in^2)", "swept_area": "swept area (1000 in^2)"}
_SCALE = {"covered_area": 1e-3, "swept_area": 1e-3}


def draw_tradeoff(title: str, runs: Sequence[PolicyRuns], out_path: str | Path,
                  metrics: Sequence[str] = TRADEOFF_METRICS) -> Path:
    """Draw and save the bar panels (PNG) of ``runs`` (one per policy); returns the path.
    ValueError naming the metric if a run lacks one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summaries = [run.summary() for run in runs]
    for metric in metrics:
        missing = [r.policy for r, s in zip(runs, summaries) if metric not in s]
        if missing:
            raise ValueError(f"metric {metric!r} is missing from the runs of {missing}")
    names = [run.policy for run in runs]
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.6 * len(metrics), 0.45 * len(names) + 2),
                             sharey=True, squeeze=False)
    colours = plt.get_cmap("tab10").colors
    for ax, metric in zip(axes[0], metrics):
        scale = _SCALE.get(metric, 1.0)
        means = [s[metric]["mean"] * scale for s in summaries]
        stds = [s[metric]["std"] * scale for s in summaries]
        ys = range(len(names))
        ax.barh(ys, means, xerr=stds, color=[colours[i % len(colours)] for i in ys],
                capsize=3)
        ax.set_title(_TITLES.get(metric, metric), fontsize=10)
        ax.grid(axis="x", alpha=0.3)
        ax.set_xlim(left=min(0.0, min(means)) * 1.1)
    axes[0][0].set_yticks(list(range(len(names))), names, fontsize=8)
    axes[0][0].invert_yaxis()
    fig.suptitle(title, fontsize=11)
    return save_figure(fig, out_path, dpi=110)
