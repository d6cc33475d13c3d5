"""Simultaneous moves: kernels.resolve_moves against the reference, and through the Swarm."""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref
from conftest import FAST, MAX_U64, cells
from hypothesis import given
from hypothesis import strategies as st

from swarm_env import MOVES, Swarm, SwarmConfig, cell_grid, grid_moves, kernels

pytestmark = pytest.mark.usefixtures("one_numba_thread")


NO_OBSTACLES = (np.zeros((0, 0), np.uint8), np.int64(0), np.int64(0))
"""The obstacle arguments of the move kernels for a world without obstacles."""

def kernel_moves(x: np.ndarray, y: np.ndarray, actions: np.ndarray, active: np.ndarray,
                 present: np.ndarray, arena: tuple[int, int] | None, key: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """kernels.resolve_moves with the occupancy of the present agents, as the core calls it."""
    n = len(x)
    bits = np.int64(kernels.table_bits(n))
    keys, values = kernels.build_occupancy(x, y, present, bits)
    new_x, new_y = np.empty(n, np.int64), np.empty(n, np.int64)
    moved, blocked = np.empty(n, bool), np.empty(n, bool)
    aw, ah = (np.int64(arena[0]), np.int64(arena[1])) if arena else (np.int64(-1), np.int64(-1))
    kernels.resolve_moves(x, y, actions.astype(np.int64), active, keys, values, bits, MOVES,
                          aw, ah, *NO_OBSTACLES, np.uint64(key), new_x, new_y, moved, blocked)
    return new_x, new_y, moved, blocked


def assert_matches_reference(x, y, actions, active, present, arena, key) -> None:
    got = kernel_moves(x, y, actions, active, present, arena, key)
    want = ref.resolve_moves(x, y, actions, active, present, arena, key)
    for name, g, w in zip(("new_x", "new_y", "moved", "blocked"), got, want):
        assert g.tolist() == list(w), name


def walled_layout(layout: tuple[np.ndarray, np.ndarray, int], walled: bool, data: st.DataObject
                  ) -> tuple[np.ndarray, np.ndarray, tuple[int, int] | None, np.ndarray]:
    """(x, y, arena, actions) of a drawn layout, moved into a square arena if walled."""
    x, y, side = layout
    if walled:
        x, y = x - x.min(), y - y.min()
    actions = np.array(data.draw(st.lists(st.integers(0, 8), min_size=len(x),
                                          max_size=len(x))))
    return x, y, ((side, side) if walled else None), actions


@FAST
@given(cells(min_agents=1, max_agents=60, max_side=12), st.data(), st.integers(0, MAX_U64),
       st.booleans())
def test_resolve_moves_matches_reference(layout, data, key: int, walled: bool) -> None:
    x, y, arena, actions = walled_layout(layout, walled, data)
    n = len(x)
    present = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    present |= np.arange(n) % 4 != 0
    active = present & np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    active |= present & (np.arange(n) % 2 == 0)
    assert_matches_reference(x, y, actions, active, present, arena, key)


def brute_nearest_sq(x: np.ndarray, y: np.ndarray, r2: int) -> np.ndarray:
    """(N,) int64: squared distance to the nearest other agent with d2 <= r2, -1 if none."""
    d2 = (x[:, None] - x[None, :]) ** 2 + (y[:, None] - y[None, :]) ** 2
    d2[np.arange(len(x)), np.arange(len(x))] = r2 + 1
    best = d2.min(axis=1)
    return np.where(best <= r2, best, -1).astype(np.int64)


@FAST
@given(cells(min_agents=1, max_agents=80, max_side=12), st.data(), st.integers(0, MAX_U64),
       st.booleans(), st.sampled_from([(0, 0), (1, 0), (0, 2), (2, 1), (4, 7), (6, 6)]),
       st.sampled_from([-1, 0, 2, 7, 8, 9, 40]))
def test_moves_on_the_dense_grid_match_the_hash_tables(layout, data, key: int, walled: bool,
                                                        shifts: tuple[int, int],
                                                        nearest_r2: int) -> None:
    """grid_moves (the core's path when no dormant agent occupies a cell) == resolve_moves,
    whatever the cell shape, in crowds where many agents contest the same cells, and
    whatever is known of the nearest neighbours (nearest_r2 -1: nothing; < 8: agents with
    no neighbour that close must still check the grid; >= 8: they skip it)."""
    x, y, arena, actions = walled_layout(layout, walled, data)
    active = np.ones(len(x), bool)
    want = kernel_moves(x, y, actions, active, active, arena, key)
    got = grid_moves_of(x, y, actions, arena, key, shifts, nearest_r2)
    for name, g, w in zip(("new_x", "new_y", "moved", "blocked"), got, want):
        assert g.tolist() == w.tolist(), name


def grid_moves_of(x: np.ndarray, y: np.ndarray, actions: np.ndarray,
                  arena: tuple[int, int] | None, key: int, shifts: tuple[int, int],
                  nearest_r2: int) -> list[np.ndarray]:
    """grid_moves.resolve_moves_on_grid for all agents active, on a dense grid of these
    cell shifts, told the true nearest neighbours within nearest_r2 (-1: nothing)."""
    n = len(x)
    active = np.ones(n, bool)
    nearest = brute_nearest_sq(x, y, max(nearest_r2, 0))
    sx, sy = np.int64(shifts[0]), np.int64(shifts[1])
    min_cx, min_cy, max_cx, max_cy, _ = cell_grid.bounding_cells(x, y, active, sx, sy)
    width, height = max_cx - min_cx + 1, max_cy - min_cy + 1
    starts, ids, xs, ys = cell_grid.build_dense_grid(x, y, active, sx, sy, min_cx, min_cy,
                                                     width, height)
    got = [np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, bool), np.empty(n, bool)]
    aw, ah = (np.int64(arena[0]), np.int64(arena[1])) if arena else (np.int64(-1), np.int64(-1))
    grid_moves.resolve_moves_on_grid.serial(
        x, y, actions.astype(np.int64), active, starts, xs, ys, ids, sx, sy, min_cx, min_cy,
        width, height, MOVES, aw, ah, *NO_OBSTACLES, np.uint64(key), nearest,
        np.int64(nearest_r2), *got)
    return got


