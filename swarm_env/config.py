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
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import ConfigError, check, is_int, is_real
from .layers import GridLayer, LayersConfig, ObstacleField, Plume, PlumeField, TerrainField
from .rewards import REWARD_TERMS, describe

DISPERSIONS: tuple[str, ...] = ("batch", "uniform", "line")
PAPER_RUNS: tuple[str, ...] = ("perfect", "death", "imperfect", "death+imperfect")
"""The paper's four runs (Table 1)."""
MISSION_NAMES: tuple[str, ...] = ("obstacles", "retask", "perimeter", "mapping")
"""The missions beside them (SPEC.md, "Beyond the paper"); defined in ``missions``."""
PRESETS: tuple[str, ...] = PAPER_RUNS + MISSION_NAMES
"""Every name ``SwarmConfig.preset`` accepts."""
SENSOR_NAMES: tuple[str, ...] = ("neighbours", "objects", "heading", "chemical", "command",
                                 "own_type")
"""Sensor components a config may list (``sensors.SENSORS``), in any order."""
PAPER_SENSORS: tuple[str, ...] = ("neighbours", "objects", "heading")
"""The paper's agent: neighbour detector, object detector, compass."""
METRIC_NAMES: tuple[str, ...] = ("cohesion", "command_efficiency", "on_contour",
                                 "contour_coverage", "mapped_fraction")
"""Mission metrics a config may ask ``Swarm.metrics()`` for (``metrics``)."""
COMPASS: dict[str, float] = {"E": 0.0, "NE": 45.0, "N": 90.0, "NW": 135.0, "W": 180.0,
                             "SW": 225.0, "S": 270.0, "SE": 315.0}
"""Command directions by name, degrees counter-clockwise from east."""


COORD_BOUND: int = 2**30
"""Bound of coordinates and distances, inches: the core keeps |x|, |y| < 2**30, so a
range, a spacing or a dispersion's size beyond it cannot be used."""
MAX_REWARD_WEIGHT: float = 1e6
"""Bound of a reward weight's magnitude (rewards stay finite float32)."""

_check = check
_is_int = is_int
_is_real = is_real


@dataclass(frozen=True)
class SensingConfig:
    """The neighbour detector: sectors centred on the heading, range and errors.

    Angles in degrees, distances in inches.
    """

    max_range: float = 100.0
    """R: the farthest a neighbour can be seen, inches (0 < R <= 2**30)."""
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
    chemical_imperfect: bool = False
    """True: the chemical sensor reads c (1 + e), e ~ Normal(0, chemical_noise), each step."""
    chemical_noise: float = 0.1
    """Standard deviation of the chemical sensor's relative error (>= 0)."""

    def __post_init__(self) -> None:
        _check(_is_real(self.max_range) and 0 < self.max_range <= COORD_BOUND, "max_range",
               self.max_range, "a number in (0, 2**30] (inches)")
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
        _check(isinstance(self.chemical_imperfect, bool), "chemical_imperfect",
               self.chemical_imperfect, "True or False")
        _check(_is_real(self.chemical_noise) and 0 <= self.chemical_noise <= 100,
               "chemical_noise", self.chemical_noise, "a number in 0..100")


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
    """Side of the batch-drop square, inches (1..2**30)."""
    spread_side: int | None = None
    """Side of the uniform square, inches; None: derived from ``uniform_spacing``."""
    uniform_spacing: float = 30.0
    """Sizes the uniform square when spread_side is None: one agent per uniform_spacing**2, inches."""
    line_spacing: int = 30
    """Distance between neighbours on the line, inches (1..2**30)."""
    origin: tuple[int, int] = (0, 0)
    """South-west corner of the square, or the first cell of the line (|x|, |y| < 2**30)."""

    def __post_init__(self) -> None:
        _check(self.kind in DISPERSIONS, "kind", self.kind, f"one of {DISPERSIONS}")
        _check(_is_int(self.side) and 1 <= self.side <= COORD_BOUND, "side", self.side,
               "an int in 1..2**30 (inches)")
        _check(self.spread_side is None or (_is_int(self.spread_side)
                                            and 1 <= self.spread_side <= COORD_BOUND),
               "spread_side", self.spread_side, "None or an int in 1..2**30 (inches)")
        _check(_is_real(self.uniform_spacing) and 0 < self.uniform_spacing <= COORD_BOUND,
               "uniform_spacing", self.uniform_spacing, "a number in (0, 2**30] (inches)")
        _check(_is_int(self.line_spacing) and 1 <= self.line_spacing <= COORD_BOUND,
               "line_spacing", self.line_spacing, "an int in 1..2**30 (inches)")
        _check(isinstance(self.origin, tuple) and len(self.origin) == 2
               and all(_is_int(v) and abs(v) < COORD_BOUND for v in self.origin), "origin",
               self.origin, "a tuple of two ints (x, y), |x|, |y| < 2**30")


