"""The fast path of neighbour sensing: a dense cell grid and one fused kernel.

Agents are counting-sorted into rectangular cells (powers of two inches wide
and tall) over the visible agents' bounding box, row-major, with sorted copies
of their coordinates, so the candidates of a query are a few contiguous runs
(one per row of cells, clipped to the sensing disc). The kernel ranks candidates by
a division-only stand-in for the bearing (``pseudo_angle``) in a branch-free
loop the compiler vectorises, and settles every candidate within ``DELTA_Q`` of
a sector edge by the exact rule of :func:`swarm_env.kernels.sense_neighbours`
(``atan2`` of the offset minus the heading angle, compared with the sector's
edges), so its output is bit-identical to that kernel's. Detection thresholds
and ``atan2`` of every offset within range come from tables computed with the
same operations. It also returns each observer's true nearest neighbour within
a second radius (for the spacing term) and its adjacent occupied cells (for the
object detector), from the same pass.

The grid is dense over the bounding box; ``grid_fits`` says when that is
affordable, and a swarm spread out or with far outliers takes coarser cells
(``fitting_shape``), or where none fits, the hashed grid of ``kernels``.

Two builds of the kernel's inner steps give the same bits: the scalar loops (any CPU,
and plain Python) and the narrow steps of :mod:`swarm_env.avx2` (``narrow``, every CPU with
AVX2, AVX-512 ones included). The narrow build scans 32-bit copies of the grid
(int16 coordinate pairs relative to its origin and int32 ids, ``avx2.narrow_grid``; the
distance and the cones' cross products one ``vpmaddwd`` each), compacting those in range with
a permutation table (less those behind every sector's reach, ``behind_cones``, unless near
enough to be the nearest neighbour; their detection draws are counter-based, so no other
draw changes); then, under imperfect sensing, draws detection for those only and compacts
again (the nearest neighbour taken in the same pass); then gives pseudo-angles to the
detected ones within the sectors' span and takes the per-sector minima sector by sector,
the sure nearest's offset carried along (its bearing then needs no read of its coordinates,
nor, where every type is 0, of its type: in a large world those rows miss the caches).
``swarm bench-stages`` (:mod:`swarm_env.kernel_stages`) times these stages. Measured on an
AMD EPYC (Zen 3, AVX2), N = 2,000, one thread: 690 -> 460 ns per observer; on a Zen 5
(AVX-512), 346 -> 250 ns. (An 8-lane int64 build for AVX-512 CPUs, which
fused the detection draws into the scan, was removed: on that Zen 5 it took 242 ns per
observer against these steps' 250, 1.03 x, under the 1.3 x that code for one vector
extension must earn.)
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit, prange

from . import libm
from .avx2 import (
    COMPRESS_4,
    COMPRESS_8,
    LANES,
    OFFSET_BIAS32,
    angles_in_span_narrow,
    detect_narrow,
    narrow_grid,
    nearest_narrow,
    scan_run_narrow,
    sector_minima_narrow,
)
from .kernels import splitmix64, wrap_pi, write_sector
from .layers import cell_blocked, segment_hits
from .parallel import serial_and_threaded

DELTA_Q = 1e-9
"""Candidates within this of a sector edge, in pseudo-angle units (at most ~2e-9 rad),
take the exact path; float error in the fast path is below 1e-15."""
EDGE_Q = 2.0 - DELTA_Q
"""Candidates this close to straight behind (the +/-pi seam) always take the exact path."""

MAX_RANGE = 1024.0
"""The dense kernel takes sensing ranges below this (beyond: the hashed kernel). Its
tables then cover every offset in range: atan2 of offsets up to +/-1023 cells
(<= 32 MiB) and detection thresholds of d2 up to 1023**2 (<= 8 MiB), so the kernel
makes no calls (which would make the compiler spill its vector registers)."""
NONE = np.int64(0x7FFFFFFFFFFFFFFF)
"""Packed key of "no candidate" (greater than every real one)."""
LOW32 = np.int64(0xFFFFFFFF)
OFFSET_BIAS = np.int64(1) << 20
"""Added to each coordinate of a packed offset (keeps both halves non-negative)."""
_S11 = np.uint64(11)
ADJACENT_DIRECTION = np.int64(0x1_2300_4765)
"""Nibble (dx + 1) + 3 (dy + 1) of this: the direction index 0..7 (E, NE, ..., SE) of the
adjacent offset (dx, dy); nibble 4 (the agent's own cell) is unused."""
OBSERVERS_PER_CHUNK = 1024
"""Observers per unit of parallel work (each unit allocates its own scratch arrays)."""

MIN_DENSE_CELLS = 2**14
"""A dense grid of this many cells always fits (``grid_fits``)."""
MAX_CELLS_PER_AGENT = 16
"""Beyond ``MIN_DENSE_CELLS``, a dense grid may have this many cells per member (the
paper's density fills about 0.2 cells each); a swarm more spread out takes coarser cells
(``fitting_shape``)."""
RUN_PAD = 8
"""Sentinel entries after the members in a dense grid's arrays. The kernel scans every run
of candidates in whole blocks of this many (the vectorised loop then needs no scalar tail):
the extra entries it reads are members of the following cells, out of range or candidates
of another run (a min-reduction does not mind a duplicate), or these sentinels, far away."""
SENTINEL_GAP = 4 * 1024
"""Sentinels lie this far (inches, > MAX_RANGE) beyond every member in x and y."""
NARROW_SHIFT_MAX = 12
"""The narrow steps (``avx2``) take cells up to 2**this inches (a run's members then lie
within 2**12 + MAX_RANGE inches of the observer each way: their offsets fit in int16 and
their d2 in int32)."""


@njit(cache=True)
def bounding_cells(x, y, member, shift_x, shift_y):
    """(min_cx, min_cy, max_cx, max_cy, count) of the members' cells, 2**shift_x inches
    wide and 2**shift_y tall; count 0: none."""
    count = 0
    top = np.int64(0x7FFFFFFFFFFFFFFF)
    min_cx = min_cy = top
    max_cx = max_cy = -top
    for i in range(x.shape[0]):  # selects, not branches: the compiler vectorises this loop
        m = member[i]
        cx = x[i] >> shift_x
        cy = y[i] >> shift_y
        min_cx = min(min_cx, cx if m else top)
        max_cx = max(max_cx, cx if m else -top)
        min_cy = min(min_cy, cy if m else top)
        max_cy = max(max_cy, cy if m else -top)
        count += np.int64(m)
    if count == 0:
        return np.int64(0), np.int64(0), np.int64(0), np.int64(0), np.int64(0)
    return min_cx, min_cy, max_cx, max_cy, count


def grid_fits(bounds: tuple[int, int, int, int, int]) -> bool:
    """Whether a dense grid over these bounds stays within the cell budget: at most
    ``MIN_DENSE_CELLS``, or ``MAX_CELLS_PER_AGENT`` per member (an empty grid, a single
    cell, always fits)."""
    min_cx, min_cy, max_cx, max_cy, count = bounds
    cells = (max_cx - min_cx + 1) * (max_cy - min_cy + 1)
    return cells <= max(MIN_DENSE_CELLS, MAX_CELLS_PER_AGENT * count)


LADDER_STEPS_MAX = 4
"""The coarsest cells of ``shift_ladder`` are 2**this times the starting height (16 x 128
inches: 2,048 x 2,048). Cells much larger than the sensing range make a dense swarm's
observers scan many times the members in range: 100,000 agents at the paper's density with
one agent 10**9 inches east took 1,649 ms a step on 4,096-inch cells, 841 ms on the hashed
kernel (what this limit gives), and with the agent 5 x 10**8 inches east, 541 ms on
2,048-inch cells (``imperfect``, coverage off, one thread, a 2-core AMD EPYC, Zen 3, AVX2,
no AVX-512)."""


@functools.cache
def shift_ladder(shifts: tuple[int, int]) -> tuple[tuple[int, int], ...]:
    """Cell shapes (shift_x, shift_y) to try, finest first: ``shifts``, then cells twice as
    wide until square, then twice as wide and tall, up to 2**``LADDER_STEPS_MAX`` times the
    first height and 2**``NARROW_SHIFT_MAX`` inches (the kernel's results do not depend on
    the shape; see ``fitting_shape`` for its speed)."""
    shift_x, shift_y = shifts
    top = min(NARROW_SHIFT_MAX, shift_y + LADDER_STEPS_MAX)
    ladder = [(shift_x, shift_y)]
    while max(shift_x, shift_y) < top:
        shift_x, shift_y = (shift_x + 1, shift_y) if shift_x < shift_y else (shift_x + 1,
                                                                             shift_y + 1)
        ladder.append((shift_x, shift_y))
    return tuple(ladder)


def fitting_shape(inch_bounds: tuple[int, int, int, int, int], shifts: tuple[int, int]
                  ) -> tuple[tuple[int, int], tuple[int, int, int, int, int]] | None:
    """The first shape of ``shift_ladder(shifts)`` whose dense grid over members with these
    bounds (``bounding_cells`` at shifts 0, 0: inches) ``grid_fits``, with its cell bounds
    (ints); None if none does.

    Coarser cells, not the hashed kernel (7 to 11 x slower than the dense one at the
    paper's density) and not a finer grid of mostly empty cells (zeroed and summed each
    step, the bigger ones in fresh pages), for a swarm with far outliers or spread out.
    ``Swarm.step``, ``imperfect`` (coverage on), one thread, a 2-core AMD EPYC (Zen 3, AVX2,
    no AVX-512), against the rule before (the finest shape within 2**20 or 16 cells a
    member, else the hashed kernel), alternating in one process: 350 agents at the paper's
    density and one 40,000 inches away, 1,481 -> 365 us (alone: 289 us); 2,000 and one
    40,000 away, 2,501 -> 1,440 us (alone: 1,155); uniform at 1,024 cells of 16 x 128 inches
    each, 2,656 -> 239 us (350 agents) and 1,469 -> 694 us (2,000: the hashed kernel
    before); the same at the paper's density. A budget of 4 cells a member timed the same
    as 16; of 64 and 256, up to 3.5 x slower."""
    min_x, min_y, max_x, max_y, count = map(int, inch_bounds)
    for shift_x, shift_y in shift_ladder(shifts):
        bounds = (min_x >> shift_x, min_y >> shift_y, max_x >> shift_x, max_y >> shift_y, count)
        if grid_fits(bounds):
            return (shift_x, shift_y), bounds
    return None


@njit(cache=True)
def build_dense_grid(x, y, member, shift_x, shift_y, min_cx, min_cy, width, height):
    """Counting sort of the members into a (height, width) grid of cells 2**shift_x
    inches wide and 2**shift_y tall, row-major.

    Returns (starts (width * height + 1,), ids, xs, ys): the members of cell c are
    ids[starts[c]:starts[c + 1]] (increasing index), at xs, ys (sorted copies). The three
    arrays hold M = starts[-1] members and then ``RUN_PAD`` sentinels (id -1, at
    ``SENTINEL_GAP`` inches beyond the members' largest x and y).
    """
    n_cells = width * height
    starts = np.zeros(n_cells + 1, np.int64)
    cell_of = np.empty(x.shape[0], np.int64)
    for i in range(x.shape[0]):
        if member[i]:
            c = ((y[i] >> shift_y) - min_cy) * width + ((x[i] >> shift_x) - min_cx)
            cell_of[i] = c
            starts[c + 1] += 1
    for c in range(n_cells):
        starts[c + 1] += starts[c]
    fill = starts[:-1].copy()
    total = starts[n_cells]
    ids = np.empty(total + RUN_PAD, np.int64)
    xs = np.empty(total + RUN_PAD, np.int64)
    ys = np.empty(total + RUN_PAD, np.int64)
    far_x = far_y = np.int64(0)
    for i in range(x.shape[0]):
        if member[i]:
            t = fill[cell_of[i]]
            ids[t] = i
            xs[t] = x[i]
            ys[t] = y[i]
            fill[cell_of[i]] += 1
            far_x = max(far_x, x[i])
            far_y = max(far_y, y[i])
    for t in range(total, total + RUN_PAD):
        ids[t] = -1
        xs[t] = far_x + SENTINEL_GAP
        ys[t] = far_y + SENTINEL_GAP
    return starts, ids, xs, ys


@njit(cache=True)
def observer_order(ids, observer, visible, y, band):
    """(M,) int64: the order in which the kernel visits the observers (any order gives
    the same results; this is for memory locality).

    ``ids``: the grid's members (``build_dense_grid``'s ids without the sentinels).
    When ids already follow space row by row (consecutive observers within ``band``
    inches north-south of each other for at least 3 in 4 of them, as the dispersions
    number agents, and so they stay while the swarm moves), id order, which reads every
    per-agent array in order; else grid order (``ids``), then the observers not in the
    grid.
    """
    count = 0
    along = 0
    previous = -1
    for i in range(observer.shape[0]):  # & and selects: no branch on the agents' data
        o = observer[i]
        along += np.int64(o & (previous >= 0) & (abs(y[i] - y[max(previous, 0)]) <= band))
        previous = i if o else previous
        count += np.int64(o)
    k = 0
    if 4 * along >= 3 * (count - 1):
        order = np.empty(observer.shape[0], np.int64)
        for i in range(observer.shape[0]):
            order[k] = i
            k += np.int64(observer[i])
        return order[:count]
    order = np.empty(count, np.int64)
    for t in range(ids.shape[0]):
        if observer[ids[t]]:
            order[k] = ids[t]
            k += 1
    for i in range(observer.shape[0]):
        if observer[i] and not visible[i]:
            order[k] = i
            k += 1
    return order


@njit(cache=True, inline="always")
def pseudo_angle(x, y):
    """A cheap, branch-free monotone stand-in for atan2(y, x): [-2, 2) over [-pi, pi).

    y / (|x| + |y|) on the right half-plane, reflected onto [1, 2) and [-2, -1) on
    the left; its slope is at least 1/2 per radian. NaN at (0, 0) (under the kernels'
    ``error_model="numpy"``).
    """
    p = y / (abs(x) + abs(y))
    q = p if x >= 0.0 else math.copysign(2.0, y) - p
    return q - 4.0 if q >= 2.0 else q


@njit(cache=True)
def detection_thresholds(size, mean_range):
    """(size,) int64: u < exp(-sqrt(d2) / mean_range) <=> (h >> 11) < out[d2], for d2 < size.

    ``pair_uniform`` draws u = (h >> 11) * 2**-53 exactly, so the integer test
    gives the same bits as the float one (and needs no int-to-float conversion).
    """
    table = np.empty(size, np.int64)
    for d2 in range(size):
        p = math.exp(-math.sqrt(np.float64(d2)) / mean_range)
        table[d2] = np.int64(math.ceil(p * 9007199254740992.0))
    return table


@njit(cache=True)
def bearing_table(reach):
    """((2 reach + 1)**2,) float64: atan2(dy, dx) at [(dy + reach) * (2 reach + 1) + dx + reach],
    the very bits ``math.atan2`` gives, for offsets within +/-reach cells."""
    side = 2 * reach + 1
    table = np.empty(side * side)
    for dy in range(-reach, reach + 1):
        for dx in range(-reach, reach + 1):
            table[(dy + reach) * side + dx + reach] = math.atan2(np.float64(dy), np.float64(dx))
    return table


@njit(cache=True, inline="always")
def _atan2(dx, dy, bearings, b_reach):
    """atan2(dy, dx) of an integer offset within +/-b_reach, from ``bearing_table(b_reach)``."""
    return bearings[(dy + b_reach) * (2 * b_reach + 1) + dx + b_reach]


@njit(cache=True, inline="always")
def _scan_run(xs, ys, ids, xi, yi, r2_cells, nn_r2_cells, nn_best, adjacent_bits, key_out,
              offset_out):
    """Phase 1 over one contiguous run of grid members (vectorised: no branches, no gathers).

    Writes per candidate its packed key (d2 << 32 | j, or NONE outside the range) and its
    offset from the observer (``_pack_offset``). Returns the nearest-neighbour key so far
    and the adjacent-cell bits so far (bit k: a member in the cell of move k + 1).
    """
    for u in range(xs.shape[0]):
        dx = xs[u] - xi
        dy = ys[u] - yi
        d2 = dx * dx + dy * dy
        packed = (d2 << 32) | ids[u]
        valid = (d2 <= r2_cells) & (d2 != 0)
        nn_best = min(nn_best, packed if valid & (d2 <= nn_r2_cells) else NONE)
        cell_code = ((dx + 1 + 3 * (dy + 1)) * 4) & 63
        adjacent_bits |= (np.int64(1) << ((ADJACENT_DIRECTION >> cell_code) & 15)
                          if (d2 <= 2) & (d2 != 0) else np.int64(0))
        key_out[u] = packed if valid else NONE
        offset_out[u] = _pack_offset(dx, dy)
    return nn_best, adjacent_bits


@njit(cache=True, inline="always")
def _pack_offset(dx, dy):
    """An offset within the range (|dx|, |dy| < MAX_RANGE) as one int64 (garbage beyond)."""
    return (dx + OFFSET_BIAS) | ((dy + OFFSET_BIAS) << 32)


@njit(cache=True, inline="always")
def _unpack_offset(packed):
    """(dx, dy) of ``_pack_offset``."""
    return (packed & LOW32) - OFFSET_BIAS, (packed >> 32) - OFFSET_BIAS


@njit(cache=True)
def _forget(n, keys, best):
    """Mark the candidate whose packed key is ``best`` as never nearest (its key NONE)."""
    for k in range(n):
        if keys[k] == best:
            keys[k] = NONE


@njit(cache=True, inline="always")
def _keep_detected(n, keys, offsets, ikey, imperfect, thresholds, draws):
    """Compact the candidates in range and (under imperfect sensing) detected to the front
    of keys and offsets and return how many (the scalar path: those in range first, then
    their detection draws, in a loop the compiler vectorises, into ``draws``, then those
    detected; in the narrow build ``avx2.scan_run_narrow`` and then ``avx2.detect_narrow``
    do this)."""
    kept = np.int64(0)
    for m in range(n):
        k = keys[m]
        keys[kept] = k
        offsets[kept] = offsets[m]
        kept += np.int64(k != NONE)
    if not imperfect:
        return kept
    t_max = np.int64(thresholds.shape[0] - 1)  # the table covers the range (MAX_RANGE)
    for m in range(kept):
        draws[m] = np.int64(splitmix64(ikey ^ np.uint64(keys[m] & LOW32)) >> _S11)
    detected = np.int64(0)
    for m in range(kept):
        k = keys[m]
        keys[detected] = k
        offsets[detected] = offsets[m]
        detected += np.int64(draws[m] < thresholds[min(k >> 32, t_max)])
    return detected


@njit(cache=True, inline="always")
def _pseudo_angles(n, offsets, hc, hs, q):
    """q[m]: the pseudo-angle of offsets[m] relative to the heading (cos hc, sin hs)."""
    for m in range(n):
        dx, dy = _unpack_offset(offsets[m])
        fdx = np.float64(dx)
        fdy = np.float64(dy)
        q[m] = pseudo_angle(fdx * hc + fdy * hs, fdy * hc - fdx * hs)


@njit(cache=True, inline="always")
def _sector_bounds(lo, hi):
    """(lo_in, hi_in, lo_out, hi_out, touches_seam) of a sector with pseudo-angle edges
    lo, hi: surely inside within (lo_in, hi_in), maybe inside within [lo_out, hi_out)
    (and straight behind when it touches the seam)."""
    lo_out = lo - DELTA_Q
    hi_out = hi + DELTA_Q
    return lo + DELTA_Q, hi - DELTA_Q, lo_out, hi_out, (hi_out > EDGE_Q) | (lo_out < -EDGE_Q)


@njit(cache=True, inline="always")
def _nearest_in_sector(n, q, keys, lo, hi, rule_lo, rule_hi, x, y, xi, yi, h_angle, bearings,
                       b_reach):
    """Phase 2: the least key among the n candidates inside pseudo-angles (lo, hi) (NONE
    keys, out of range, never win; NaN pseudo-angles, the observer's own, are never inside).

    Candidates within DELTA_Q of an edge (or straight behind, for a sector that
    reaches there) are settled by the exact rule, rule_lo <= bearing < rule_hi.
    """
    lo_in, hi_in, lo_out, hi_out, touches_seam = _sector_bounds(lo, hi)
    # best: among the candidates surely inside; wide: among those that may be inside.
    # Only when a doubtful one beats every sure one (wide < best) is the exact rule needed.
    best = NONE
    wide = NONE
    if not touches_seam:
        for m in range(n):
            qm = q[m]
            k = keys[m]
            best = min(best, k if (qm > lo_in) & (qm < hi_in) else NONE)
            wide = min(wide, k if (qm >= lo_out) & (qm < hi_out) else NONE)
    else:
        for m in range(n):
            qm = q[m]
            k = keys[m]
            seam = (qm <= -EDGE_Q) | (qm >= EDGE_Q)
            best = min(best, k if (qm > lo_in) & (qm < hi_in) & ~seam else NONE)
            wide = min(wide, k if (qm >= lo_out) & (qm < hi_out) | seam else NONE)
    if wide < best:
        for m in range(n):
            qm = q[m]
            k = keys[m]
            if k >= best or not ((qm >= lo_out) & (qm < hi_out)
                                 | touches_seam & ((qm <= -EDGE_Q) | (qm >= EDGE_Q))):
                continue
            j = k & LOW32
            rel = wrap_pi(_atan2(x[j] - xi, y[j] - yi, bearings, b_reach) - h_angle)
            if rel >= rule_lo and rel < rule_hi:
                best = k
    return best


def _sense_dense(x, y, heading, types, order, starts, ids, xs, ys, shift_x, shift_y, min_cx,
                 min_cy,
                 width, height, max_range, heading_angles, heading_cs, sector_lo, sector_hi,
                 offsets, edges, imperfect, thresholds, thresholds_high, bearings, b_reach,
                 key, out,
                 nn_radius, nn_out, want_adjacent, moves, arena_w, arena_h, obstacles,
                 obstacles_x0, obstacles_y0, adjacent, occluders, occluders_x0, occluders_y0,
                 cones, narrow):
    """Fused neighbour detector + nearest neighbour over a dense grid (see module doc).

    Per observer: phase 1 walks the grid rows that cross its sensing disc (each
    clipped to the disc) and writes every candidate's packed key and offset to scratch
    arrays, branch-free so that the compiler vectorises it (each chunk of observers
    first gathers its own state, in a loop of independent loads); the candidates in
    range and (under imperfect sensing: the counter-based draw against the threshold
    table) detected are then compacted, and only they get a pseudo-angle (with ``narrow``,
    those outside every sector's reach are then dropped); phase 2 takes
    per sector the least packed key (nearest, ties to the lower index) among the
    candidates strictly inside the sector's pseudo-angle interval (two min-reductions:
    sure-inside and maybe-inside), and settles the few within ``DELTA_Q`` of an edge
    (when one of them would win) by the exact rule of ``kernels.sense_neighbours``, so
    the output is bit-identical to that kernel's.

    ``types``: (N,) int64 the agents' types, or (0,) when every type is 0 (the readings'
    type column is then 0, with no read of a winner's row, which misses the caches in a
    large world);
    ``shift_x``, ``shift_y``: cells are 2**shift_x inches wide and 2**shift_y tall (floor
    division is a shift);
    ``edges``: (M, S, 2) pseudo-angles of each sector's edges (``sector_edges``),
    M = N (per-agent offsets) or 1 (shared); ``heading_cs``: (8, 2) cos, sin of each
    heading; ``thresholds``: ``detection_thresholds`` for every d2 <= max_range**2, and
    ``thresholds_high``: ``avx2.thresholds_high`` of it (the narrow draws' first test);
    ``bearings``: ``bearing_table(b_reach)`` with b_reach >= max_range.
    ``out``: (N, 4 S) float32 as in ``kernels.sense_neighbours``; ``nn_out``: (N,)
    int64 squared distance to the nearest member within ``nn_radius`` (any
    direction), -1 if none. With ``want_adjacent`` (needs max_range >= 2, and the
    members to be every agent that occupies a cell), ``adjacent``: (N, 8) bool,
    the cell of move k + 1 (``moves``) occupied by a member or blocked by the world
    (``layers.cell_blocked``: arena_w < 0 unbounded; ``obstacles`` (H, W) uint8 over cells
    obstacles_x0.., obstacles_y0.., (0, 0) for none). ``order``: the observers, in any
    order (``observer_order`` picks one that reads memory in order). Rows of other agents
    are left as they are. ``occluders``: (H, W) uint8 obstacle cells over occluders_x0..,
    occluders_y0.. that hide the candidates behind them (``layers.segment_hits``; (0, 0):
    no occlusion): each sector's nearest detected candidate is checked, and while it is
    hidden it is forgotten and the next nearest taken (the exact rule of
    ``_nearest_in_sector``), so only a few short segments are walked per observer.
    ``cones``: (8, 5) int64 ``behind_cones`` per heading: the narrow scan drops the
    candidates behind every sector's reach (unless within ``nn_radius``) before their
    detection draws (the draws are counter-based, so the others' bits do not change).
    ``narrow``: True for the narrow (int16 and int32 lane) steps of ``avx2`` (where
    ``avx2.AVX2_STEPS``; cells up to 2**NARROW_SHIFT_MAX inches and a grid whose ids
    fit ``avx2.narrow_grid``, else the scalar loops), None for the scalar loops
    (a kernel compiled for None has no vector steps); the same results either way. Needs
    max_range < MAX_RANGE.
    """
    n_sectors = sector_lo.shape[0]
    occluding = occluders.shape[0] > 0
    r2 = max_range * max_range
    row_height = np.int64(1) << shift_y
    stride = np.int64(1) if edges.shape[0] > 1 else np.int64(0)
    reach = np.int64(math.floor(max_range))
    r2_cells = np.int64(math.floor(r2))  # d2 <= r2_cells  <=>  float(d2) <= r2
    nn_r2_cells = np.int64(math.floor(nn_radius * nn_radius))
    n_obs = order.shape[0]
    n_chunks = (n_obs + OBSERVERS_PER_CHUNK - 1) // OBSERVERS_PER_CHUNK
    capacity = ids.shape[0]  # runs do not overlap: at most every member, then one block
    half_width = np.empty(reach + 1, np.int64)  # of the disc, at each distance from its centre
    for gap in range(reach + 1):
        half_width[gap] = np.int64(math.floor(math.sqrt(r2 - np.float64(gap * gap))))
    origin_x = min_cx << shift_x
    origin_y = min_cy << shift_y
    narrow_xys = narrow_ids = np.empty(0, np.int32)
    if narrow is not None and max(shift_x, shift_y) <= NARROW_SHIFT_MAX:
        narrow_xys, narrow_ids = narrow_grid(xs, ys, ids, origin_x, origin_y)
    narrowed = narrow_ids.shape[0] > 0  # else (an id too large for int32): the scalar loops
    nn_r2_narrow = min(nn_r2_cells, r2_cells)
    t_max = np.int64(thresholds.shape[0] - 1)
    for chunk in prange(n_chunks):
        first = chunk * OBSERVERS_PER_CHUNK
        count = min(n_obs, first + OBSERVERS_PER_CHUNK) - first
        # Gather the chunk's per-observer state first: in a loop of independent loads the
        # memory system overlaps the cache misses (when observers are not in id order).
        own_x = np.empty(count, np.int64)
        own_y = np.empty(count, np.int64)
        own_heading = np.empty(count, np.int64)
        own_offsets = np.empty((count, n_sectors))
        own_edges = np.empty((count if stride else 1, n_sectors, 2))
        for u in range(count):
            i = order[first + u]
            own_x[u] = x[i]
            own_y[u] = y[i]
            own_heading[u] = heading[i]
            for s in range(n_sectors):
                own_offsets[u, s] = offsets[i, s]
                if stride:
                    own_edges[u, s, 0] = edges[i, s, 0]
                    own_edges[u, s, 1] = edges[i, s, 1]
        if not stride:
            own_edges[0] = edges[0]
        bounds = np.empty((5, n_sectors))  # per sector: lo_in, hi_in, lo_out, hi_out, touch
        best_of = np.empty(n_sectors, np.int64)
        wide_of = np.empty(n_sectors, np.int64)
        q = np.empty(capacity, np.float64)
        keys = np.empty(capacity, np.int64)
        deltas = np.empty(capacity, np.int64)
        draws = np.empty(capacity if not narrowed and imperfect else 0, np.int64)
        js = np.empty(capacity if narrowed else 0, np.int32)  # the narrow scan's outputs
        deltas32 = np.empty(capacity if narrowed else 0, np.int32)
        kept_deltas = np.empty(capacity if narrowed else 0, np.int64)  # of those in a span
        delta_of = np.empty(n_sectors, np.int64)  # each sector's sure nearest's offset
        nn_lanes = np.empty(LANES, np.int64)
        adjacency_lanes = np.empty(LANES, np.int64)  # the narrow scan's running adjacency bits
        for u in range(count):
            i = order[first + u]
            e = u * stride
            xi = own_x[u]
            yi = own_y[u]
            hc = heading_cs[own_heading[u], 0]
            hs = heading_cs[own_heading[u], 1]
            h_angle = heading_angles[own_heading[u]]
            ikey = splitmix64(key ^ np.uint64(i))  # pair_uniform's first half, per observer
            nn_best = NONE
            adjacent_bits = np.int64(0)
            n = np.int64(0)
            if narrowed:
                adjacency_lanes[:] = 0
            row_lo = max(((yi - reach) >> shift_y) - min_cy, np.int64(0))
            row_hi = min(((yi + reach) >> shift_y) - min_cy, height - 1)
            for row in range(row_lo, row_hi + 1):
                y_lo = (row + min_cy) * row_height
                gap = max(y_lo - yi, yi - (y_lo + row_height - 1), np.int64(0))
                if gap > reach:  # <=> gap * gap > r2
                    continue
                half = half_width[gap]
                col_lo = max(((xi - half) >> shift_x) - min_cx, np.int64(0))
                col_hi = min(((xi + half) >> shift_x) - min_cx, width - 1)
                if col_lo > col_hi:
                    continue
                a = starts[row * width + col_lo]
                b = starts[row * width + col_hi + 1]
                if narrowed:  # int16 offsets, int32 lanes: scan and compact those in range
                    n = scan_run_narrow(narrow_xys, narrow_ids, a, b - a, xi - origin_x,
                                        yi - origin_y, r2_cells, nn_r2_narrow,
                                        cones[own_heading[u]], COMPRESS_8, js, deltas32, n,
                                        adjacency_lanes)
                    continue
                c = a + ((b - a + RUN_PAD - 1) // RUN_PAD) * RUN_PAD  # whole blocks (RUN_PAD)
                nn_best, adjacent_bits = _scan_run(
                    xs[a:c], ys[a:c], ids[a:c], xi, yi, r2_cells, nn_r2_cells, nn_best,
                    adjacent_bits, keys[n:n + c - a], deltas[n:n + c - a])
                n += b - a  # the block's tail is overwritten by the next run, or left out
            if narrowed:
                for k in range(LANES):
                    adjacent_bits |= adjacency_lanes[k]
            if want_adjacent:
                for d in range(8):
                    tx = xi + moves[d + 1, 0]
                    ty = yi + moves[d + 1, 1]
                    wall = cell_blocked(tx, ty, arena_w, arena_h, obstacles, obstacles_x0,
                                        obstacles_y0)
                    adjacent[i, d] = wall or (adjacent_bits >> d) & 1 != 0
            if narrowed:  # the nearest and the draws, then the pseudo-angles of those kept
                span_lo = np.inf  # where any sector may reach: the candidates elsewhere
                span_hi = -np.inf  # (behind the observer) are dropped before the minima
                seam = False
                for s in range(n_sectors):
                    lo_in, hi_in, lo_out, hi_out, touches = _sector_bounds(own_edges[e, s, 0],
                                                                           own_edges[e, s, 1])
                    bounds[0, s] = lo_in
                    bounds[1, s] = hi_in
                    bounds[2, s] = lo_out
                    bounds[3, s] = hi_out
                    bounds[4, s] = 1.0 if touches else 0.0
                    span_lo = min(span_lo, lo_out)
                    span_hi = max(span_hi, hi_out)
                    seam |= touches
                if seam:  # some sector reaches straight behind: keep every candidate
                    span_lo = -np.inf
                    span_hi = np.inf
                if imperfect:
                    n = detect_narrow(js, deltas32, n, ikey, nn_r2_narrow, t_max, thresholds,
                                      thresholds_high, COMPRESS_8, nn_lanes)
                else:
                    n = nearest_narrow(js, deltas32, n, ikey, nn_r2_narrow, t_max, thresholds,
                                       thresholds_high, COMPRESS_8, nn_lanes)
                n = angles_in_span_narrow(js, deltas32, n, hc, hs, span_lo, span_hi, COMPRESS_4,
                                          keys, q, kept_deltas)
                for k in range(LANES):
                    nn_best = min(nn_best, nn_lanes[k])
                sector_minima_narrow(q, keys, n, bounds, n_sectors, EDGE_Q, best_of, wide_of,
                                     kept_deltas, delta_of)
            else:
                n = _keep_detected(n, keys, deltas, ikey, imperfect, thresholds, draws)
                _pseudo_angles(n, deltas, hc, hs, q)  # the kept only (never the observer itself)
            nn_out[i] = nn_best >> 32 if nn_best != NONE else np.int64(-1)
            for s in range(n_sectors):
                offset = own_offsets[u, s]
                sure = narrowed and wide_of[s] >= best_of[s]
                if sure:
                    best = best_of[s]  # no candidate near an edge beats the sure ones
                else:
                    best = _nearest_in_sector(n, q, keys, own_edges[e, s, 0],
                                              own_edges[e, s, 1], sector_lo[s] + offset,
                                              sector_hi[s] + offset, x, y, xi, yi, h_angle,
                                              bearings, b_reach)
                # Occlusion, lazily: while the sector's nearest detected candidate is hidden
                # behind an obstacle, it is forgotten (for every sector) and the next taken.
                while occluding and best != NONE and segment_hits(
                        xi, yi, x[best & LOW32], y[best & LOW32], occluders, occluders_x0,
                        occluders_y0):
                    _forget(n, keys, best)
                    best = _nearest_in_sector(n, q, keys, own_edges[e, s, 0],
                                              own_edges[e, s, 1], sector_lo[s] + offset,
                                              sector_hi[s] + offset, x, y, xi, yi, h_angle,
                                              bearings, b_reach)
                found = best != NONE
                j = best & LOW32
                bearing = 0.0
                if found:
                    # the sure nearest's offset came with it (no read of its coordinates,
                    # which miss the caches in a large world); else (the exact rule, an
                    # occluded one) its coordinates
                    if sure and not occluding:
                        dx = (delta_of[s] & 0xFFFF) - OFFSET_BIAS32
                        dy = (delta_of[s] >> 16) - OFFSET_BIAS32
                    else:
                        dx = x[j] - xi
                        dy = y[j] - yi
                    bearing = wrap_pi(_atan2(dx, dy, bearings, b_reach) - h_angle) + offset
                kind = types[j] if found and types.shape[0] > 0 else 0
                write_sector(out, i, s, found, best >> 32, bearing, kind)


sense_dense = serial_and_threaded(_sense_dense, error_model="numpy")


def sector_edges(sector_lo: np.ndarray, sector_hi: np.ndarray,
                 offsets: np.ndarray) -> np.ndarray:
    """(M, S, 2) float64: each sector's low and high edge as a pseudo-angle.

    Edges beyond +/-pi are extended monotonically (q + 4 per turn), matching the
    exact rule's comparison of a wrapped bearing with unwrapped edges.
    """
    angles = np.stack([sector_lo[None, :] + offsets, sector_hi[None, :] + offsets], axis=-1)
    q = pseudo_angle_array(libm.cos(angles), libm.sin(angles))
    q = np.where(angles >= math.pi, q + 4.0, np.where(angles < -math.pi, q - 4.0, q))
    return np.ascontiguousarray(q, dtype=np.float64)


CONE_SCALE = 4096
"""Length of the integer rays of ``behind_cones`` (their direction is within 2e-4 rad)."""
CONE_MARGIN = 0.01
"""Radians between a sector's reach and the cone's edge (far above the rays' rounding)."""
NO_CONE = np.zeros((8, 5), np.int64)
"""``behind_cones`` that drop nothing."""


def behind_cones(sector_lo: np.ndarray, sector_hi: np.ndarray, offset_bound: float
                 ) -> np.ndarray:
    """(8, 5) int64: per heading k (angle k pi / 4), the integer rays a, b (ax, ay, bx, by,
    ``CONE_SCALE`` long) and ``union`` of the cone behind the observer that no sector can
    reach, with sectors at ``sector_lo``, ``sector_hi`` radians from the heading, each turned
    by at most ``offset_bound`` radians: from a, counter-clockwise, to b, ``CONE_MARGIN``
    inside the reach. An offset d is in it when cross(a, d) > 0 and cross(b, d) < 0 (or,
    with union = 1, a cone wider than pi); all zeros (``NO_CONE``) when the sectors may
    reach all round."""
    reach_hi = float(np.max(sector_hi)) + offset_bound + CONE_MARGIN
    reach_lo = float(np.min(sector_lo)) - offset_bound - CONE_MARGIN
    width = reach_lo + 2.0 * math.pi - reach_hi
    if width <= 2.0 * CONE_MARGIN:
        return NO_CONE.copy()
    cones = np.zeros((8, 5), np.int64)
    for k in range(8):
        a = k * math.pi / 4.0 + reach_hi
        b = k * math.pi / 4.0 + reach_lo + 2.0 * math.pi
        cones[k] = (round(CONE_SCALE * math.cos(a)), round(CONE_SCALE * math.sin(a)),
                    round(CONE_SCALE * math.cos(b)), round(CONE_SCALE * math.sin(b)),
                    int(width > math.pi))
    return cones


def pseudo_angle_array(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``pseudo_angle`` over arrays, with the same IEEE operations (so the same bits)."""
    p = y / (np.abs(x) + np.abs(y))
    q = np.where(x >= 0.0, p, np.copysign(2.0, y) - p)
    return np.where(q >= 2.0, q - 4.0, q)
