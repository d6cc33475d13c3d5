"""Coverage stamped on threads, in bands of the start-of-step grid's rows of cells."""

from __future__ import annotations

import copy

import numba
import numpy as np
import pytest

from swarm_env import cell_grid, coverage
from swarm_env.coverage import BAND_GAP, SweptArea, band_edges, band_starts
from swarm_env.directions import MOVES


def _grid(x: np.ndarray, y: np.ndarray, shift_x: int, shift_y: int) -> tuple:
    """(min_cx, min_cy, width, height, starts, ids) of the dense grid over every agent."""
    member = np.ones(x.shape[0], dtype=bool)
    min_cx, min_cy, max_cx, max_cy, _ = cell_grid.bounding_cells(
        x, y, member, np.int64(shift_x), np.int64(shift_y))
    width, height = int(max_cx - min_cx + 1), int(max_cy - min_cy + 1)
    starts, ids, _, _ = cell_grid.build_dense_grid(
        x, y, member, np.int64(shift_x), np.int64(shift_y), min_cx, min_cy, np.int64(width),
        np.int64(height))
    return int(min_cx), int(min_cy), width, height, starts, ids


@pytest.mark.parametrize("shift_y", [3, 5, 7])
@pytest.mark.parametrize("reach", [1, 15, 40])
def test_bands_of_one_round_stamp_disjoint_tile_rows(shift_y: int, reach: int) -> None:
    """The bands partition the grid's members in whole rows of cells, and two bands with one
    between them, whose agents start anywhere in their rows and move a cell, stamp (``reach``
    cells around) tile rows no other band of their round does."""
    rng = np.random.default_rng(shift_y * 100 + reach)
    x = rng.integers(-300, 300, size=3000)
    y = rng.integers(-517, 383, size=3000)  # the grid's origin below 0, off the rows' edges
    _, min_cy, width, height, starts, ids = _grid(x, y, max(0, shift_y - 3), shift_y)
    bands = band_starts(starts, width, height, shift_y, reach)
    members = ids[:starts[-1]]
    assert bands[0] == 0 and bands[-1] == members.size and (np.diff(bands) >= 0).all()
    row_of = (y[members] >> shift_y) - min_cy
    rows = []  # each band's rows of cells [first, last]
    for b in range(bands.size - 1):
        band_rows = row_of[bands[b]:bands[b + 1]]
        first = int(np.flatnonzero(starts[::width] <= bands[b])[-1])
        last = int(np.flatnonzero(starts[::width] < bands[b + 1])[-1]) if band_rows.size else first
        assert (band_rows >= first).all() and (band_rows <= last).all()
        rows.append((first, last))
    edges = band_edges(min_cy, height, shift_y, reach)
    assert edges.size == bands.size
    for b, (first, last) in enumerate(rows):
        assert edges[b] == (first + min_cy) << shift_y
        assert (y[members[bands[b]:bands[b + 1]]] < edges[b + 1]).all()
    for b in range(len(rows) - 2):
        # what the kernel stamps of band b: agents at y in [edges[b] - 1, edges[b + 1]]
        hi_a = edges[b + 1] + reach
        lo_c = edges[b + 2] - 1 - reach
        assert hi_a >> 3 < lo_c >> 3, (b, rows[b], rows[b + 2])


def test_band_height_leaves_a_tile_between_the_stamps() -> None:
    """A band is the fewest whole rows of cells at least 2 reach + 2 + a tile tall."""
    starts = np.arange(0, 101, dtype=np.int64)  # 100 rows of one cell, one member each
    for shift_y, reach, rows in ((7, 15, 1), (3, 15, 5), (4, 15, 3), (0, 1, 12), (3, 16, 6)):
        bands = band_starts(starts, 1, 100, shift_y, reach)
        assert (np.diff(bands)[:-1] == rows).all(), (shift_y, reach)
        assert rows << shift_y >= 2 * reach + 2 + BAND_GAP > (rows - 1) << shift_y


