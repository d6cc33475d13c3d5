"""Social potential force functions (Reif and Wang; the paper's equations 1-4).

``f(d) = -c1 / d**a1 + c2 / d**a2`` with ``c1, c2 >= 0`` and ``a1 > a2 > 0``:
negative values repel, positive attract; distances in inches. The paper's
function is ``ForceFunction()`` (c1 = 30000, a1 = 2, c2 = 1000, a2 = 1), whose
equilibrium is at 30 inches. A :class:`ForceField` maps neighbour types to
force functions (heterogeneous swarms), a :class:`PairForceField` maps
(own type, neighbour type) pairs to them (it needs the agent's own type in the
observation, an ``own_type`` column), and :func:`net_force` sums the field
over the perceived neighbours of every agent at once, optionally weighted by
the neighbour's bearing: f(d, theta) = f(d) (1 + k cos theta) (``angle_gain`` k).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarm_env import libm

from .layout import ObsLayout


def _is_real(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class ForceFunction:
    """f(d) = -c1 / d**a1 + c2 / d**a2 (force units per neighbour, d in inches)."""

    c1: float = 30000.0
    """Repulsion strength (>= 0)."""
    a1: float = 2.0
    """Repulsion exponent (> a2)."""
    c2: float = 1000.0
    """Attraction strength (>= 0)."""
    a2: float = 1.0
    """Attraction exponent (> 0)."""

    def __post_init__(self) -> None:
        for name in ("c1", "a1", "c2", "a2"):
            value = getattr(self, name)
            if not _is_real(value):
                raise ValueError(f"ForceFunction {name}={value!r} is invalid: allowed a finite "
                                 f"number")
        if self.c1 < 0:
            raise ValueError(f"ForceFunction c1={self.c1!r} is invalid: allowed c1 >= 0")
        if self.c2 < 0:
            raise ValueError(f"ForceFunction c2={self.c2!r} is invalid: allowed c2 >= 0")
        if not self.a2 > 0:
            raise ValueError(f"ForceFunction a2={self.a2!r} is invalid: allowed a2 > 0")
        if not self.a1 > self.a2:
            raise ValueError(f"ForceFunction a1={self.a1!r} is invalid: allowed a1 > a2 "
                             f"(a2={self.a2!r})")

    @property
    def equilibrium(self) -> float:
        """Distance where f changes sign, (c1 / c2) ** (1 / (a1 - a2)), inches.

        ``inf`` when c2 = 0 < c1 (repulsion everywhere), 0 when c1 = 0 < c2,
        ``nan`` when both are 0 (no force at all).
        """
        if self.c1 == 0 and self.c2 == 0:
            return math.nan
        if self.c2 == 0:
            return math.inf
        return (self.c1 / self.c2) ** (1.0 / (self.a1 - self.a2))

    def __call__(self, d: np.ndarray | float) -> np.ndarray:
        """f at distances ``d`` (> 0, inches); float64 array of the same shape."""
        d = np.asarray(d, dtype=np.float64)
        if np.any(~(d > 0)):
            raise ValueError("ForceFunction: distances d must be > 0 (inches)")
        return (-self.c1 * libm.scalar_power(d, -self.a1)
                + self.c2 * libm.scalar_power(d, -self.a2))


@dataclass(frozen=True)
class ForceField:
    """Neighbour type -> force function; types without an entry use ``default``.

    ``default=None`` makes neighbours of unlisted types exert no force.
    """

    by_type: Mapping[int, ForceFunction] = field(default_factory=dict)
    default: ForceFunction | None = field(default_factory=ForceFunction)

    def __post_init__(self) -> None:
        if not isinstance(self.by_type, Mapping):
            raise TypeError(f"ForceField by_type={self.by_type!r} is invalid: allowed a mapping "
                             f"neighbour type (int >= 0) -> ForceFunction")
        for kind, fn in self.by_type.items():
            if not isinstance(kind, (int, np.integer)) or isinstance(kind, bool) or kind < 0:
                raise ValueError(f"ForceField by_type key {kind!r} is invalid: allowed an int >= 0"
                                 f" (a neighbour type)")
            if not isinstance(fn, ForceFunction):
                raise TypeError(f"ForceField by_type[{kind}]={fn!r} is invalid: allowed a "
                                 f"ForceFunction")
        if self.default is not None and not isinstance(self.default, ForceFunction):
            raise ValueError(f"ForceField default={self.default!r} is invalid: allowed a "
                             f"ForceFunction or None")
        object.__setattr__(self, "by_type", dict(self.by_type))
        object.__setattr__(self, "_table", self._coefficient_table())

    @classmethod
    def of(cls, force: ForceFunction | ForceField | PairForceField
           | Mapping[int, ForceFunction] | Mapping[tuple[int, int], ForceFunction]
           ) -> ForceField | PairForceField:
        """A field from one function (every type alike), a field, a type mapping, or a
        mapping (own type, neighbour type) -> ForceFunction (a :class:`PairForceField`)."""
        if isinstance(force, (ForceField, PairForceField)):
            return force
        if isinstance(force, ForceFunction):
            return cls(default=force)
        if isinstance(force, Mapping):
            if force and all(isinstance(key, tuple) for key in force):
                return PairForceField(by_pair=force, default=None)
            return cls(by_type=force, default=None)
        raise ValueError(f"force={force!r} is invalid: allowed a ForceFunction, a ForceField, a "
                         f"PairForceField, a mapping neighbour type -> ForceFunction or a "
                         f"mapping (own type, neighbour type) -> ForceFunction")

    def _coefficient_table(self) -> np.ndarray:
        """(K + 1, 4) float64 rows (c1, a1, c2, a2) per type 0..K-1, the last row the default."""
        size = max(self.by_type, default=-1) + 1
        rows = np.zeros((size + 1, 4))
        rows[:, 1] = 2.0
        rows[:, 3] = 1.0  # valid exponents for rows whose c1 = c2 = 0 (no force)
        fallback = self.default
        for kind in range(size):
            fn = self.by_type.get(kind, fallback)
            if fn is not None:
                rows[kind] = (fn.c1, fn.a1, fn.c2, fn.a2)
        if fallback is not None:
            rows[size] = (fallback.c1, fallback.a1, fallback.c2, fallback.a2)
        return rows

    def __call__(self, d: np.ndarray, kind: np.ndarray) -> np.ndarray:
        """f of each neighbour: distances ``d`` (> 0, inches) and types ``kind`` (ints >= 0),
        same shape; float64 array of that shape."""
        d = np.asarray(d, dtype=np.float64)
        kind = np.asarray(kind, dtype=np.int64)
        if not self.by_type:  # one function for every type: scalar coefficients, fast path
            if self.default is None:
                return np.zeros_like(d)
            return self.default(d)
        if np.any(~(d > 0)):
            raise ValueError("ForceField: distances d must be > 0 (inches)")
        table: np.ndarray = self._table  # type: ignore[attr-defined]
        row = np.where((kind >= 0) & (kind < table.shape[0] - 1), kind, table.shape[0] - 1)
        c1, a1, c2, a2 = (table[row, j] for j in range(4))
        return -c1 * libm.power(d, -a1) + c2 * libm.power(d, -a2)


def _coefficients(fn: ForceFunction | None) -> tuple[float, float, float, float]:
    """(c1, a1, c2, a2) of ``fn``; for None, no force (c1 = c2 = 0, valid exponents)."""
    return (0.0, 2.0, 0.0, 1.0) if fn is None else (fn.c1, fn.a1, fn.c2, fn.a2)


def _is_type(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= 0


@dataclass(frozen=True)
class PairForceField:
    """(own type, neighbour type) -> force function; pairs without an entry use ``default``.

    ``default=None`` makes the unlisted pairs exert no force. Reading it needs the
    agent's own type: :func:`net_force` takes it from the layout's ``own_type`` column.
    """

    by_pair: Mapping[tuple[int, int], ForceFunction] = field(default_factory=dict)
    default: ForceFunction | None = field(default_factory=ForceFunction)

    def __post_init__(self) -> None:
        if not isinstance(self.by_pair, Mapping):
            raise TypeError(f"PairForceField by_pair={self.by_pair!r} is invalid: allowed a "
                            f"mapping (own type, neighbour type) -> ForceFunction")
        for key, fn in self.by_pair.items():
            if not (isinstance(key, tuple) and len(key) == 2 and all(map(_is_type, key))):
                raise ValueError(f"PairForceField by_pair key {key!r} is invalid: allowed a "
                                 f"pair (own type, neighbour type) of ints >= 0")
            if not isinstance(fn, ForceFunction):
                raise TypeError(f"PairForceField by_pair[{key}]={fn!r} is invalid: allowed a "
                                f"ForceFunction")
        if self.default is not None and not isinstance(self.default, ForceFunction):
            raise ValueError(f"PairForceField default={self.default!r} is invalid: allowed a "
                             f"ForceFunction or None")
        pairs = {(int(a), int(b)): fn for (a, b), fn in self.by_pair.items()}
        object.__setattr__(self, "by_pair", pairs)
        own = max((a for a, _ in pairs), default=-1) + 1
        other = max((b for _, b in pairs), default=-1) + 1
        # (own + 1, other + 1, 4): the last row and the last column are the default.
        table = np.empty((own + 1, other + 1, 4))
        table[:] = _coefficients(self.default)
        for (a, b), fn in pairs.items():
            table[a, b] = _coefficients(fn)
        object.__setattr__(self, "_table", table)

    def __call__(self, d: np.ndarray, kind: np.ndarray, own: np.ndarray) -> np.ndarray:
        """f of each neighbour: distances ``d`` (> 0, inches), neighbour types ``kind`` and
        own types ``own`` (ints >= 0, broadcastable to d's shape, e.g. (N, S), (N, S) and
        (N, 1)); float64 array of d's shape."""
        d = np.asarray(d, dtype=np.float64)
        if np.any(~(d > 0)):
            raise ValueError("PairForceField: distances d must be > 0 (inches)")
        table: np.ndarray = self._table  # type: ignore[attr-defined]
        kind = np.broadcast_to(np.asarray(kind, dtype=np.int64), d.shape)
        own = np.broadcast_to(np.asarray(own, dtype=np.int64), d.shape)
        row = np.where((own >= 0) & (own < table.shape[0] - 1), own, table.shape[0] - 1)
        col = np.where((kind >= 0) & (kind < table.shape[1] - 1), kind, table.shape[1] - 1)
        coefficients = table[row, col]
        c1, a1, c2, a2 = (coefficients[..., j] for j in range(4))
        return -c1 * libm.power(d, -a1) + c2 * libm.power(d, -a2)


