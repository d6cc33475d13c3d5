"""The fast path of neighbour sensing: a dense cell grid and one fused kernel.

Agents are counting-sorted into square cells over the visible agents' bounding
box, row-major, with sorted copies of their coordinates, so the candidates of a
query are a few contiguous runs (one per row of cells, clipped to the sensing
disc). The kernel classifies candidates into sectors with cross products
against the sectors' edge vectors and falls back to the exact rule of
:func:`swarm_env.kernels.sense_neighbours` (``atan2`` of the offset minus the
heading angle, compared with the sector's edges) whenever a candidate lies
within ``BOUNDARY_EPS`` radians of an edge, so its output is bit-identical to
that kernel's. It also returns each observer's true nearest neighbour within a
second radius (for the spacing term), from the same pass.

The grid is dense over the bounding box; ``grid_fits`` says when that is
affordable (a swarm with far outliers uses the hashed grid of ``kernels``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .kernels import pair_uniform, relative_bearing, write_sector

DELTA_Q = 1e-9
"""Candidates within this of a sector edge, in diamond-angle units (at most ~2e-9 rad),
take the exact path; float error in the fast path is below 1e-15."""
EDGE_Q = 2.0 - DELTA_Q
"""Candidates this close to straight behind (the +/-pi seam) always take the exact path."""

DETECTION_TABLE_MAX = 2**22
"""Longest detection-probability table (entries, float64): 32 MiB, R up to 2048."""

MAX_CELLS_PER_AGENT = 16
"""A dense grid may have up to this many cells per member (and at least 2**20 cells)."""


@njit(cache=True)
def bounding_cells(x, y, member, cell):
    """(min_cx, min_cy, max_cx, max_cy, count) of the members' cells; count 0: none."""
    count = 0
    min_cx = min_cy = max_cx = max_cy = np.int64(0)
    for i in range(x.shape[0]):
        if member[i]:
            cx = x[i] // cell
            cy = y[i] // cell
            if count == 0:
                min_cx = max_cx = cx
                min_cy = max_cy = cy
            else:
                min_cx = min(min_cx, cx)
                max_cx = max(max_cx, cx)
                min_cy = min(min_cy, cy)
                max_cy = max(max_cy, cy)
            count += 1
    return min_cx, min_cy, max_cx, max_cy, count


def grid_fits(bounds: tuple[int, int, int, int, int]) -> bool:
    """Whether a dense grid over these bounds stays within the cell budget (an empty
    one, a single cell, always does)."""
    min_cx, min_cy, max_cx, max_cy, count = bounds
    cells = (max_cx - min_cx + 1) * (max_cy - min_cy + 1)
    return cells <= max(MAX_CELLS_PER_AGENT * count, 2**20)


