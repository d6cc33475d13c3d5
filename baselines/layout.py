"""Where the controller finds each perception in an observation row.

The controller never hard-codes column numbers: an :class:`ObsLayout` is read
from the observation's column names (``Swarm.obs_columns``, or the default
sensors of a :class:`~swarm_env.SwarmConfig`), as documented in
``swarm_env.sensors``: per sector ``sector{s}_detected`` / ``_range`` /
``_bearing`` / ``_type``, the eight ``occupied_{E..SE}`` flags (world frame,
action k + 1 for flag k) and ``heading_cos`` / ``heading_sin``; optionally
``own_type`` (the agent's own type, for force constants per (own, neighbour)
type pair; ``None`` in the layout when the sensors do not give it).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swarm_env import libm
from swarm_env.config import SwarmConfig
from swarm_env.directions import ACTION_NAMES
from swarm_env.sensors import default_sensors

_SECTOR = re.compile(r"^sector(\d+)_(detected|range|bearing|type)$")
OCCUPIED_COLUMNS: tuple[str, ...] = tuple(f"occupied_{d}" for d in ACTION_NAMES[1:])
"""Object-detector columns, in the order of actions 1..8 (E, NE, ..., SE)."""
OWN_TYPE_COLUMN = "own_type"
"""The optional column of the agent's own type (an index 0..n_types-1)."""


