"""The sensor net's coverage: the union of discs around the agents, counted in cells.

Each agent covers the cells whose centres are within ``radius`` of its own
(SPEC.md: radius 15 inches, half the desired spacing); in a walled arena only
cells inside the arena count. ``SweptArea`` keeps a bitmap of every cell
covered at any step so far; it grows with the bounding box of the area swept
(one byte a cell, at most ``MAX_BITMAP_CELLS``), so a swarm spread very far
apart needs ``track_coverage=False``.
"""

from __future__ import annotations

import numpy as np

from .kernels import stamp_discs

MAX_BITMAP_CELLS = 2**30
"""Largest bitmap (cells = bytes) coverage will allocate: 1 GiB."""

_UNBOUNDED = (-(2**62), -(2**62), 2**62, 2**62)


class CoverageError(ValueError, MemoryError):
    """The agents are spread too far apart for the coverage bitmap."""


def _clip_box(arena: tuple[int, int] | None) -> tuple[int, int, int, int]:
    """(lo_x, lo_y, hi_x, hi_y), hi exclusive: the cells that can be covered."""
    return _UNBOUNDED if arena is None else (0, 0, arena[0], arena[1])


def _refuse(width: int, height: int) -> CoverageError:
    return CoverageError(
        f"coverage would need a {width} x {height} cell bitmap ({width * height / 2**30:.1f} "
        f"GiB > {MAX_BITMAP_CELLS / 2**30:.0f} GiB): the agents are spread too far apart; set "
        "track_coverage=False (SwarmConfig) to run without coverage metrics")


def disc_offsets(radius: float) -> np.ndarray:
    """(K, 2) int64: the cell offsets (dx, dy) with dx**2 + dy**2 <= radius**2."""
    r = int(np.floor(radius))
    d = np.arange(-r, r + 1, dtype=np.int64)
    dx, dy = np.meshgrid(d, d, indexing="xy")
    inside = dx * dx + dy * dy <= radius * radius
    return np.stack([dx[inside], dy[inside]], axis=1)


def _disc_box(xs: np.ndarray, ys: np.ndarray, r: int,
              clip: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
    """Half-open box [x0, x1) x [y0, y1) of the discs around (xs, ys), clipped."""
    return (max(int(xs.min()) - r, clip[0]), max(int(ys.min()) - r, clip[1]),
            min(int(xs.max()) + r + 1, clip[2]), min(int(ys.max()) + r + 1, clip[3]))


def covered_area(x: np.ndarray, y: np.ndarray, member: np.ndarray, disc: np.ndarray,
                 arena: tuple[int, int] | None = None) -> int:
    """Cells covered now: the area of the union of discs around the member agents."""
    if not member.any():
        return 0
    clip = _clip_box(arena)
    x0, y0, x1, y1 = _disc_box(x[member], y[member], int(np.abs(disc).max(initial=0)), clip)
    if (x1 - x0) * (y1 - y0) > MAX_BITMAP_CELLS:
        raise _refuse(x1 - x0, y1 - y0)
    bitmap = np.zeros((max(y1 - y0, 0), max(x1 - x0, 0)), dtype=np.uint8)
    return int(stamp_discs(bitmap, x0, y0, x, y, member, disc, *clip))


class SweptArea:
    """Cells covered at any step so far, as a growing bitmap."""

    def __init__(self, radius: float, arena: tuple[int, int] | None = None) -> None:
        self.disc = disc_offsets(radius)
        self._r = int(np.abs(self.disc).max(initial=0))
        self._clip = _clip_box(arena)
        self._bitmap = np.zeros((0, 0), dtype=np.uint8)
        self._box = (0, 0, 0, 0)  # [x0, x1) x [y0, y1) held by the bitmap
        self.total = 0
        """Cells swept so far (square inches)."""

    def swept(self, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
        """(y1 - y0 + 1, x1 - x0 + 1) bool: which cells of the box x0..x1, y0..y1 (inclusive)
        were swept so far (row = y - y0)."""
        out = np.zeros((y1 - y0 + 1, x1 - x0 + 1), dtype=bool)
        bx0, by0, bx1, by1 = self._box
        lo_x, lo_y = max(x0, bx0), max(y0, by0)
        hi_x, hi_y = min(x1 + 1, bx1), min(y1 + 1, by1)
        if self._bitmap.size and lo_x < hi_x and lo_y < hi_y:
            out[lo_y - y0:hi_y - y0, lo_x - x0:hi_x - x0] = (
                self._bitmap[lo_y - by0:hi_y - by0, lo_x - bx0:hi_x - bx0] != 0)
        return out

    def check(self, x: np.ndarray, y: np.ndarray, member: np.ndarray) -> None:
        """Raise ``CoverageError`` if adding these agents would need too big a bitmap."""
        if member.any():
            self._plan(x[member], y[member])

    def add(self, x: np.ndarray, y: np.ndarray, member: np.ndarray) -> int:
        """Stamp the discs of the member agents; returns the number of newly swept cells."""
        if not member.any():
            return 0
        box = self._plan(x[member], y[member])
        if box is not None:
            self._grow(box)
        x0, y0 = self._box[0], self._box[1]
        new = int(stamp_discs(self._bitmap, x0, y0, x, y, member, self.disc, *self._clip))
        self.total += new
        return new

    def _plan(self, xs: np.ndarray, ys: np.ndarray) -> tuple[int, int, int, int] | None:
        """The box the bitmap must grow to (None: it holds these discs already)."""
        need = _disc_box(xs, ys, self._r, self._clip)
        held = self._box
        if self._bitmap.size and (need[0] >= held[0] and need[1] >= held[1]
                                  and need[2] <= held[2] and need[3] <= held[3]):
            return None
        if self._bitmap.size:
            need = (min(need[0], held[0]), min(need[1], held[1]),
                    max(need[2], held[2]), max(need[3], held[3]))
        # Grow with a margin, so that a drifting swarm does not reallocate every step.
        mx = max(64, (need[2] - need[0]) // 2)
        my = max(64, (need[3] - need[1]) // 2)
        clip = self._clip
        roomy = (max(need[0] - mx, clip[0]), max(need[1] - my, clip[1]),
                 min(need[2] + mx, clip[2]), min(need[3] + my, clip[3]))
        for box in (roomy, need):
            if (box[2] - box[0]) * (box[3] - box[1]) <= MAX_BITMAP_CELLS:
                return box
        raise _refuse(need[2] - need[0], need[3] - need[1])

    def _grow(self, box: tuple[int, int, int, int]) -> None:
        grown = np.zeros((box[3] - box[1], box[2] - box[0]), dtype=np.uint8)
        if self._bitmap.size:
            ox, oy = self._box[0] - box[0], self._box[1] - box[1]
            height, width = self._bitmap.shape
            grown[oy:oy + height, ox:ox + width] = self._bitmap
        self._bitmap = grown
        self._box = box
