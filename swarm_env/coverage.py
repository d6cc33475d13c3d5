"""The sensor net's coverage: the union of discs around the agents, counted in cells.

Each agent covers the cells whose centres are within ``radius`` of its own
(SPEC.md: radius 15 inches, half the desired spacing). ``SweptArea`` keeps a
bitmap of every cell covered at any step so far; it grows with the bounding
box of the area swept (one byte a cell, at most ``MAX_BITMAP_CELLS``), so a
swarm spread very far apart needs ``track_coverage=False``.
"""

from __future__ import annotations

import numpy as np

from .kernels import stamp_discs

MAX_BITMAP_CELLS = 2**30
"""Largest bitmap (cells = bytes) coverage will allocate: 1 GiB."""


def _check_size(height: int, width: int) -> None:
    if height * width > MAX_BITMAP_CELLS:
        raise MemoryError(
            f"coverage would need a {width} x {height} cell bitmap ({height * width / 2**30:.1f}"
            f" GiB > {MAX_BITMAP_CELLS / 2**30:.0f} GiB): the agents are spread too far apart; "
            "set track_coverage=False (SwarmConfig) to run without coverage metrics")


def disc_offsets(radius: float) -> np.ndarray:
    """(K, 2) int64: the cell offsets (dx, dy) with dx**2 + dy**2 <= radius**2."""
    r = int(np.floor(radius))
    d = np.arange(-r, r + 1, dtype=np.int64)
    dx, dy = np.meshgrid(d, d, indexing="xy")
    inside = dx * dx + dy * dy <= radius * radius
    return np.stack([dx[inside], dy[inside]], axis=1)


def covered_area(x: np.ndarray, y: np.ndarray, member: np.ndarray, disc: np.ndarray) -> int:
    """Cells covered now: the area of the union of discs around the member agents."""
    if not member.any():
        return 0
    r = int(np.abs(disc).max(initial=0))
    xs, ys = x[member], y[member]
    x0, y0 = int(xs.min()) - r, int(ys.min()) - r
    shape = (int(ys.max()) + r + 1 - y0, int(xs.max()) + r + 1 - x0)
    _check_size(*shape)
    bitmap = np.zeros(shape, dtype=np.uint8)
    return int(stamp_discs(bitmap, x0, y0, x, y, member, disc))


class SweptArea:
    """Cells covered at any step so far, as a growing bitmap."""

    def __init__(self, radius: float) -> None:
        self.disc = disc_offsets(radius)
        self._r = int(np.abs(self.disc).max(initial=0))
        self._bitmap = np.zeros((0, 0), dtype=np.uint8)
        self._origin = (0, 0)
        self.total = 0
        """Cells swept so far (square inches)."""

    def reset(self) -> None:
        self._bitmap = np.zeros((0, 0), dtype=np.uint8)
        self._origin = (0, 0)
        self.total = 0

    def add(self, x: np.ndarray, y: np.ndarray, member: np.ndarray) -> int:
        """Stamp the discs of the member agents; returns the number of newly swept cells."""
        if not member.any():
            return 0
        self._grow(x[member], y[member])
        new = int(stamp_discs(self._bitmap, self._origin[0], self._origin[1], x, y, member,
                              self.disc))
        self.total += new
        return new

    def _grow(self, xs: np.ndarray, y_s: np.ndarray) -> None:
        r = self._r
        lo_x, hi_x = int(xs.min()) - r, int(xs.max()) + r
        lo_y, hi_y = int(y_s.min()) - r, int(y_s.max()) + r
        ox, oy = self._origin
        height, width = self._bitmap.shape
        if width and lo_x >= ox and hi_x < ox + width and lo_y >= oy and hi_y < oy + height:
            return
        if width == 0:
            ox, oy, ex, ey = lo_x, lo_y, hi_x + 1, hi_y + 1
        else:
            ex, ey = ox + width, oy + height
        margin_x = max(64, (ex - ox) // 2)
        margin_y = max(64, (ey - oy) // 2)
        nox = lo_x - margin_x if lo_x < ox or width == 0 else ox
        noy = lo_y - margin_y if lo_y < oy or width == 0 else oy
        nex = hi_x + 1 + margin_x if hi_x >= ex or width == 0 else ex
        ney = hi_y + 1 + margin_y if hi_y >= ey or width == 0 else ey
        _check_size(ney - noy, nex - nox)
        grown = np.zeros((ney - noy, nex - nox), dtype=np.uint8)
        if width:
            grown[oy - noy:oy - noy + height, ox - nox:ox - nox + width] = self._bitmap
        self._bitmap = grown
        self._origin = (nox, noy)