@dataclass(frozen=True)
class ObsLayout:
    """Column indices of the perceptions the paper's controller uses.

    ``detected``, ``range``, ``bearing``, ``type``: (S,) int64, one per sector;
    ``occupied``: (8,) int64, adjacent cells E..SE; ``heading_cos``,
    ``heading_sin``: ints; ``obs_dim``: width of a row; ``own_type``: the
    column of the agent's own type, or None when the observation has none.
    """

    detected: np.ndarray
    range: np.ndarray
    bearing: np.ndarray
    type: np.ndarray
    occupied: np.ndarray
    heading_cos: int
    heading_sin: int
    obs_dim: int
    own_type: int | None = None
    names: tuple[str, ...] = ()
    """Every column's name, in order (what ``index`` looks up)."""

    def __post_init__(self) -> None:
        # How each column set is read: a slice (a strided view) where it can be.
        views = {name: _as_slice(getattr(self, name))
                 for name in ("detected", "range", "bearing", "type", "occupied")}
        object.__setattr__(self, "_views", views)

    @property
    def n_sectors(self) -> int:
        return int(self.detected.shape[0])

    @classmethod
    def from_columns(cls, columns: Sequence[str]) -> ObsLayout:
        """Parse observation column names (e.g. ``Swarm.obs_columns``).

        Raises ValueError naming what is missing: a neighbour detector with
        every field of every sector, the 8 occupancy flags, the heading pair.
        An ``own_type`` column is optional (``own_type=None`` without it).
        """
        columns = tuple(columns)
        index = {name: i for i, name in enumerate(columns)}
        sectors: dict[int, dict[str, int]] = {}
        for i, name in enumerate(columns):
            match = _SECTOR.match(name)
            if match:
                sectors.setdefault(int(match.group(1)), {})[match.group(2)] = i
        if not sectors or sorted(sectors) != list(range(len(sectors))):
            raise ValueError(f"columns: need neighbour-detector columns sector0_* .. sector{{S-1}}_*"
                             f" numbered from 0; got sectors {sorted(sectors)}")
        fields = ("detected", "range", "bearing", "type")
        for s, got in sorted(sectors.items()):
            missing = [f for f in fields if f not in got]
            if missing:
                names = [f"sector{s}_{f}" for f in missing]
                raise ValueError(f"columns: sector{s} lacks {names}")
        needed = (*OCCUPIED_COLUMNS, "heading_cos", "heading_sin")
        missing = [name for name in needed if name not in index]
        if missing:
            raise ValueError(f"columns: missing {missing}; the controller needs the object "
                             f"detector {list(OCCUPIED_COLUMNS)} and heading_cos/heading_sin")
        per = {f: np.array([sectors[s][f] for s in range(len(sectors))], dtype=np.int64)
               for f in fields}
        return cls(detected=per["detected"], range=per["range"], bearing=per["bearing"],
                   type=per["type"],
                   occupied=np.array([index[c] for c in OCCUPIED_COLUMNS], dtype=np.int64),
                   heading_cos=index["heading_cos"], heading_sin=index["heading_sin"],
                   obs_dim=len(columns), own_type=index.get(OWN_TYPE_COLUMN), names=columns)

    @classmethod
    def from_config(cls, config: SwarmConfig) -> ObsLayout:
        """The layout of the sensors ``config`` names (``default_sensors(config)``)."""
        sensors = default_sensors(config)
        return cls.from_columns([c for s in sensors for c in s.columns()])

    def index(self, name: str) -> int:
        """The column called ``name``; ValueError naming the columns there are if none."""
        if name not in self.names:
            raise ValueError(f"columns: no {name!r} column (there are {list(self.names)}); "
                             f"the behaviour needs a sensor that gives it")
        return self.names.index(name)

    # -- readers: obs (N, obs_dim) -> arrays ------------------------------------------------
    def check(self, obs: np.ndarray) -> np.ndarray:
        """obs as a 2-D float array of width ``obs_dim``; ValueError otherwise."""
        array = np.asarray(obs)
        if array.ndim != 2 or array.shape[1] != self.obs_dim:
            raise ValueError(f"obs has shape {array.shape}: allowed (N, {self.obs_dim})")
        return array

    def heading_angle(self, obs: np.ndarray) -> np.ndarray:
        """(N,) float64 world-frame heading, radians, from the compass columns."""
        return libm.arctan2(obs[:, self.heading_sin].astype(np.float64),
                          obs[:, self.heading_cos].astype(np.float64))

    def neighbours(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                    np.ndarray]:
        """Perceived neighbours, each (N, S): detected (bool), range (inches, float64),
        world-frame direction (radians: heading + perceived bearing), type (int64)."""
        views = self._views  # type: ignore[attr-defined]
        detected = obs[:, views["detected"]] > 0.5
        distance = obs[:, views["range"]].astype(np.float64)
        angle = self.heading_angle(obs)[:, None] + obs[:, views["bearing"]].astype(np.float64)
        kind = np.rint(obs[:, views["type"]]).astype(np.int64)
        return detected, distance, angle, kind

    def bearings(self, obs: np.ndarray) -> np.ndarray:
        """(N, S) float64 perceived relative bearing of each sector's neighbour, radians
        counter-clockwise from the heading (0 where nothing was detected)."""
        return obs[:, self._views["bearing"]].astype(np.float64)  # type: ignore[attr-defined]

    def own_types(self, obs: np.ndarray) -> np.ndarray:
        """(N,) int64 own type of every row, from the ``own_type`` column.

        ValueError when the layout has no such column (the sensors do not give it).
        """
        if self.own_type is None:
            raise ValueError(f"columns: no {OWN_TYPE_COLUMN!r} column; force constants per "
                             f"(own type, neighbour type) pair need sensors that observe the "
                             f"agent's own type")
        return np.rint(obs[:, self.own_type]).astype(np.int64)

    def occupied_flags(self, obs: np.ndarray) -> np.ndarray:
        """(N, 8) bool: adjacent cell of action k + 1 (E..SE, world frame) occupied."""
        return obs[:, self._views["occupied"]] > 0.5  # type: ignore[attr-defined]


def _as_slice(columns: np.ndarray) -> slice | np.ndarray:
    """``columns`` as a slice when they are evenly spaced and increasing, as the default
    sensors' are (obs[:, slice] is a strided view: no gather, 4 x faster at a million rows),
    else themselves."""
    if len(columns) > 1:
        step = int(columns[1] - columns[0])
        if step > 0 and bool((np.diff(columns) == step).all()):
            return slice(int(columns[0]), int(columns[-1]) + 1, step)
    elif len(columns) == 1:
        return slice(int(columns[0]), int(columns[0]) + 1)
    return columns
