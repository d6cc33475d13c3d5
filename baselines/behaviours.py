"""The paper's behaviours as components of a subsumption stack (section 3.4).

Every behaviour has the same interface: ``behaviour(obs, layout, proposed) ->
actions``, where ``obs`` is (N, obs_dim), ``proposed`` (N,) int64 is what the
layers below it want (``NO_ACTION`` = -1 where none of them has an opinion),
and the result (N,) int64 is what this layer passes up: ``proposed`` where the
behaviour is not triggered, its own action where it suppresses the layers
below. Actions are 0..8 (stay, E, NE, N, NW, W, SW, S, SE). Nothing here loops
over agents; nothing reads the world, only the observation rows.

- :class:`Wandering` (lowest): move in a fixed direction (east by default), or
  a seeded random walk.
- :class:`GroupFormation`: the social potential field F(A); if |F(A)| exceeds
  the critical force, move in the direction of F(A) rounded to the nearest of
  the eight moves; otherwise (the neutral zone) leave the lower layers' action.
  Two remedies for imperfect sensing are options of it (0: the paper's):
  ``residual_decay`` (a per-agent moving average of F(A) over steps) and
  ``angle_gain`` (forces weighted by the neighbour's bearing).
- :class:`CollisionAvoidance` (highest): if the intended cell is occupied, try
  90 degrees to the right (clockwise), then again, up to a full circle; if all
  are occupied, stay.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numba import njit

from swarm_env import libm
from swarm_env.directions import ACTION_NAMES, action_of_angle

from .forces import ForceField, ForceFunction, PairForceField, _is_real, check_angle_gain, net_force
from .layout import ObsLayout

NO_ACTION: int = -1
"""A layer's "no opinion": the controller turns what is left of it into stay (0)."""

STAY: int = 0


@runtime_checkable
class Behaviour(Protocol):
    """One layer of the subsumption stack."""

    name: str

    def reset(self, seed: int | None = None) -> None:
        """Start of an episode: reseed any randomness, clear any memory."""
        ...

    def __call__(self, obs: np.ndarray, layout: ObsLayout, proposed: np.ndarray) -> np.ndarray:
        """obs (N, obs_dim), proposed (N,) int64 (-1: none) -> actions (N,) int64 (-1: none)."""
        ...


def parse_direction(direction: int | str) -> int:
    """A move as an action 1..8, from its name (``"E"``, ``"NE"``, ...) or its number."""
    if isinstance(direction, str) and direction.upper() in ACTION_NAMES[1:]:
        return ACTION_NAMES.index(direction.upper())
    if isinstance(direction, (int, np.integer)) and not isinstance(direction, bool) \
            and 1 <= direction <= 8:
        return int(direction)
    raise ValueError(f"direction={direction!r} is invalid: allowed one of "
                     f"{list(ACTION_NAMES[1:])} or an action 1..8")


class Wandering:
    """Move when nothing else does: a fixed direction, or a uniform random walk.

    ``direction``: a move name or action 1..8 (default ``"E"``, the paper's), or
    ``"random"``: each agent picks one of the 8 moves uniformly each step, from
    a generator seeded by ``reset(seed)``.
    """

    name = "wandering"

    def __init__(self, direction: int | str = "E", seed: int | None = None) -> None:
        self.random_walk = isinstance(direction, str) and direction.lower() == "random"
        self.action = STAY if self.random_walk else parse_direction(direction)
        self._rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray, layout: ObsLayout, proposed: np.ndarray) -> np.ndarray:
        n = len(obs)
        mine = (self._rng.integers(1, 9, size=n, dtype=np.int64) if self.random_walk
                else np.full(n, self.action, dtype=np.int64))
        return np.where(proposed == NO_ACTION, mine, proposed)

    def __repr__(self) -> str:
        return f"Wandering({'random' if self.random_walk else ACTION_NAMES[self.action]!r})"


def check_residual_decay(residual_decay: Any) -> float:
    """``residual_decay`` lambda as a float; ValueError unless a finite number in [0, 1)."""
    if not _is_real(residual_decay) or not 0.0 <= residual_decay < 1.0:
        raise ValueError(f"residual_decay={residual_decay!r} is invalid: allowed a finite number"
                         f" in [0, 1) (0: the paper's forces, no memory)")
    return float(residual_decay)


