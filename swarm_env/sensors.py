"""Sensors as components (the paper's "plug-in" sensor models).

A sensor declares its output ``width``, its column names and bounds, may draw
per-agent state at reset (``init_state``, e.g. the offset errors), and fills
its columns of the observation (``observe``). An agent's observation is the
concatenation of its sensors' columns, in order. Sensors see only what an
agent perceives, through a :class:`SensingContext`; they never change the world.

The default sensors and their columns (``obs_dim`` = 4 * n_sectors + 8 + 2 = 30):

=========  ===========================  =========  =======================================
columns    what                         units      range
=========  ===========================  =========  =======================================
4s + 0     sector s: detected           flag       {0, 1}
4s + 1     sector s: range              inches     [0, max_range]; 0 if nothing detected
4s + 2     sector s: relative bearing   radians    [-pi, pi], counter-clockwise from the
                                                   heading; includes the offset error;
                                                   0 if nothing detected
4s + 3     sector s: neighbour type     index      [0, n_types - 1]; 0 if nothing detected
20 + k     adjacent cell k occupied     flag       {0, 1}; k = 0..7 is E, NE, N, NW, W, SW,
                                                   S, SE (world frame, action k + 1); a
                                                   wall counts as occupied
28, 29     cos, sin of own heading      unitless   [-1, 1]; world frame
=========  ===========================  =========  =======================================

Sector s = 0..4 is centred on relative bearing (s - 2) * 45 degrees: 0 is the
right-hand sensor (-90), 2 looks straight ahead, 4 is the left-hand one (+90).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from . import avx2, cell_grid, kernels
from .config import SensingConfig, SwarmConfig
from .directions import HEADING_ANGLES, MOVES
from .layers import World
from .row_copies import (
    ROW_COPIES,
    bool_rows_as_float32,
    c_contiguous,
    rows_contiguous,
    table_pairs,
)

HEADING_CS = np.array([[math.cos(a), math.sin(a)] for a in HEADING_ANGLES.tolist()])
"""(8, 2) float64: cos, sin of each heading (Python's math: the C library's, as ``libm``)."""
HEADING_CS_F32 = HEADING_CS.astype(np.float32)


_NO_OBSTACLES = np.zeros((0, 0), dtype=np.uint8)
_NO_OCCLUSION = (_NO_OBSTACLES, np.int64(0), np.int64(0))
NO_TYPES = np.zeros(0, dtype=np.int64)
"""The dense kernel's ``types`` where every agent's type is 0."""


@dataclass
class SensingContext:
    """What sensors may query at one instant. Arrays of shape (N,) unless stated."""

    x: np.ndarray
    """int64 cell x of every agent (meaningful where present)."""
    y: np.ndarray
    heading: np.ndarray
    """int64 heading index 0..7 (E, NE, ..., SE)."""
    types: np.ndarray
    """int64 neighbour type of every agent."""
    observer: np.ndarray
    """bool: rows to fill."""
    visible: np.ndarray
    """bool: agents a neighbour detector can see (alive and active)."""
    key: np.uint64
    """Per-step random key for detection draws."""
    grid_cell: int
    """Cell side of the hashed grid (``grid()``), inches."""
    adjacent_occupied: np.ndarray | None = None
    """(N, 8) bool: adjacent cells (E, NE, ..., SE) occupied or walled, for observers;
    None until ``adjacent()`` computes it (or a neighbour detector fills it from its pass)."""
    present: np.ndarray | None = None
    """bool: agents that occupy a cell (alive, active or dormant); with ``occupancy``."""
    occupancy: tuple[np.ndarray, np.ndarray, np.int64] | None = None
    """(keys, values, bits) of ``kernels.build_occupancy`` over ``present``; None: built
    from ``present`` when first needed (``occupancy_table()``)."""
    arena: tuple[int, int] = (-1, -1)
    """(width, height) of the walled arena, cells; (-1, -1): unbounded."""
    nearest_radius: float | None = None
    """If set, a neighbour detector that can do so from its own pass fills ``nearest_sq``."""
    nearest_sq: np.ndarray | None = None
    """(N,) int64: squared distance to the nearest visible agent within ``nearest_radius``
    (any direction; -1 if none), for observers; None until a sensor fills it."""
    occupants_visible: bool | None = None
    """Whether the visible agents are all that occupy cells (``visible_are_all_occupants``),
    if the caller knows; None: computed from ``present`` when first asked."""
    world: World | None = None
    """The layers (obstacles, terrain, contamination); None: the open plane (``arena`` only)."""
    command: tuple[float, float] | None = None
    """The operator's command in force, (cos, sin) world frame; None: no command."""
    _grid: tuple[np.ndarray, np.ndarray, int] | None = field(default=None, repr=False)
    _dense: dict[tuple[int, int], tuple | None] = field(default_factory=dict, repr=False)

    def occupancy_table(self) -> tuple[np.ndarray, np.ndarray, np.int64]:
        """``occupancy``, built from ``present`` on first use."""
        if self.occupancy is None:
            if self.present is None:
                raise ValueError("SensingContext needs occupancy or present for the object "
                                 "detector")
            bits = np.int64(kernels.table_bits(len(self.x)))
            keys, values = kernels.build_occupancy(self.x, self.y, self.present, bits)
            self.occupancy = (keys, values, bits)
        return self.occupancy

    def built_dense_grid(self) -> tuple[tuple[int, int], tuple] | None:
        """((shift_x, shift_y), grid) of a dense grid some sensor built (``dense_grid``),
        or None."""
        for built in self._dense.values():
            if built is not None:
                return built
        return None

    def adjacent(self) -> np.ndarray:
        """``adjacent_occupied``, computed from the occupancy table on first use."""
        if self.adjacent_occupied is None:
            if self.occupancy is None and self.present is None:
                raise ValueError("SensingContext needs adjacent_occupied, occupancy or present "
                                 "for the object detector")
            keys, values, bits = self.occupancy_table()
            out = np.zeros((len(self.x), 8), dtype=bool)
            kernel = kernels.adjacent_occupancy.for_agents(len(self.x))
            kernel(self.x, self.y, self.observer, keys, values, bits, MOVES,
                   *self.blocked_args(), out)
            self.adjacent_occupied = out
        return self.adjacent_occupied

    def blocked_args(self) -> tuple[np.int64, np.int64, np.ndarray, np.int64, np.int64]:
        """The world's arguments of ``layers.cell_blocked``: (arena_w, arena_h, obstacles,
        x0, y0)."""
        if self.world is not None:
            return self.world.blocked_args
        return (np.int64(self.arena[0]), np.int64(self.arena[1]), _NO_OBSTACLES, np.int64(0),
                np.int64(0))

    def visible_are_all_occupants(self) -> bool:
        """Whether the visible agents are all that occupy cells (no dormant ones), so a
        pass over the visible agents can tell the adjacent cells too (computed once)."""
        if self.occupants_visible is None:
            self.occupants_visible = (self.present is not None
                                      and not np.count_nonzero(self.present > self.visible))
        return self.occupants_visible

    def grid(self) -> tuple[np.ndarray, np.ndarray, int]:
        """(starts, items, bits) of the spatial grid over the visible agents (built once)."""
        if self._grid is None:
            bits = kernels.table_bits(int(self.visible.sum()))
            starts, items = kernels.build_grid(self.x, self.y, self.visible,
                                               np.int64(self.grid_cell), np.int64(bits))
            self._grid = (starts, items, bits)
        return self._grid

    def dense_grid(self, shifts: tuple[int, int]) -> tuple[tuple[int, int], tuple] | None:
        """((shift_x, shift_y), grid): the dense grid over the visible agents (``cell_grid``)
        of cells 2**shift_x inches wide and 2**shift_y tall, or of the first coarser shape of
        ``cell_grid.shift_ladder`` that fits the budget where that one does not (a swarm
        spread out, or with far outliers); None when none fits (built once per ``shifts``)."""
        if shifts not in self._dense:
            fit = cell_grid.fitting_shape(cell_grid.bounding_cells(
                self.x, self.y, self.visible, np.int64(0), np.int64(0)), shifts)
            if fit is None:
                self._dense[shifts] = None
            else:
                (shift_x, shift_y), (min_cx, min_cy, max_cx, max_cy, _) = fit
                width, height = max_cx - min_cx + 1, max_cy - min_cy + 1
                arrays = cell_grid.build_dense_grid(self.x, self.y, self.visible, shift_x,
                                                    shift_y, min_cx, min_cy, width, height)
                self._dense[shifts] = ((shift_x, shift_y),
                                       (min_cx, min_cy, width, height, *arrays))
        return self._dense[shifts]


