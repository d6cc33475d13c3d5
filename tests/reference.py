"""Slow, obviously-correct per-agent reference implementations of the core's rules.

Written from SPEC.md and the documented rules of ``swarm_env.kernels`` with the
``math`` module and Python ints, one agent at a time, never by calling the
kernels. Angles are computed with exactly the documented formula
(``math.atan2(dy, dx) - HEADING_ANGLES[h]``, then one wrap into [-pi, pi)), so
results can be compared to the vectorised core with ``==``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence
from fractions import Fraction

import numpy as np

MASK64 = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15
TWO_PI = 2.0 * math.pi

# The eight moves, written out from SPEC.md ("counter-clockwise from east").
MOVE_OFFSETS: tuple[tuple[int, int], ...] = (
    (0, 0), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1),
)
HEADING_ANGLES: tuple[float, ...] = tuple(h * (math.pi / 4.0) for h in range(8))
"""World-frame angle of heading h, computed as ``h * (pi / 4)`` (the documented value)."""

Cells = set[tuple[int, int]] | frozenset[tuple[int, int]]
"""A set of cells (x, y), e.g. the obstacle cells of a world."""


# -- counter-based hashing -------------------------------------------------------------------
def splitmix64(z: int) -> int:
    """The splitmix64 finaliser on Python ints masked to 64 bits."""
    z = (z + GOLDEN) & MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return z ^ (z >> 31)


def pair_uniform(key: int, i: int, j: int) -> float:
    """Uniform in [0, 1) from (key, i, j): the top 53 bits of a double hash, over 2**53."""
    h = splitmix64(splitmix64((key ^ i) & MASK64) ^ j)
    return (h >> 11) / float(1 << 53)


def agent_priority(key: int, i: int) -> int:
    """Priority of agent i under key; the lowest wins a contested cell."""
    return splitmix64((key ^ i) & MASK64)


# -- geometry -------------------------------------------------------------------------------
def wrap_once(rel: float) -> float:
    """One documented wrap step into [-pi, pi)."""
    if rel < -math.pi:
        return rel + TWO_PI
    if rel >= math.pi:
        return rel - TWO_PI
    return rel


def relative_bearing(dx: int, dy: int, heading: int) -> float:
    """Bearing of offset (dx, dy) relative to heading index ``heading``, radians."""
    return wrap_once(math.atan2(float(dy), float(dx)) - HEADING_ANGLES[heading])


def sector_bounds(n_sectors: int, width_deg: float) -> tuple[list[float], list[float]]:
    """(lo, hi) of each sector, radians from the heading, centred on the heading."""
    width = math.radians(width_deg)
    half_span = width * n_sectors / 2.0
    lo = [-half_span + s * width for s in range(n_sectors)]
    return lo, [v + width for v in lo]


def within_range(d2: int, max_range: float) -> bool:
    """True if a squared distance d2 (an int) is at most max_range, exactly."""
    return Fraction(d2) <= Fraction(max_range) ** 2


# -- sensors --------------------------------------------------------------------------------
def neighbour_detector(x: Sequence[int], y: Sequence[int], heading: Sequence[int],
                       types: Sequence[int], observer: Sequence[bool], visible: Sequence[bool],
                       n_sectors: int, width_deg: float, offsets: np.ndarray | None,
                       max_range: float, imperfect: bool, mean_range: float,
                       key: int, occluders: Cells | None = None) -> np.ndarray:
    """The neighbour detector by brute force: (N, 4 * n_sectors) float32.

    For observer i and sector s: the nearest visible j != i within max_range
    whose relative bearing lies in [lo_s + off_is, hi_s + off_is), detected
    (imperfect only) when pair_uniform(key, i, j) < exp(-d / mean_range); ties in
    distance go to the lower index. Row: detected, range, bearing + offset (wrapped
    once into [-pi, pi)), type.
    Non-observer rows are zero. ``occluders`` (occlusion on): a set of obstacle cells; j
    is not detected when one of them lies on the segment between the two cell centres
    (``occluded``).
    """
    n = len(x)
    lo, hi = sector_bounds(n_sectors, width_deg)
    out = np.zeros((n, 4 * n_sectors), dtype=np.float32)
    for i in range(n):
        if not observer[i]:
            continue
        for s in range(n_sectors):
            off = float(offsets[i, s]) if offsets is not None else 0.0
            best: tuple[int, int, float] | None = None
            for j in range(n):
                if j == i or not visible[j]:
                    continue
                dx = int(x[j]) - int(x[i])
                dy = int(y[j]) - int(y[i])
                d2 = dx * dx + dy * dy
                if not within_range(d2, max_range):
                    continue
                rel = relative_bearing(dx, dy, int(heading[i]))
                if not (lo[s] + off <= rel < hi[s] + off):
                    continue
                if occluders and occluded(int(x[i]), int(y[i]), int(x[j]), int(y[j]),
                                          occluders):
                    continue
                if imperfect:
                    p = math.exp(-math.sqrt(d2) / mean_range)
                    if not pair_uniform(key, i, j) < p:
                        continue
                if best is None or (d2, j) < (best[0], best[1]):
                    best = (d2, j, rel)
            if best is not None:
                d2, j, rel = best
                out[i, 4 * s:4 * s + 4] = (1.0, math.sqrt(d2), wrap_once(rel + off),
                                           float(types[j]))
    return out


def adjacent_occupied(x: Sequence[int], y: Sequence[int], observer: Sequence[bool],
                      present: Sequence[bool],
                      arena: tuple[int, int] | None,
                      obstacles: Cells | None = None) -> np.ndarray:
    """(N, 8) bool: each of the 8 adjacent cells (E, NE, ..., SE) holds a present agent,
    lies outside the arena or is an obstacle cell (``obstacles``, a set of cells);
    rows of non-observers False."""
    occupied = {(int(x[j]), int(y[j])) for j in range(len(x)) if present[j]}
    out = np.zeros((len(x), 8), dtype=bool)
    for i in range(len(x)):
        if not observer[i]:
            continue
        for k in range(8):
            dx, dy = MOVE_OFFSETS[k + 1]
            cell = (int(x[i]) + dx, int(y[i]) + dy)
            out[i, k] = cell in occupied or world_blocks(cell, arena, obstacles)
    return out


def heading_sensor(heading: Sequence[int], observer: Sequence[bool]) -> np.ndarray:
    """(N, 2) float32: cos and sin of the heading angle for observers."""
    out = np.zeros((len(heading), 2), dtype=np.float32)
    for i, h in enumerate(heading):
        if observer[i]:
            out[i] = (math.cos(HEADING_ANGLES[int(h)]), math.sin(HEADING_ANGLES[int(h)]))
    return out


def in_arena(cell: tuple[int, int], arena: tuple[int, int] | None) -> bool:
    """True on the unbounded plane, or inside cells 0..w-1 x 0..h-1."""
    if arena is None:
        return True
    return 0 <= cell[0] < arena[0] and 0 <= cell[1] < arena[1]


def world_blocks(cell: tuple[int, int], arena: tuple[int, int] | None,
                 obstacles: Cells | None = None) -> bool:
    """True where the world itself forbids the cell: outside the arena, or an obstacle."""
    return not in_arena(cell, arena) or (obstacles is not None and cell in obstacles)


# -- moves ----------------------------------------------------------------------------------
def resolve_moves(x: Sequence[int], y: Sequence[int], actions: Sequence[int],
                  active: Sequence[bool], present: Sequence[bool],
                  arena: tuple[int, int] | None, key: int,
                  obstacles: Cells | None = None,
                  terrain: dict[tuple[int, int], float] | None = None,
                  terrain_key: int | None = None
                  ) -> tuple[list[int], list[int], list[bool], list[bool]]:
    """SPEC.md simultaneous moves, one agent at a time.

    A move of an active agent into a cell occupied (by a present agent) at the
    start of the step, outside the arena or onto an obstacle (``obstacles``, a set of
    cells) is blocked. Among the claimants of a free cell the lowest (agent_priority,
    index) moves; the others are blocked. Then terrain (``terrain``: cell -> cost c,
    cells not in it cost 1): a move into a cell whose success probability
    p = ``terrain_success(c)`` is below 1 fails when pair_uniform(terrain_key, i, 0) >= p;
    the agent stays and counts as blocked.
    Returns new_x, new_y, moved, blocked.
    """
    n = len(x)
    occupied = {(int(x[j]), int(y[j])) for j in range(n) if present[j]}
    new_x, new_y = [int(v) for v in x], [int(v) for v in y]
    moved, blocked = [False] * n, [False] * n
    claims: dict[tuple[int, int], list[int]] = {}
    for i in range(n):
        if not active[i] or int(actions[i]) == 0:
            continue
        dx, dy = MOVE_OFFSETS[int(actions[i])]
        target = (int(x[i]) + dx, int(y[i]) + dy)
        if target in occupied or world_blocks(target, arena, obstacles):
            blocked[i] = True
        else:
            claims.setdefault(target, []).append(i)
    for target, who in claims.items():
        winner = min(who, key=lambda i: (agent_priority(key, i), i))
        for i in who:
            if i == winner:
                new_x[i], new_y[i] = target
                moved[i] = True
            else:
                blocked[i] = True
    if terrain:
        if terrain_key is None:
            raise ValueError("terrain needs terrain_key")
        for i in range(n):
            if not moved[i]:
                continue
            p = terrain_success(terrain.get((new_x[i], new_y[i]), 1.0))
            if p < 1.0 and pair_uniform(terrain_key, i, 0) >= p:
                new_x[i], new_y[i] = int(x[i]), int(y[i])
                moved[i], blocked[i] = False, True
    return new_x, new_y, moved, blocked


def terrain_success(cost: float) -> float:
    """The success probability of a move into a cell of terrain cost ``cost``: 1 / cost,
    rounded to float32 (the precision in which the world stores it)."""
    return float(np.float32(1.0 / cost))


# -- layers: occlusion and contamination -----------------------------------------------------
def segment_touches_square(x0: int, y0: int, x1: int, y1: int, cx: int, cy: int) -> bool:
    """Whether the segment between points (x0, y0) and (x1, y1) meets the closed square
    [cx - 1/2, cx + 1/2] x [cy - 1/2, cy + 1/2]: clip the parameter t in [0, 1] against
    each axis's slab, in exact rational arithmetic."""
    half = Fraction(1, 2)
    t_lo, t_hi = Fraction(0), Fraction(1)
    for p0, p1, c in ((x0, x1, cx), (y0, y1, cy)):
        d = p1 - p0
        lo, hi = c - half, c + half
        if d == 0:
            if not lo <= p0 <= hi:
                return False
            continue
        ta, tb = Fraction(lo - p0) / d, Fraction(hi - p0) / d
        if ta > tb:
            ta, tb = tb, ta
        t_lo, t_hi = max(t_lo, ta), min(t_hi, tb)
        if t_lo > t_hi:
            return False
    return True