@pytest.mark.parametrize("nearest_r2", [-1, 4, 8, 40])
def test_grid_moves_of_two_agents_two_cells_apart(nearest_r2: int) -> None:
    """Every pair of agents within two cells of each other (squared distance <= 8: each
    could take or contest the other's target) and every pair of actions: the grid's moves,
    which skip the grid for agents with no neighbour that close, == the hash tables'."""
    offsets = [(dx, dy) for dx in range(-2, 3) for dy in range(-2, 3) if (dx, dy) != (0, 0)]
    for dx, dy in offsets:
        x = np.array([5, 5 + dx], np.int64)
        y = np.array([5, 5 + dy], np.int64)
        for a in range(9):
            for b in range(9):
                actions = np.array([a, b])
                want = kernel_moves(x, y, actions, np.ones(2, bool), np.ones(2, bool), None,
                                    12345)
                got = grid_moves_of(x, y, actions, None, 12345, (4, 4), nearest_r2)
                for name, g, w in zip(("new_x", "new_y", "moved", "blocked"), got, want):
                    assert g.tolist() == w.tolist(), (name, dx, dy, a, b)


@FAST
@given(st.integers(0, MAX_U64), st.integers(2, 8))
def test_contested_cell_goes_to_lowest_priority(key: int, k: int) -> None:
    """k agents around a free centre cell all move into it: exactly one gets it."""
    ring = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)][:k]
    x = np.array([p[0] for p in ring], np.int64)
    y = np.array([p[1] for p in ring], np.int64)
    # Action towards the centre: the opposite direction of the offset.
    actions = np.array([1 + (ring.index(p) + 4) % 8 for p in ring])
    on = np.ones(k, bool)
    new_x, new_y, moved, blocked = kernel_moves(x, y, actions, on, on, None, key)
    assert moved.sum() == 1 and blocked.sum() == k - 1
    winner = int(np.flatnonzero(moved)[0])
    assert (new_x[winner], new_y[winner]) == (0, 0)
    assert winner == min(range(k), key=lambda i: (ref.agent_priority(key, i), i))
    losers = ~moved
    assert (new_x[losers] == x[losers]).all() and (new_y[losers] == y[losers]).all()


def test_contested_cell_winner_is_random() -> None:
    """Over many keys, each of two claimants wins about half the time."""
    x, y = np.array([0, 2], np.int64), np.array([0, 0], np.int64)
    on = np.ones(2, bool)
    wins = sum(int(kernel_moves(x, y, np.array([1, 5]), on, on, None, ref.splitmix64(k))[2][0])
               for k in range(400))
    assert 140 < wins < 260  # binomial(400, 0.5): mean 200, sd 10


