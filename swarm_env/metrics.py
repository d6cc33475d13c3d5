"""Episode metrics: the columns of the paper's Table 1, spacing, coverage, losses.

All distances in inches, areas in square inches (cells). Table 1 columns are
means over the agents alive (and active) at the moment of measurement.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

TABLE1_COLUMNS: tuple[str, ...] = (
    "easterly", "x_dist", "x_motion", "y_dist", "y_motion", "total_dist", "efficiency",
)


@dataclass(frozen=True)
class SwarmMetrics:
    """Where an episode stands. Per-agent figures are means over the agents alive now."""

    step: int
    alive: int
    """Agents alive and active now."""
    deaths: int
    """Agents that died so far."""
    easterly: float
    """Mean net displacement east, inches (negative: west)."""
    x_dist: float
    """Mean |net dx|, inches."""
    x_motion: float
    """Mean of the summed |dx| of every step, inches."""
    y_dist: float
    y_motion: float
    total_dist: float
    """Mean net Euclidean displacement, inches."""
    efficiency: float
    """easterly / x_motion (0 when nobody moved along x)."""
    spacing_in_tolerance: float
    """Fraction of agents whose true nearest neighbour is within target +/- tolerance."""
    covered_area: int
    """Cells covered by the sensor net now (union of discs; 0 when coverage tracking is off)."""
    swept_area: int
    """Cells covered at any step so far (0 when coverage tracking is off)."""
    blocked_moves: int
    """Moves asked for and refused, all agents, all steps so far."""
    cohesion: float | None = None
    """Mission metric (``obstacles``): fraction of alive agents in the largest group of agents
    linked when within ``cohesion_link`` (60) inches; None unless the config asks for it."""
    command_efficiency: float | None = None
    """Mission metric (``retask``): per agent, displacement along the command in force at each
    step, summed, over the path length; mean over alive agents. None unless asked for."""
    on_contour: float | None = None
    """Mission metric (``perimeter``): fraction of alive agents within ``contour_band`` of the
    contour c = ``contour_level`` of the plume. None unless asked for."""
    contour_coverage: float | None = None
    """Mission metric (``perimeter``): fraction of 360 contour points (one a degree) within
    ``contour_band`` of an alive agent. None unless asked for."""
    mapped_fraction: float | None = None
    """Mission metric (``mapping``): contaminated cells of ``mapping_box`` swept by the sensor
    net so far, over all contaminated cells there. None unless asked for."""

    def as_dict(self) -> dict[str, float | int | None]:
        return asdict(self)


def motion_columns(net_dx: np.ndarray, net_dy: np.ndarray, x_motion: np.ndarray,
                   y_motion: np.ndarray) -> dict[str, float]:
    """The Table 1 columns from per-agent arrays (M,) over the agents to average."""
    if net_dx.size == 0:
        return {name: 0.0 for name in TABLE1_COLUMNS}
    net_dx = net_dx.astype(np.float64)
    net_dy = net_dy.astype(np.float64)
    easterly = float(net_dx.mean())
    x_mot = float(x_motion.mean())
    return {
        "easterly": easterly,
        "x_dist": float(np.abs(net_dx).mean()),
        "x_motion": x_mot,
        "y_dist": float(np.abs(net_dy).mean()),
        "y_motion": float(y_motion.mean()),
        "total_dist": float(np.hypot(net_dx, net_dy).mean()),
        "efficiency": easterly / x_mot if x_mot > 0 else 0.0,
    }


def in_tolerance(nearest_d2: np.ndarray, target: float, tolerance: float) -> np.ndarray:
    """(N,) bool: nearest-neighbour squared distances (-1: none in range) within the band."""
    lo, hi = target - tolerance, target + tolerance
    return (nearest_d2 >= lo * lo) & (nearest_d2 <= hi * hi)
