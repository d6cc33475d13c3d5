"""Simultaneous moves resolved on the dense cell grid (no hash tables).

The same rule as :func:`swarm_env.kernels.resolve_moves` (SPEC.md,
"Simultaneous moves"), for the common case where the dense grid of
:mod:`swarm_env.cell_grid` holds every agent that occupies a cell (no dormant
ones): a move into a cell occupied at the start of the step, or one the world
forbids (outside the arena, an obstacle: ``layers.cell_blocked``), is blocked;
among the agents moving into the same free cell, the one of lowest
``agent_priority(key, i)`` (then lowest index) gets it. Every agent is
decided on its own, from the grid cells around its target: any rival for that
target stands within one cell of it. Agents near in space are near in the
grid's arrays, so a million-agent step reads memory almost in order, where the
hash tables' slots are scattered over tens of megabytes.

An agent whose nearest occupant is known to stand more than two cells away (squared
distance > 8, from the previous observation's nearest-neighbour pass) can neither find
its target occupied nor meet a rival for it, so only the arena's walls are checked for
it: the grid is read only around the few agents that have a neighbour that close (where
the branches of the full check are unpredictable, they cost more than the check's reads).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .kernels import agent_priority
from .layers import cell_blocked
from .parallel import serial_and_threaded


@njit(cache=True, inline="always")
def _cell_range(lo, hi, shift, origin, size):
    """First and last grid cell (clipped to 0..size - 1) covering coordinates lo..hi."""
    return max((lo >> shift) - origin, np.int64(0)), min((hi >> shift) - origin, size - 1)


def _resolve_moves_on_grid(x, y, actions, active, starts, xs, ys, ids, shift_x, shift_y,
                           min_cx, min_cy, width, height, moves, arena_w, arena_h, obstacles,
                           obstacles_x0, obstacles_y0, key, nearest, nearest_r2, new_x, new_y,
                           moved, blocked):
    """Write new_x, new_y (N,) int64 and moved, blocked (N,) bool for one step.

    ``starts, xs, ys, ids``: ``cell_grid.build_dense_grid`` over the active agents at
    the start of the step, which must be every agent that occupies a cell;
    cells are 2**shift_x inches wide and 2**shift_y tall. The world's own rule for a
    cell (``layers.cell_blocked``: arena_w < 0 unbounded; ``obstacles`` (H, W) uint8 over
    cells obstacles_x0.., obstacles_y0.., (0, 0) for none) is asked for every target.
    ``nearest``: (N,) int64, each active agent's squared distance to its nearest other
    occupant with squared distance <= ``nearest_r2``, -1 if none (``Swarm``'s nearest
    neighbour pass over the same positions); agents farther than two cells from every
    other (nearest > 8, or -1 with nearest_r2 >= 8) skip the grid. All -1 with
    nearest_r2 < 8: nothing known (every agent checks the grid).
    """
    alone_if_none = nearest_r2 >= 8
    for i in prange(x.shape[0]):
        a = actions[i]
        tx = x[i] + moves[a, 0]
        ty = y[i] + moves[a, 1]
        # & and |, not `and` and `or`: no branches on the agents' data but the rare one
        wants = active[i] & (a != 0)
        inside = not cell_blocked(tx, ty, arena_w, arena_h, obstacles, obstacles_x0,
                                  obstacles_y0)
        d2 = nearest[i]
        alone = (d2 > 8) | ((d2 < 0) & alone_if_none)
        go = wants & inside
        if go and not alone:
            go = _free_and_won(i, tx, ty, actions, starts, xs, ys, ids, shift_x, shift_y,
                               min_cx, min_cy, width, height, moves, key)
        new_x[i] = tx if go else x[i]
        new_y[i] = ty if go else y[i]
        moved[i] = go
        blocked[i] = wants & (not go)


@njit(cache=True, inline="always")
def _free_and_won(i, tx, ty, actions, starts, xs, ys, ids, shift_x, shift_y, min_cx, min_cy,
                  width, height, moves, key):
    """Whether agent i's target (tx, ty), inside the arena, was free at the start of the step
    and i wins it against every rival (``agent_priority``, then lower index)."""
    mine = np.uint64(0)  # agent_priority(key, i), computed when a rival shows up
    rivals = False
    wins = True
    row_lo, row_hi = _cell_range(ty - 1, ty + 1, shift_y, min_cy, height)
    col_lo, col_hi = _cell_range(tx - 1, tx + 1, shift_x, min_cx, width)
    for row in range(row_lo, row_hi + 1):
        for t in range(starts[row * width + col_lo], starts[row * width + col_hi + 1]):
            ox = xs[t] - tx
            oy = ys[t] - ty
            if ox < -1 or ox > 1 or oy < -1 or oy > 1:
                continue
            if ox == 0 and oy == 0:  # someone stands in the target cell
                return False
            j = ids[t]
            b = actions[j]
            if j == i or b == 0 or xs[t] + moves[b, 0] != tx or ys[t] + moves[b, 1] != ty:
                continue
            if not rivals:
                mine = agent_priority(key, i)
                rivals = True
            theirs = agent_priority(key, j)
            if theirs < mine or (theirs == mine and j < i):
                wins = False
    return wins


resolve_moves_on_grid = serial_and_threaded(_resolve_moves_on_grid)
