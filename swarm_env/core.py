"""The array core: the whole swarm as arrays of shape (N, ...), stepped at once.

``Swarm(config).reset(seed)`` -> obs (N, obs_dim) float32;
``Swarm.step(actions)`` with actions (N,) ints in 0..8 ->
``(obs, rewards, terminated, truncated, info)``. All randomness comes from one
``numpy.random.Generator`` seeded at reset; the same seed gives the same
rollout, to the bit, whatever the number of threads.

Order of one step (SPEC.md), one method a stage:
1. ``_move``: every active agent's action is resolved against the occupancy at the
   start of the step and the world's own rule for a cell (``layers.cell_blocked``:
   walls, obstacles): blocked / contested / moved; then the terrain's draws (a move into
   a cell of cost c succeeds with probability 1 / c); headings follow successful moves;
2. ``_age``: the clock advances; agents whose lifetime has run out die (``terminated``)
   and vanish; dormant agents whose activation step has come become active;
3. ``_observe``, ``_rewards``: the observations of the agents alive now and of those
   that just died (their last observation; rows of agents dead before this step, or
   still dormant, are zero), then the rewards of the agents that acted
   (``rewards.REWARD_TERMS``), on the world as it is now (the spacing term comes from
   the neighbour detector's own pass);
4. at ``max_steps`` every agent still alive is ``truncated``.

Everything a step reads and carries to the next is one value, :class:`SwarmState`
(``Swarm.snapshot()`` / ``Swarm.restore(state)``).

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

from . import grid_moves, kernels, mission_metrics
from .config import COMPASS, SwarmConfig, direction_degrees
from .coverage import SweptArea, covered_area, stamps_in_bands
from .directions import EAST, MOVES, N_ACTIONS
from .dispersions import (
    PositionsError,
    check_not_blocked,
    initial_positions,
    validate_positions,
)
from .layers import World, build_world
from .metrics import SwarmMetrics, in_tolerance, motion_columns
from .mission_metrics import contour_radius
from .recycling import Recycler, recycles
from .rewards import REWARD_TERMS, TERM_NAMES, TaskSignals, compute_rewards
from .row_copies import ROW_COPIES, c_contiguous, mask_rows, zero_fill
from .sensors import SensingContext, Sensor, default_sensors
from .state import SwarmState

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
        The agents' sensor components, in observation order; by default those the
        config's ``sensors`` names (``sensors.default_sensors(config)``).
    """

    def __init__(self, config: SwarmConfig | None = None,
                 sensors: Sequence[Sensor] | None = None) -> None:
        self.config = config if config is not None else SwarmConfig()
        if not isinstance(self.config, SwarmConfig):
            raise TypeError(f"config must be a SwarmConfig, got {type(self.config).__name__}")
        self.sensors: tuple[Sensor, ...] = tuple(
            sensors if sensors is not None else default_sensors(self.config))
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
        self._grid_cell = max(1, int(np.ceil(self.config.sensing.max_range)))
        w = self.config.rewards
        self._reward_weights = np.array([getattr(w, name) for name in TERM_NAMES],
                                        dtype=np.float32)
        lo, hi = w.spacing_target - w.spacing_tolerance, w.spacing_target + w.spacing_tolerance
        self._spacing_band_sq = (float(lo * lo), float(hi * hi))
        self._nearest_radius = float(w.spacing_target + w.spacing_tolerance)
        """The nearest-neighbour pass's radius: the spacing band's upper edge (inches)."""
        self._nearest_r2 = np.int64(math.floor(self._nearest_radius ** 2))
        self._arena_ints = (int(arena[0]), int(arena[1])) if arena else (-1, -1)
        self._tracks_command = "command_efficiency" in self.config.task.metrics
        needed = {t.needs for t in REWARD_TERMS if getattr(w, t.name) != 0}
        self.computed_terms: frozenset[str] = frozenset(
            t.name for t in REWARD_TERMS
            if t.needs is None or t.needs in needed
            or (t.needs == "coverage" and self.config.track_coverage))
        """The reward terms this world computes (the rest are 0 whatever their weight): those
        needing nothing, coverage where tracked, a mission term where its world weighs one
        of its kind."""
        self._rewards_command = "command" in needed
        self._contour: tuple[float, float, float] | None = None
        """(centre x, centre y, radius) inches of the contour the contour terms reward."""
        if "contour" in needed:
            plume = self.config.layers.plumes[0]
            self._contour = (plume.x, plume.y, contour_radius(
                plume.sigma, plume.amplitude, self.config.task.contour_level))
        self._no_task_signals = TaskSignals.zeros(self.n_agents)
        self._has_commands = bool(self.config.task.commands)
        self._pending_rng: np.random.Generator | None = None
        """The generator before the first reset (``np_random``)."""
        self._state: SwarmState | None = None
        self._obs_arrays = Recycler(recycles((self.n_agents, self.obs_dim), np.float32))
        """Each step's observation array: last step's again where the caller dropped it."""
        self._term_arrays = Recycler(recycles((len(REWARD_TERMS), self.n_agents), np.float32))
        """Each step's (terms, N) reward-term rows, likewise (``info["reward_terms"]``)."""

    # -- public state -------------------------------------------------------------------------
    def _require_reset(self) -> SwarmState:
        if self._state is None:
            raise RuntimeError("the swarm has not been reset yet: call reset() first")
        return self._state

    @property
    def t(self) -> int:
        """Steps taken since reset (-1 before the first reset)."""
        return -1 if self._state is None else self._state.t

    @property
    def _rng(self) -> np.random.Generator | None:
        return self._pending_rng if self._state is None else self._state.rng

    @_rng.setter
    def _rng(self, rng: np.random.Generator) -> None:
        if self._state is None:
            self._pending_rng = rng
        else:
            self._state.rng = rng

    @property
    def np_random(self) -> np.random.Generator:
        if self._rng is None:
            self._rng = np.random.default_rng()
        return self._rng

    @property
    def positions(self) -> np.ndarray:
        """(N, 2) int64 cells (a copy); meaningless for the dead."""
        s = self._require_reset()
        return np.stack([s.x, s.y], axis=1)

    @property
    def headings(self) -> np.ndarray:
        """(N,) int64 heading index 0..7 (a copy)."""
        return self._require_reset().heading.copy()

    @property
    def alive(self) -> np.ndarray:
        """(N,) bool: alive and active (a copy)."""
        return self._require_reset().active.copy()

    @property
    def dormant(self) -> np.ndarray:
        """(N,) bool: present but not yet active (a copy)."""
        return self._require_reset().dormant.copy()

    @property
    def types(self) -> np.ndarray:
        return self._require_reset().types.copy()

    @property
    def world(self) -> World:
        """This episode's layers (obstacles, terrain, contamination), drawn at reset."""
        return self._require_reset().world

    @property
    def done(self) -> bool:
        """True once the time limit is reached or nobody is left to act or wake."""
        s = self._require_reset()
        return s.t >= self.config.max_steps or s.n_active + s.n_dormant == 0

    def blocked(self, cells: Any) -> np.ndarray:
        """(K, 2) int cells -> (K,) bool: True where the world itself (the arena's walls,
        obstacles) forbids the cell; robots are not counted."""
        return self._require_reset().world.blocked(cells)

    def command(self, t: int | None = None) -> tuple[float, float] | None:
        """The operator's command in force at step ``t`` (default: now) as (cos, sin), world
        frame; None when the world has no commands (``task.commands``)."""
        if not self._has_commands:
            return None
        s = self._require_reset()
        t = s.t if t is None else t
        k = int(np.searchsorted(s.command_starts, max(t, 0), side="right")) - 1
        angle = s.command_angles[k]
        return (math.cos(angle), math.sin(angle))

    def set_command(self, direction: str | float) -> None:
        """The operator commands ``direction`` (a compass name ``"E"``.. ``"SE"`` or degrees
        counter-clockwise from east) from now on, replacing the rest of the config's schedule.
        It is in force for the next step (its command-efficiency bookkeeping) and reported
        by the command sensor from the next observation on (the one the agents hold now was
        taken before it). ValueError for a world without commands or a direction that is not
        one; nothing is changed then."""
        s = self._require_reset()
        if not self._has_commands:
            raise ValueError("set_command: this world has no operator commands (give "
                             "task.commands, e.g. SwarmConfig.preset('retask'))")
        degrees = direction_degrees(direction)
        if degrees is None:
            raise ValueError(f"direction={direction!r} is invalid: allowed one of "
                             f"{list(COMPASS)} or a finite number of degrees")
        keep = s.command_starts < s.t
        s.command_starts = np.append(s.command_starts[keep], np.int64(s.t))
        s.command_angles = np.append(s.command_angles[keep], math.radians(degrees))

    def snapshot(self) -> SwarmState:
        """The whole state now, as a value (a deep copy): ``restore`` continues from it."""
        return self._require_reset().copy()

    def restore(self, state: SwarmState, rebuild: bool = False) -> None:
        """Continue from a ``snapshot`` of a swarm of the same config (a copy is taken).

        ``rebuild``: recompute the state's derived fields (the start-of-step occupancy and
        the action mask) from its positions and statuses, for a state changed by hand
        (positions moved, agents killed: keep ``present``/``active``/``dormant`` and the
        counts consistent); a snapshot restored either way continues bit for bit (a state
        changed by hand and restored without it moves against the old occupancy).
        """
        if not isinstance(state, SwarmState) or state.x.shape != (self.n_agents,):
            raise ValueError(f"state is invalid: allowed a SwarmState of {self.n_agents} agents "
                             f"(Swarm.snapshot() of a swarm with this config)")
        state = state.copy()
        if rebuild:
            conflict = kernels.first_occupant_conflict(state.x, state.y, state.present,
                                                       np.int64(kernels.table_bits(self.n_agents)))
            if conflict >= 0:
                raise PositionsError(f"state: agent {conflict} shares cell "
                                     f"({state.x[conflict]}, {state.y[conflict]}) with another")
            check_not_blocked(np.stack([state.x, state.y], axis=1)[state.present], state.world,
                              "state")
            bits = np.int64(kernels.table_bits(self.n_agents))
            keys, values = kernels.build_occupancy(state.x, state.y, state.present, bits)
            state.occupancy = (keys, values, bits)
            state.move_grid = None  # the hash-table path: the same moves as the grid's
            state.nearest = np.full(self.n_agents, -1, dtype=np.int64)  # not read by it
            adjacent = np.zeros((self.n_agents, 8), dtype=bool)
            kernels.adjacent_occupancy.serial(state.x, state.y, state.active, keys, values,
                                              bits, MOVES, *state.world.blocked_args, adjacent)
            state.action_mask = np.empty((self.n_agents, N_ACTIONS), dtype=bool)
            kernels.action_mask(state.active, adjacent, state.action_mask)
            if self.config.track_coverage:  # the steps stamp crescents: every active
                state.swept.add(state.x, state.y, state.active)  # agent's disc must be in
        self._state = state

    # -- reset ------------------------------------------------------------------------------
    def reset(self, seed: int | None = None,
              options: Mapping[str, Any] | None = None) -> np.ndarray:
        """Start an episode; returns obs (N, obs_dim) float32.

        ``options``: ``"positions"`` (N, 2) distinct integer cells, none on an obstacle;
        ``"activation_step"`` an int or (N,) ints >= 0 (agents stay dormant until
        that step); ``"types"`` (N,) ints in 0..n_types-1. Any other key is an error.
        Draws, in order: the layers (obstacles, terrain, plumes), the positions, the
        lifetimes, the sensors' states.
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
        world = build_world(cfg.layers, cfg.arena, rng)
        if given_pos is not None:
            check_not_blocked(given_pos, world, "options['positions']")
        positions = given_pos if given_pos is not None else initial_positions(rng, cfg, world)
        conflict = kernels.first_occupant_conflict(
            positions[:, 0].copy(), positions[:, 1].copy(), np.ones(n, bool),
            np.int64(kernels.table_bits(n)))
        if conflict >= 0:
            raise PositionsError(f"options['positions']: agent {conflict} shares cell "
                                 f"{tuple(int(v) for v in positions[conflict])} with another agent")
        swept = SweptArea(cfg.rewards.coverage_radius, cfg.arena)
        if cfg.track_coverage:  # may raise for a swarm spread too far: before any change
            swept.add(positions[:, 0].copy(), positions[:, 1].copy(), activation == 0)
        lifetime = (rng.exponential(cfg.death.mean_lifetime, size=n) if cfg.death.enabled
                    else np.full(n, np.inf))
        sensor_states = [s.init_state(rng, n) for s in self.sensors]
        x = np.ascontiguousarray(positions[:, 0], dtype=np.int64)
        y = np.ascontiguousarray(positions[:, 1], dtype=np.int64)
        dormant = activation > 0
        n_dormant = int(np.count_nonzero(dormant))
        tracked = n if self._tracks_command else 0
        command_starts, command_angles = cfg.task.command_angles()
        self._state = SwarmState(
            t=0, rng=rng, world=world, x=x, y=y, heading=np.full(n, EAST, dtype=np.int64),
            types=types, lifetime=lifetime, activation=activation, active=~dormant,
            dormant=dormant, present=np.ones(n, dtype=bool), n_active=n - n_dormant,
            n_dormant=n_dormant, start_x=x.copy(), start_y=y.copy(),
            x_motion=np.zeros(n, dtype=np.int64), y_motion=np.zeros(n, dtype=np.int64),
            along_command=np.zeros(tracked), path_length=np.zeros(tracked),
            command_starts=command_starts, command_angles=command_angles, blocked_total=0,
            deaths=0, sensor_states=sensor_states, swept=swept,
            action_mask=np.zeros((n, N_ACTIONS), dtype=bool), nearest=np.full(n, -1, np.int64),
            move_grid=None, occupancy=None)
        obs, _ = self._observe(self._state.active, self._next_key())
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
        generator = self._state.rng if self._state is not None else self.np_random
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
        if self._state is None:
            raise RuntimeError("step() called before reset()")
        if self.done:
            raise RuntimeError(f"the episode is over (t={self._state.t}, max_steps="
                               f"{self.config.max_steps}): call reset()")
        acts = self.validate_actions(actions)
        s = self._state
        cfg = self.config
        acted = s.active.copy()
        new_x, new_y, moved, blocked = self._move(s, acts, acted)
        if cfg.track_coverage:  # may refuse a swarm spread too far: before anything changes
            s.swept.reserve_step(new_x, new_y, s.present, moved, s.dormant, s.activation,
                                 s.t + 1)
        along = (self._along_command(s, new_x, new_y)
                 if self._tracks_command or self._rewards_command else None)
        task = self._task_signals(s, new_x, new_y, along)
        if along is not None and self._tracks_command:
            self._track_command(s, along, new_x, new_y, moved)
        dx = np.empty_like(s.x)
        kernels.commit_moves(s.x, s.y, new_x, new_y, moved, acts, s.heading, s.x_motion,
                             s.y_motion, dx)
        s.x, s.y = new_x, new_y
        s.blocked_total += int(np.count_nonzero(blocked))
        died, woke, n_died, n_woke = self._age(s, acted)
        new_cells = 0
        if cfg.track_coverage:  # a mover adds the crescent its move uncovered, a waker its disc
            new_cells = self._stamp_coverage(s, woke, n_woke, moved, acts)
        observers = s.active | died if n_died else s.active
        obs, nearest = self._observe(observers, self._next_key())
        rewards, terms = self._rewards(acted, dx, blocked, new_cells, nearest, task)
        truncated = (s.active.copy() if s.t >= cfg.max_steps
                     else np.zeros(self.n_agents, dtype=bool))
        info = {
            "alive": s.active.copy(), "dormant": s.dormant.copy(), "died": died.copy(),
            "moved": moved, "blocked": blocked, "action_mask": s.action_mask.copy(),
            "reward_terms": terms, "t": s.t,
        }
        return obs, rewards, died, truncated, info

    def _move(self, s: SwarmState, acts: np.ndarray, acted: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Stage 1: (new_x, new_y (N,) int64, moved, blocked (N,) bool) of the simultaneous
        moves against the start-of-step occupancy and ``layers.cell_blocked``, then terrain."""
        new_x = np.empty_like(s.x)
        new_y = np.empty_like(s.y)
        moved = np.empty(self.n_agents, dtype=bool)
        blocked = np.empty(self.n_agents, dtype=bool)
        move_key = self._next_key()
        world_args = s.world.blocked_args
        if s.move_grid is not None:  # the cells at the start of this step, as a grid
            shifts, (min_cx, min_cy, width, height, starts, ids, xs, ys) = s.move_grid
            resolve = grid_moves.resolve_moves_on_grid.for_agents(self.n_agents)
            resolve(s.x, s.y, acts, acted, starts, xs, ys, ids, np.int64(shifts[0]),
                    np.int64(shifts[1]), min_cx, min_cy, width, height, MOVES, *world_args,
                    move_key, s.nearest, self._nearest_r2, new_x, new_y, moved, blocked)
        else:  # ... or as a hash table
            keys, values, bits = s.occupancy
            kernels.resolve_moves(s.x, s.y, acts, acted, keys, values, bits, MOVES, *world_args,
                                  move_key, new_x, new_y, moved, blocked)
        if s.world.has_terrain:  # its own key: the paper's runs draw exactly as before
            world = s.world
            kernels.fail_terrain_moves(s.x, s.y, new_x, new_y, moved, blocked, world.terrain,
                                       np.int64(world.terrain_origin[0]),
                                       np.int64(world.terrain_origin[1]), self._next_key())
        return new_x, new_y, moved, blocked

    def _stamp_coverage(self, s: SwarmState, woke: np.ndarray, n_woke: int, moved: np.ndarray,
                        acts: np.ndarray) -> int:
        """The cells this step's arrivals newly cover, stamped into ``s.swept``: on threads,
        in bands of the start-of-step grid's rows (``coverage.band_starts``), where
        ``coverage.stamps_in_bands`` and that grid exists; else in turn (``_stamp_order``)."""
        if s.move_grid is None or not stamps_in_bands(self.n_agents):
            return s.swept.add_step(s.x, s.y, self._stamp_order(s, woke, n_woke), woke, moved,
                                    s.active, acts)
        shifts, grid = s.move_grid
        return s.swept.add_step_bands(s.x, s.y, grid, shifts[1], woke, moved, s.active, acts)

    @staticmethod
    def _stamp_order(s: SwarmState, woke: np.ndarray, n_woke: int) -> np.ndarray:
        """(K,) int64: the agents to stamp coverage for, in spatial order where known (the
        start-of-step grid's, which holds every agent active then, plus the ``n_woke`` that
        woke), else every agent by index."""
        if s.move_grid is None:
            return np.arange(s.x.shape[0], dtype=np.int64)
        starts, ids = s.move_grid[1][4], s.move_grid[1][5]
        members = ids[:starts[-1]]
        return np.concatenate([members, np.flatnonzero(woke)]) if n_woke else members

    def _along_command(self, s: SwarmState, new_x: np.ndarray, new_y: np.ndarray
                       ) -> np.ndarray:
        """(N,) float64 inches each agent moves along the command in force this step."""
        cos_a, sin_a = self.command(s.t)
        dx = (new_x - s.x).astype(np.float64)
        dy = (new_y - s.y).astype(np.float64)
        return dx * cos_a + dy * sin_a

    def _task_signals(self, s: SwarmState, new_x: np.ndarray, new_y: np.ndarray,
                      along_command: np.ndarray | None) -> TaskSignals:
        """The mission reward terms' inputs of this step's moves (before they commit): only
        those a term with a non-zero weight reads, zeros for the rest. ``along_command``:
        :meth:`_along_command`'s, where computed."""
        if not self._rewards_command and self._contour is None:
            return self._no_task_signals
        none = self._no_task_signals
        along, gap, approach = none.along, none.gap, none.approach
        if self._rewards_command:
            along = along_command.astype(np.float32)
        if self._contour is not None:
            cx, cy, radius = self._contour
            before = np.abs(np.hypot(s.x - cx, s.y - cy) - radius)
            after = np.abs(np.hypot(new_x - cx, new_y - cy) - radius)
            gap = after.astype(np.float32)
            approach = (before - after).astype(np.float32)
        return TaskSignals(along, gap, approach, self.config.task.contour_band)

    def _track_command(self, s: SwarmState, along: np.ndarray, new_x: np.ndarray,
                       new_y: np.ndarray, moved: np.ndarray) -> None:
        """The command-efficiency bookkeeping of this step's moves (before they commit);
        ``along``: :meth:`_along_command`'s."""
        s.along_command += along
        diagonal = (new_x != s.x) & (new_y != s.y)
        s.path_length += np.where(moved, np.where(diagonal, math.sqrt(2.0), 1.0), 0.0)

    def _age(self, s: SwarmState, acted: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, int, int]:
        """Stage 2: the clock advances, lifetimes run out, dormant agents wake.
        Returns (died, woke (N,) bool, number died, number woke)."""
        s.t += 1
        died = np.empty(self.n_agents, dtype=bool)
        woke = np.empty(self.n_agents, dtype=bool)
        n_died, n_woke = kernels.age_and_wake(s.t, acted, s.activation, s.lifetime, s.active,
                                              s.present, s.dormant, s.x, s.y, s.start_x,
                                              s.start_y, died, woke)
        s.deaths += n_died
        s.n_active += n_woke - n_died
        s.n_dormant -= n_woke
        if self._tracks_command and n_woke:
            s.along_command[woke] = 0.0
            s.path_length[woke] = 0.0
        return died, woke, n_died, n_woke

    def _rewards(self, acted: np.ndarray, dx: np.ndarray, blocked: np.ndarray, new_cells: int,
                 nearest: np.ndarray, task: TaskSignals
                 ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Stage 4: (rewards (N,) float32, the named terms (N,) float32) of the agents that
        acted (``rewards.REWARD_TERMS``)."""
        share = new_cells / max(int(np.count_nonzero(acted)), 1) if new_cells else 0.0
        rows = self._term_arrays.take((len(REWARD_TERMS), self.n_agents), np.float32,
                                      zero=False)
        return compute_rewards(acted, dx, blocked, nearest, self._spacing_band_sq, share,
                               self._reward_weights, task, rows)

    def nearest_neighbour_sq(self, observer: np.ndarray | None = None,
                             radius: float | None = None) -> np.ndarray:
        """(N,) int64: squared distance to the true nearest active agent within ``radius``
        (default: the spacing band's upper edge), -1 if none or not an observer."""
        s = self._require_reset()
        radius = self._nearest_radius if radius is None else float(radius)
        observer = s.active if observer is None else observer
        cell = max(1, int(np.ceil(radius)))
        bits = np.int64(kernels.table_bits(int(s.active.sum())))
        starts, items = kernels.build_grid(s.x, s.y, s.active, np.int64(cell), bits)
        out = np.empty(self.n_agents, dtype=np.int64)
        kernel = kernels.nearest_distance_sq.for_agents(self.n_agents)
        kernel(s.x, s.y, observer, starts, items, np.int64(cell), bits, radius, out)
        return out

    def spacing_ok(self, observer: np.ndarray | None = None) -> np.ndarray:
        """(N,) bool: true nearest neighbour within spacing_target +/- spacing_tolerance."""
        w = self.config.rewards
        observer = self._require_reset().active if observer is None else observer
        return in_tolerance(self.nearest_neighbour_sq(observer), w.spacing_target,
                            w.spacing_tolerance) & observer

    # -- observation ------------------------------------------------------------------------
    def _observe(self, observer: np.ndarray, key: np.uint64) -> tuple[np.ndarray, np.ndarray]:
        """Stage 3: (obs (N, obs_dim), nearest (N,) int64) of the world now.

        ``nearest`` is each observer's squared distance to its true nearest active
        neighbour within the spacing band's upper edge (-1 if none), taken from the
        neighbour detector's pass when it can give it. Also sets the state's action mask
        and its derived fields: the cells occupied now, which are the next step's
        start-of-step cells (``move_grid`` or ``occupancy``), and ``nearest``.
        """
        s = self._state
        n = self.n_agents
        ctx = self._sensing_context(s, observer, key, self._nearest_radius)
        # Rows the sensors leave alone read 0: zeroed on threads at large N.
        zero_on_threads = zero_fill.for_agents(n) is zero_fill.threaded
        obs = self._obs_arrays.take((n, self.obs_dim), np.float32, zero=not zero_on_threads)
        if zero_on_threads:
            zero_fill.threaded(obs.reshape(-1))
        for sensor, state, cols in zip(self.sensors, s.sensor_states, self.obs_slices.values()):
            sensor.observe(ctx, state, obs[:, cols])
        nearest = (ctx.nearest_sq if ctx.nearest_sq is not None
                   else self.nearest_neighbour_sq(observer))
        s.nearest = nearest  # within _nearest_radius, for the next step's moves
        mask = np.empty((n, N_ACTIONS), dtype=bool)
        adjacent = ctx.adjacent()
        if ROW_COPIES and c_contiguous(adjacent, np.bool_) and adjacent.shape == (n, 8):
            mask_rows.for_agents(n)(s.active, adjacent, mask)  # one store a row
        else:
            kernels.action_mask(s.active, adjacent, mask)
        s.action_mask = mask
        # The next step's start-of-step cells: the sensors' dense grid when it holds every
        # agent that occupies a cell, else the occupancy table.
        grid = ctx.built_dense_grid()
        s.move_grid = grid if grid is not None and ctx.visible_are_all_occupants() else None
        s.occupancy = ctx.occupancy_table() if s.move_grid is None else None
        return obs, nearest

    def _sensing_context(self, s: SwarmState, observer: np.ndarray, key: np.uint64,
                         nearest_radius: float | None) -> SensingContext:
        """What the sensors read of the world now: the agents ``observer`` (N,) bool see the
        active ones; ``key`` seeds the detection draws."""
        return SensingContext(x=s.x, y=s.y, heading=s.heading, types=s.types,
                              observer=observer, visible=s.active, key=key,
                              grid_cell=self._grid_cell, present=s.present,
                              arena=self._arena_ints, nearest_radius=nearest_radius,
                              occupants_visible=s.n_dormant == 0, world=s.world,
                              command=self.command(s.t) if self._has_commands else None)

    def observe_with(self, sensors: Sequence[Sensor], sensor_states: Sequence[Any],
                     key: int = 0) -> np.ndarray:
        """obs (N, sum of the sensors' widths) float32: the world now as other sensors would
        report it to the active agents (rows of the others are zero); the swarm does not
        change and its random stream is not drawn from.

        For privileged observations (a teacher that sees without error, an asymmetric
        critic): ``sensors`` e.g. ``default_sensors(config)`` of the same world with
        ``imperfect=False``, ``sensor_states`` their ``init_state`` values; ``key`` (an int in
        0..2**64-1) seeds the detection draws of sensors that make any.
        """
        s = self._require_reset()
        sensors, sensor_states = tuple(sensors), tuple(sensor_states)
        if len(sensors) != len(sensor_states):
            raise ValueError(f"sensor_states has {len(sensor_states)} entries: allowed one per "
                             f"sensor ({len(sensors)})")
        if isinstance(key, bool) or not isinstance(key, (int, np.integer)) \
                or not 0 <= int(key) < 2**64:
            raise ValueError(f"key={key!r} is invalid: allowed an int in 0..2**64-1")
        ctx = self._sensing_context(s, s.active, np.uint64(key), None)
        widths = [sensor.width for sensor in sensors]
        obs = np.zeros((self.n_agents, sum(widths)), dtype=np.float32)
        start = 0
        for sensor, state, width in zip(sensors, sensor_states, widths):
            sensor.observe(ctx, state, obs[:, start:start + width])
            start += width
        return obs

    @property
    def action_mask(self) -> np.ndarray:
        """(N, 9) bool: moves into free cells (stay always allowed) for the next step."""
        return self._require_reset().action_mask.copy()

    # -- true state and metrics -------------------------------------------------------------
    def state(self) -> np.ndarray:
        """(N, 6) float32 true state, columns ``STATE_COLUMNS``; dead rows are zero."""
        s = self._require_reset()
        life_left = np.where(np.isfinite(s.lifetime),
                             s.lifetime - np.maximum(s.t - s.activation, 0), -1.0)
        out = np.stack([s.x, s.y, s.heading, s.active, s.dormant, life_left],
                       axis=1).astype(np.float32)
        out[~s.present] = 0.0
        return out

    def metrics(self, mission: bool = True) -> SwarmMetrics:
        """The episode so far, over the agents active now (SPEC.md, Table 1 and spacing),
        and the mission metrics the config's ``task.metrics`` names (``mission=False``:
        None, skipping what can cost a pass over the whole map, e.g. ``mapped_fraction``)."""
        s = self._require_reset()
        live = s.active
        cols = motion_columns(s.x[live] - s.start_x[live], s.y[live] - s.start_y[live],
                              s.x_motion[live], s.y_motion[live])
        n_live = int(live.sum())
        spacing = float(self.spacing_ok().sum()) / n_live if n_live else 0.0
        disc = s.swept.disc
        return SwarmMetrics(
            step=s.t, alive=n_live, deaths=s.deaths, spacing_in_tolerance=spacing,
            covered_area=covered_area(s.x, s.y, live, disc, self.config.arena)
            if self.config.track_coverage
            else 0,
            swept_area=s.swept.total, blocked_moves=s.blocked_total, **cols,
            **(self._mission_metrics(s) if mission else {}))

    def _mission_metrics(self, s: SwarmState) -> dict[str, float]:
        """The metrics of ``config.task.metrics`` (``mission_metrics.METRICS``), by name."""
        return {name: mission_metrics.METRICS[name](s, self.config)
                for name in self.config.task.metrics}