def _check_rewards(self: Any) -> None:
    for term in REWARD_TERMS:
        weight = getattr(self, term.name)
        _check(_is_real(weight) and abs(weight) <= MAX_REWARD_WEIGHT, term.name, weight,
               "a number in [-1e6, 1e6]")
    _check(_is_real(self.spacing_target) and 0 < self.spacing_target <= COORD_BOUND,
           "spacing_target", self.spacing_target, "a number in (0, 2**30] (inches)")
    _check(_is_real(self.spacing_tolerance) and 0 <= self.spacing_tolerance < self.spacing_target,
           "spacing_tolerance", self.spacing_tolerance,
           f"a number in [0, spacing_target={self.spacing_target}) (inches)")
    _check(_is_real(self.coverage_radius) and 0 < self.coverage_radius <= 1000,
           "coverage_radius", self.coverage_radius, "a number in (0, 1000] (inches)")


RewardConfig = dataclasses.make_dataclass(
    "RewardConfig",
    [*((t.name, float, field(default=t.default_weight)) for t in REWARD_TERMS),
     ("spacing_target", float, field(default=30.0)),
     ("spacing_tolerance", float, field(default=6.0)),
     ("coverage_radius", float, field(default=15.0))],
    frozen=True,
    namespace={"__post_init__": _check_rewards, "__doc__": (
        "Reward weights, one field per term of ``rewards.REWARD_TERMS`` (made from it: a "
        "term is named once); reward = sum of weight * term.\n\n"
        + describe() + "\n\n"
        "Also: ``spacing_target`` (desired spacing, inches, (0, 2**30], default 30), "
        "``spacing_tolerance`` (half-width of the spacing band, inches, 0 <= tol < target, "
        "default 6), ``coverage_radius`` (radius of the disc each agent's sensors cover, "
        "inches, (0, 1000], default 15). A non-zero ``coverage`` weight needs "
        "``SwarmConfig.track_coverage``, ``command`` needs ``task.commands``, ``contour`` "
        "and ``contour_approach`` need exactly one plume in ``layers.plumes``.")})
RewardConfig.__module__ = __name__


def direction_degrees(value: Any) -> float | None:
    """A command direction in degrees from a compass name or a number, None if neither."""
    if isinstance(value, str):
        return COMPASS.get(value.upper())
    return float(value) if _is_real(value) else None