def test_moving_into_vacated_cell_is_blocked() -> None:
    """A train: 0 follows 1 east, 1 moves east into a free cell. 0 is blocked (SPEC)."""
    x, y = np.array([0, 1], np.int64), np.zeros(2, np.int64)
    on = np.ones(2, bool)
    new_x, _, moved, blocked = kernel_moves(x, y, np.array([1, 1]), on, on, None, 7)
    assert new_x.tolist() == [0, 2] and moved.tolist() == [False, True]
    assert blocked.tolist() == [True, False]
    # A swap: both blocked.
    new_x, _, moved, blocked = kernel_moves(x, y, np.array([1, 5]), on, on, None, 7)
    assert new_x.tolist() == [0, 1] and blocked.tolist() == [True, True]


def test_dormant_blocks_and_dead_do_not() -> None:
    """Cells of present (dormant) agents block; cells of absent (dead) agents do not."""
    x, y = np.array([0, 1, 0], np.int64), np.array([0, 0, 1], np.int64)
    present = np.array([True, True, False])
    active = np.array([True, False, False])
    _, _, moved, blocked = kernel_moves(x, y, np.array([1, 8, 8]), active, present, None, 1)
    assert blocked.tolist() == [True, False, False] and not moved.any()
    _, new_y, moved, _ = kernel_moves(x, y, np.array([3, 0, 0]), active, present, None, 1)
    assert moved.tolist() == [True, False, False] and new_y[0] == 1


def test_arena_walls_block() -> None:
    x, y = np.array([0, 2, 1], np.int64), np.array([0, 2, 1], np.int64)
    on = np.ones(3, bool)
    # Corner agents push outwards; the centre one moves freely.
    new_x, new_y, moved, blocked = kernel_moves(x, y, np.array([6, 2, 1]), on, on, (3, 3), 5)
    assert blocked.tolist() == [True, True, False] and moved.tolist() == [False, False, True]
    assert (new_x.tolist(), new_y.tolist()) == ([0, 2, 2], [0, 2, 1])
    for a in range(1, 9):
        _, _, _, blocked = kernel_moves(np.array([0], np.int64), np.array([0], np.int64),
                                        np.array([a]), on[:1], on[:1], (1, 1), 5)
        assert blocked.tolist() == [True]


# -- through the Swarm ----------------------------------------------------------------------
def test_swarm_train_swap_and_contest() -> None:
    positions = [[0, 0], [1, 0],      # a train going east
                 [10, 0], [11, 0],    # a swap
                 [20, 0], [22, 0]]    # two claimants of (21, 0)
    swarm = Swarm(SwarmConfig(n_agents=6, max_steps=3))
    swarm.reset(seed=0, options={"positions": positions})
    *_, info = swarm.step(np.array([1, 1, 1, 5, 1, 5]))
    assert info["moved"].tolist()[:4] == [False, True, False, False]
    assert info["blocked"].tolist()[:4] == [True, False, True, True]
    assert info["moved"][4:].sum() == 1 and info["blocked"][4:].sum() == 1
    pos = swarm.positions
    assert pos[:4].tolist() == [[0, 0], [2, 0], [10, 0], [11, 0]]
    assert [21, 0] in pos[4:].tolist()
    assert swarm.metrics().blocked_moves == 4


@FAST
@given(cells(min_agents=2, max_agents=40, max_side=8), st.integers(0, 2**32 - 1),
       st.booleans())
def test_swarm_step_consistent_with_rule(layout, seed: int, walled: bool) -> None:
    """Every outcome of Swarm.step is what the SPEC rule allows for some priority order:
    blocked exactly for occupied/outside targets and contest losers, one winner per cell."""
    x, y, side = layout
    n = len(x)
    if walled:
        x, y = x - x.min(), y - y.min()
    arena = (side, side) if walled else None
    swarm = Swarm(SwarmConfig(n_agents=n, max_steps=5, arena=arena))
    swarm.reset(seed=seed, options={"positions": np.stack([x, y], 1)})
    rng = np.random.default_rng(seed)
    while not swarm.done:
        before = swarm.positions
        actions = rng.integers(0, 9, n)
        _, _, _, _, info = swarm.step(actions)
        after = swarm.positions
        occupied = {tuple(p) for p in before.tolist()}
        claims: dict[tuple[int, int], list[int]] = {}
        for i in range(n):
            target = tuple((before[i] + MOVES[actions[i]]).tolist())
            if actions[i] == 0:
                assert not info["moved"][i] and not info["blocked"][i]
            elif target in occupied or not ref.in_arena(target, arena):
                assert info["blocked"][i] and tuple(after[i]) == tuple(before[i])
            else:
                claims.setdefault(target, []).append(i)
        for target, who in claims.items():
            winners = [i for i in who if info["moved"][i]]
            assert len(winners) == 1
            assert tuple(after[winners[0]]) == target
            assert all(info["blocked"][i] and tuple(after[i]) == tuple(before[i])
                       for i in who if i != winners[0])