@runtime_checkable
class Sensor(Protocol):
    """The interface every sensor component implements."""

    width: int
    """Number of observation columns the sensor fills."""

    def columns(self) -> tuple[str, ...]:
        """One name per column."""
        ...

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high), each (width,) float32."""
        ...

    def init_state(self, rng: np.random.Generator, n_agents: int) -> Any:
        """Per-episode, per-agent state drawn at reset (or None)."""
        ...

    def observe(self, ctx: SensingContext, state: Any, out: np.ndarray) -> None:
        """Fill ``out`` (N, width) float32 for the observer rows."""
        ...


SENSING_PATHS: tuple[str, ...] = ("auto", "avx2", "scalar")
"""Values of the environment variable ``SWARM_SENSING_PATH``: which steps the dense kernel
takes (``auto``: AVX2's where the CPU has it, AVX-512 CPUs included, else the scalar
loops; the AVX-512 steps that ``avx512`` asked for were removed, see ``avx2``). Both give
the same bits; forcing one lets a machine time them side by side (``swarm bench
--sensing-path``)."""


def sensing_path() -> str:
    """The dense kernel's steps for new detectors: ``SWARM_SENSING_PATH`` resolved (not
    "auto"); ValueError naming the variable when it asks for what this CPU cannot run."""
    return resolve_sensing_path(os.environ.get("SWARM_SENSING_PATH", "auto"))


def resolve_sensing_path(asked: str) -> str:
    """``asked`` (one of ``SENSING_PATHS``) as the steps that run here; ValueError if this
    CPU cannot run them."""
    asked = asked.strip().lower() or "auto"
    available = {"avx2": avx2.AVX2_STEPS, "scalar": True}
    if asked not in SENSING_PATHS:
        raise ValueError(f"SWARM_SENSING_PATH={asked!r} is invalid: allowed one of "
                         f"{SENSING_PATHS}")
    if asked == "auto":
        return next(name for name in ("avx2", "scalar") if available[name])
    if not available[asked]:
        runs = [name for name, ok in available.items() if ok]
        raise ValueError(f"SWARM_SENSING_PATH={asked!r} is invalid here: this CPU (as numba "
                         f"compiles for it) runs {runs}")
    return asked


KERNELS: tuple[str, ...] = ("auto", "dense", "hashed")
"""Implementations a NeighbourDetector can run (identical results)."""


class NeighbourDetector:
    """Five (``n_sectors``) 45-degree sensors centred on the heading (SPEC.md).

    Each returns the nearest detected visible agent inside its sector and within
    ``max_range``: detected flag, range (inches), relative bearing (radians)
    and type. Imperfect sensing adds a constant per-sensor offset (uniform in
    +/- max_offset_deg, drawn at reset) that rotates the sector and biases the
    reported bearing by the same angle, and a per-step detection of each
    candidate with probability exp(-d / mean_detection_range).

    ``kernel``: ``"auto"`` (the dense-grid kernel of ``cell_grid`` when the visible
    agents fit a dense grid, else the hashed one of ``kernels``), ``"dense"`` or
    ``"hashed"`` to force one. Both give the same bits; the dense one is faster.
    """

    def __init__(self, sensing: SensingConfig, n_types: int = 1, kernel: str = "auto") -> None:
        self.sensing = sensing
        self.n_types = n_types
        self.n_sectors = sensing.n_sectors
        self.width = 4 * sensing.n_sectors
        width = math.radians(sensing.sector_width_deg)
        half_span = width * sensing.n_sectors / 2.0
        self.sector_lo = np.array([-half_span + s * width for s in range(self.n_sectors)])
        self.sector_hi = self.sector_lo + width
        if kernel not in KERNELS:
            raise ValueError(f"kernel={kernel!r} is invalid: allowed one of {KERNELS}")
        self.kernel = kernel
        path = sensing_path()
        self.narrow_steps = path == "avx2"
        """Whether the dense kernel takes the narrow steps of ``avx2`` (default: where the
        CPU has AVX2; ``sensing_path``); the same bits either way."""
        dense_possible = sensing.max_range < cell_grid.MAX_RANGE
        if kernel == "dense" and not dense_possible:
            raise ValueError(f"kernel='dense' needs max_range < {cell_grid.MAX_RANGE:g}, got "
                             f"{sensing.max_range} (use kernel='auto' or 'hashed')")
        self._dense_ok = dense_possible and kernel != "hashed"
        # Cells the smallest power of two >= R tall (a disc crosses two or three rows of
        # cells: few, long runs for the vectorised scan) and an eighth of that wide (each
        # run clipped close to the disc); powers of two, so floor division is a shift.
        # Measured at R = 100: 14 % less time than 64 x 64 cells, 8 % less than 16 x 64.
        shift_y = max(0, math.ceil(math.log2(max(sensing.max_range, 1.0))))
        self._dense_shifts = (max(0, shift_y - 3), shift_y)
        self._shared_edges = cell_grid.sector_edges(self.sector_lo, self.sector_hi,
                                                    np.zeros((1, self.n_sectors)))
        self._edge_cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._tables: tuple[np.ndarray, np.ndarray, np.ndarray, np.int64] | None = None

    def columns(self) -> tuple[str, ...]:
        return tuple(f"sector{s}_{what}" for s in range(self.n_sectors)
                     for what in ("detected", "range", "bearing", "type"))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high), each (4 * n_sectors,) float32. A type column's high is
        ``max(n_types - 1, 1)``: with one type it reads 0, and a [0, 1] bound keeps low < high
        (PettingZoo's api_test warns on a column whose low equals its high)."""
        low = np.tile(np.array([0.0, 0.0, -np.pi, 0.0], dtype=np.float32), self.n_sectors)
        high = np.tile(np.array([1.0, self.sensing.max_range, np.pi, max(self.n_types - 1, 1)],
                                dtype=np.float32), self.n_sectors)
        return low, high

    def init_state(self, rng: np.random.Generator, n_agents: int) -> np.ndarray:
        """Offsets (N, n_sectors) float64 radians; zero under perfect sensing."""
        if not self.sensing.imperfect:
            return np.zeros((n_agents, self.n_sectors))
        limit = abs(self.sensing.max_offset_deg)  # -0.0 passes 0..45; uniform needs high >= low
        return np.radians(rng.uniform(-limit, limit, size=(n_agents, self.n_sectors)))

    def observe(self, ctx: SensingContext, state: np.ndarray, out: np.ndarray) -> None:
        """Fill the sector columns; ``state`` is the offsets array of ``init_state``.

        Takes the dense-grid kernel (``cell_grid``) when it applies, else the hashed
        one; both give the same bits. Also fills ``ctx.nearest_sq`` when asked for a
        radius within range and the dense kernel runs.
        """
        built = ctx.dense_grid(self._dense_shifts) if self._dense_ok else None
        if built is None and self.kernel == "dense":
            raise ValueError("kernel='dense' cannot run here: the visible agents are too "
                             "spread out for a dense grid (use kernel='auto')")
        if built is None:
            self._observe_hashed(ctx, state, out)
            return
        # The shape the grid took (``_dense_shifts``, or a coarser one of the ladder).
        (shift_x, shift_y), (min_cx, min_cy, width, height, starts, ids, xs, ys) = built
        band = 1 << shift_y  # observer_order's band: a row of cells (ints: numba's int64)
        edges, cones = self._edges(state)
        thresholds, thresholds_high, bearings, b_reach = self._dense_tables()
        max_range = self.sensing.max_range
        n = len(ctx.x)
        want_nearest = ctx.nearest_radius is not None and ctx.nearest_radius <= max_range
        nearest = np.empty(n, dtype=np.int64)
        want_adjacent = (ctx.adjacent_occupied is None and max_range >= 2.0
                         and ctx.visible_are_all_occupants())
        adjacent = np.zeros((n if want_adjacent else 0, 8), dtype=bool)
        kernel = cell_grid.sense_dense.for_agents(n)
        order = cell_grid.observer_order(ids[:starts[-1]], ctx.observer, ctx.visible, ctx.y,
                                         band)
        # all 0: the kernel reads none (count_nonzero: a third of any()'s 3 us at small N)
        types = ctx.types if np.count_nonzero(ctx.types) else NO_TYPES
        kernel(ctx.x, ctx.y, ctx.heading, types, order, starts, ids, xs, ys, shift_x,
               shift_y, min_cx, min_cy, width, height, float(max_range), HEADING_ANGLES,
               HEADING_CS, self.sector_lo, self.sector_hi, state, edges, self.sensing.imperfect,
               thresholds, thresholds_high, bearings, b_reach, np.uint64(ctx.key), out,
               float(ctx.nearest_radius if want_nearest else 0.0), nearest, want_adjacent,
               MOVES, *ctx.blocked_args(), adjacent, *self._occluders(ctx), cones,
               True if self.narrow_steps else None)
        if want_nearest:
            ctx.nearest_sq = nearest
        if want_adjacent:
            ctx.adjacent_occupied = adjacent

    def _observe_hashed(self, ctx: SensingContext, state: np.ndarray, out: np.ndarray) -> None:
        starts, items, bits = ctx.grid()
        kernel = kernels.sense_neighbours.for_agents(len(ctx.x))
        kernel(
            ctx.x, ctx.y, ctx.heading, ctx.types, ctx.observer, starts, items,
            np.int64(ctx.grid_cell), np.int64(bits), float(self.sensing.max_range),
            HEADING_ANGLES, self.sector_lo, self.sector_hi, state, self.sensing.imperfect,
            float(self.sensing.mean_detection_range), np.uint64(ctx.key), *self._occluders(ctx),
            out)

    @staticmethod
    def _occluders(ctx: SensingContext) -> tuple[np.ndarray, np.int64, np.int64]:
        """The obstacle grid that hides neighbours, with its origin ((0, 0) grid: none)."""
        if ctx.world is None:
            return _NO_OCCLUSION
        return ctx.world.occlusion_args

    def _edges(self, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sector edges as pseudo-angles, ``cell_grid.behind_cones``) for these offsets
        (cached while the same array is used)."""
        if self._edge_cache is None or self._edge_cache[0] is not offsets:
            edges = (cell_grid.sector_edges(self.sector_lo, self.sector_hi, offsets)
                     if offsets.any() else self._shared_edges)
            bound = float(np.abs(offsets).max()) if offsets.size else 0.0
            cones = (cell_grid.behind_cones(self.sector_lo, self.sector_hi, bound)
                     if math.isfinite(bound) else cell_grid.NO_CONE)
            self._edge_cache = (offsets, edges, cones)
        return self._edge_cache[1], self._edge_cache[2]

    def _dense_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.int64]:
        """(detection thresholds, their top 32 bits, atan2 table, its reach) for the dense
        kernel: built on first use, covering every offset within range."""
        if self._tables is None:
            reach = math.floor(self.sensing.max_range)
            thresholds = (cell_grid.detection_thresholds(
                math.floor(self.sensing.max_range ** 2) + 1,
                float(self.sensing.mean_detection_range))
                if self.sensing.imperfect else np.zeros(1, np.int64))
            self._tables = (thresholds, avx2.thresholds_high(thresholds),
                            cell_grid.bearing_table(np.int64(reach)), np.int64(reach))
        return self._tables


class ObjectDetector:
    """Whether each of the 8 adjacent cells is occupied by any agent present, or blocked by
    the world (a wall, an obstacle: ``layers.cell_blocked``).

    Columns in world directions E, NE, N, NW, W, SW, S, SE; no error.
    """

    width = 8

    def columns(self) -> tuple[str, ...]:
        return tuple(f"occupied_{d}" for d in ("E", "NE", "N", "NW", "W", "SW", "S", "SE"))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(8, dtype=np.float32), np.ones(8, dtype=np.float32)

    def init_state(self, rng: np.random.Generator, n_agents: int) -> None:
        return None

    def observe(self, ctx: SensingContext, state: None, out: np.ndarray) -> None:
        adjacent = ctx.adjacent()
        if (ROW_COPIES and rows_contiguous(out, np.float32, 8)
                and c_contiguous(adjacent, np.bool_) and adjacent.shape == out.shape
                and c_contiguous(ctx.observer, np.bool_) and len(ctx.observer) == len(out)):
            bool_rows_as_float32.for_agents(len(out))(out, adjacent, ctx.observer)
        else:
            kernels.copy_observer_rows(out, adjacent, ctx.observer)


class HeadingSensor:
    """The agent's own heading as (cos, sin), world frame (a compass)."""

    width = 2

    def columns(self) -> tuple[str, ...]:
        return ("heading_cos", "heading_sin")

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return -np.ones(2, dtype=np.float32), np.ones(2, dtype=np.float32)

    def init_state(self, rng: np.random.Generator, n_agents: int) -> None:
        return None

    def observe(self, ctx: SensingContext, state: None, out: np.ndarray) -> None:
        if (ROW_COPIES and rows_contiguous(out, np.float32, 2)
                and c_contiguous(ctx.heading, np.int64) and len(ctx.heading) == len(out)
                and c_contiguous(ctx.observer, np.bool_) and len(ctx.observer) == len(out)):
            table_pairs.for_agents(len(out))(out, HEADING_CS_F32, ctx.heading, ctx.observer)
        else:
            kernels.copy_table_rows(out, HEADING_CS_F32, ctx.heading, ctx.observer)