def supercover(x0: int, y0: int, x1: int, y1: int) -> set[tuple[int, int]]:
    """Every cell of the segment's bounding box whose closed unit square the segment
    between the two cell centres touches, both end cells excluded (brute force)."""
    return {(cx, cy)
            for cx in range(min(x0, x1), max(x0, x1) + 1)
            for cy in range(min(y0, y1), max(y0, y1) + 1)
            if (cx, cy) not in ((x0, y0), (x1, y1))
            and segment_touches_square(x0, y0, x1, y1, cx, cy)}


def occluded(x0: int, y0: int, x1: int, y1: int, obstacles: Cells) -> bool:
    """Whether an obstacle cell lies in the segment's supercover (ends excluded)."""
    return any(cell in obstacles for cell in supercover(x0, y0, x1, y1))


def concentration(cx: int, cy: int, plumes: Sequence[tuple[float, float, float, float]]
                  ) -> float:
    """c at the centre of cell (cx, cy): sum of a exp(-|p - s|^2 / (2 sigma^2)) over the
    plumes (x, y, sigma, a), in plume order, with math.exp."""
    total = 0.0
    for px, py, sigma, amplitude in plumes:
        dx, dy = float(cx) - px, float(cy) - py
        total += amplitude * math.exp(-(dx * dx + dy * dy) / (2.0 * sigma * sigma))
    return total