def _moved_swarm(seed: int, n: int, side: int, n_woke: int) -> tuple:
    """A swept area holding n agents' discs at their start cells, then each agent's random
    move of one cell (or none) and n_woke agents appearing elsewhere, reserved (odd seeds:
    in a walled arena; even ones: unbounded, around the origin)."""
    rng = np.random.default_rng(seed)
    origin = 0 if seed % 2 else -side // 2  # unbounded: cells below 0 too
    x0 = rng.integers(0, side, size=n + n_woke) + origin
    y0 = rng.integers(0, side, size=n + n_woke) + origin
    on_grid = np.arange(n + n_woke) < n
    actions = rng.integers(0, 9, size=n + n_woke).astype(np.int64)
    x = x0 + MOVES[actions, 0]
    y = y0 + MOVES[actions, 1]
    moved = (actions > 0) & (rng.random(n + n_woke) < 0.9)
    x, y = np.where(moved, x, x0), np.where(moved, y, y0)
    active = on_grid & (rng.random(n + n_woke) < 0.97)  # a few died this step: no stamp
    woke = ~on_grid
    active |= woke
    area = SweptArea(15.0, arena=(side, side) if seed % 2 else None)
    area.add(x0, y0, on_grid)
    area.reserve(x, y, np.ones(n + n_woke, dtype=bool))
    return x0, y0, x, y, on_grid, woke, moved, active, actions, area


@pytest.mark.parametrize(("seed", "shape"), [(0, (4, 7)), (1, (4, 7)), (2, (4, 7)),
                                            (3, (6, 7)), (4, (8, 8))])
def test_banded_stamps_give_the_stamps_in_turn(seed: int, shape: tuple[int, int]) -> None:
    """``add_step_bands`` (threaded where numba has two threads) sets the same bits and counts
    the same newly swept cells as ``add_step`` over the grid's members then those that woke,
    on the sensor's cells and on coarser ones (``cell_grid.shift_ladder``)."""
    x0, y0, x, y, on_grid, woke, moved, active, actions, area = _moved_swarm(
        seed, 4000, 1400, 25)
    shift_x, shift_y = shape
    grid = _grid(x0[on_grid], y0[on_grid], shift_x, shift_y)
    _, _, width, height, starts, ids = grid
    assert band_starts(starts, width, height, shift_y, area.reach).size - 1 >= 6  # 3 a round
    members = ids[:starts[-1]]
    in_turn, banded = area, copy.deepcopy(area)
    saved = numba.get_num_threads()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    try:
        got = banded.add_step_bands(x, y, grid, shift_y, woke, moved, active, actions)
    finally:
        numba.set_num_threads(saved)
    order = np.concatenate([members, np.flatnonzero(woke)])
    want = in_turn.add_step(x, y, order, woke, moved, active, actions)
    assert got == want > 0
    assert banded.total == in_turn.total
    np.testing.assert_array_equal(banded._bitmap.words, in_turn._bitmap.words)


def test_an_agent_beyond_its_band_is_stamped_after_the_bands() -> None:
    """An agent of the grid that now stands more than a cell beyond its band's rows (a state
    changed by hand) is left out of the parallel rounds, marked late, and stamped in turn
    after them: the same bits and count as ``add_step``."""
    x0, y0, x, y, _, woke, moved, active, actions, area = _moved_swarm(3, 4000, 1400, 0)
    shift_y = 7
    grid = _grid(x0, y0, 4, shift_y)
    _, min_cy, width, height, starts, ids = grid
    moved[:] = True
    active[:] = True
    actions[:] = np.where(actions == 0, 1, actions)
    far = np.array([5, 77, 1234, 3999])
    y = y.copy()
    y[far] = y0[far] + np.array([300, -300, 2, -2])  # two cells off for the last two
    area.reserve(x, y, np.ones(x.shape[0], dtype=bool))
    in_turn, banded = area, copy.deepcopy(area)
    bands = band_starts(starts, width, height, shift_y, area.reach)
    edges = band_edges(min_cy, height, shift_y, area.reach)
    late = np.zeros(x.shape[0], dtype=bool)
    st = area._stamps
    words = banded._bitmap.words.copy()
    held = banded._bitmap.tiles
    coverage.stamp_step_bands(words, held[0], held[1], x, y, ids, bands, edges, late, woke,
                              moved, active, actions, st.starts, st.tile_dx, st.tile_dy,
                              st.masks)
    band_of = np.searchsorted(edges, y0, side="right") - 1  # each agent's band, by start y
    beyond = (y < edges[band_of] - 1) | (y > edges[band_of + 1])
    assert beyond[far[:2]].all() and late.tolist() == beyond.tolist()
    got = banded.add_step_bands(x, y, grid, shift_y, woke, moved, active, actions)
    want = in_turn.add_step(x, y, ids[:starts[-1]], woke, moved, active, actions)
    assert got == want > 0
    np.testing.assert_array_equal(banded._bitmap.words, in_turn._bitmap.words)