class ChemicalSensor:
    """The contamination at the agent's own cell (SPEC.md, "Chemical sensor").

    Perfect: the exact concentration c. Imperfect (``chemical_imperfect``): c (1 + e),
    e ~ Normal(0, ``chemical_noise``) drawn each step for each agent (counter-based, from
    the step's key: independent of threads), clipped at 0. Readings below the
    contamination threshold (0.05) read 0. One column, ``chemical``, >= 0.
    """

    width = 1

    def __init__(self, sensing: SensingConfig, threshold: float = 0.05) -> None:
        self.imperfect = sensing.chemical_imperfect
        self.noise = float(sensing.chemical_noise)
        self.threshold = float(threshold)

    def columns(self) -> tuple[str, ...]:
        return ("chemical",)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(1, dtype=np.float32), np.full(1, np.inf, dtype=np.float32)

    def init_state(self, rng: np.random.Generator, n_agents: int) -> None:
        return None

    def observe(self, ctx: SensingContext, state: None, out: np.ndarray) -> None:
        if ctx.world is None:
            raise ValueError("ChemicalSensor needs SensingContext.world (the contamination)")
        kernel = kernels.chemical_readings.for_agents(len(ctx.x))
        kernel(ctx.x, ctx.y, ctx.observer, ctx.world.plumes,
               self.noise if self.imperfect else 0.0, np.uint64(ctx.key),
               np.int64(CHEMICAL_SALT), self.threshold, out[:, 0])