@dataclass(frozen=True)
class TaskConfig:
    """What the swarm is asked beyond the paper's run: operator commands and mission metrics.

    ``commands``: ((start_step, direction), ...), the first at step 0, steps increasing;
    a direction is a compass name (``"E"``, ``"NE"``, ... ``"SE"``) or degrees
    counter-clockwise from east. The command sensor reports the one in force.
    ``metrics``: names from ``METRIC_NAMES`` that ``Swarm.metrics()`` computes.
    """

    commands: tuple[tuple[int, str | float], ...] = ()
    metrics: tuple[str, ...] = ()
    contour_level: float = 0.28
    """The perimeter: the contour c = contour_level around the first plume."""
    contour_band: float = 15.0
    """On-contour tolerance and the reach of a contour point's coverage, inches (> 0)."""
    cohesion_link: float = 60.0
    """Agents within this distance are linked (cohesion's groups), inches (> 0)."""
    mapping_box: tuple[int, int, int, int] = (-500, -500, 3500, 1900)
    """(x0, y0, x1, y1): the cells whose contamination the mapping mission counts."""

    def __post_init__(self) -> None:
        commands = self.commands
        ok = isinstance(commands, tuple) and all(
            isinstance(c, tuple) and len(c) == 2 and _is_int(c[0]) and 0 <= c[0] <= 2**62
            for c in commands)
        _check(ok, "commands", commands, "a tuple of (start_step, direction) pairs, "
               "start_step an int in 0..2**62")
        for start, direction in commands:
            _check(direction_degrees(direction) is not None, "commands", commands,
                   f"directions that are one of {list(COMPASS)} or a finite number of degrees "
                   f"(got {direction!r} at step {start})")
        starts = [c[0] for c in commands]
        _check(not starts or (starts[0] == 0 and bool((np.diff(starts) > 0).all())),
               "commands", commands, "start steps beginning at 0 and strictly increasing")
        _check(isinstance(self.metrics, tuple) and all(m in METRIC_NAMES for m in self.metrics)
               and len(set(self.metrics)) == len(self.metrics), "metrics", self.metrics,
               f"a tuple of distinct names from {METRIC_NAMES}")
        _check("command_efficiency" not in self.metrics or bool(commands), "metrics",
               self.metrics, "'command_efficiency' only with commands")
        _check(_is_real(self.contour_level) and self.contour_level > 0, "contour_level",
               self.contour_level, "a finite number > 0")
        _check(_is_real(self.contour_band) and 0 < self.contour_band <= 1e6, "contour_band",
               self.contour_band, "a number in (0, 1e6] (inches)")
        _check(_is_real(self.cohesion_link) and 0 < self.cohesion_link <= 1e4, "cohesion_link",
               self.cohesion_link, "a number in (0, 1e4] (inches)")
        box = self.mapping_box
        _check(isinstance(box, tuple) and len(box) == 4 and all(_is_int(v) and abs(v) < 2**29
                                                                for v in box)
               and box[0] <= box[2] and box[1] <= box[3]
               and (box[2] - box[0] + 1) * (box[3] - box[1] + 1) <= 2**27,
               "mapping_box", box, "(x0, y0, x1, y1) ints, x0 <= x1, y0 <= y1, |v| < 2**29, at "
               "most 2**27 cells")

    def command_angles(self) -> tuple[np.ndarray, np.ndarray]:
        """(start steps (K,) int64, directions (K,) float64 radians) of the commands."""
        starts = np.array([c[0] for c in self.commands], dtype=np.int64)
        angles = np.radians(np.array([direction_degrees(c[1]) for c in self.commands],
                                     dtype=np.float64))
        return starts, angles


_PARTS: tuple[str, ...] = ("sensing", "death", "dispersion", "rewards", "layers", "task")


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
    sensors: tuple[str, ...] = PAPER_SENSORS
    """The agents' sensor components, in observation order (names from ``SENSOR_NAMES``)."""
    sensing: SensingConfig = field(default_factory=SensingConfig)
    death: DeathConfig = field(default_factory=DeathConfig)
    dispersion: DispersionConfig = field(default_factory=DispersionConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)
    layers: LayersConfig = field(default_factory=LayersConfig)
    task: TaskConfig = field(default_factory=TaskConfig)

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
        for part, cls in zip(_PARTS, _PART_TYPES):
            _check(isinstance(getattr(self, part), cls), part, getattr(self, part),
                   f"a {cls.__name__}")
        _check(isinstance(self.sensors, tuple) and all(n in SENSOR_NAMES for n in self.sensors)
               and len(set(self.sensors)) == len(self.sensors), "sensors", self.sensors,
               f"a tuple of distinct names from {SENSOR_NAMES}")
        _check("command" not in self.sensors or bool(self.task.commands), "sensors",
               self.sensors, "'command' only with task.commands set")
        _check("chemical" not in self.sensors or self.layers.has_contamination, "sensors",
               self.sensors, "'chemical' only with plumes or a plume_field in layers")
        metrics = self.task.metrics
        _check(not ({"on_contour", "contour_coverage"} & set(metrics))
               or len(self.layers.plumes) == 1, "metrics", metrics,
               "'on_contour' and 'contour_coverage' only with exactly one plume in layers.plumes")
        _check("mapped_fraction" not in metrics or (self.layers.has_contamination
                                                    and self.track_coverage),
               "metrics", metrics, "'mapped_fraction' only with a contamination field and "
               "track_coverage=True")
        if self.layers.plumes and {"on_contour", "contour_coverage"} & set(metrics):
            plume = self.layers.plumes[0]
            _check(self.task.contour_level < plume.amplitude, "contour_level",
                   self.task.contour_level, f"a level below the plume's amplitude "
                   f"{plume.amplitude} (else there is no contour)")
        if self.arena is not None:
            width, height = self.arena
            _check(self.n_agents <= width * height, "n_agents", self.n_agents,
                   f"at most the arena's {width * height} cells")
        has = {"coverage": self.track_coverage, "command": bool(self.task.commands),
               "contour": len(self.layers.plumes) == 1
               and self.task.contour_level < self.layers.plumes[0].amplitude}
        unmet = {"coverage": "track_coverage=False (it needs the swept-area bitmap)",
                 "command": "the world has no task.commands",
                 "contour": "layers.plumes is not exactly one plume with amplitude above "
                            "task.contour_level (there is no contour)"}
        for term in REWARD_TERMS:
            if term.needs is not None:
                weight = getattr(self.rewards, term.name)
                _check(has[term.needs] or weight == 0, f"rewards.{term.name}", weight,
                       f"0 when {unmet[term.needs]}")

    # -- building -------------------------------------------------------------------------
    def replace(self, **overrides: Any) -> SwarmConfig:
        """A copy with fields changed; names may be top-level or a part's field names."""
        top: dict[str, Any] = {}
        parts: dict[str, dict[str, Any]] = {p: {} for p in _PARTS}
        for name, value in overrides.items():
            value = _tuples(value)  # lists, as read from JSON or a command line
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
            elif changes:  # the part given whole, and some of its fields: both applied
                cls = _PART_TYPES[_PARTS.index(part)]
                _check(isinstance(top[part], cls), part, top[part], f"a {cls.__name__}")
                top[part] = dataclasses.replace(top[part], **changes)

        return dataclasses.replace(self, **top)

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> SwarmConfig:
        """One of the paper's four runs or a mission (``PRESETS``), with optional overrides.

        The paper's four: 350 agents, batch drop in a 400 x 400 square, 500 steps.
        ``"death"`` turns on exponential lifetimes (mean 1000 steps),
        ``"imperfect"`` turns on offset and detection errors, and
        ``"death+imperfect"`` both. The missions (``"obstacles"``, ``"retask"``,
        ``"perimeter"``, ``"mapping"``) are described in :mod:`swarm_env.missions`.
        """
        from .missions import mission  # the missions build configs: imported late

        return mission(name).config(**overrides)


