"""Configuration of a swarm world: frozen dataclasses, validated when built.

Every number of ``SPEC.md`` is a default here, never a constant in code. A bad
value raises :class:`ConfigError` (a ``ValueError``) naming the field and the
allowed values. ``SwarmConfig.preset(name, **overrides)`` builds the paper's
four runs; overrides may name a field of ``SwarmConfig`` or, by its unique name,
a field of one of its parts (``SwarmConfig.preset("imperfect",
mean_detection_range=60)``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

DISPERSIONS: tuple[str, ...] = ("batch", "uniform", "line")
PRESETS: tuple[str, ...] = ("perfect", "death", "imperfect", "death+imperfect")


class ConfigError(ValueError):
    """A configuration value out of range; the message names the field."""


def _check(ok: bool, name: str, value: Any, allowed: str) -> None:
    if not ok:
        raise ConfigError(f"{name}={value!r} is invalid: allowed {allowed}")


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_real(value: Any) -> bool:
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)) and math.isfinite(value))


@dataclass(frozen=True)
class SensingConfig:
    """The neighbour detector: sectors centred on the heading, range and errors.

    Angles in degrees, distances in inches.
    """

    max_range: float = 100.0
    """R: the farthest a neighbour can be seen, inches (> 0)."""
    n_sectors: int = 5
    """Number of neighbour sensors (1..8)."""
    sector_width_deg: float = 45.0
    """Angular width of each sensor, degrees; n_sectors * width <= 360."""
    imperfect: bool = False
    """True: offset and detection errors on (SPEC.md, imperfect sensing)."""
    max_offset_deg: float = 2.0
    """Offsets are drawn uniformly in [-max_offset_deg, +max_offset_deg] per sensor (>= 0)."""
    mean_detection_range: float = 40.0
    """Each candidate at distance d is detected with probability exp(-d / this) (> 0)."""

    def __post_init__(self) -> None:
        _check(_is_real(self.max_range) and self.max_range > 0, "max_range", self.max_range,
               "a finite number > 0 (inches)")
        _check(_is_int(self.n_sectors) and 1 <= self.n_sectors <= 8, "n_sectors", self.n_sectors,
               "an int in 1..8")
        _check(_is_real(self.sector_width_deg) and self.sector_width_deg > 0
               and self.n_sectors * self.sector_width_deg <= 360.0,
               "sector_width_deg", self.sector_width_deg,
               f"a number > 0 with n_sectors * sector_width_deg <= 360 (n_sectors={self.n_sectors})")
        _check(isinstance(self.imperfect, bool), "imperfect", self.imperfect, "True or False")
        _check(_is_real(self.max_offset_deg) and 0 <= self.max_offset_deg <= 45,
               "max_offset_deg", self.max_offset_deg, "a number in 0..45 (degrees)")
        _check(_is_real(self.mean_detection_range) and self.mean_detection_range > 0,
               "mean_detection_range", self.mean_detection_range, "a finite number > 0 (inches)")


@dataclass(frozen=True)
class DeathConfig:
    """Agent failure: lifetimes drawn at reset from an exponential distribution."""

    enabled: bool = False
    """True: agents die when their lifetime runs out."""
    mean_lifetime: float = 1000.0
    """Mean of the exponential lifetime, steps (> 0)."""

    def __post_init__(self) -> None:
        _check(isinstance(self.enabled, bool), "enabled", self.enabled, "True or False")
        _check(_is_real(self.mean_lifetime) and self.mean_lifetime > 0, "mean_lifetime",
               self.mean_lifetime, "a finite number > 0 (steps)")


@dataclass(frozen=True)
class DispersionConfig:
    """How agents are placed at reset (unless ``reset(options={"positions": ...})``).

    - ``"batch"``: distinct cells uniform in a ``side`` x ``side`` square at ``origin``
      (the paper's batch drop).
    - ``"uniform"``: distinct cells uniform in a square of side ``spread_side``,
      or, when that is None, of side ``uniform_spacing * sqrt(n_agents)`` (one agent
      per ``uniform_spacing**2`` square inches).
    - ``"line"``: a north-south line from ``origin``, ``line_spacing`` inches apart.
    """

    kind: str = "batch"
    side: int = 400
    """Side of the batch-drop square, inches (>= 1)."""
    spread_side: int | None = None
    """Side of the uniform square, inches; None: derived from ``uniform_spacing``."""
    uniform_spacing: float = 30.0
    """Sizes the uniform square when spread_side is None: one agent per uniform_spacing**2, inches."""
    line_spacing: int = 30
    """Distance between neighbours on the line, inches (>= 1)."""
    origin: tuple[int, int] = (0, 0)
    """South-west corner of the square, or the first cell of the line."""

    def __post_init__(self) -> None:
        _check(self.kind in DISPERSIONS, "kind", self.kind, f"one of {DISPERSIONS}")
        _check(_is_int(self.side) and self.side >= 1, "side", self.side, "an int >= 1 (inches)")
        _check(self.spread_side is None or (_is_int(self.spread_side) and self.spread_side >= 1),
               "spread_side", self.spread_side, "None or an int >= 1 (inches)")
        _check(_is_real(self.uniform_spacing) and self.uniform_spacing > 0, "uniform_spacing",
               self.uniform_spacing, "a finite number > 0 (inches)")
        _check(_is_int(self.line_spacing) and self.line_spacing >= 1, "line_spacing",
               self.line_spacing, "an int >= 1 (inches)")
        _check(isinstance(self.origin, tuple) and len(self.origin) == 2
               and all(_is_int(v) for v in self.origin), "origin", self.origin,
               "a tuple of two ints (x, y)")


@dataclass(frozen=True)
class RewardConfig:
    """Named reward terms and their weights; reward = sum of weight * term.

    Terms, per agent and step: ``progress`` = cells moved east this step (-1, 0 or 1);
    ``spacing`` = 1 if the true nearest alive neighbour is within
    ``spacing_target +/- spacing_tolerance`` inches after the move, else 0;
    ``blocked`` = 1 if the agent asked to move and stayed; ``coverage`` = cells
    newly swept by the team's sensor net this step divided by the number of
    acting agents (a team term, shared equally).
    """

    progress: float = 0.1
    spacing: float = 1.0
    blocked: float = -0.2
    coverage: float = 0.0
    """Weight of the coverage term; non-zero needs ``SwarmConfig.track_coverage``."""
    spacing_target: float = 30.0
    """Desired spacing, inches (> 0)."""
    spacing_tolerance: float = 6.0
    """Half-width of the spacing band, inches (0 <= tol < target)."""
    coverage_radius: float = 15.0
    """Radius of the disc each agent's sensors cover, inches (> 0)."""

    def __post_init__(self) -> None:
        for name in ("progress", "spacing", "blocked", "coverage"):
            _check(_is_real(getattr(self, name)), name, getattr(self, name), "a finite number")
        _check(_is_real(self.spacing_target) and self.spacing_target > 0, "spacing_target",
               self.spacing_target, "a finite number > 0 (inches)")
        _check(_is_real(self.spacing_tolerance) and 0 <= self.spacing_tolerance < self.spacing_target,
               "spacing_tolerance", self.spacing_tolerance,
               f"a number in [0, spacing_target={self.spacing_target}) (inches)")
        _check(_is_real(self.coverage_radius) and 0 < self.coverage_radius <= 1000,
               "coverage_radius", self.coverage_radius, "a number in (0, 1000] (inches)")


_PARTS: tuple[str, ...] = ("sensing", "death", "dispersion", "rewards")


@dataclass(frozen=True)
class SwarmConfig:
    """The whole world. Distances in inches (cells), time in steps (seconds)."""

    n_agents: int = 350
    """Number of robots, N (>= 1)."""
    max_steps: int = 500
    """Steps after which every agent is truncated (>= 1)."""
    n_types: int = 1
    """Number of neighbour types the detector can report (>= 1)."""
    arena: tuple[int, int] | None = None
    """None: the unbounded plane. (width, height): cells 0..width-1 x 0..height-1, walled."""
    track_coverage: bool = True
    """Keep the swept-area bitmap (needed for the coverage metrics and reward)."""
    sensing: SensingConfig = field(default_factory=SensingConfig)
    death: DeathConfig = field(default_factory=DeathConfig)
    dispersion: DispersionConfig = field(default_factory=DispersionConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        _check(_is_int(self.n_agents) and 1 <= self.n_agents <= 50_000_000, "n_agents",
               self.n_agents, "an int in 1..50,000,000")
        _check(_is_int(self.max_steps) and self.max_steps >= 1, "max_steps", self.max_steps,
               "an int >= 1")
        _check(_is_int(self.n_types) and 1 <= self.n_types <= 1024, "n_types", self.n_types,
               "an int in 1..1024")
        _check(self.arena is None or (isinstance(self.arena, tuple) and len(self.arena) == 2
               and all(_is_int(v) and 1 <= v <= 2**30 for v in self.arena)),
               "arena", self.arena, "None or a tuple (width, height) of ints in 1..2**30")
        _check(isinstance(self.track_coverage, bool), "track_coverage", self.track_coverage,
               "True or False")
        for part, cls in zip(_PARTS, (SensingConfig, DeathConfig, DispersionConfig, RewardConfig)):
            _check(isinstance(getattr(self, part), cls), part, getattr(self, part),
                   f"a {cls.__name__}")
        if self.arena is not None:
            width, height = self.arena
            _check(self.n_agents <= width * height, "n_agents", self.n_agents,
                   f"at most the arena's {width * height} cells")
        _check(self.track_coverage or self.rewards.coverage == 0, "rewards.coverage",
               self.rewards.coverage, "0 when track_coverage=False (the coverage reward "
               "needs the swept-area bitmap)")

    # -- building -------------------------------------------------------------------------
    def replace(self, **overrides: Any) -> SwarmConfig:
        """A copy with fields changed; names may be top-level or a part's field names."""
        top: dict[str, Any] = {}
        parts: dict[str, dict[str, Any]] = {p: {} for p in _PARTS}
        for name, value in overrides.items():
            if name in ("arena", "origin") and isinstance(value, list):
                value = tuple(value)  # lists, as read from JSON or a command line
            if name in _field_names(SwarmConfig):
                top[name] = value
                continue
            owners = [p for p in _PARTS if name in _field_names(type(getattr(self, p)))]
            if len(owners) != 1:
                allowed = sorted(set(_field_names(SwarmConfig)) | set(flat_field_names()))
                raise ConfigError(f"unknown configuration field {name!r}: allowed {allowed}")
            parts[owners[0]][name] = value
        for part, changes in parts.items():
            if changes and part not in top:
                top[part] = dataclasses.replace(getattr(self, part), **changes)
            elif changes:
                top[part] = dataclasses.replace(top[part], **changes)

        return dataclasses.replace(self, **top)

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> SwarmConfig:
        """One of the paper's four runs (``PRESETS``), with optional overrides.

        All four: 350 agents, batch drop in a 400 x 400 square, 500 steps.
        ``"death"`` turns on exponential lifetimes (mean 1000 steps),
        ``"imperfect"`` turns on offset and detection errors, and
        ``"death+imperfect"`` both.
        """
        if name not in PRESETS:
            raise ConfigError(f"preset={name!r} is invalid: allowed one of {PRESETS}")
        base = cls(
            sensing=SensingConfig(imperfect="imperfect" in name),
            death=DeathConfig(enabled="death" in name),
        )
        return base.replace(**overrides) if overrides else base


def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


def flat_field_names() -> dict[str, str]:
    """Map each overridable field name to the part that owns it ('' for top level)."""
    names = {n: "" for n in _field_names(SwarmConfig) if n not in _PARTS}
    for part, cls in zip(_PARTS, (SensingConfig, DeathConfig, DispersionConfig, RewardConfig)):
        for n in _field_names(cls):
            names.setdefault(n, part)
    return names