def standard_normal(key: int, i: int, salt: int) -> float:
    """Box-Muller of u1 = pair_uniform(key, i, salt), u2 = pair_uniform(key, i, salt - 1):
    sqrt(-2 ln(1 - u1)) cos(2 pi u2)."""
    u1 = pair_uniform(key, i, salt & MASK64)
    u2 = pair_uniform(key, i, (salt - 1) & MASK64)
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(TWO_PI * u2)


def chemical_sensor(x: Sequence[int], y: Sequence[int], observer: Sequence[bool],
                    plumes: Sequence[tuple[float, float, float, float]], threshold: float,
                    noise: float | None = None, key: int = 0) -> np.ndarray:
    """(N, 1) float32: the concentration at each observer's cell; with ``noise`` (imperfect
    sensing) c (1 + noise z), z = standard_normal(key, i, -1), clipped at 0; readings
    below ``threshold`` read 0. Rows of non-observers zero."""
    out = np.zeros((len(x), 1), dtype=np.float32)
    for i in range(len(x)):
        if not observer[i]:
            continue
        c = concentration(int(x[i]), int(y[i]), plumes)
        if noise:
            c = max(c * (1.0 + noise * standard_normal(key, i, -1)), 0.0)
        out[i, 0] = c if c >= threshold else 0.0
    return out