_PART_TYPES: tuple[type, ...] = (SensingConfig, DeathConfig, DispersionConfig, RewardConfig,
                                 LayersConfig, TaskConfig)


def _tuples(value: Any) -> Any:
    """Lists (as JSON and command lines give them) as tuples, nested ones too."""
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    if isinstance(value, tuple):
        return tuple(_tuples(v) for v in value)
    return value


def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


def flat_field_names() -> dict[str, str]:
    """Map each overridable field name to the part that owns it ('' for top level)."""
    names = {n: "" for n in _field_names(SwarmConfig) if n not in _PARTS}
    for part, cls in zip(_PARTS, _PART_TYPES):
        for n in _field_names(cls):
            names.setdefault(n, part)
    return names


# -- to and from JSON ------------------------------------------------------------------------
_NESTED: dict[str, type] = {"obstacles": GridLayer, "terrain": GridLayer,
                            "obstacle_field": ObstacleField, "terrain_field": TerrainField,
                            "plume_field": PlumeField}
"""Fields of LayersConfig whose values are (None or) one of these dataclasses."""


def _jsonable(value: Any) -> Any:
    if isinstance(value, GridLayer):
        return {"values": value.values.tolist(), "dtype": value.values.dtype.str,
                "origin": list(value.origin)}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def config_to_dict(config: SwarmConfig) -> dict[str, Any]:
    """A JSON-able dict of a :class:`SwarmConfig` (tuples become lists, layers nested
    lists with their dtype); :func:`config_from_dict` is its inverse."""
    return _jsonable(config)


def _layers_from_dict(values: dict[str, Any]) -> LayersConfig:
    out: dict[str, Any] = {}
    for name, value in values.items():
        if value is not None and name in ("obstacles", "terrain"):
            out[name] = GridLayer(np.array(value["values"], dtype=np.dtype(value["dtype"])),
                                  tuple(value["origin"]))
        elif value is not None and name in _NESTED:
            out[name] = _NESTED[name](**{k: _tuples(v) for k, v in value.items()})
        elif name == "plumes":
            out[name] = tuple(Plume(**p) for p in value)
        else:
            out[name] = value
    return LayersConfig(**out)


def config_from_dict(values: dict[str, Any]) -> SwarmConfig:
    """The SwarmConfig of :func:`config_to_dict`'s dict (ConfigError on a bad value; a part
    missing from the dict takes its defaults)."""
    top = {k: _tuples(v) for k, v in values.items() if k not in _PARTS}
    for part, cls in zip(_PARTS, _PART_TYPES):
        if part not in values:
            continue
        sub = dict(values[part])
        if part == "layers":
            top[part] = _layers_from_dict(sub)
        else:
            top[part] = cls(**{k: _tuples(v) for k, v in sub.items()})
    return SwarmConfig(**top)
