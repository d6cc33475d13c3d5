"""Environment layers: grids aligned with the world's cells, and the contamination field.

SPEC.md, "Layers". A layer covers a rectangle of cells (``origin`` = (x0, y0), its
``values`` (H, W) with row = y - y0, column = x - x0); outside it the layer has its
neutral value. Layers never move during an episode.

- ``obstacles`` (bool, neutral False): a cell that cannot be entered; the object
  detector reports it occupied; no agent is placed on one. Optional ``occlusion``: a
  neighbour is not detected when the segment between the two cell centres passes
  through an obstacle cell (its supercover, both end cells excluded).
- ``terrain`` (float cost c >= 1, neutral 1): a move into a cell of cost c succeeds with
  probability 1 / c.
- ``plumes``: the contamination field c(p) = sum_k a_k exp(-|p - s_k|^2 / (2 sigma_k^2)),
  evaluated at cell centres (no grid: it works on the unbounded plane).

This module holds the configuration values (``GridLayer``, ``Plume``, the generators
``ObstacleField``, ``TerrainField``, ``PlumeField`` that missions draw from the reset
seed) and :class:`World`, the layers of one episode as arrays, with the one predicate
(``World.blocked``, and :func:`cell_blocked` for the compiled kernels) that says which
cells the world itself forbids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from .errors import ConfigError, check, is_int, is_real


# -- configuration values -------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class GridLayer:
    """A rectangle of cell values: ``values`` (H, W), row = y - origin[1], column = x - origin[0].

    The array is copied and made read-only. Equality and hashing compare the values.
    """

    values: np.ndarray
    origin: tuple[int, int] = (0, 0)

    def __post_init__(self) -> None:
        array = np.asarray(self.values)
        check(array.ndim == 2 and array.size > 0, "values", f"shape {array.shape}",
              "a non-empty 2-D array (H, W), row = y - y0")
        check(array.shape[0] <= 2**20 and array.shape[1] <= 2**20, "values",
              f"shape {array.shape}", "at most 2**20 x 2**20 cells")
        origin = tuple(self.origin) if isinstance(self.origin, (tuple, list)) else self.origin
        check(isinstance(origin, tuple) and len(origin) == 2 and all(is_int(v) and abs(v) < 2**30
                                                                     for v in origin),
              "origin", self.origin, "a tuple (x0, y0) of ints with |x0|, |y0| < 2**30")
        copy = np.array(array)
        copy.flags.writeable = False
        object.__setattr__(self, "values", copy)
        object.__setattr__(self, "origin", (int(origin[0]), int(origin[1])))

    @property
    def shape(self) -> tuple[int, int]:
        return self.values.shape  # type: ignore[return-value]

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, GridLayer) and self.origin == other.origin
                and self.values.dtype == other.values.dtype
                and np.array_equal(self.values, other.values))

    def __hash__(self) -> int:
        return hash((self.origin, self.values.shape, self.values.dtype.str,
                     self.values.tobytes()))

    def __repr__(self) -> str:
        return (f"GridLayer(shape={self.values.shape}, dtype={self.values.dtype}, "
                f"origin={self.origin})")


def _check_range(name: str, value: Any, lo_min: float, allowed: str,
                 integer: bool = False, hi_max: float = math.inf) -> tuple[float, float]:
    """ConfigError naming ``name`` unless ``value`` is a pair (lo, hi) of numbers (ints with
    ``integer``) with lo_min <= lo <= hi <= hi_max."""
    ok = (isinstance(value, tuple) and len(value) == 2
          and all((is_int(v) if integer else is_real(v)) for v in value)
          and lo_min <= value[0] <= value[1] <= hi_max)
    check(ok, name, value, allowed)
    return value


@dataclass(frozen=True)
class Plume:
    """One isotropic Gaussian plume: a exp(-|p - s|^2 / (2 sigma^2)), s = (x, y) in inches."""

    x: float
    y: float
    sigma: float
    """Spread, inches (> 0)."""
    amplitude: float = 1.0
    """Peak concentration a (>= 0)."""

    def __post_init__(self) -> None:
        check(is_real(self.x) and abs(self.x) < 2**30, "plume.x", self.x,
              "a finite number with |x| < 2**30 (inches)")
        check(is_real(self.y) and abs(self.y) < 2**30, "plume.y", self.y,
              "a finite number with |y| < 2**30 (inches)")
        check(is_real(self.sigma) and 0 < self.sigma <= 2**30, "plume.sigma", self.sigma,
              "a finite number > 0 (inches)")
        check(is_real(self.amplitude) and 0 <= self.amplitude <= 1e6, "plume.amplitude",
              self.amplitude, "a finite number in 0..1e6")


@dataclass(frozen=True)
class ObstacleField:
    """Obstacle discs drawn from the reset seed: radius uniform in ``radius`` (cells), centre
    uniform in the rectangle ``x`` x ``y``, until ``fraction`` of the rectangle's cells are
    obstacles (SPEC.md, mission ``obstacles``)."""

    x: tuple[int, int] = (450, 1450)
    y: tuple[int, int] = (-200, 600)
    radius: tuple[float, float] = (8.0, 25.0)
    fraction: float = 0.08

    def __post_init__(self) -> None:
        _check_range("obstacle_field.x", self.x, -2**29, "a tuple (lo, hi) of ints, lo <= hi",
                     integer=True)
        _check_range("obstacle_field.y", self.y, -2**29, "a tuple (lo, hi) of ints, lo <= hi",
                     integer=True)
        check(max(abs(v) for v in (*self.x, *self.y)) < 2**29, "obstacle_field", (self.x, self.y),
              "a rectangle within |x|, |y| < 2**29")
        check((self.x[1] - self.x[0] + 1) * (self.y[1] - self.y[0] + 1) <= 2**26,
              "obstacle_field", (self.x, self.y), "a rectangle of at most 2**26 cells")
        _check_range("obstacle_field.radius", self.radius, 1.0,
                     "a tuple (lo, hi) of numbers, 1 <= lo <= hi <= 1000 (cells)", hi_max=1000)
        check(is_real(self.fraction) and 0 <= self.fraction <= 0.9, "obstacle_field.fraction",
              self.fraction, "a number in 0..0.9")


@dataclass(frozen=True)
class TerrainField:
    """Terrain patches of cost ``cost`` (discs of radius uniform in ``radius``) drawn from the
    reset seed over the obstacle field's rectangle until ``fraction`` of its cells are
    terrain and not obstacle (SPEC.md: "another 10 %")."""

    cost: float = 2.0
    radius: tuple[float, float] = (20.0, 60.0)
    fraction: float = 0.10

    def __post_init__(self) -> None:
        check(is_real(self.cost) and 1 <= self.cost <= 1e6, "terrain_field.cost", self.cost,
              "a finite number in 1..1e6 (a move succeeds with probability 1 / cost)")
        _check_range("terrain_field.radius", self.radius, 1.0,
                     "a tuple (lo, hi) of numbers, 1 <= lo <= hi <= 1000 (cells)", hi_max=1000)
        check(is_real(self.fraction) and 0 <= self.fraction <= 0.9, "terrain_field.fraction",
              self.fraction, "a number in 0..0.9")


@dataclass(frozen=True)
class PlumeField:
    """``count`` plumes drawn from the reset seed: centres uniform in ``x`` x ``y``, sigma
    uniform in ``sigma``, amplitude ``amplitude`` (SPEC.md, mission ``mapping``)."""

    count: int = 3
    x: tuple[float, float] = (1400.0, 2600.0)
    y: tuple[float, float] = (0.0, 1400.0)
    sigma: tuple[float, float] = (100.0, 250.0)
    amplitude: float = 1.0

    def __post_init__(self) -> None:
        check(is_int(self.count) and 1 <= self.count <= 1000, "plume_field.count", self.count,
              "an int in 1..1000")
        for name in ("x", "y"):
            _check_range(f"plume_field.{name}", getattr(self, name), -2**29,
                         "a tuple (lo, hi) of numbers, lo <= hi, |value| < 2**29")
            check(max(abs(v) for v in getattr(self, name)) < 2**29, f"plume_field.{name}",
                  getattr(self, name), "a tuple (lo, hi) of numbers, |value| < 2**29")
        _check_range("plume_field.sigma", self.sigma, 1e-9,
                     "a tuple (lo, hi) of numbers, 0 < lo <= hi")
        check(is_real(self.amplitude) and 0 <= self.amplitude <= 1e6, "plume_field.amplitude",
              self.amplitude, "a finite number in 0..1e6")


@dataclass(frozen=True)
class LayersConfig:
    """The world's layers (SPEC.md, "Layers"); none by default (the paper's open plane).

    ``obstacles`` / ``terrain``: fixed grids; ``obstacle_field`` / ``terrain_field``:
    generators drawn from the reset seed (both may be given: their union). ``plumes`` and
    ``plume_field`` likewise make the contamination field.
    """

    obstacles: GridLayer | None = None
    """bool (H, W): True where a cell cannot be entered."""
    terrain: GridLayer | None = None
    """float (H, W) costs >= 1: a move into cost c succeeds with probability 1 / c."""
    plumes: tuple[Plume, ...] = ()
    obstacle_field: ObstacleField | None = None
    terrain_field: TerrainField | None = None
    plume_field: PlumeField | None = None
    occlusion: bool = False
    """True: obstacle cells hide neighbours behind them from the neighbour detector."""
    contamination_threshold: float = 0.05
    """A cell is contaminated when c >= this; chemical readings below it read 0."""

    def __post_init__(self) -> None:
        if self.obstacles is not None:
            check(isinstance(self.obstacles, GridLayer) and self.obstacles.values.dtype == bool,
                  "obstacles", self.obstacles, "None or a GridLayer of bool values")
        if self.terrain is not None:
            ok = (isinstance(self.terrain, GridLayer)
                  and self.terrain.values.dtype.kind in "fiu"
                  and self.terrain.values.dtype != bool)
            check(ok, "terrain", self.terrain, "None or a GridLayer of numeric costs")
            values = self.terrain.values.astype(np.float64)
            bad = ~(np.isfinite(values) & (values >= 1) & (values <= 1e6))
            if bad.any():
                row, col = (int(v) for v in np.argwhere(bad)[0])
                check(False, "terrain", f"GridLayer with cost {values[row, col]!r} at row {row}, "
                      f"column {col}", "costs that are finite numbers in 1..1e6 (no NaN, none "
                      "below 1)")
        plumes = tuple(self.plumes) if isinstance(self.plumes, list) else self.plumes
        check(isinstance(plumes, tuple) and all(isinstance(p, Plume) for p in plumes)
              and len(plumes) <= 1000, "plumes", self.plumes,
              "a tuple of at most 1000 Plume(x, y, sigma, amplitude)")
        object.__setattr__(self, "plumes", plumes)
        for name, cls in (("obstacle_field", ObstacleField), ("terrain_field", TerrainField),
                          ("plume_field", PlumeField)):
            value = getattr(self, name)
            check(value is None or isinstance(value, cls), name, value, f"None or a {cls.__name__}")
        check(self.terrain_field is None or self.obstacle_field is not None, "terrain_field",
              self.terrain_field, "None unless obstacle_field is set (its patches are drawn "
              "over the obstacle field's rectangle)")
        check(isinstance(self.occlusion, bool), "occlusion", self.occlusion, "True or False")
        check(is_real(self.contamination_threshold) and 0 <= self.contamination_threshold <= 1e6,
              "contamination_threshold", self.contamination_threshold, "a number in 0..1e6")

    @property
    def has_obstacles(self) -> bool:
        return self.obstacles is not None or self.obstacle_field is not None

    @property
    def has_terrain(self) -> bool:
        return self.terrain is not None or self.terrain_field is not None

    @property
    def has_contamination(self) -> bool:
        return bool(self.plumes) or self.plume_field is not None


# -- the compiled predicate -------------------------------------------------------------------
@njit(cache=True, inline="always")
def cell_blocked(tx, ty, arena_w, arena_h, obstacles, obstacles_x0, obstacles_y0):
    """Whether the world itself forbids cell (tx, ty): outside the walled arena (arena_w >= 0)
    or an obstacle. ``obstacles``: (H, W) uint8 over cells x0.., y0.. ((0, 0): none).
    Every move resolver and the object detector ask this; robots are not counted."""
    wall = arena_w >= 0 and ((tx < 0) | (ty < 0) | (tx >= arena_w) | (ty >= arena_h))
    if obstacles.shape[0] == 0:  # the same for every call of a kernel: predicted
        return wall
    ox = tx - obstacles_x0
    oy = ty - obstacles_y0
    if (ox >= 0) & (oy >= 0) & (ox < obstacles.shape[1]) & (oy < obstacles.shape[0]):
        return wall | (obstacles[oy, ox] != 0)
    return wall


@njit(cache=True)
def _blocked_cells(x, y, arena_w, arena_h, obstacles, x0, y0, out):
    for k in range(x.shape[0]):
        out[k] = cell_blocked(x[k], y[k], arena_w, arena_h, obstacles, x0, y0)


@njit(cache=True, inline="always")
def concentration_at(x, y, plumes):
    """c(x, y) = sum_k a_k exp(-|p - s_k|^2 / (2 sigma_k^2)) (float64) of ``plumes`` (K, 4)
    rows (x, y, sigma, amplitude), plume by plume, with the C library's ``exp``."""
    total = 0.0
    for k in range(plumes.shape[0]):
        dx = x - plumes[k, 0]
        dy = y - plumes[k, 1]
        sigma = plumes[k, 2]
        total += plumes[k, 3] * math.exp(-(dx * dx + dy * dy) / (2.0 * sigma * sigma))
    return total


