"""Simultaneous moves resolved on the dense cell grid (no hash tables).

The same rule as :func:`swarm_env.kernels.resolve_moves` (SPEC.md,
"Simultaneous moves"), for the common case where the dense grid of
:mod:`swarm_env.cell_grid` holds every agent that occupies a cell (no dormant
ones): a move into a cell occupied at the start of the step, or outside the
arena, is blocked; among the agents moving into the same free cell, the one of
lowest ``agent_priority(key, i)`` (then lowest index) gets it. Every agent is
decided on its own, from the grid cells around its target: any rival for that
target stands within one cell of it. Agents near in space are near in the
grid's arrays, so a million-agent step reads memory almost in order, where the
hash tables' slots are scattered over tens of megabytes.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .kernels import agent_priority


@njit(cache=True, inline="always")
def _cell_range(lo, hi, shift, origin, size):
    """First and last grid cell (clipped to 0..size - 1) covering coordinates lo..hi."""
    return max((lo >> shift) - origin, np.int64(0)), min((hi >> shift) - origin, size - 1)


def _resolve_moves_on_grid(x, y, actions, active, starts, xs, ys, ids, shift_x, shift_y,
                           min_cx, min_cy, width, height, moves, arena_w, arena_h, key, new_x,
                           new_y, moved, blocked):
    """Write new_x, new_y (N,) int64 and moved, blocked (N,) bool for one step.

    ``starts, xs, ys, ids``: ``cell_grid.build_dense_grid`` over the active agents at
    the start of the step, which must be every agent that occupies a cell;
    cells are 2**shift_x inches wide and 2**shift_y tall. arena_w < 0: unbounded.
    """
    for i in prange(x.shape[0]):
        new_x[i] = x[i]
        new_y[i] = y[i]
        moved[i] = False
        blocked[i] = False
        a = actions[i]
        if not active[i] or a == 0:
            continue
        tx = x[i] + moves[a, 0]
        ty = y[i] + moves[a, 1]
        if arena_w >= 0 and (tx < 0 or ty < 0 or tx >= arena_w or ty >= arena_h):
            blocked[i] = True
            continue
        mine = np.uint64(0)  # agent_priority(key, i), computed when a rival shows up
        rivals = False
        free = True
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
                    free = False
                    break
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
            if not free:
                break
        if free and wins:
            new_x[i] = tx
            new_y[i] = ty
            moved[i] = True
        else:
            blocked[i] = True


resolve_moves_on_grid = njit(cache=True)(_resolve_moves_on_grid)
resolve_moves_on_grid_parallel = njit(cache=True, parallel=True)(_resolve_moves_on_grid)