@njit(cache=True)
def build_dense_grid(x, y, member, cell, min_cx, min_cy, width, height):
    """Counting sort of the members into a (height, width) grid of cells, row-major.

    Returns (starts (width * height + 1,), ids, xs, ys): the members of cell c are
    ids[starts[c]:starts[c + 1]] (increasing index), at xs, ys (sorted copies).
    """
    n_cells = width * height
    starts = np.zeros(n_cells + 1, np.int64)
    cell_of = np.empty(x.shape[0], np.int64)
    for i in range(x.shape[0]):
        if member[i]:
            c = (y[i] // cell - min_cy) * width + (x[i] // cell - min_cx)
            cell_of[i] = c
            starts[c + 1] += 1
    for c in range(n_cells):
        starts[c + 1] += starts[c]
    fill = starts[:-1].copy()
    total = starts[n_cells]
    ids = np.empty(total, np.int64)
    xs = np.empty(total, np.int64)
    ys = np.empty(total, np.int64)
    for i in range(x.shape[0]):
        if member[i]:
            t = fill[cell_of[i]]
            ids[t] = i
            xs[t] = x[i]
            ys[t] = y[i]
            fill[cell_of[i]] += 1
    return starts, ids, xs, ys


def observer_order(ids: np.ndarray, observer: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """(M,) int64: the observers in grid order, then the observers not in the grid."""
    in_grid = ids[observer[ids]]
    rest = np.flatnonzero(observer & ~visible)
    return np.concatenate([in_grid, rest]) if rest.size else in_grid


@njit(cache=True, inline="always")
def pseudo_angle(x, y):
    """A cheap, branch-free monotone stand-in for atan2(y, x): [-2, 2) over [-pi, pi).

    y / (|x| + |y|) on the right half-plane, reflected onto [1, 2) and [-2, -1) on
    the left; its slope is at least 1/2 per radian. (x, y) must not be (0, 0).
    """
    p = y / (abs(x) + abs(y))
    q = p if x >= 0.0 else math.copysign(2.0, y) - p
    return q - 4.0 if q >= 2.0 else q


def _sense_dense(x, y, heading, types, order, starts, ids, xs, ys, cell, min_cx, min_cy,
                 width, height, max_range, heading_angles, heading_cs, sector_lo, sector_hi,
                 offsets, edges, cuts, imperfect, detect_p, mean_range, key, out, nn_radius,
                 nn_out):
    """Fused neighbour detector + nearest neighbour over a dense grid (see module doc).

    ``edges``: (M, S, 2) pseudo-angles of each sector's low and high edge
    (``sector_edges``), M = N (per-agent offsets) or 1 (shared); ``cuts``: (M, S)
    the midpoints between neighbouring sectors (``sector_cuts``); ``heading_cs``:
    (8, 2) cos, sin of each heading; ``detect_p``: (K,) exp(-sqrt(d2) / mean_range)
    for d2 < K (``detection_table``; beyond K it is computed). ``out``: (N, 4 S) float32 as in
    ``kernels.sense_neighbours``; ``nn_out``: (N,) int64 squared distance to the
    nearest member within ``nn_radius`` (any direction), -1 if none. ``order``: the
    observers' indices, best in grid order (``observer_order``) so that memory is
    read near where it was last read. Rows of other agents are left as they are.
    Needs max_range < 46340 (packed keys).
    """
    n_sectors = sector_lo.shape[0]
    r2 = max_range * max_range
    nn_r2 = nn_radius * nn_radius
    stride = np.int64(1) if edges.shape[0] > 1 else np.int64(0)
    none = np.int64(0x7FFFFFFFFFFFFFFF)
    low32 = np.int64(0xFFFFFFFF)
    reach = np.int64(math.floor(max_range))
    r2_cells = np.int64(math.floor(r2))  # d2 <= r2_cells  <=>  float(d2) <= r2
    nn_r2_cells = np.int64(math.floor(nn_r2))
    n_table = detect_p.shape[0]
    best_all = np.empty((order.shape[0], n_sectors), np.int64)
    for k in prange(order.shape[0]):
        i = order[k]
        best = best_all[k]  # per sector: d2 << 32 | j of the best so far (min wins)
        for s in range(n_sectors):
            best[s] = none
        e = np.int64(i) * stride
        nn_best = none
        xi = x[i]
        yi = y[i]
        hc = heading_cs[heading[i], 0]
        hs = heading_cs[heading[i], 1]
        h_angle = heading_angles[heading[i]]
        row_lo = max((yi - reach) // cell - min_cy, np.int64(0))
        row_hi = min((yi + reach) // cell - min_cy, height - 1)
        for row in range(row_lo, row_hi + 1):
            y_lo = (row + min_cy) * cell
            gap = max(y_lo - yi, yi - (y_lo + cell - 1), np.int64(0))
            room = r2 - np.float64(gap * gap)
            if room < 0.0:
                continue
            half = np.int64(math.floor(math.sqrt(room)))
            col_lo = max((xi - half) // cell - min_cx, np.int64(0))
            col_hi = min((xi + half) // cell - min_cx, width - 1)
            if col_lo > col_hi:
                continue
            base = row * width
            for t in range(starts[base + col_lo], starts[base + col_hi + 1]):
                # The common case is branch-free (selects and min-reductions on packed
                # keys); only candidates near a sector edge, or in two overlapping
                # sectors, or straight behind, take the exact path below.
                dx = xs[t] - xi
                dy = ys[t] - yi
                d2 = dx * dx + dy * dy
                j = ids[t]
                packed = (d2 << 32) | j
                valid = (d2 <= r2_cells) & (d2 != 0)
                nn_best = min(nn_best, packed if valid & (d2 <= nn_r2_cells) else none)
                fdx = np.float64(dx)
                fdy = np.float64(dy)
                q = pseudo_angle(fdx * hc + fdy * hs, fdy * hc - fdx * hs) if d2 != 0 else 0.0
                s0 = np.int64(0)
                for k in range(1, n_sectors):
                    s0 += np.int64(q >= cuts[e, k])
                lo = edges[e, s0, 0]
                hi = edges[e, s0, 1]
                rare = ((q <= lo + DELTA_Q) & (q >= lo - DELTA_Q)) | (q >= hi - DELTA_Q) & (
                    q < hi + DELTA_Q) | (q <= -EDGE_Q) | (q >= EDGE_Q) | (
                    (s0 > 0) & (q < edges[e, max(s0 - 1, 0), 1] + DELTA_Q)) | (
                    (s0 + 1 < n_sectors) & (q >= edges[e, min(s0 + 1, n_sectors - 1), 0] - DELTA_Q))
                detected = True
                if imperfect:
                    if d2 < n_table:
                        p = detect_p[d2]
                    elif valid:  # a table shorter than max_range**2 (very long ranges)
                        p = math.exp(-math.sqrt(np.float64(d2)) / mean_range)
                    else:
                        p = 0.0
                    detected = pair_uniform(key, i, j) < p
                if valid & rare:
                    s_first = max(s0 - 1, 0)
                    s_last = min(s0 + 1, n_sectors - 1)
                    for s in range(s_first, s_last + 1):
                        if packed >= best[s]:
                            continue
                        rel = relative_bearing(dx, dy, h_angle)
                        if rel < sector_lo[s] + offsets[i, s] or rel >= sector_hi[s] + offsets[i, s]:
                            continue
                        if detected:
                            best[s] = packed
                else:
                    take = valid & detected & (q > lo) & (q < hi)
                    best[s0] = min(best[s0], packed if take else none)
        nn_out[i] = nn_best >> 32 if nn_best != none else np.int64(-1)
        for s in range(n_sectors):
            found = best[s] != none
            j = best[s] & low32
            write_sector(out, i, s, found, best[s] >> 32,
                         relative_bearing(x[j] - xi, y[j] - yi, h_angle) + offsets[i, s]
                         if found else 0.0, types[j] if found else 0)


@njit(cache=True)
def detection_table(size, mean_range):
    """(size,) float64: exp(-sqrt(d2) / mean_range) for d2 = 0..size-1, as the kernels compute it."""
    table = np.empty(size)
    for d2 in range(size):
        table[d2] = math.exp(-math.sqrt(np.float64(d2)) / mean_range)
    return table


sense_dense_serial = njit(cache=True)(_sense_dense)
sense_dense_parallel = njit(cache=True, parallel=True)(_sense_dense)


def sector_edges(sector_lo: np.ndarray, sector_hi: np.ndarray,
                 offsets: np.ndarray) -> np.ndarray:
    """(M, S, 2) float64: each sector's low and high edge as a pseudo-angle.

    Edges beyond +/-pi are extended monotonically (q + 4 per turn), matching the
    exact rule's comparison of a wrapped bearing with unwrapped edges.
    """
    angles = np.stack([sector_lo[None, :] + offsets, sector_hi[None, :] + offsets], axis=-1)
    q = pseudo_angle_array(np.cos(angles), np.sin(angles))
    q = np.where(angles >= math.pi, q + 4.0, np.where(angles < -math.pi, q - 4.0, q))
    return np.ascontiguousarray(q, dtype=np.float64)


def pseudo_angle_array(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``pseudo_angle`` over arrays, with the same IEEE operations (so the same bits)."""
    p = y / (np.abs(x) + np.abs(y))
    q = np.where(x >= 0.0, p, np.copysign(2.0, y) - p)
    return np.where(q >= 2.0, q - 4.0, q)


def sector_cuts(edges: np.ndarray) -> np.ndarray:
    """(M, S) float64: cuts[:, k] = midpoint between sector k - 1's high and k's low edge."""
    cuts = np.zeros(edges.shape[:2])
    cuts[:, 1:] = 0.5 * (edges[:, :-1, 1] + edges[:, 1:, 0])
    return cuts