@njit(cache=True)
def _concentrations(x, y, plumes, out):
    """out[i] = concentration_at(x[i], y[i], plumes) for 1-d float64 x, y, out."""
    for i in range(x.shape[0]):
        out[i] = concentration_at(x[i], y[i], plumes)


@njit(cache=True)
def segment_hits(x0, y0, x1, y1, grid, gx0, gy0):
    """Whether the supercover of the segment between the centres of cells (x0, y0) and
    (x1, y1) (every cell whose closed unit square the segment touches), both end cells
    excluded, contains a nonzero cell of ``grid`` (H, W) over cells gx0.., gy0..."""
    h = grid.shape[0]
    w = grid.shape[1]
    # A segment whose bounding box misses the grid crosses none of its cells.
    if (max(x0, x1) < gx0) | (min(x0, x1) >= gx0 + w) | (max(y0, y1) < gy0) \
            | (min(y0, y1) >= gy0 + h):
        return False
    dx = x1 - x0
    dy = y1 - y0
    nx = abs(dx)
    ny = abs(dy)
    sx = 1 if dx > 0 else -1
    sy = 1 if dy > 0 else -1
    x = x0
    y = y0
    ix = 0
    iy = 0
    while ix < nx or iy < ny:
        # compare (0.5 + ix) / nx with (0.5 + iy) / ny without division
        decision = (1 + 2 * ix) * ny - (1 + 2 * iy) * nx
        if decision == 0:  # through a corner: both side cells are touched
            cx = x + sx
            cy = y + sy
            for px, py in ((cx, y), (x, cy)):
                if not (px == x1 and py == y1):
                    ox = px - gx0
                    oy = py - gy0
                    if 0 <= ox < w and 0 <= oy < h and grid[oy, ox] != 0:
                        return True
            x = cx
            y = cy
            ix += 1
            iy += 1
        elif decision < 0:
            x += sx
            ix += 1
        else:
            y += sy
            iy += 1
        if x == x1 and y == y1:
            break
        ox = x - gx0
        oy = y - gy0
        if 0 <= ox < w and 0 <= oy < h and grid[oy, ox] != 0:
            return True
    return False



