"""The sensor net's coverage: the union of discs around the agents, counted in cells.

Each agent covers the cells whose centres are within ``radius`` of its own
(SPEC.md: radius 15 inches, half the desired spacing); in a walled arena only
cells inside the arena count.

``SweptArea`` keeps a bitmap of every cell covered at any step so far, one bit a cell
in tiles of 8 x 8 cells (one uint64 a tile, bit ``8 * row + column``). Every active
agent's disc is in it, so an agent that moves one cell adds only the crescent its move
uncovers (``arrival_offsets``: 31 to 43 of the 709 cells of a disc of radius 15, in 5 to
8 tiles), and only an agent that appears (at reset, on waking) stamps a whole disc. The
stamps are precomputed per kind of arrival and position within a tile as (tile offset,
bit mask) pairs (``TileStamps``), so a stamp is a few word operations. Cells outside
the arena are set when a tile is made, so they are never counted. The bitmap grows with
the bounding box of the area swept (at most ``MAX_BITMAP_CELLS`` cells), so a swarm
spread very far apart needs ``track_coverage=False``.

A large swarm on threads (``stamps_in_bands``) stamps its step's arrivals in bands of the
start-of-step grid's rows of cells (``band_starts``), each band tall enough that two bands
with one between them write disjoint words: the even bands in parallel, then the odd ones
(``stamp_step_bands``), then, in turn, those that woke and any agent that stands more than a
cell beyond its band (none, unless a state was changed by hand). The bitmap and the count
are the same as stamping in turn: a cell is swept or not whatever the order, and the count
is of the cells that were not.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.core import config
from numba.extending import intrinsic

from .cell_grid import bounding_cells
from .directions import MOVES
from .parallel import threaded_njit, use_parallel

MAX_BITMAP_CELLS = 2**33
"""Largest bitmap coverage will allocate, in cells (one bit each): 1 GiB."""

TILE = 8
"""Cells a tile is wide and tall (a tile is one uint64)."""
_SHIFT = 3  # log2(TILE)
_BIAS = 1 << 20  # keeps tile offsets non-negative inside tile_stamps' keys
_UNBOUNDED = (-(2**62), -(2**62), 2**62, 2**62)


class CoverageError(ValueError, MemoryError):
    """The agents are spread too far apart for the coverage bitmap."""


def _clip_box(arena: tuple[int, int] | None) -> tuple[int, int, int, int]:
    """(lo_x, lo_y, hi_x, hi_y), hi exclusive: the cells that can be covered."""
    return _UNBOUNDED if arena is None else (0, 0, arena[0], arena[1])


def _refuse(width: int, height: int) -> CoverageError:
    return CoverageError(
        f"coverage would need a {width} x {height} cell bitmap ({width * height / 2**33:.1f} "
        f"GiB > {MAX_BITMAP_CELLS / 2**33:.0f} GiB): the agents are spread too far apart; set "
        "track_coverage=False (SwarmConfig) to run without coverage metrics")


def disc_offsets(radius: float) -> np.ndarray:
    """(K, 2) int64: the cell offsets (dx, dy) with dx**2 + dy**2 <= radius**2."""
    r = int(np.floor(radius))
    d = np.arange(-r, r + 1, dtype=np.int64)
    dx, dy = np.meshgrid(d, d, indexing="xy")
    inside = dx * dx + dy * dy <= radius * radius
    return np.stack([dx[inside], dy[inside]], axis=1)


def arrival_offsets(disc: np.ndarray, moves: np.ndarray = MOVES) -> list[np.ndarray]:
    """The cells an agent newly covers when it arrives at a cell, by how it came there:
    one (K_k, 2) int64 array of offsets per kind k.

    Kind 0 (it appeared there: placed or woke) is the whole ``disc``; kind k >= 1 (it
    moved by ``moves[k]``) the disc's offsets o whose cell was outside the disc around
    the cell it came from (o + moves[k] not in the disc).
    """
    inside = {(int(dx), int(dy)) for dx, dy in disc}
    kinds = [np.asarray(disc, dtype=np.int64).reshape(-1, 2)]
    for dx, dy in moves[1:]:
        kinds.append(np.array([o for o in kinds[0].tolist()
                               if (o[0] + int(dx), o[1] + int(dy)) not in inside],
                              dtype=np.int64).reshape(-1, 2))
    return kinds


@dataclass(frozen=True)
class TileStamps:
    """Per kind of arrival k and position (sx, sy) in its tile (g = 64 k + 8 sy + sx), the
    words ``starts[g]:starts[g + 1]`` to set: tile offsets ``tile_dx``, ``tile_dy`` (E,)
    int64 from the agent's tile and bit masks ``masks`` (E,) uint64."""

    starts: np.ndarray
    tile_dx: np.ndarray
    tile_dy: np.ndarray
    masks: np.ndarray
    reach: int
    """The largest |offset| of a stamped cell, in cells."""