class GroupFormation:
    """Reif and Wang's social potential field with the paper's critical force.

    ``force``: a ForceFunction (every neighbour type alike; the paper's by
    default), a ForceField, a mapping neighbour type -> ForceFunction, or a
    PairForceField / mapping (own type, neighbour type) -> ForceFunction (the
    observation must then have an ``own_type`` column).
    ``critical_force``: |F| must exceed it (strictly) to act (>= 0; 5 in the
    paper); at or below it the agent is in the neutral zone and the lower
    layers decide.

    Remedies (both 0 by default: the paper's behaviour, bit for bit):

    - ``residual_decay`` lambda in [0, 1): the force used at step t is
      F_used(t) = (1 - lambda) F(t) + lambda F_used(t - 1), F_used = 0 before the
      first step; the critical-force test and the direction use F_used. The
      memory is per observation row: the layer is stateful. ``reset(seed)``
      clears it; the first call after a reset sizes it to that call's N rows,
      and every later call must pass the same N rows in the same order (the
      Swarm's full (N, obs_dim) batch, dead agents' rows included), else
      ValueError. Through PettingZoo's dicts (where the dead drop out) use
      ``DictPolicy(controller, env.possible_agents)``, which keeps every row.
    - ``angle_gain`` k in [-1, 1]: f(d, theta) = f(d) (1 + k cos theta), theta
      the neighbour's perceived relative bearing (see :func:`net_force`).
    """

    name = "group_formation"

    def __init__(self, force: ForceFunction | ForceField | PairForceField
                 | Mapping[int, ForceFunction] | Mapping[tuple[int, int], ForceFunction]
                 | None = None, critical_force: float = 5.0, residual_decay: float = 0.0,
                 angle_gain: float = 0.0) -> None:
        self.field = ForceField.of(force if force is not None else ForceFunction())
        if not isinstance(critical_force, (int, float, np.number)) or isinstance(
                critical_force, bool) or not np.isfinite(critical_force) or critical_force < 0:
            raise ValueError(f"critical_force={critical_force!r} is invalid: allowed a finite "
                             f"number >= 0")
        self.critical_force = float(critical_force)
        self.residual_decay = check_residual_decay(residual_decay)
        self.angle_gain = check_angle_gain(angle_gain)
        self._used: np.ndarray | None = None
        """(N, 2) float64 F_used of the last call (None: no call since the last reset)."""

    @property
    def needs_own_type(self) -> bool:
        """True when the field is keyed by (own type, neighbour type) pairs."""
        return isinstance(self.field, PairForceField)

    @property
    def used_force(self) -> np.ndarray | None:
        """(N, 2) float64 world-frame force the last call acted on (F_used; F itself when
        ``residual_decay`` is 0), a copy; None before the first call after a reset."""
        return None if self._used is None else self._used.copy()

    def reset(self, seed: int | None = None) -> None:
        """Clear the residual-force memory (F_used = 0 before the next first step)."""
        self._used = None

    def force(self, obs: np.ndarray, layout: ObsLayout) -> np.ndarray:
        """F(A) of every row at this step, (N, 2) float64, world frame (no memory)."""
        return net_force(layout, obs, self.field, self.angle_gain)

    def _residual(self, f: np.ndarray) -> np.ndarray:
        """F_used from this step's F (N, 2) and the memory; updates the memory."""
        lam = self.residual_decay
        if lam == 0.0:
            self._used = f
            return f
        previous = self._used
        if previous is None:
            previous = np.zeros_like(f)
        elif previous.shape != f.shape:
            raise ValueError(
                f"obs has {len(f)} rows but this GroupFormation (residual_decay={lam}) holds "
                f"the residual forces of {len(previous)} agents since its last reset: a "
                f"stateful controller needs the full (N, obs_dim) batch every step (the "
                f"Swarm's form, dead agents' rows included), or reset(seed) before a new N")
        used = (1.0 - lam) * f + lam * previous
        self._used = used
        return used

    def __call__(self, obs: np.ndarray, layout: ObsLayout, proposed: np.ndarray) -> np.ndarray:
        f = self._residual(self.force(obs, layout))
        active = np.hypot(f[:, 0], f[:, 1]) > self.critical_force
        return np.where(active, action_of_angle(libm.arctan2(f[:, 1], f[:, 0])), proposed)

    def __repr__(self) -> str:
        extra = "".join(f", {n}={getattr(self, n)}" for n in ("residual_decay", "angle_gain")
                        if getattr(self, n) != 0.0)
        return (f"GroupFormation(field={self.field!r}, critical_force={self.critical_force}"
                f"{extra})")


@njit(cache=True)
def _avoid(proposed, occupied, turns, out):
    """out[i]: proposed[i] when it is not a move; else the first of the moves proposed[i]
    turned by turns (octants) whose cell is free (occupied (N, 8) bool), STAY if none."""
    for i in range(proposed.shape[0]):
        out[i] = proposed[i]
        if proposed[i] > STAY:
            out[i] = STAY
            for t in range(turns.shape[0]):
                octant = (proposed[i] - 1 + turns[t]) % 8
                if not occupied[i, octant]:
                    out[i] = octant + 1
                    break


class CollisionAvoidance:
    """Look at the intended cell; if occupied, turn right (clockwise) and look again.

    ``turn_deg``: the turn between tries, one of 45, 90 (the paper's), 180
    degrees; the agent tries 360 / turn_deg directions in all (a full circle)
    and stays if every one is occupied. ``clockwise``: turn right (True, the
    paper's) or left. Occupancy comes from the object-detector columns.
    """

    name = "collision_avoidance"

    def __init__(self, turn_deg: int = 90, clockwise: bool = True) -> None:
        if turn_deg not in (45, 90, 180) or isinstance(turn_deg, bool):
            raise ValueError(f"turn_deg={turn_deg!r} is invalid: allowed one of 45, 90, 180")
        if not isinstance(clockwise, bool):
            raise TypeError(f"clockwise={clockwise!r} is invalid: allowed True or False")
        self.turn_deg = int(turn_deg)
        self.clockwise = clockwise
        step = (-1 if clockwise else 1) * (self.turn_deg // 45)
        self._turns = step * np.arange(360 // self.turn_deg, dtype=np.int64)
        """Octant offsets of the tries, the intended direction first."""

    def reset(self, seed: int | None = None) -> None:
        return None

    def __call__(self, obs: np.ndarray, layout: ObsLayout, proposed: np.ndarray) -> np.ndarray:
        out = np.empty_like(proposed)
        _avoid(proposed, layout.occupied_flags(obs), self._turns, out)
        return out

    def __repr__(self) -> str:
        return f"CollisionAvoidance(turn_deg={self.turn_deg}, clockwise={self.clockwise})"