# -- one episode's layers ---------------------------------------------------------------------
_EMPTY_U8 = np.zeros((0, 0), dtype=np.uint8)
_EMPTY_F32 = np.zeros((0, 0), dtype=np.float32)


@dataclass
class World:
    """The layers of one episode, as arrays (drawn at reset; they never change).

    ``obstacles`` (H, W) uint8 over cells ``obstacles_origin``..; ``terrain`` (H', W')
    float32 success probabilities 1 / cost over ``terrain_origin``.. (outside: 1);
    ``plumes`` (K, 4) float64 rows (x, y, sigma, amplitude); ``arena`` (width, height)
    or (-1, -1) for the unbounded plane.
    """

    arena: tuple[int, int] = (-1, -1)
    obstacles: np.ndarray = field(default_factory=lambda: _EMPTY_U8)
    obstacles_origin: tuple[int, int] = (0, 0)
    terrain: np.ndarray = field(default_factory=lambda: _EMPTY_F32)
    terrain_origin: tuple[int, int] = (0, 0)
    plumes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    occlusion: bool = False
    contamination_threshold: float = 0.05

    @property
    def has_obstacles(self) -> bool:
        return self.obstacles.size > 0

    @property
    def has_terrain(self) -> bool:
        return self.terrain.size > 0

    @property
    def blocked_args(self) -> tuple[np.int64, np.int64, np.ndarray, np.int64, np.int64]:
        """The arguments of :func:`cell_blocked` after the cell: (arena_w, arena_h,
        obstacles, x0, y0); made on first use (a world never changes once built)."""
        try:
            return self.__dict__["_blocked_args"]
        except KeyError:
            args = (np.int64(self.arena[0]), np.int64(self.arena[1]), self.obstacles,
                    np.int64(self.obstacles_origin[0]), np.int64(self.obstacles_origin[1]))
            self.__dict__["_blocked_args"] = args
            return args

    @property
    def occlusion_args(self) -> tuple[np.ndarray, np.int64, np.int64]:
        """The obstacle grid that hides neighbours, with its origin, as the detector kernels
        take it: (grid, x0, y0), a (0, 0) grid when occlusion is off; made once."""
        try:
            return self.__dict__["_occlusion_args"]
        except KeyError:
            grid = self.obstacles if self.occlusion and self.has_obstacles else _EMPTY_U8
            args = (grid, np.int64(self.obstacles_origin[0]), np.int64(self.obstacles_origin[1]))
            self.__dict__["_occlusion_args"] = args
            return args

    def blocked(self, cells: Any) -> np.ndarray:
        """(K, 2) int cells -> (K,) bool: True where the arena's walls or an obstacle forbid
        the cell (robots not counted)."""
        array = np.asarray(cells)
        if array.ndim != 2 or array.shape[1] != 2 or array.dtype.kind not in "iu":
            raise ValueError(f"cells has shape {array.shape} and dtype {array.dtype}: allowed "
                             f"(K, 2) integers (x, y)")
        x = np.ascontiguousarray(array[:, 0], dtype=np.int64)
        y = np.ascontiguousarray(array[:, 1], dtype=np.int64)
        out = np.empty(len(x), dtype=bool)
        _blocked_cells(x, y, *self.blocked_args, out)
        return out

    def concentration(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """c at cell centres (x, y), float64 of their shape (0 without plumes)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64),
                                   np.asarray(y, dtype=np.float64))
        out = np.zeros(x.shape)
        if len(self.plumes) and out.size:
            flat = out.reshape(-1)
            _concentrations(np.ascontiguousarray(x).reshape(-1),
                            np.ascontiguousarray(y).reshape(-1), self.plumes, flat)
        return out

    def contaminated(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """bool of their shape: c >= contamination_threshold (False without plumes)."""
        if not len(self.plumes):
            return np.zeros(np.broadcast(np.asarray(x), np.asarray(y)).shape, dtype=bool)
        return self.concentration(x, y) >= self.contamination_threshold


def _disc_union(rng: np.random.Generator, grid: np.ndarray, radius: tuple[float, float],
                target: int, counted: np.ndarray | None) -> int:
    """Stamp discs (centre uniform over the grid's cells, radius uniform in ``radius``, >= 1
    so that each covers at least the cell under its centre) into the bool ``grid`` until
    ``target`` of its cells are set (and not in ``counted``, if given). Returns the number
    of discs drawn."""
    h, w = grid.shape
    count = 0
    have = 0
    while have < target:
        cx = rng.uniform(0, w)
        cy = rng.uniform(0, h)
        r = rng.uniform(radius[0], radius[1])
        count += 1
        lo_x, hi_x = max(0, math.floor(cx - r)), min(w, math.ceil(cx + r) + 1)
        lo_y, hi_y = max(0, math.floor(cy - r)), min(h, math.ceil(cy + r) + 1)
        if lo_x >= hi_x or lo_y >= hi_y:
            continue
        gy, gx = np.mgrid[lo_y:hi_y, lo_x:hi_x]
        inside = (gx + 0.5 - cx) ** 2 + (gy + 0.5 - cy) ** 2 <= r * r
        window = grid[lo_y:hi_y, lo_x:hi_x]
        new = inside & ~window
        if counted is not None:
            new &= ~counted[lo_y:hi_y, lo_x:hi_x]
        have += int(np.count_nonzero(new))
        window |= inside
    return count


def build_world(config: LayersConfig, arena: tuple[int, int] | None,
                rng: np.random.Generator) -> World:
    """The layers of one episode: fixed grids and plumes, plus those drawn from ``rng``
    (obstacle discs, then terrain patches, then plumes)."""
    world = World(arena=arena if arena is not None else (-1, -1), occlusion=config.occlusion,
                  contamination_threshold=float(config.contamination_threshold))
    obstacles = None
    if config.obstacle_field is not None:
        f = config.obstacle_field
        w, h = f.x[1] - f.x[0] + 1, f.y[1] - f.y[0] + 1
        drawn = np.zeros((h, w), dtype=bool)
        _disc_union(rng, drawn, f.radius, math.ceil(f.fraction * w * h), None)
        obstacles = GridLayer(drawn, (f.x[0], f.y[0]))
        if config.terrain_field is not None:
            t = config.terrain_field
            patches = np.zeros((h, w), dtype=bool)
            _disc_union(rng, patches, t.radius,
                        math.ceil(t.fraction * w * h), drawn)
            costs = np.where(patches, np.float64(t.cost), 1.0)
            terrain = GridLayer(costs, (f.x[0], f.y[0]))
        else:
            terrain = None
    else:
        terrain = None
    obstacles = _union_bool(obstacles, config.obstacles)
    terrain = _max_cost(terrain, config.terrain)
    if obstacles is not None:
        world.obstacles = np.ascontiguousarray(obstacles.values, dtype=np.uint8)
        world.obstacles_origin = obstacles.origin
    if terrain is not None:
        world.terrain = np.ascontiguousarray(1.0 / terrain.values, dtype=np.float32)
        world.terrain_origin = terrain.origin
    plumes = [(p.x, p.y, p.sigma, p.amplitude) for p in config.plumes]
    if config.plume_field is not None:
        f = config.plume_field
        for _ in range(f.count):
            px = rng.uniform(*f.x)
            py = rng.uniform(*f.y)
            sigma = rng.uniform(*f.sigma)
            plumes.append((px, py, sigma, f.amplitude))
    world.plumes = np.array(plumes, dtype=np.float64).reshape(-1, 4)
    return world


def _cover(a: GridLayer, b: GridLayer) -> tuple[int, int, int, int]:
    x0 = min(a.origin[0], b.origin[0])
    y0 = min(a.origin[1], b.origin[1])
    x1 = max(a.origin[0] + a.shape[1], b.origin[0] + b.shape[1])
    y1 = max(a.origin[1] + a.shape[0], b.origin[1] + b.shape[0])
    return x0, y0, x1 - x0, y1 - y0


def _union_bool(a: GridLayer | None, b: GridLayer | None) -> GridLayer | None:
    if a is None or b is None:
        return a if b is None else b
    x0, y0, w, h = _cover(a, b)
    out = np.zeros((h, w), dtype=bool)
    for layer in (a, b):
        ox, oy = layer.origin[0] - x0, layer.origin[1] - y0
        out[oy:oy + layer.shape[0], ox:ox + layer.shape[1]] |= layer.values
    return GridLayer(out, (x0, y0))


def _max_cost(a: GridLayer | None, b: GridLayer | None) -> GridLayer | None:
    if a is None or b is None:
        return a if b is None else b
    x0, y0, w, h = _cover(a, b)
    out = np.ones((h, w), dtype=np.float64)
    for layer in (a, b):
        ox, oy = layer.origin[0] - x0, layer.origin[1] - y0
        view = out[oy:oy + layer.shape[0], ox:ox + layer.shape[1]]
        np.maximum(view, layer.values, out=view)
    return GridLayer(out, (x0, y0))


__all__ = ["ConfigError", "GridLayer", "LayersConfig", "ObstacleField", "Plume", "PlumeField",
           "TerrainField", "World", "build_world", "cell_blocked", "segment_hits"]