def tile_stamps(kinds: list[np.ndarray]) -> TileStamps:
    """``TileStamps`` of the offsets of each kind (``arrival_offsets``)."""
    starts = [0]
    tile_dx: list[np.ndarray] = []
    tile_dy: list[np.ndarray] = []
    masks: list[np.ndarray] = []
    for offsets in kinds:
        for sy in range(TILE):
            for sx in range(TILE):
                cx = offsets[:, 0] + sx
                cy = offsets[:, 1] + sy
                tiles = (((cy >> _SHIFT) + _BIAS) << 32) + ((cx >> _SHIFT) + _BIAS)  # a tile
                bits = np.left_shift(np.uint64(1),
                                     ((cy & (TILE - 1)) * TILE + (cx & (TILE - 1))).astype(np.uint64))
                keys, inverse = np.unique(tiles, return_inverse=True)
                word = np.zeros(len(keys), dtype=np.uint64)
                np.bitwise_or.at(word, inverse, bits)
                tile_dy.append((keys >> 32) - _BIAS)
                tile_dx.append((keys & 0xFFFFFFFF) - _BIAS)
                masks.append(word)
                starts.append(starts[-1] + len(keys))
    reach = max((int(np.abs(k).max(initial=0)) for k in kinds), default=0)
    return TileStamps(starts=np.array(starts, dtype=np.int64),
                      tile_dx=np.concatenate(tile_dx).astype(np.int64),
                      tile_dy=np.concatenate(tile_dy).astype(np.int64),
                      masks=np.concatenate(masks), reach=reach)


@functools.lru_cache(maxsize=16)
def _stamps_of_radius(radius: float) -> TileStamps:
    return tile_stamps(arrival_offsets(disc_offsets(radius)))


@functools.lru_cache(maxsize=16)
def _stamps_of_disc(disc_bytes: bytes) -> TileStamps:
    """The whole-disc ``TileStamps`` of a disc given as its (K, 2) int64 offsets' bytes."""
    return tile_stamps([np.frombuffer(disc_bytes, dtype=np.int64).reshape(-1, 2)])


@intrinsic
def _ctpop(typingctx, v):
    """LLVM's population count of a uint64 (one instruction where the CPU has POPCNT)."""
    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.ctpop", [ir.IntType(64)])
        return builder.call(fn, [args[0]])

    return types.int64(types.uint64), codegen


def _swar_popcount(v: np.uint64) -> int:
    """Set bits of a uint64, as plain Python (NUMBA_DISABLE_JIT=1: intrinsics cannot run)."""
    return int(v).bit_count()


_popcount = njit(inline="always")(_swar_popcount) if config.DISABLE_JIT else _ctpop


@njit(cache=True, inline="always")
def _stamp_one(flat, width, tile_x0, tile_y0, xi, yi, k, starts, tile_dx, tile_dy, masks):
    """Set the cells of the ``TileStamps`` of kind k at (xi, yi) in the flat tiles; returns
    how many bits went from 0 to 1."""
    new = np.int64(0)
    base = ((yi >> 3) - tile_y0) * width + (xi >> 3) - tile_x0
    g = k * 64 + (yi & 7) * 8 + (xi & 7)
    for e in range(starts[g], starts[g + 1]):
        p = np.uint64(base + tile_dy[e] * width + tile_dx[e])  # unsigned: no wraparound
        w = flat[p]
        m = masks[e]
        new += _popcount(m & ~w)
        flat[p] = w | m
    return new


