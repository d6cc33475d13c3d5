"""The missions' metrics (SPEC.md, "Missions"), each a function of arrays.

Distances in inches. The functions take the positions (M,) int64 of the agents alive now
(and what else they need); :data:`METRICS` maps each metric's name to its reading of a
``SwarmState``, and ``Swarm.metrics()`` calls those that ``config.task.metrics`` names.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit

from . import kernels, libm
from .config import SwarmConfig
from .state import SwarmState


@njit(cache=True)
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit(cache=True)
def _largest_group(x, y, starts, items, cell, bits, link2):
    """Size of the largest connected group, agents linked when d2 <= link2 (union-find over
    the hashed grid of cell side ``cell``)."""
    n = x.shape[0]
    parent = np.arange(n)
    mask = (np.int64(1) << bits) - 1
    for i in range(n):
        cxi = x[i] // cell
        cyi = y[i] // cell
        for qx in range(cxi - 1, cxi + 2):
            for qy in range(cyi - 1, cyi + 2):
                b = ((qx * np.int64(73856093)) ^ (qy * np.int64(19349663))) & mask
                for t in range(starts[b], starts[b + 1]):
                    j = items[t]
                    if j <= i or x[j] // cell != qx or y[j] // cell != qy:
                        continue
                    dx = x[j] - x[i]
                    dy = y[j] - y[i]
                    if dx * dx + dy * dy <= link2:
                        a = _find(parent, i)
                        b2 = _find(parent, j)
                        if a != b2:
                            parent[a] = b2
    sizes = np.zeros(n, np.int64)
    best = 0
    for i in range(n):
        r = _find(parent, i)
        sizes[r] += 1
        best = max(best, sizes[r])
    return best


def cohesion(x: np.ndarray, y: np.ndarray, link: float) -> float:
    """Fraction of the M agents in the largest group of agents linked when within ``link``."""
    n = len(x)
    if n == 0:
        return 0.0
    cell = max(1, math.ceil(link))
    x = np.ascontiguousarray(x, dtype=np.int64)
    y = np.ascontiguousarray(y, dtype=np.int64)
    bits = np.int64(kernels.table_bits(n))
    starts, items = kernels.build_grid(x, y, np.ones(n, bool), np.int64(cell), bits)
    link2 = np.int64(math.floor(link * link))
    return float(_largest_group(x, y, starts, items, np.int64(cell), bits, link2)) / n


def command_efficiency(along: np.ndarray, path: np.ndarray) -> float:
    """Mean over the M agents of along / path (0 for an agent that never moved)."""
    if len(along) == 0:
        return 0.0
    ratio = np.divide(along, path, out=np.zeros_like(along), where=path > 0)
    return float(ratio.mean())


def contour_radius(sigma: float, amplitude: float, level: float) -> float:
    """r* where a exp(-r^2 / (2 sigma^2)) = level: sigma sqrt(2 ln(a / level)), inches."""
    return sigma * math.sqrt(2.0 * math.log(amplitude / level))


def on_contour(x: np.ndarray, y: np.ndarray, centre: tuple[float, float], radius: float,
               band: float) -> float:
    """Fraction of the M agents with | |p - s| - r* | <= band."""
    if len(x) == 0:
        return 0.0
    r = np.hypot(x - centre[0], y - centre[1])
    return float(np.count_nonzero(np.abs(r - radius) <= band)) / len(x)


def contour_coverage(x: np.ndarray, y: np.ndarray, centre: tuple[float, float], radius: float,
                     band: float, n_points: int = 360) -> float:
    """Fraction of ``n_points`` contour points (one a degree) within ``band`` of an agent."""
    if len(x) == 0:
        return 0.0
    angles = np.radians(np.arange(n_points, dtype=np.float64) * (360.0 / n_points))
    px = centre[0] + radius * libm.cos(angles)
    py = centre[1] + radius * libm.sin(angles)
    near = np.abs(np.hypot(x - centre[0], y - centre[1]) - radius) <= band  # only these can
    if not near.any():
        return 0.0
    ax = x[near].astype(np.float64)
    ay = y[near].astype(np.float64)
    d2 = (px[:, None] - ax[None, :]) ** 2 + (py[:, None] - ay[None, :]) ** 2
    return float(np.count_nonzero((d2 <= band * band).any(axis=1))) / n_points


def mapped_fraction(contaminated: np.ndarray, swept: np.ndarray) -> float:
    """Contaminated cells swept, over contaminated cells (both (H, W) bool over one box);
    0 when nothing is contaminated."""
    total = int(np.count_nonzero(contaminated))
    return float(np.count_nonzero(contaminated & swept)) / total if total else 0.0


def _cohesion(s: SwarmState, config: SwarmConfig) -> float:
    return cohesion(s.x[s.active], s.y[s.active], config.task.cohesion_link)


def _command_efficiency(s: SwarmState, config: SwarmConfig) -> float:
    return command_efficiency(s.along_command[s.active], s.path_length[s.active])


def _contour(s: SwarmState, config: SwarmConfig) -> tuple[tuple[float, float], float]:
    px, py, sigma, amplitude = s.world.plumes[0]
    return (px, py), contour_radius(sigma, amplitude, config.task.contour_level)


def _on_contour(s: SwarmState, config: SwarmConfig) -> float:
    centre, radius = _contour(s, config)
    return on_contour(s.x[s.active], s.y[s.active], centre, radius, config.task.contour_band)


def _contour_coverage(s: SwarmState, config: SwarmConfig) -> float:
    centre, radius = _contour(s, config)
    return contour_coverage(s.x[s.active], s.y[s.active], centre, radius,
                            config.task.contour_band)


def _mapped_fraction(s: SwarmState, config: SwarmConfig) -> float:
    """Over the mapping box; its contaminated cells are computed once per episode (they
    never change) and kept on the world."""
    x0, y0, x1, y1 = config.task.mapping_box
    cached = s.world.__dict__.get("_contaminated_box")
    if cached is None:
        gy, gx = np.mgrid[y0:y1 + 1, x0:x1 + 1]
        cached = s.world.contaminated(gx, gy)
        s.world.__dict__["_contaminated_box"] = cached
    return mapped_fraction(cached, s.swept.swept(x0, y0, x1, y1))


METRICS: dict[str, Callable[[SwarmState, SwarmConfig], float]] = {
    "cohesion": _cohesion,
    "command_efficiency": _command_efficiency,
    "on_contour": _on_contour,
    "contour_coverage": _contour_coverage,
    "mapped_fraction": _mapped_fraction,
}
"""Metric name (``config.METRIC_NAMES``, ``SwarmMetrics`` field) -> its value now."""