CHEMICAL_SALT = -1
"""The ``j`` of ``pair_uniform(key, i, j)`` for the chemical sensor's noise (agent ids are
never negative, so it never meets the neighbour detector's draws)."""


class CommandSensor:
    """The operator's commanded direction as (cos, sin), world frame, the same for every
    agent (SPEC.md, "Command sensor"). Columns ``command_cos``, ``command_sin``."""

    width = 2

    def columns(self) -> tuple[str, ...]:
        return ("command_cos", "command_sin")

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return -np.ones(2, dtype=np.float32), np.ones(2, dtype=np.float32)

    def init_state(self, rng: np.random.Generator, n_agents: int) -> None:
        return None

    def observe(self, ctx: SensingContext, state: None, out: np.ndarray) -> None:
        if ctx.command is None:
            raise ValueError("CommandSensor needs SensingContext.command (the config's "
                             "task.commands)")
        out[ctx.observer] = np.asarray(ctx.command, dtype=np.float32)


class OwnTypeSensor:
    """The agent's own type (index 0..n_types-1), one column ``own_type``: what a
    controller with force constants per pair of types needs."""

    width = 1

    def __init__(self, n_types: int = 1) -> None:
        self.n_types = n_types

    def columns(self) -> tuple[str, ...]:
        return ("own_type",)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(1, dtype=np.float32), np.full(1, self.n_types - 1, dtype=np.float32)

    def init_state(self, rng: np.random.Generator, n_agents: int) -> None:
        return None

    def observe(self, ctx: SensingContext, state: None, out: np.ndarray) -> None:
        out[ctx.observer, 0] = ctx.types[ctx.observer]


def default_sensors(sensing: SensingConfig | SwarmConfig, n_types: int = 1
                    ) -> tuple[Sensor, ...]:
    """The sensor components of a world: for a ``SwarmConfig``, those its ``sensors`` name
    (``SENSORS``), in that order; for a ``SensingConfig``, the paper's agent (neighbour
    detector, object detector, heading)."""
    if isinstance(sensing, SwarmConfig):
        config = sensing
        return tuple(SENSORS[name](config) for name in config.sensors)
    return (NeighbourDetector(sensing, n_types), ObjectDetector(), HeadingSensor())


SENSORS: dict[str, Callable[[SwarmConfig], Sensor]] = {
    "neighbours": lambda c: NeighbourDetector(c.sensing, c.n_types),
    "objects": lambda c: ObjectDetector(),
    "heading": lambda c: HeadingSensor(),
    "chemical": lambda c: ChemicalSensor(c.sensing, c.layers.contamination_threshold),
    "command": lambda c: CommandSensor(),
    "own_type": lambda c: OwnTypeSensor(c.n_types),
}
"""Sensor name (``SwarmConfig.sensors``) -> its component built from the config. A new
sensor is a class here and one entry (and its name in ``config.SENSOR_NAMES``)."""