@njit(cache=True)
def stamp_tiles(words, tile_x0, tile_y0, x, y, order, came_by, starts, tile_dx, tile_dy,
                masks):
    """Set the cells each agent i of ``order`` with ``k = came_by[i] >= 0`` newly covers
    (``TileStamps`` of kind k at (x[i], y[i])); agents with came_by < 0 stamp nothing. Any
    order gives the same bits; one that visits neighbours together reads fewer cache lines.

    ``words``: (TH, TW) uint64, tile (r, c) covering cells x in 8 (tile_x0 + c) .. + 7,
    y in 8 (tile_y0 + r) .. + 7; it must hold every stamped tile. Returns the number of
    bits that went from 0 to 1.
    """
    width = words.shape[1]
    flat = words.reshape(-1)
    new = np.int64(0)
    for u in range(order.shape[0]):
        i = order[u]
        k = came_by[i]
        if k >= 0:
            new += _stamp_one(flat, width, tile_x0, tile_y0, x[i], y[i], k, starts, tile_dx,
                              tile_dy, masks)
    return new


@njit(cache=True)
def stamp_step(words, tile_x0, tile_y0, x, y, order, woke, moved, active, actions, starts,
               tile_dx, tile_dy, masks):
    """``stamp_tiles`` of one step's arrivals, each agent's kind taken in the same pass (no
    ``came_by`` array): 0 (its whole disc) for an agent that woke, its action 1..8 (the
    crescent) for an active agent that moved, nothing for the others."""
    width = words.shape[1]
    flat = words.reshape(-1)
    new = np.int64(0)
    for u in range(order.shape[0]):
        i = order[u]
        k = 0 if woke[i] else (actions[i] if moved[i] and active[i] else -1)
        if k >= 0:
            new += _stamp_one(flat, width, tile_x0, tile_y0, x[i], y[i], k, starts, tile_dx,
                              tile_dy, masks)
    return new


BAND_GAP = 8
"""Cells between the stamps of two bands stamped at once (``band_starts``): a tile's height,
so that no tile row holds cells of both."""
BANDS_MIN_AGENTS = 10_000
"""Smallest N whose steps stamp on threads (``stamps_in_bands``). On a 2-core AMD EPYC
(Zen 3, AVX2, no AVX-512; ``imperfect`` as it comes, 2 threads) the banded stamps took
0.80, 0.72, 0.75 and 0.74 x the serial stamps' time at 2,000, 10,000, 100,000 and 1,000,000
agents (a captured step's arguments), and the whole step 1.02-1.05, 0.983, 0.964 and 0.926 x
(with and without, alternating chunks in one process)."""


def stamps_in_bands(n_agents: int) -> bool:
    """Whether a step of ``n_agents`` stamps its arrivals on threads (``stamp_step_bands``):
    ``parallel.use_parallel`` from ``BANDS_MIN_AGENTS``."""
    return use_parallel(n_agents, BANDS_MIN_AGENTS)


def band_rows(shift_y: int, reach: int) -> int:
    """Rows of cells (2**shift_y inches tall) a band spans: the fewest at least ``2 reach + 2
    + BAND_GAP`` cells tall, so that two bands with one between them, whose agents stand at
    most a cell beyond their rows, stamp (``reach`` cells around) disjoint tile rows."""
    return max(1, -(-(2 * reach + 2 + BAND_GAP) >> shift_y))  # ceil


def _band_first_rows(height: int, shift_y: int, reach: int) -> np.ndarray:
    """(B + 1,) int64: the first row of each band of ``band_rows`` rows of a grid ``height``
    rows tall, then ``height``."""
    return np.append(np.arange(0, height, band_rows(shift_y, reach), dtype=np.int64), height)


def band_starts(starts: np.ndarray, width: int, height: int, shift_y: int,
                reach: int) -> np.ndarray:
    """(B + 1,) int64: where each band of ``band_rows`` rows of a dense grid's cells begins in
    its ids (the last entry: the members' count)."""
    cells = _band_first_rows(height, shift_y, reach) * width
    return np.ascontiguousarray(starts[cells], dtype=np.int64)


def band_edges(min_cy: int, height: int, shift_y: int, reach: int) -> np.ndarray:
    """(B + 1,) int64: the y (inches) where each band of ``band_starts`` begins (the last
    entry: where the grid's rows end); band b's rows hold y in [edges[b], edges[b + 1])."""
    rows = _band_first_rows(height, shift_y, reach)
    return np.ascontiguousarray((rows + min_cy) << shift_y, dtype=np.int64)


