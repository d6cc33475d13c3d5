"""The nine discrete moves and the eight headings of the grid world.

Action ``a`` in ``0..8``: 0 = stay, then 1..8 = E, NE, N, NW, W, SW, S, SE
(counter-clockwise from east, y pointing north). A heading is one of the eight
directions ``0..7`` (E, NE, ..., SE); heading ``h`` is the direction of action
``h + 1``.
"""

from __future__ import annotations

import numpy as np

N_ACTIONS: int = 9
"""Size of the action space: stay plus eight moves."""

ACTION_NAMES: tuple[str, ...] = ("stay", "E", "NE", "N", "NW", "W", "SW", "S", "SE")

MOVES: np.ndarray = np.array(
    [[0, 0], [1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1]],
    dtype=np.int64,
)
"""(9, 2) int64: the cell offset (dx, dy) of each action, in inches."""

HEADING_ANGLES: np.ndarray = np.arange(8, dtype=np.float64) * (np.pi / 4.0)
"""(8,) float64: the world-frame angle of each heading, radians, counter-clockwise from east."""

EAST: int = 0
"""Heading index of east, the heading every agent has at reset."""


def action_of_angle(angle: np.ndarray) -> np.ndarray:
    """Round world-frame angles (radians) to the nearest of the eight moves.

    Returns actions in ``1..8`` with the same shape as ``angle``.
    """
    octant = np.rint(np.asarray(angle, dtype=np.float64) / (np.pi / 4.0)).astype(np.int64) % 8
    return octant + 1