def check_angle_gain(angle_gain: Any) -> float:
    """``angle_gain`` k as a float; ValueError unless a finite number with -1 <= k <= 1
    (|k| <= 1 keeps 1 + k cos theta >= 0: no neighbour's force changes sign)."""
    if not _is_real(angle_gain) or not -1.0 <= angle_gain <= 1.0:
        raise ValueError(f"angle_gain={angle_gain!r} is invalid: allowed a finite number in "
                         f"[-1, 1] (0: the paper's forces)")
    return float(angle_gain)


def net_force(layout: ObsLayout, obs: np.ndarray, force: ForceField | PairForceField,
              angle_gain: float = 0.0) -> np.ndarray:
    """F(A) for every row: (N, 2) float64 world-frame (x east, y north).

    F(A) = sum over perceived neighbours i of f(d_i) (1 + k cos theta_i) times the
    unit vector towards i, whose world angle is the agent's heading plus the
    perceived relative bearing theta_i; k = ``angle_gain`` (0, the paper's: f(d_i)
    alone, bit for bit). Sectors that detected nothing contribute nothing. A
    :class:`PairForceField` reads the agent's own type from the layout's
    ``own_type`` column (ValueError when there is none).
    """
    k = check_angle_gain(angle_gain)
    detected, distance, angle, kind = layout.neighbours(obs)
    seen = detected & (distance > 0)
    safe = np.where(seen, distance, 1.0)
    if isinstance(force, PairForceField):
        value = force(safe, kind, layout.own_types(obs)[:, None])
    else:
        value = force(safe, kind)
    if k != 0.0:
        value = value * (1.0 + k * libm.cos(layout.bearings(obs)))
    magnitude = np.where(seen, value, 0.0)
    return np.stack([_row_sums(magnitude * libm.cos(angle)),
                     _row_sums(magnitude * libm.sin(angle))], axis=1)


def _row_sums(a: np.ndarray) -> np.ndarray:
    """a.sum(axis=1), bit for bit: numpy adds fewer than 8 columns left to right (8 or more
    pairwise), so those are added column by column here, 5 x faster for a few columns."""
    if not 1 <= a.shape[1] < 8:
        return a.sum(axis=1)
    total = a[:, 0].copy()
    for column in range(1, a.shape[1]):
        total += a[:, column]
    return total
