"""The array core: the whole swarm as arrays of shape (N, ...), stepped at once.

``Swarm(config).reset(seed)`` -> obs (N, obs_dim) float32;
``Swarm.step(actions)`` with actions (N,) ints in 0..8 ->
``(obs, rewards, terminated, truncated, info)``. All randomness comes from one
``numpy.random.Generator`` seeded at reset; the same seed gives the same
rollout, to the bit, whatever the number of threads.

Order of one step (SPEC.md):
1. every active agent's action is resolved against the occupancy at the start
   of the step (blocked / contested / moved), headings follow successful moves;
2. the clock advances; agents whose lifetime has run out die (``terminated``)
   and vanish; dormant agents whose activation step has come become active;
3. the observations of the agents alive now and of those that just died (their
   last observation; rows of agents dead before this step, or still dormant,
   are zero), then the rewards of the agents that acted, on the world as it is
   now (the spacing term comes from the neighbour detector's own pass);
4. at ``max_steps`` every agent still alive is ``truncated``.

Agent status: *active* (alive and acting), *dormant* (present, occupying its
cell and seen by object detectors, but not acting, not ageing and not seen by
neighbour detectors until its activation step), *dead* (gone).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from . import grid_moves, kernels, simd
from .config import SwarmConfig
from .coverage import SweptArea, covered_area
from .directions import EAST, MOVES, N_ACTIONS
from .dispersions import PositionsError, initial_positions, validate_positions
from .metrics import SwarmMetrics, in_tolerance, motion_columns
from .parallel import use_parallel
from .sensors import SensingContext, Sensor, default_sensors

_RAW_IS_UINT64 = (np.random.PCG64, np.random.PCG64DXSM, np.random.Philox, np.random.SFC64)
"""Bit generators whose raw output is the 64-bit draw ``Generator.integers`` takes for the
whole uint64 range (MT19937's raw output is 32-bit)."""

RESET_OPTIONS: tuple[str, ...] = ("positions", "activation_step", "types")
"""Keys allowed in ``reset(options=...)``."""

STATE_COLUMNS: tuple[str, ...] = ("x", "y", "heading", "alive", "dormant", "life_left")
"""Columns of :meth:`Swarm.state` (cells, cells, heading index 0..7, flag, flag, steps)."""


class Swarm:
    """N robots on the integer plane (or a walled arena), stepped as arrays.

    Parameters
    ----------
    config:
        The world; ``SwarmConfig()`` (the paper's perfect run) by default.
    sensors:
        The agents' sensor components, in observation order; by default
        ``default_sensors(config.sensing, config.n_types)``.
    """

    def __init__(self, config: SwarmConfig | None = None,
                 sensors: Sequence[Sensor] | None = None) -> None:
        self.config = config if config is not None else SwarmConfig()
        if not isinstance(self.config, SwarmConfig):
            raise TypeError(f"config must be a SwarmConfig, got {type(self.config).__name__}")
        self.sensors: tuple[Sensor, ...] = tuple(
            sensors if sensors is not None
            else default_sensors(self.config.sensing, self.config.n_types))
        for sensor in self.sensors:
            if not isinstance(sensor, Sensor):
                raise TypeError(f"sensor {sensor!r} does not implement the Sensor protocol")
        self.n_agents = self.config.n_agents
        self.obs_slices: dict[str, slice] = {}
        """Name of each sensor's class -> its columns of the observation."""
        start = 0
        for sensor in self.sensors:
            name = type(sensor).__name__
            if name in self.obs_slices:
                name = f"{name}_{len(self.obs_slices)}"
            self.obs_slices[name] = slice(start, start + sensor.width)
            start += sensor.width
        self.obs_dim = start
        lows, highs = zip(*(s.bounds() for s in self.sensors)) if self.sensors else ((), ())
        self.obs_low = np.concatenate(lows).astype(np.float32) if lows else np.zeros(0, np.float32)
        self.obs_high = np.concatenate(highs).astype(np.float32) if highs else np.zeros(0, np.float32)
        self.obs_columns: tuple[str, ...] = tuple(c for s in self.sensors for c in s.columns())
        arena = self.config.arena
        self._arena_w, self._arena_h = (np.int64(arena[0]), np.int64(arena[1])) if arena else (
            np.int64(-1), np.int64(-1))
        self._grid_cell = max(1, int(np.ceil(self.config.sensing.max_range)))
        self._rng: np.random.Generator | None = None
        self._swept = SweptArea(self.config.rewards.coverage_radius, self.config.arena)
        w = self.config.rewards
        self._reward_weights = np.array([w.progress, w.spacing, w.blocked, w.coverage],
                                        dtype=np.float32)
        lo, hi = w.spacing_target - w.spacing_tolerance, w.spacing_target + w.spacing_tolerance
        self._spacing_band_sq = (float(lo * lo), float(hi * hi))
        self._nearest_radius = float(w.spacing_target + w.spacing_tolerance)
        """The nearest-neighbour pass's radius: the spacing band's upper edge (inches)."""
        self._nearest_r2 = np.int64(math.floor(self._nearest_radius ** 2))
        self._arena_ints = (int(self._arena_w), int(self._arena_h))
        self._t = -1

    # -- public state -------------------------------------------------------------------------
    def _require_reset(self) -> None:
        if self._t < 0:
            raise RuntimeError("the swarm has not been reset yet: call reset() first")

    @property
    def t(self) -> int:
        """Steps taken since reset (-1 before the first reset)."""
        return self._t

    @property
    def np_random(self) -> np.random.Generator:
        if self._rng is None:
            self._rng = np.random.default_rng()
        return self._rng

    @property
    def positions(self) -> np.ndarray:
        """(N, 2) int64 cells (a copy); meaningless for the dead."""
        self._require_reset()
        return np.stack([self._x, self._y], axis=1)

    @property
    def headings(self) -> np.ndarray:
        """(N,) int64 heading index 0..7 (a copy)."""
        self._require_reset()
        return self._heading.copy()

    @property
    def alive(self) -> np.ndarray:
        """(N,) bool: alive and active (a copy)."""
        self._require_reset()
        return self._active.copy()

    @property
    def dormant(self) -> np.ndarray:
        """(N,) bool: present but not yet active (a copy)."""
        self._require_reset()
        return self._dormant.copy()

    @property
    def types(self) -> np.ndarray:
        self._require_reset()
        return self._types.copy()

    @property
    def done(self) -> bool:
        """True once the time limit is reached or nobody is left to act or wake."""
        self._require_reset()
        return self._t >= self.config.max_steps or self._n_active + self._n_dormant == 0

    # -- reset ------------------------------------------------------------------------------
    def reset(self, seed: int | None = None,
              options: Mapping[str, Any] | None = None) -> np.ndarray:
        """Start an episode; returns obs (N, obs_dim) float32.

        ``options``: ``"positions"`` (N, 2) distinct integer cells;
        ``"activation_step"`` an int or (N,) ints >= 0 (agents stay dormant until
        that step); ``"types"`` (N,) ints in 0..n_types-1. Any other key is an error.
        """
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"options={options!r:.80} is invalid: allowed None or a mapping with "
                             f"keys from {list(RESET_OPTIONS)}")
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}: allowed {list(RESET_OPTIONS)}")
        if seed is not None and (not isinstance(seed, (int, np.integer))
                                 or isinstance(seed, bool) or seed < 0):
            raise ValueError(f"seed={seed!r} is invalid: allowed None or an int >= 0")
        n = self.n_agents
        cfg = self.config
        # Check everything given before drawing anything, so a bad option changes nothing.
        given_pos = (validate_positions(options["positions"], n, cfg.arena)
                     if "positions" in options else None)
        activation = self._parse_activation(options.get("activation_step", 0))
        types = self._parse_types(options.get("types"))
        # The new generator replaces the old one only once the options are known to be good.
        rng = (np.random.default_rng(int(seed)) if seed is not None
               else copy.deepcopy(self.np_random))  # a failed reset leaves it untouched
        positions = given_pos if given_pos is not None else initial_positions(rng, cfg)
        conflict = kernels.first_occupant_conflict(
            positions[:, 0].copy(), positions[:, 1].copy(), np.ones(n, bool),
            np.int64(kernels.table_bits(n)))
        if conflict >= 0:
            raise PositionsError(f"options['positions']: agent {conflict} shares cell "
                                 f"{tuple(int(v) for v in positions[conflict])} with another agent")
        swept = SweptArea(cfg.rewards.coverage_radius, cfg.arena)
        if cfg.track_coverage:  # may raise for a swarm spread too far: before any change
            swept.add(positions[:, 0].copy(), positions[:, 1].copy(), activation == 0)
        self._rng = rng
        lifetime = (rng.exponential(cfg.death.mean_lifetime, size=n) if cfg.death.enabled
                    else np.full(n, np.inf))
        self._sensor_states = [s.init_state(rng, n) for s in self.sensors]
        self._x = np.ascontiguousarray(positions[:, 0], dtype=np.int64)
        self._y = np.ascontiguousarray(positions[:, 1], dtype=np.int64)
        self._heading = np.full(n, EAST, dtype=np.int64)
        self._types = types
        self._lifetime = lifetime
        self._activation = activation
        self._dormant = activation > 0
        self._present = np.ones(n, dtype=bool)
        self._active = ~self._dormant
        self._n_dormant = int(np.count_nonzero(self._dormant))
        self._n_active = n - self._n_dormant
        self._start_x = self._x.copy()
        self._start_y = self._y.copy()
        self._x_motion = np.zeros(n, dtype=np.int64)
        self._y_motion = np.zeros(n, dtype=np.int64)
        self._blocked_total = 0
        self._deaths = 0
        self._t = 0
        self._swept = swept
        obs, self._action_mask, _ = self._observe(self._active, self._next_key())
        return obs

    def _parse_activation(self, value: Any) -> np.ndarray:
        array = np.asarray(value)
        if array.ndim == 0:
            array = np.full(self.n_agents, array)
        if (array.shape != (self.n_agents,) or array.dtype.kind not in "iu" or (array < 0).any()
                or (array.size and int(array.max()) > 2**62)):
            raise ValueError(f"options['activation_step'] is invalid: allowed an int in 0..2**62 "
                             f"or ({self.n_agents},) such ints; got {value!r:.80}")
        return array.astype(np.int64)

    def _parse_types(self, value: Any) -> np.ndarray:
        if value is None:
            return np.zeros(self.n_agents, dtype=np.int64)
        array = np.asarray(value)
        k = self.config.n_types
        if (array.shape != (self.n_agents,) or array.dtype.kind not in "iu"
                or (array < 0).any() or (array >= k).any()):
            raise ValueError(f"options['types'] is invalid: allowed ({self.n_agents},) ints in "
                             f"0..{k - 1} (n_types={k}); got {value!r:.80}")
        return array.astype(np.int64)

    def _next_key(self) -> np.uint64:
        """A uniform 64-bit key from np_random: integers(0, 2**64 - 1, endpoint=True), read
        as the bit generator's raw output where that is the same 64-bit draw (10 x faster)."""
        generator = self.np_random
        if type(generator.bit_generator) in _RAW_IS_UINT64:
            return np.uint64(generator.bit_generator.random_raw())
        return generator.integers(0, 2**64 - 1, dtype=np.uint64, endpoint=True)

    # -- step -------------------------------------------------------------------------------
    def validate_actions(self, actions: Any) -> np.ndarray:
        """Check an action array: shape (N,), integers in 0..8. Returns it as int64."""
        array = np.asarray(actions)
        if array.shape != (self.n_agents,):
            raise ValueError(f"actions has shape {array.shape}: allowed ({self.n_agents},)")
        if array.dtype.kind not in "iu":
            raise ValueError(f"actions has dtype {array.dtype}: allowed integers 0..{N_ACTIONS - 1}")
        acts = array.astype(np.int64, copy=False)  # uint64 beyond int64 turn negative
        i = kernels.first_outside(acts, np.int64(N_ACTIONS))
        if i >= 0:
            raise ValueError(f"actions[{i}]={array[i]} is invalid: allowed 0..{N_ACTIONS - 1}")
        return acts

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        """Advance one step. See the module docstring for the order of events.

        Returns obs (N, obs_dim) float32, rewards (N,) float32, terminated (N,)
        bool (died this step), truncated (N,) bool (alive at the time limit), and
        info: ``alive``, ``dormant``, ``died``, ``moved``, ``blocked`` (N,) bool,
        ``action_mask`` (N, 9) bool for the next step, ``reward_terms`` (dict of
        (N,) float32), ``t``.
        """
        if self._t < 0:
            raise RuntimeError("step() called before reset()")
        if self.done:
            raise RuntimeError(f"the episode is over (t={self._t}, max_steps="
                               f"{self.config.max_steps}): call reset()")
        acts = self.validate_actions(actions)
        cfg = self.config
        acted = self._active.copy()
        new_x = np.empty_like(self._x)
        new_y = np.empty_like(self._y)
        moved = np.empty(self.n_agents, dtype=bool)
        blocked = np.empty(self.n_agents, dtype=bool)
        move_key = self._next_key()
        if self._move_grid is not None:  # the cells at the start of this step, as a grid
            shifts, (min_cx, min_cy, width, height, starts, ids, xs, ys) = self._move_grid
            resolve = (grid_moves.resolve_moves_on_grid_parallel if use_parallel(self.n_agents)
                       else grid_moves.resolve_moves_on_grid)
            resolve(self._x, self._y, acts, acted, starts, xs, ys, ids, np.int64(shifts[0]),
                    np.int64(shifts[1]), min_cx, min_cy, width, height, MOVES, self._arena_w,
                    self._arena_h, move_key, self._nearest, self._nearest_r2, new_x, new_y,
                    moved, blocked)
        else:  # ... or as a hash table
            keys, values, bits = self._occupancy
            kernels.resolve_moves(self._x, self._y, acts, acted, keys, values, bits, MOVES,
                                  self._arena_w, self._arena_h, move_key, new_x, new_y, moved,
                                  blocked)
        if cfg.track_coverage:  # may refuse a swarm spread too far: before anything changes
            waking = self._dormant & (self._activation <= self._t + 1)
            self._swept.check(new_x, new_y, self._present & (moved | waking))
        dx = np.empty_like(self._x)
        kernels.commit_moves(self._x, self._y, new_x, new_y, moved, acts, self._heading,
                             self._x_motion, self._y_motion, dx)
        self._x, self._y = new_x, new_y
        self._blocked_total += int(np.count_nonzero(blocked))
        self._t += 1
        t = self._t
        died = np.empty(self.n_agents, dtype=bool)
        woke = np.empty(self.n_agents, dtype=bool)
        n_died, n_woke = kernels.age_and_wake(t, acted, self._activation, self._lifetime,
                                              self._active, self._present, self._dormant,
                                              self._x, self._y, self._start_x, self._start_y,
                                              died, woke)
        self._deaths += n_died
        self._n_active += n_woke - n_died
        self._n_dormant -= n_woke
        new_cells = 0
        if cfg.track_coverage:
            new_cells = self._swept.add(self._x, self._y, self._active & (moved | woke))
        observers = self._active | died if n_died else self._active
        obs, self._action_mask, nearest = self._observe(observers, self._next_key())
        rewards, terms = self._rewards(acted, dx, blocked, new_cells, nearest)
        truncated = (self._active.copy() if t >= cfg.max_steps
                     else np.zeros(self.n_agents, dtype=bool))
        info = {
            "alive": self._active.copy(), "dormant": self._dormant.copy(), "died": died.copy(),
            "moved": moved, "blocked": blocked, "action_mask": self._action_mask.copy(),
            "reward_terms": terms, "t": t,
        }
        return obs, rewards, died, truncated, info

    def _rewards(self, acted: np.ndarray, dx: np.ndarray, blocked: np.ndarray, new_cells: int,
                 nearest: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(rewards (N,) float32, the named terms (N,) float32) of the agents that acted."""
        n = self.n_agents
        terms = {name: np.empty(n, dtype=np.float32)
                 for name in ("progress", "spacing", "blocked", "coverage")}
        rewards = np.empty(n, dtype=np.float32)
        share = new_cells / max(int(np.count_nonzero(acted)), 1) if new_cells else 0.0
        band_lo2, band_hi2 = self._spacing_band_sq
        kernels.reward_terms(acted, dx, blocked, nearest, band_lo2, band_hi2, share,
                             self._reward_weights,
                             terms["progress"], terms["spacing"], terms["blocked"],
                             terms["coverage"], rewards)
        return rewards, terms

    def nearest_neighbour_sq(self, observer: np.ndarray | None = None,
                             radius: float | None = None) -> np.ndarray:
        """(N,) int64: squared distance to the true nearest active agent within ``radius``
        (default: the spacing band's upper edge), -1 if none or not an observer."""
        radius = self._nearest_radius if radius is None else float(radius)
        observer = self._active if observer is None else observer
        cell = max(1, int(np.ceil(radius)))
        bits = np.int64(kernels.table_bits(int(self._active.sum())))
        starts, items = kernels.build_grid(self._x, self._y, self._active, np.int64(cell), bits)
        out = np.empty(self.n_agents, dtype=np.int64)
        kernel = (kernels.nearest_distance_sq if use_parallel(self.n_agents)
                  else kernels.nearest_distance_sq_serial)
        kernel(self._x, self._y, observer, starts, items, np.int64(cell), bits, radius, out)
        return out

    def spacing_ok(self, observer: np.ndarray | None = None) -> np.ndarray:
        """(N,) bool: true nearest neighbour within spacing_target +/- spacing_tolerance."""
        w = self.config.rewards
        observer = self._active if observer is None else observer
        return in_tolerance(self.nearest_neighbour_sq(observer), w.spacing_target,
                            w.spacing_tolerance) & observer

    # -- observation ------------------------------------------------------------------------
    def _observe(self, observer: np.ndarray, key: np.uint64
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(obs (N, obs_dim), action mask (N, 9), nearest (N,) int64) of the world now.

        ``nearest`` is each observer's squared distance to its true nearest active
        neighbour within the spacing band's upper edge (-1 if none), taken from the
        neighbour detector's pass when it can give it. Also keeps the cells occupied
        now, which are the next step's start-of-step cells (``_move_grid`` or
        ``_occupancy``), and ``nearest`` (``_nearest``, within ``_nearest_r2``) for the
        next step's moves.
        """
        n = self.n_agents
        ctx = SensingContext(x=self._x, y=self._y, heading=self._heading, types=self._types,
                             observer=observer, visible=self._active, key=key,
                             grid_cell=self._grid_cell, present=self._present,
                             arena=self._arena_ints, nearest_radius=self._nearest_radius,
                             occupants_visible=self._n_dormant == 0)
        obs = np.zeros((n, self.obs_dim), dtype=np.float32)
        for sensor, state, cols in zip(self.sensors, self._sensor_states,
                                       self.obs_slices.values()):
            sensor.observe(ctx, state, obs[:, cols])
        nearest = (ctx.nearest_sq if ctx.nearest_sq is not None
                   else self.nearest_neighbour_sq(observer))
        self._nearest = nearest  # within _nearest_radius, for the next step's moves
        mask = np.empty((n, N_ACTIONS), dtype=bool)
        adjacent = ctx.adjacent()
        if simd.ROW_COPIES and simd.c_contiguous(adjacent, np.bool_) and adjacent.shape == (n, 8):
            simd.mask_rows(self._active, adjacent, mask)  # one store a row
        else:
            kernels.action_mask(self._active, adjacent, mask)
        # The next step's start-of-step cells: the sensors' dense grid when it holds every
        # agent that occupies a cell, else the occupancy table.
        grid = ctx.built_dense_grid()
        self._move_grid = grid if grid is not None and ctx.visible_are_all_occupants() else None
        self._occupancy = ctx.occupancy_table() if self._move_grid is None else None
        return obs, mask, nearest

    @property
    def action_mask(self) -> np.ndarray:
        """(N, 9) bool: moves into free cells (stay always allowed) for the next step."""
        self._require_reset()
        return self._action_mask.copy()

    # -- true state and metrics -------------------------------------------------------------
    def state(self) -> np.ndarray:
        """(N, 6) float32 true state, columns ``STATE_COLUMNS``; dead rows are zero."""
        self._require_reset()
        life_left = np.where(np.isfinite(self._lifetime),
                             self._lifetime - np.maximum(self._t - self._activation, 0), -1.0)
        out = np.stack([self._x, self._y, self._heading, self._active, self._dormant,
                        life_left], axis=1).astype(np.float32)
        out[~self._present] = 0.0
        return out

    def metrics(self) -> SwarmMetrics:
        """The episode so far, over the agents active now (SPEC.md, Table 1 and spacing)."""
        self._require_reset()
        live = self._active
        cols = motion_columns(self._x[live] - self._start_x[live],
                              self._y[live] - self._start_y[live],
                              self._x_motion[live], self._y_motion[live])
        n_live = int(live.sum())
        spacing = float(self.spacing_ok().sum()) / n_live if n_live else 0.0
        disc = self._swept.disc
        return SwarmMetrics(
            step=self._t, alive=n_live, deaths=self._deaths, spacing_in_tolerance=spacing,
            covered_area=covered_area(self._x, self._y, live, disc, self.config.arena)
            if self.config.track_coverage
            else 0,
            swept_area=self._swept.total, blocked_moves=self._blocked_total, **cols)
