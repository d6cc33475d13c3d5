"""Observation features for the learned policy: sector frame transform and frame stacking.

The core's observation (``swarm_env.sensors``) reports each neighbour sector as
(detected, range in inches, relative bearing in radians, type). A network has
to learn a rotation to turn a relative bearing into a world direction, and a
range of 0..100 is badly scaled. :class:`FeaturePipeline` rewrites each sector
as four (five with several types) well-scaled numbers and stacks the last
``n_stack`` frames (imperfect sensing drops detections at random from one step
to the next, so a short history helps):

=================  =============================================  ==========
per sector         what                                            range
=================  =============================================  ==========
detected           1 if the sector reports a neighbour              {0, 1}
range / max_range  0 if nothing detected                            [0, 1]
cos, sin           direction of the neighbour; world frame          [-1, 1]
                   (heading + perceived bearing) or the agent's
                   own frame (the perceived bearing alone);
                   0 if nothing detected
type / (k - 1)     only when n_types = k > 1                        [0, 1]
band offset        only with ``band=True``: (range - spacing         [-1, 1]
                   target) / (4 * tolerance), clipped; in the
                   spacing band it is within +/- 0.25; 0 if
                   nothing detected
=================  =============================================  ==========

All other columns (object detector, heading) pass through unchanged. With
``frame="raw"`` the core's columns pass through untouched. A row of zeros (a
dead or dormant agent) maps to zeros. Stacked output: ``n_stack`` frames,
oldest first, each ``frame_dim`` wide; at the start of an episode the older
frames are zeros.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from swarm_env import libm
from swarm_env.config import SwarmConfig

FRAMES: tuple[str, ...] = ("world", "relative", "raw")
"""Allowed values of :attr:`FeatureSpec.frame`."""


@dataclass(frozen=True)
class FeatureSpec:
    """How raw observations become the network's input."""

    frame: str = "world"
    """Sector directions in the ``"world"`` frame, the agent's ``"relative"`` frame, or the
    core's ``"raw"`` columns unchanged."""
    n_stack: int = 4
    """Number of most recent frames given to the network (>= 1)."""
    band: bool = False
    """Add each sector's range relative to the spacing band (well scaled where it matters)."""

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise ValueError(f"frame={self.frame!r} is invalid: allowed one of {FRAMES}")
        if not (isinstance(self.n_stack, int) and not isinstance(self.n_stack, bool)
                and 1 <= self.n_stack <= 64):
            raise ValueError(f"n_stack={self.n_stack!r} is invalid: allowed an int in 1..64")
        if self.band is not True and self.band is not False:
            raise ValueError(f"band={self.band!r} is invalid: allowed True or False")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class FeaturePipeline:
    """Raw observations (M, obs_dim) -> stacked features (M, n_stack * frame_dim) float32.

    Parameters
    ----------
    spec:
        The transform and the stack depth.
    obs_columns:
        Names of the raw columns (``Swarm.obs_columns``); the sector columns are
        found by name (``sector{s}_detected``, ``_range``, ``_bearing``, ``_type``) and
        the heading by ``heading_cos`` / ``heading_sin``.
    max_range:
        The neighbour detector's range, inches (scales the range column).
    n_types:
        Number of neighbour types (a type column is kept only when > 1).
    n_rows:
        M, the number of rows (agents or VecEnv slots) whose history is kept.
    spacing:
        (target, tolerance) of the spacing band, inches (used by ``band``).
    """

    def __init__(self, spec: FeatureSpec, obs_columns: Sequence[str], max_range: float,
                 n_types: int, n_rows: int, spacing: tuple[float, float] = (30.0, 6.0)) -> None:
        self.spec = spec
        self._band = (float(spacing[0]), 4.0 * float(spacing[1]))
        if spec.band and self._band[1] <= 0:
            raise ValueError(f"spacing={spacing!r} is invalid with band=True: allowed a "
                             "tolerance > 0")
        self.n_rows = int(n_rows)
        columns = list(obs_columns)
        self._raw_dim = len(columns)
        self._max_range = float(max_range)
        self._n_types = int(n_types)
        sectors = []
        s = 0
        while f"sector{s}_detected" in columns:
            sectors.append([columns.index(f"sector{s}_{what}")
                            for what in ("detected", "range", "bearing", "type")])
            s += 1
        self._sectors = np.array(sectors, dtype=np.int64).reshape(-1, 4)
        if spec.frame != "raw" and len(sectors) == 0:
            raise ValueError(f"frame={spec.frame!r} needs neighbour-sector columns "
                             "('sector0_detected', ...): allowed frame='raw' for this sensor set")
        if spec.frame == "world" and not {"heading_cos", "heading_sin"} <= set(columns):
            raise ValueError("frame='world' needs the 'heading_cos'/'heading_sin' columns: "
                             "allowed frame='relative' or 'raw' for this sensor set")
        self._heading_cols = ((columns.index("heading_cos"), columns.index("heading_sin"))
                              if "heading_cos" in columns else None)
        used = set(self._sectors.ravel().tolist()) if spec.frame != "raw" else set()
        self._passthrough = np.array([i for i in range(len(columns)) if i not in used],
                                     dtype=np.int64)
        per_sector = 4 + (1 if self._n_types > 1 else 0) + (1 if spec.band else 0)
        self.frame_dim = (self._raw_dim if spec.frame == "raw"
                          else len(sectors) * per_sector + len(self._passthrough))
        self.dim = spec.n_stack * self.frame_dim
        self._history = np.zeros((self.n_rows, spec.n_stack, self.frame_dim), dtype=np.float32)
        self._low, self._high = self._frame_bounds(columns, per_sector)

    @classmethod
    def for_config(cls, spec: FeatureSpec, config: SwarmConfig, obs_columns: Sequence[str],
                   n_rows: int) -> FeaturePipeline:
        """The pipeline for a world: its detector range, types and spacing band."""
        return cls(spec, obs_columns, config.sensing.max_range, config.n_types, n_rows,
                   (config.rewards.spacing_target, config.rewards.spacing_tolerance))

    # -- bounds -------------------------------------------------------------------------------
    def _frame_bounds(self, columns: list[str], per_sector: int) -> tuple[np.ndarray, np.ndarray]:
        if self.spec.frame == "raw":
            return np.full(self.frame_dim, -np.inf, np.float32), np.full(self.frame_dim, np.inf,
                                                                          np.float32)
        n_sec = len(self._sectors)
        lows, highs = [0, 0, -1, -1], [1, 1, 1, 1]
        if self._n_types > 1:
            lows, highs = [*lows, 0], [*highs, 1]
        if self.spec.band:
            lows, highs = [*lows, -1], [*highs, 1]
        low = np.tile(np.array(lows, np.float32), n_sec)
        high = np.tile(np.array(highs, np.float32), n_sec)
        pass_low = np.array([-1.0 if columns[i].startswith("heading") else 0.0
                             for i in self._passthrough], np.float32)
        pass_high = np.ones(len(self._passthrough), np.float32)
        return np.concatenate([low, pass_low]), np.concatenate([high, pass_high])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high), each (dim,) float32, of the stacked output (inf for raw columns)."""
        return np.tile(self._low, self.spec.n_stack), np.tile(self._high, self.spec.n_stack)

    # -- transform ----------------------------------------------------------------------------
    def frame(self, obs: np.ndarray) -> np.ndarray:
        """One frame: raw obs (M, obs_dim) -> (M, frame_dim) float32, no history."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != self._raw_dim:
            raise ValueError(f"obs has shape {obs.shape}: allowed (M, {self._raw_dim})")
        if self.spec.frame == "raw":
            return obs.copy()
        det = obs[:, self._sectors[:, 0]]
        rng = obs[:, self._sectors[:, 1]] / np.float32(self._max_range)
        angle = obs[:, self._sectors[:, 2]].astype(np.float64)
        if self.spec.frame == "world":
            hc, hs = self._heading_cols  # type: ignore[misc]
            angle = angle + libm.arctan2_float32(obs[:, hs], obs[:, hc]).astype(np.float64)[:, None]
        parts = [det, rng, det * libm.cos(angle).astype(np.float32),
                 det * libm.sin(angle).astype(np.float32)]
        if self._n_types > 1:
            parts.append(obs[:, self._sectors[:, 3]] / np.float32(self._n_types - 1))
        if self.spec.band:
            target, scale = self._band
            raw_range = obs[:, self._sectors[:, 1]]
            parts.append(det * np.clip((raw_range - np.float32(target)) / np.float32(scale),
                                       -1.0, 1.0))
        sectors = np.stack(parts, axis=2).reshape(len(obs), -1)
        return np.concatenate([sectors, obs[:, self._passthrough]], axis=1).astype(np.float32)

    def push(self, obs: np.ndarray) -> np.ndarray:
        """Append the frame of ``obs`` (n_rows, obs_dim) to every row's history.

        Returns the stacked features (n_rows, dim) float32 (a new array).
        """
        if len(obs) != self.n_rows:
            raise ValueError(f"obs has {len(obs)} rows: allowed {self.n_rows}")
        new = self.frame(obs)
        if self.spec.n_stack > 1:
            self._history[:, :-1] = self._history[:, 1:]
        self._history[:, -1] = new
        return self._history.reshape(self.n_rows, self.dim).copy()

    def clear(self, rows: np.ndarray | slice | None = None) -> None:
        """Forget the history of ``rows`` (bool mask, indices or slice; None: all)."""
        if rows is None:
            self._history[:] = 0.0
        else:
            self._history[rows] = 0.0

    def stacked(self) -> np.ndarray:
        """The current stacked features (n_rows, dim) float32 (a new array)."""
        return self._history.reshape(self.n_rows, self.dim).copy()
