"""Compiled kernels of the array core (numba, cached on disk).

Everything here works on plain arrays of shape (N, ...). Randomness inside a
step comes from counter-based hashing (splitmix64) of a per-step key drawn from
the swarm's ``numpy.random.Generator``, so a result never depends on the order
in which agents are visited, nor on the number of threads.

Coordinates are int64 cells with ``|x|, |y| < 2**30``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .layers import cell_blocked, concentration_at, segment_hits
from .parallel import serial_and_threaded

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_INV_2_53 = 1.0 / 9007199254740992.0
_LOW32 = np.int64(0xFFFFFFFF)
_S32 = np.int64(32)
EMPTY = np.int64(-(2**63))
"""Sentinel key of an empty hash-table slot (no cell packs to it)."""
TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def splitmix64(z: np.uint64) -> np.uint64:
    """The splitmix64 finaliser: a bijective 64-bit mix."""
    z = z + _GOLDEN
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(cache=True, inline="always")
def pair_uniform(key: np.uint64, i: np.int64, j: np.int64) -> float:
    """A uniform float in [0, 1) determined by (key, i, j)."""
    h = splitmix64(splitmix64(key ^ np.uint64(i)) ^ np.uint64(j))
    return np.float64(h >> _S11) * _INV_2_53


@njit(cache=True, inline="always")
def agent_priority(key: np.uint64, i: np.int64) -> np.uint64:
    """A random 64-bit priority of agent i under key (lowest wins a contested cell)."""
    return splitmix64(key ^ np.uint64(i))


@njit(cache=True, inline="always")
def pack_cell(x: np.int64, y: np.int64) -> np.int64:
    return (x << _S32) | (y & _LOW32)


@njit(cache=True, inline="always")
def wrap_pi(angle):
    """An angle in [-3 pi, 3 pi) wrapped into [-pi, pi) (radians). Two selects, no branches
    (the kernels call it where a branch would be hard to predict); the first one's sum is
    exact there (Sterbenz), so the second never undoes it."""
    angle = angle + TWO_PI if angle < -math.pi else angle
    return angle - TWO_PI if angle >= math.pi else angle


@njit(cache=True, inline="always")
def relative_bearing(dx, dy, h_angle):
    """Bearing of the offset (dx, dy) relative to a heading at h_angle, in [-pi, pi)."""
    return wrap_pi(math.atan2(np.float64(dy), np.float64(dx)) - h_angle)


@njit(cache=True, inline="always")
def write_sector(out, i, s, found, d2, bearing, kind):
    """Columns 4 s .. 4 s + 3 of row i: detected, range, bearing (wrapped), type; zeros
    when nothing was found."""
    c = 4 * s
    if found:
        out[i, c] = 1.0
        out[i, c + 1] = math.sqrt(np.float64(d2))
        out[i, c + 2] = wrap_pi(bearing)
        out[i, c + 3] = kind
    else:
        out[i, c] = 0.0
        out[i, c + 1] = 0.0
        out[i, c + 2] = 0.0
        out[i, c + 3] = 0.0


@njit(cache=True, inline="always")
def _slot(key: np.int64, bits: np.int64) -> np.int64:
    h = np.uint64(key) * _GOLDEN
    return np.int64(h >> np.uint64(64 - bits))


def table_bits(n: int) -> int:
    """Bits of a hash table with at least 2 n slots (and at least 16)."""
    return max(4, int(2 * max(n, 1) - 1).bit_length())


# -- occupancy: one agent per cell ---------------------------------------------------------
@njit(cache=True)
def build_occupancy(x, y, occupant, bits):
    """Open-addressing table cell -> agent for the agents with ``occupant`` True.

    Returns (keys, values): (2**bits,) int64 each; empty slots hold ``EMPTY``, -1.
    """
    size = np.int64(1) << bits
    mask = size - 1
    keys = np.full(size, EMPTY, np.int64)
    values = np.full(size, -1, np.int64)
    for i in range(x.shape[0]):
        if occupant[i]:
            k = pack_cell(x[i], y[i])
            h = _slot(k, bits)
            while keys[h] != EMPTY:
                h = (h + 1) & mask
            keys[h] = k
            values[h] = i
    return keys, values


@njit(cache=True, inline="always")
def lookup(keys, values, bits, k):
    """The agent at packed cell k, or -1."""
    mask = (np.int64(1) << bits) - 1
    h = _slot(k, bits)
    while keys[h] != EMPTY:
        if keys[h] == k:
            return values[h]
        h = (h + 1) & mask
    return np.int64(-1)


@njit(cache=True)
def first_occupant_conflict(x, y, occupant, bits):
    """Index of the first occupant sharing its cell with an earlier one, or -1."""
    size = np.int64(1) << bits
    mask = size - 1
    keys = np.full(size, EMPTY, np.int64)
    for i in range(x.shape[0]):
        if occupant[i]:
            k = pack_cell(x[i], y[i])
            h = _slot(k, bits)
            while keys[h] != EMPTY:
                if keys[h] == k:
                    return i
                h = (h + 1) & mask
            keys[h] = k
    return -1


def _adjacent_occupancy(x, y, active, keys, values, bits, moves, arena_w, arena_h, obstacles,
                        obstacles_x0, obstacles_y0, out):
    """out[i, k] = cell (x, y) + moves[k + 1] is occupied or blocked by the world
    (``layers.cell_blocked``: the arena's walls, obstacles), for active i.

    ``out``: (N, 8) bool, rows of inactive agents left False. arena_w < 0: unbounded;
    ``obstacles`` (H, W) uint8 over cells obstacles_x0.., obstacles_y0.. ((0, 0): none).
    """
    for i in prange(x.shape[0]):
        if not active[i]:
            continue
        for k in range(8):
            tx = x[i] + moves[k + 1, 0]
            ty = y[i] + moves[k + 1, 1]
            if cell_blocked(tx, ty, arena_w, arena_h, obstacles, obstacles_x0, obstacles_y0):
                out[i, k] = True
            else:
                out[i, k] = lookup(keys, values, bits, pack_cell(tx, ty)) >= 0


adjacent_occupancy = serial_and_threaded(_adjacent_occupancy)


# -- simultaneous moves -------------------------------------------------------------------
@njit(cache=True)
def resolve_moves(x, y, actions, active, keys, values, bits, moves, arena_w, arena_h,
                  obstacles, obstacles_x0, obstacles_y0, key, new_x, new_y, moved, blocked):
    """Apply one step of simultaneous moves (SPEC.md, "Simultaneous moves").

    A move into a cell occupied at the start of the step, or that the world forbids
    (``layers.cell_blocked``: outside the arena, an obstacle), is blocked. Among several
    agents moving into the same free cell, the one of lowest ``agent_priority(key, i)``
    gets it; the others are blocked. Writes
    new_x, new_y (N,) int64 and moved, blocked (N,) bool.
    """
    n = x.shape[0]
    n_claims = 0
    for i in range(n):
        new_x[i] = x[i]
        new_y[i] = y[i]
        moved[i] = False
        blocked[i] = False
        if active[i] and actions[i] != 0:
            n_claims += 1
    cbits = max(np.int64(4), np.int64(math.ceil(math.log2(2 * n_claims + 2))))
    csize = np.int64(1) << cbits
    cmask = csize - 1
    ckeys = np.full(csize, EMPTY, np.int64)
    cbest = np.full(csize, -1, np.int64)
    cprio = np.zeros(csize, np.uint64)
    target = np.full(n, EMPTY, np.int64)
    for i in range(n):
        if not active[i] or actions[i] == 0:
            continue
        tx = x[i] + moves[actions[i], 0]
        ty = y[i] + moves[actions[i], 1]
        if cell_blocked(tx, ty, arena_w, arena_h, obstacles, obstacles_x0, obstacles_y0):
            blocked[i] = True
            continue
        k = pack_cell(tx, ty)
        if lookup(keys, values, bits, k) >= 0:
            blocked[i] = True
            continue
        target[i] = k
        prio = agent_priority(key, i)
        h = _slot(k, cbits)
        while ckeys[h] != EMPTY and ckeys[h] != k:
            h = (h + 1) & cmask
        if ckeys[h] == EMPTY:
            ckeys[h] = k
            cbest[h] = i
            cprio[h] = prio
        elif prio < cprio[h] or (prio == cprio[h] and i < cbest[h]):
            cbest[h] = i
            cprio[h] = prio
    for i in range(n):
        k = target[i]
        if k == EMPTY:
            continue
        h = _slot(k, cbits)
        while ckeys[h] != k:
            h = (h + 1) & cmask
        if cbest[h] == i:
            new_x[i] = x[i] + moves[actions[i], 0]
            new_y[i] = y[i] + moves[actions[i], 1]
            moved[i] = True
        else:
            blocked[i] = True


@njit(cache=True)
def fail_terrain_moves(x, y, new_x, new_y, moved, blocked, success, success_x0, success_y0,
                       key):
    """Terrain (SPEC.md, "Layers"): a move into a cell whose success probability
    ``success`` (H, W) float32 over cells success_x0.., success_y0.. is p < 1 fails when
    ``pair_uniform(key, i, 0) >= p``: the agent stays, and counts as blocked. Cells outside
    the grid have p = 1. Changes new_x, new_y, moved, blocked (N,) in place."""
    h = success.shape[0]
    w = success.shape[1]
    for i in range(x.shape[0]):
        if not moved[i]:
            continue
        ox = new_x[i] - success_x0
        oy = new_y[i] - success_y0
        if ox < 0 or oy < 0 or ox >= w or oy >= h:
            continue
        p = success[oy, ox]
        if p < 1.0 and pair_uniform(key, i, 0) >= p:
            new_x[i] = x[i]
            new_y[i] = y[i]
            moved[i] = False
            blocked[i] = True


@njit(cache=True, inline="always")
def standard_normal(key, i, salt):
    """A Normal(0, 1) draw for agent i, from ``pair_uniform(key, i, salt)`` and
    ``(..., salt - 1)`` (Box-Muller): counter-based, so independent of threads."""
    u1 = pair_uniform(key, i, salt)
    u2 = pair_uniform(key, i, salt - 1)
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(TWO_PI * u2)


def _chemical_readings(x, y, observer, plumes, noise, key, salt, threshold, out):
    """The chemical sensor of every observer in one pass: out[i] (float32, any stride) =
    c at its cell (``layers.concentration_at``), times 1 + noise e with e =
    ``standard_normal(key, i, salt)`` when noise > 0, clipped at 0, and 0 below
    ``threshold``. Rows of other agents are left as they are. (``chemical_readings.serial``;
    ``.threaded`` shares the agents out: the same bits.)"""
    for i in prange(x.shape[0]):
        if not observer[i]:
            continue
        c = concentration_at(np.float64(x[i]), np.float64(y[i]), plumes)
        if noise > 0.0:
            c = c * (1.0 + noise * standard_normal(key, np.int64(i), salt))
            c = c if c >= 0.0 or math.isnan(c) else 0.0  # as np.maximum(c, 0.0)
        out[i] = c if c >= threshold else 0.0


chemical_readings = serial_and_threaded(_chemical_readings)


@njit(cache=True)
def commit_moves(x, y, new_x, new_y, moved, actions, heading, x_motion, y_motion, dx):
    """After ``resolve_moves``: dx = new_x - x (cells), motion totals += |dx|, |dy|, and
    the heading of every agent that moved becomes its move's direction (all (N,) arrays)."""
    for i in range(x.shape[0]):
        step_x = new_x[i] - x[i]
        dx[i] = step_x
        x_motion[i] += abs(step_x)
        y_motion[i] += abs(new_y[i] - y[i])
        heading[i] = actions[i] - 1 if moved[i] else heading[i]  # a select, not a branch


@njit(cache=True)
def age_and_wake(t, acted, activation, lifetime, active, present, dormant, x, y, start_x,
                 start_y, died, woke):
    """The clock is now t: agents that acted and whose lifetime has run out die (leave
    ``active`` and ``present``); then dormant agents whose activation step has come wake
    (their start position is where they stand). Fills died, woke (N,) bool; returns
    (number died, number woke)."""
    n_died = 0
    n_woke = 0
    for i in range(acted.shape[0]):
        dies = acted[i] & ((t - activation[i]) >= lifetime[i])  # &: no branch per agent
        died[i] = dies
        if dies:
            active[i] = False
            present[i] = False
            n_died += 1
        wakes = dormant[i] & (activation[i] <= t)
        woke[i] = wakes
        if wakes:
            dormant[i] = False
            active[i] = True
            start_x[i] = x[i]
            start_y[i] = y[i]
            n_woke += 1
    return n_died, n_woke


@njit(cache=True)
def first_outside(values, limit):
    """The first index i with values[i] outside 0..limit - 1, or -1 if none. (N,) int64."""
    outside = False
    for i in range(values.shape[0]):  # no early exit: the compiler vectorises this loop
        outside |= (values[i] < 0) | (values[i] >= limit)
    if outside:
        for i in range(values.shape[0]):
            if values[i] < 0 or values[i] >= limit:
                return i
    return -1


@njit(cache=True)
def action_mask(active, adjacent, out):
    """out (N, 9) bool: stay (action 0) always allowed; move k + 1 where the agent is active
    and adjacent[i, k] (that cell occupied or outside the arena) is False."""
    for i in range(out.shape[0]):
        out[i, 0] = True
        for k in range(8):
            out[i, k + 1] = active[i] and not adjacent[i, k]


@njit(cache=True)
def copy_observer_rows(out, source, observer):
    """out[i] = source[i] (cast to out's dtype) for the observers i; other rows untouched."""
    for i in range(out.shape[0]):
        if observer[i]:
            for c in range(out.shape[1]):
                out[i, c] = source[i, c]


@njit(cache=True)
def copy_table_rows(out, table, index, observer):
    """out[i] = table[index[i]] for the observers i; other rows untouched."""
    for i in range(out.shape[0]):
        if observer[i]:
            for c in range(out.shape[1]):
                out[i, c] = table[index[i], c]


# -- spatial grid over the visible agents -------------------------------------------------
@njit(cache=True, inline="always")
def _bucket(cx, cy, mask):
    return ((cx * np.int64(73856093)) ^ (cy * np.int64(19349663))) & mask


@njit(cache=True)
def build_grid(x, y, member, cell, bits):
    """Bucket the member agents by square cell of side ``cell`` (counting sort).

    Returns (starts, items): agents of bucket b are items[starts[b]:starts[b + 1]],
    in increasing index order. Different cells may share a bucket; callers
    filter by the exact cell.
    """
    size = np.int64(1) << bits
    mask = size - 1
    counts = np.zeros(size + 1, np.int64)
    for i in range(x.shape[0]):
        if member[i]:
            counts[_bucket(x[i] // cell, y[i] // cell, mask) + 1] += 1
    for b in range(size):
        counts[b + 1] += counts[b]
    fill = counts[:-1].copy()
    items = np.empty(counts[size], np.int64)
    for i in range(x.shape[0]):
        if member[i]:
            b = _bucket(x[i] // cell, y[i] // cell, mask)
            items[fill[b]] = i
            fill[b] += 1
    return counts, items


def _sense_neighbours(x, y, heading, types, observer, starts, items, cell, bits, max_range,
                     heading_angles, sector_lo, sector_hi, offsets, imperfect, mean_range,
                     key, occluders, occluders_x0, occluders_y0, out):
    """The 5-sector neighbour detector for every observer (SPEC.md, "Sensors").

    Sector s of agent i covers relative bearings [sector_lo[s] + offsets[i, s],
    sector_hi[s] + offsets[i, s]) (radians, counter-clockwise from the heading)
    and reports the nearest detected grid member within ``max_range``; ties in
    distance go to the lower index. Under imperfect sensing, candidate j is
    detected by i with probability exp(-d / mean_range), decided by
    ``pair_uniform(key, i, j)``. The reported bearing is the true relative
    bearing plus the sector's offset, wrapped into [-pi, pi).

    ``occluders``: (H, W) uint8 obstacle cells over occluders_x0.., occluders_y0.. ((0, 0):
    no occlusion): a candidate whose segment to the observer passes through one
    (``layers.segment_hits``) is not detected.

    ``out``: (N, 4 * S) float32; per sector: detected (0/1), range (inches),
    bearing (radians), type. Rows of non-observers are left as they are.
    """
    n_sectors = sector_lo.shape[0]
    occlusion = occluders.shape[0] > 0
    mask = (np.int64(1) << bits) - 1
    r2 = max_range * max_range
    span = np.int64(math.ceil(max_range / cell))
    for i in prange(x.shape[0]):
        if not observer[i]:
            continue
        best_d2 = np.full(n_sectors, np.int64(-1))
        best_j = np.full(n_sectors, np.int64(-1))
        best_rel = np.zeros(n_sectors)
        xi = x[i]
        yi = y[i]
        h_angle = heading_angles[heading[i]]
        cxi = xi // cell
        cyi = yi // cell
        for qx in range(cxi - span, cxi + span + 1):
            for qy in range(cyi - span, cyi + span + 1):
                b = _bucket(qx, qy, mask)
                for t in range(starts[b], starts[b + 1]):
                    j = items[t]
                    if j == i or x[j] // cell != qx or y[j] // cell != qy:
                        continue
                    dx = x[j] - xi
                    dy = y[j] - yi
                    d2 = dx * dx + dy * dy
                    if np.float64(d2) > r2:
                        continue
                    rel = relative_bearing(dx, dy, h_angle)
                    detection = 0  # 0: not yet drawn, 1: detected, -1: missed
                    for s in range(n_sectors):
                        lo = sector_lo[s] + offsets[i, s]
                        hi = sector_hi[s] + offsets[i, s]
                        if rel < lo or rel >= hi:
                            continue
                        if best_j[s] >= 0 and (d2 > best_d2[s] or (d2 == best_d2[s] and j > best_j[s])):
                            continue
                        if occlusion and detection == 0 and segment_hits(
                                xi, yi, x[j], y[j], occluders, occluders_x0, occluders_y0):
                            detection = -1
                        if imperfect and detection == 0:
                            p = math.exp(-math.sqrt(np.float64(d2)) / mean_range)
                            detection = 1 if pair_uniform(key, i, j) < p else -1
                        if detection == -1:
                            continue
                        best_d2[s] = d2
                        best_j[s] = j
                        best_rel[s] = rel
        for s in range(n_sectors):
            found = best_j[s] >= 0
            write_sector(out, i, s, found, best_d2[s], best_rel[s] + offsets[i, s],
                         types[best_j[s]] if found else 0)


sense_neighbours = serial_and_threaded(_sense_neighbours)


def _nearest_distance_sq(x, y, observer, starts, items, cell, bits, radius, out):
    """out[i] = squared distance from observer i to its nearest grid member within
    ``radius`` (any direction, itself excluded), or -1 if none. (N,) int64."""
    mask = (np.int64(1) << bits) - 1
    r2 = radius * radius
    span = np.int64(math.ceil(radius / cell))
    for i in prange(x.shape[0]):
        best = np.int64(-1)
        if observer[i]:
            xi = x[i]
            yi = y[i]
            cxi = xi // cell
            cyi = yi // cell
            for qx in range(cxi - span, cxi + span + 1):
                for qy in range(cyi - span, cyi + span + 1):
                    b = _bucket(qx, qy, mask)
                    for t in range(starts[b], starts[b + 1]):
                        j = items[t]
                        if j == i or x[j] // cell != qx or y[j] // cell != qy:
                            continue
                        dx = x[j] - xi
                        dy = y[j] - yi
                        d2 = dx * dx + dy * dy
                        if np.float64(d2) <= r2 and (best < 0 or d2 < best):
                            best = d2
        out[i] = best


nearest_distance_sq = serial_and_threaded(_nearest_distance_sq)