def _stamp_step_bands(words, tile_x0, tile_y0, x, y, members, bands, edges, late, woke, moved,
                      active, actions, starts, tile_dx, tile_dy, masks):
    """``stamp_step`` of the agents ``members[bands[b]:bands[b + 1]]`` of each band b
    (``band_starts``, ``band_edges``), in two rounds, even bands then odd ones, the bands of
    a round in parallel (they write disjoint words). An agent that now stands more than a
    cell beyond its band's rows (no move does that; a state changed by hand might) is not
    stamped but marked in ``late`` (N,) bool, for the caller to stamp in turn. Returns the
    bits that went from 0 to 1: their number does not depend on the order of the stamps."""
    width = words.shape[1]
    flat = words.reshape(-1)
    n_bands = bands.shape[0] - 1
    new = np.int64(0)
    for parity in range(2):
        for j in prange((n_bands - parity + 1) // 2):
            b = 2 * j + parity
            lo = edges[b] - 1
            hi = edges[b + 1]  # inclusive: one cell past the band's last y
            band_new = np.int64(0)
            for u in range(bands[b], bands[b + 1]):
                i = members[u]
                k = 0 if woke[i] else (actions[i] if moved[i] and active[i] else -1)
                if k >= 0:
                    if y[i] < lo or y[i] > hi:
                        late[i] = True
                    else:
                        band_new += _stamp_one(flat, width, tile_x0, tile_y0, x[i], y[i], k,
                                               starts, tile_dx, tile_dy, masks)
            new += band_new
    return new


stamp_step_bands = threaded_njit(_stamp_step_bands)


@njit(cache=True)
def arrival_bounds(x, y, present, moved, dormant, activation, t_next):
    """(min_x, min_y, max_x, max_y, count) of the cells of the agents that will stamp this
    step: present, and moved or waking (dormant with activation <= t_next); count 0: none.
    ``cell_grid.bounding_cells`` of that member mask, without making it."""
    count = 0
    top = np.int64(0x7FFFFFFFFFFFFFFF)
    min_x = min_y = top
    max_x = max_y = -top
    for i in range(x.shape[0]):  # selects, not branches: the compiler vectorises this loop
        m = present[i] & (moved[i] | (dormant[i] & (activation[i] <= t_next)))
        min_x = min(min_x, x[i] if m else top)
        max_x = max(max_x, x[i] if m else -top)
        min_y = min(min_y, y[i] if m else top)
        max_y = max(max_y, y[i] if m else -top)
        count += np.int64(m)
    return min_x, min_y, max_x, max_y, count


class _TiledBitmap:
    """Cells as bits in 8 x 8 tiles over a box of whole tiles; the cells outside the clip
    box are set from the start (so stamping never counts them)."""

    def __init__(self, clip: tuple[int, int, int, int]) -> None:
        self.clip = clip
        self.words = np.zeros((0, 0), dtype=np.uint64)
        self.tiles = (0, 0, 0, 0)  # tile box [tx0, tx1) x [ty0, ty1)

    def holds(self, tiles: tuple[int, int, int, int]) -> bool:
        held = self.tiles
        return bool(self.words.size) and (tiles[0] >= held[0] and tiles[1] >= held[1]
                                          and tiles[2] <= held[2] and tiles[3] <= held[3])

    def grow(self, tiles: tuple[int, int, int, int]) -> None:
        """Make the bitmap hold this tile box (and what it held)."""
        tx0, ty0 = tiles[0], tiles[1]
        grown = self._outside_words(tiles)
        if self.words.size:
            ox, oy = self.tiles[0] - tx0, self.tiles[1] - ty0
            height, width = self.words.shape
            grown[oy:oy + height, ox:ox + width] = self.words
        self.words = grown
        self.tiles = tiles

    def _outside_words(self, tiles: tuple[int, int, int, int]) -> np.ndarray:
        """(TH, TW) uint64 of the tile box: the bits of the cells outside the clip box set
        (a tile's word is the rows of it outside in y or the columns outside in x)."""
        tx0, ty0, tx1, ty1 = tiles
        lo_x, lo_y, hi_x, hi_y = self.clip
        xs = np.arange(tx0 * TILE, tx1 * TILE, dtype=np.int64).reshape(-1, TILE)
        ys = np.arange(ty0 * TILE, ty1 * TILE, dtype=np.int64).reshape(-1, TILE)
        lane = np.arange(TILE, dtype=np.uint64)
        # Per tile column: the columns outside as one byte, repeated in each of the 8 rows.
        column_bytes = (((xs < lo_x) | (xs >= hi_x)).astype(np.uint64) << lane).sum(axis=1)
        columns = column_bytes.astype(np.uint64) * np.uint64(0x0101010101010101)
        # Per tile row: the whole rows outside (a byte of ones each).
        rows = (((ys < lo_y) | (ys >= hi_y)).astype(np.uint64) * np.uint64(0xFF)
                << (lane * np.uint64(TILE))).sum(axis=1).astype(np.uint64)
        return rows[:, None] | columns[None, :]

    def cells(self, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        """(y1 - y0 + 1, x1 - x0 + 1) bool of the bits of cells x0..x1, y0..y1 (inclusive);
        False outside the bitmap and outside the clip box."""
        out = np.zeros((y1 - y0 + 1, x1 - x0 + 1), dtype=bool)
        if not self.words.size:
            return out
        tx0, ty0, tx1, ty1 = self.tiles
        lo_x = max(x0, tx0 * TILE, self.clip[0])
        lo_y = max(y0, ty0 * TILE, self.clip[1])
        hi_x = min(x1 + 1, tx1 * TILE, self.clip[2])
        hi_y = min(y1 + 1, ty1 * TILE, self.clip[3])
        if lo_x >= hi_x or lo_y >= hi_y:
            return out
        a_x, a_y = lo_x // TILE, lo_y // TILE
        b_x, b_y = -(-hi_x // TILE), -(-hi_y // TILE)
        block = self.words[a_y - ty0:b_y - ty0, a_x - tx0:b_x - tx0]
        bits = _unpack(block)  # (rows, columns) of cells from (a_x * 8, a_y * 8)
        out[lo_y - y0:hi_y - y0, lo_x - x0:hi_x - x0] = bits[
            lo_y - a_y * TILE:hi_y - a_y * TILE, lo_x - a_x * TILE:hi_x - a_x * TILE]
        return out


def _unpack(words: np.ndarray) -> np.ndarray:
    """(h, w) uint64 tiles as (8 h, 8 w) bool cells."""
    h, w = words.shape
    rows = np.ascontiguousarray(words, dtype="<u8").view(np.uint8).reshape(h, w, TILE)
    bits = np.unpackbits(rows, axis=-1, bitorder="little").reshape(h, w, TILE, TILE)
    return bits.transpose(0, 2, 1, 3).reshape(h * TILE, w * TILE).astype(bool)


def _tile_box(x: np.ndarray, y: np.ndarray, member: np.ndarray,
              reach: int) -> tuple[int, int, int, int] | None:
    """Tile box [tx0, tx1) x [ty0, ty1) of every cell within ``reach`` of a member agent
    (a stamp writes whole words, so the tiles of clipped cells must exist too); None if
    there is no member."""
    return _tiles_of(bounding_cells(x, y, member, np.int64(0), np.int64(0)), reach)


def _tiles_of(bounds: tuple[int, int, int, int, int],
              reach: int) -> tuple[int, int, int, int] | None:
    """``_tile_box`` of (min_x, min_y, max_x, max_y, count) cell bounds; None if count 0."""
    min_x, min_y, max_x, max_y, count = bounds
    if count == 0:
        return None
    return ((int(min_x) - reach) >> _SHIFT, (int(min_y) - reach) >> _SHIFT,
            ((int(max_x) + reach) >> _SHIFT) + 1, ((int(max_y) + reach) >> _SHIFT) + 1)


def _cells_of(tiles: tuple[int, int, int, int]) -> int:
    return (tiles[2] - tiles[0]) * (tiles[3] - tiles[1]) * TILE * TILE


def covered_area(x: np.ndarray, y: np.ndarray, member: np.ndarray, disc: np.ndarray,
                 arena: tuple[int, int] | None = None) -> int:
    """Cells covered now: the area of the union of discs around the member agents."""
    disc = np.ascontiguousarray(disc, dtype=np.int64).reshape(-1, 2)
    stamps = _stamps_of_disc(disc.tobytes())
    tiles = _tile_box(x, y, member, stamps.reach)
    if tiles is None:
        return 0
    if _cells_of(tiles) > MAX_BITMAP_CELLS:
        raise _refuse((tiles[2] - tiles[0]) * TILE, (tiles[3] - tiles[1]) * TILE)
    bitmap = _TiledBitmap(_clip_box(arena))
    bitmap.grow(tiles)
    return int(stamp_tiles(bitmap.words, tiles[0], tiles[1], x, y, np.flatnonzero(member),
                           np.where(member, 0, -1).astype(np.int64), stamps.starts,
                           stamps.tile_dx, stamps.tile_dy, stamps.masks))


class SweptArea:
    """Cells covered at any step so far, as a growing bitmap."""

    def __init__(self, radius: float, arena: tuple[int, int] | None = None) -> None:
        self.disc = disc_offsets(radius)
        self._stamps = _stamps_of_radius(float(radius))
        self._clip = _clip_box(arena)
        self._bitmap = _TiledBitmap(self._clip)
        self.total = 0
        """Cells swept so far (square inches)."""

    def swept(self, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        """(y1 - y0 + 1, x1 - x0 + 1) bool: which cells of the box x0..x1, y0..y1 (inclusive)
        were swept so far (row = y - y0)."""
        return self._bitmap.cells(x0, y0, x1, y1)

    def reserve(self, x: np.ndarray, y: np.ndarray, member: np.ndarray) -> None:
        """Grow the bitmap to hold the member agents' discs now (``CoverageError``, and
        nothing changed, if too big), so that stamping them later need not plan
        (``add_arrivals(..., reserved=True)``); the swept cells stay as they are."""
        self._grow_to(_tile_box(x, y, member, self._stamps.reach))

    def reserve_step(self, x: np.ndarray, y: np.ndarray, present: np.ndarray,
                     moved: np.ndarray, dormant: np.ndarray, activation: np.ndarray,
                     t_next: int) -> None:
        """``reserve`` for one step's arrivals at (x, y): the present agents that moved or
        wake at ``t_next`` (dormant, activation <= t_next), in one pass over the agents."""
        bounds = arrival_bounds(x, y, present, moved, dormant, activation, np.int64(t_next))
        self._grow_to(_tiles_of(bounds, self._stamps.reach))

    def add_step(self, x: np.ndarray, y: np.ndarray, order: np.ndarray, woke: np.ndarray,
                 moved: np.ndarray, active: np.ndarray, actions: np.ndarray) -> int:
        """``add_arrivals(x, y, came_by, order, reserved=True)`` of one step after
        ``reserve_step``, came_by taken in the same pass (``stamp_step``); returns the newly
        swept cells."""
        return self._stamp(stamp_step, x, y, order, woke, moved, active, actions)

    def add_step_bands(self, x: np.ndarray, y: np.ndarray, grid: tuple, shift_y: int,
                       woke: np.ndarray, moved: np.ndarray, active: np.ndarray,
                       actions: np.ndarray) -> int:
        """``add_step`` of one step after ``reserve_step``: the agents of the start-of-step
        grid ``grid`` (``cell_grid``'s (min_cx, min_cy, width, height, starts, ids, ...),
        rows of cells 2**shift_y inches tall) stamped on threads in the bands of
        ``band_starts`` (``stamp_step_bands``), then in turn those that woke (on no grid) and
        any that stood more than a cell beyond their band: the same bits and count."""
        _, min_cy, width, height, starts, ids = grid[:6]
        bands = band_starts(starts, int(width), int(height), int(shift_y), self.reach)
        edges = band_edges(int(min_cy), int(height), int(shift_y), self.reach)
        late = np.zeros(x.shape[0], dtype=bool)
        new = self._stamp(stamp_step_bands, x, y, ids, bands, edges, late, woke, moved, active,
                          actions)
        rest = late | woke
        if np.count_nonzero(rest):
            new += self._stamp(stamp_step, x, y, np.flatnonzero(rest), woke, moved, active,
                               actions)
        return new

    @property
    def reach(self) -> int:
        """The largest |offset| of a cell a stamp sets, in cells."""
        return self._stamps.reach

    def add(self, x: np.ndarray, y: np.ndarray, member: np.ndarray) -> int:
        """Stamp the whole discs of the member agents; returns the number of newly swept
        cells."""
        return self.add_arrivals(x, y, np.where(member, 0, -1).astype(np.int64))

    def add_arrivals(self, x: np.ndarray, y: np.ndarray, came_by: np.ndarray,
                     order: np.ndarray | None = None, reserved: bool = False) -> int:
        """Stamp what each agent with ``came_by`` (N,) int64 >= 0 newly covers at (x, y):
        0 its whole disc (it appeared there), k in 1..8 the crescent of its move ``MOVES[k]``
        (its disc at the cell it came from must be stamped already). Agents with
        came_by < 0 stamp nothing. ``order``: (K,) int64 agent indices that include every
        agent with came_by >= 0, best in spatial order (default: all, by index).
        ``reserved``: ``reserve`` was called for (a superset of) these agents at these
        cells, so the bitmap holds them already. Returns the number of newly swept cells."""
        if not reserved:
            member = came_by >= 0
            if not self._bitmap.words.size and not member.any():
                return 0
            self.reserve(x, y, member)
        if order is None:
            order = np.arange(x.shape[0], dtype=np.int64)
        return self._stamp(stamp_tiles, x, y, order, came_by)

    def _stamp(self, kernel: Callable[..., int], x: np.ndarray, y: np.ndarray, order: np.ndarray,
               *kinds: np.ndarray) -> int:
        """Run a stamping kernel (``stamp_tiles``, ``stamp_step`` or ``stamp_step_bands``,
        ``kinds`` its other arguments before the stamps) over the bitmap reserved for it;
        add and return the newly swept cells."""
        if not self._bitmap.words.size:
            return 0
        st = self._stamps
        held = self._bitmap.tiles
        new = int(kernel(self._bitmap.words, held[0], held[1], x, y, order, *kinds, st.starts,
                         st.tile_dx, st.tile_dy, st.masks))
        self.total += new
        return new

    def _grow_to(self, need: tuple[int, int, int, int] | None) -> None:
        """Grow the bitmap to hold the tile box ``need`` (``_plan``; None: no member)."""
        tiles = self._plan(need)
        if tiles is not None:
            self._bitmap.grow(tiles)

    def _plan(self, need: tuple[int, int, int, int] | None
              ) -> tuple[int, int, int, int] | None:
        """The tile box the bitmap must grow to for the tile box ``need`` the stamps need
        (None: it holds them already, or no member)."""
        bitmap = self._bitmap
        if need is None or bitmap.holds(need):
            return None
        if bitmap.words.size:
            held = bitmap.tiles
            need = (min(need[0], held[0]), min(need[1], held[1]),
                    max(need[2], held[2]), max(need[3], held[3]))
        # Grow with a margin (64 cells, or an eighth of the box: a million agents' box
        # grows by half its area, not four-fold), so that a drifting swarm does not
        # reallocate every step, but not beyond the arena's tiles. Near the size limit,
        # the widest margin that fits (half, a quarter, ...), so that a swarm spreading
        # there does not reallocate (seconds, at a gigabyte) whenever an agent goes further.
        mx = max(8, (need[2] - need[0]) // 8)
        my = max(8, (need[3] - need[1]) // 8)
        lo_x, lo_y, hi_x, hi_y = self._clip
        while True:
            roomy = (max(need[0] - mx, min(need[0], lo_x >> _SHIFT)),
                     max(need[1] - my, min(need[1], lo_y >> _SHIFT)),
                     min(need[2] + mx, max(need[2], ((hi_x - 1) >> _SHIFT) + 1)),
                     min(need[3] + my, max(need[3], ((hi_y - 1) >> _SHIFT) + 1)))
            if _cells_of(roomy) <= MAX_BITMAP_CELLS:
                return roomy
            if mx == my == 0:
                raise _refuse((need[2] - need[0]) * TILE, (need[3] - need[1]) * TILE)
            mx, my = mx // 2, my // 2