# -- nearest neighbour, spacing, coverage ----------------------------------------------------
def nearest_sq(x: Sequence[int], y: Sequence[int], observer: Sequence[bool],
               member: Sequence[bool]) -> list[int]:
    """Squared distance from each observer to its nearest other member (-1 if none)."""
    out = []
    for i in range(len(x)):
        best = -1
        if observer[i]:
            for j in range(len(x)):
                if j != i and member[j]:
                    d2 = (int(x[j]) - int(x[i])) ** 2 + (int(y[j]) - int(y[i])) ** 2
                    if best < 0 or d2 < best:
                        best = d2
        out.append(best)
    return out


def spacing_ok(x: Sequence[int], y: Sequence[int], alive: Sequence[bool], target: float,
               tolerance: float) -> list[bool]:
    """Alive agents whose true nearest alive neighbour is within target +/- tolerance."""
    lo, hi = Fraction(target) - Fraction(tolerance), Fraction(target) + Fraction(tolerance)
    return [d2 >= 0 and lo * lo <= d2 <= hi * hi and bool(alive[i])
            for i, d2 in enumerate(nearest_sq(x, y, alive, alive))]


@functools.cache
def _disc(radius: float) -> tuple[tuple[int, int], ...]:
    r2 = Fraction(radius) ** 2
    r = math.floor(radius)
    return tuple((dx, dy) for dx in range(-r, r + 1) for dy in range(-r, r + 1)
                 if dx * dx + dy * dy <= r2)


def disc_cells(cx: int, cy: int, radius: float) -> set[tuple[int, int]]:
    """Cells whose centres lie within radius of cell (cx, cy), exactly."""
    return {(cx + dx, cy + dy) for dx, dy in _disc(radius)}


def covered_cells(cells: Iterable[tuple[int, int]], radius: float,
                  arena: tuple[int, int] | None = None) -> set[tuple[int, int]]:
    """The union of the discs around the given agent cells, as a set (inside the arena)."""
    out: set[tuple[int, int]] = set()
    for cx, cy in cells:
        out |= disc_cells(int(cx), int(cy), radius)
    if arena is not None:
        out = {(x, y) for x, y in out if 0 <= x < arena[0] and 0 <= y < arena[1]}
    return out


def motion_columns(start: Sequence[tuple[int, int]], end: Sequence[tuple[int, int]],
                   x_motion: Sequence[int], y_motion: Sequence[int]) -> dict[str, float]:
    """SPEC.md's Table 1 columns over the given agents, with plain Python arithmetic."""
    m = len(start)
    if m == 0:
        return dict.fromkeys(("easterly", "x_dist", "x_motion", "y_dist", "y_motion",
                              "total_dist", "efficiency"), 0.0)
    ndx = [e[0] - s[0] for s, e in zip(start, end)]
    ndy = [e[1] - s[1] for s, e in zip(start, end)]
    easterly = sum(ndx) / m
    xm = sum(x_motion) / m
    return {
        "easterly": easterly,
        "x_dist": sum(abs(v) for v in ndx) / m,
        "x_motion": xm,
        "y_dist": sum(abs(v) for v in ndy) / m,
        "y_motion": sum(y_motion) / m,
        "total_dist": sum(math.hypot(a, b) for a, b in zip(ndx, ndy)) / m,
        "efficiency": easterly / xm if xm > 0 else 0.0,
    }


def layer_cells(values: np.ndarray, origin: tuple[int, int]) -> set[tuple[int, int]]:
    """The cells (x, y) where a layer's ``values`` (H, W), row = y - y0, are True."""
    return {(origin[0] + int(c), origin[1] + int(r)) for r, c in zip(*np.nonzero(values))}


def layer_costs(values: np.ndarray, origin: tuple[int, int]) -> dict[tuple[int, int], float]:
    """cell (x, y) -> cost of a terrain layer's ``values`` (H, W), row = y - y0."""
    h, w = values.shape
    return {(origin[0] + c, origin[1] + r): float(values[r, c])
            for r in range(h) for c in range(w)}
