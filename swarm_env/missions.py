"""Missions: named worlds, each a value bundling its layers, sensors, metrics, duration and
scripted baseline (SPEC.md, "Missions"); the paper's four runs are missions too.

``mission(name)`` returns a :class:`Mission`; ``Mission.config(**overrides)`` its
``SwarmConfig`` (``SwarmConfig.preset(name, **overrides)`` is the same). Every entry point
that takes a preset name (``swarm_env.parallel_env(name)``, ``swarm table1 --configs``,
``swarm compare --presets``, ``swarm figures``) accepts every mission.

==============  =========================================================================
mission         world
==============  =========================================================================
perfect         the paper's run: 350 agents, batch drop 400 x 400, 500 steps
death           ... with exponential lifetimes (mean 1000 steps)
imperfect       ... with offset and detection errors
death+imperfect both
obstacles       ``perfect`` for 1000 steps through an obstacle field (discs, 8 % of
                x 450..1450, y -200..600) and terrain of cost 2 (another 10 %); metric
                ``cohesion``
retask          ``perfect`` for 750 steps with a command sensor: E (0..249), N (250..499),
                SW (500..749); metric ``command_efficiency``
perimeter       100 agents dropped in 200 x 200, one plume at (800, 100), sigma 300; 1500
                steps, imperfect chemical sensing; metrics ``on_contour``,
                ``contour_coverage`` (the contour c = 0.28, radius ~479 inches)
mapping         the HAZMAT scenario: 2000 agents dropped in 1400 x 1400, three plumes drawn
                from the reset seed, 1500 steps, imperfect sensing; metric
                ``mapped_fraction``
==============  =========================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .config import (
    MISSION_NAMES,
    PAPER_RUNS,
    PAPER_SENSORS,
    PRESETS,
    ConfigError,
    DeathConfig,
    DispersionConfig,
    SensingConfig,
    SwarmConfig,
    TaskConfig,
)
from .layers import LayersConfig, ObstacleField, Plume, PlumeField, TerrainField


@dataclass(frozen=True)
class Mission:
    """A named world and how it is judged.

    ``base``: its configuration; ``baseline``: the scripted controller's factory as
    ``"module:function"`` (called ``factory(config, **options)``, resolved when asked, so
    this package does not import ``baselines``); ``headline``: the ``SwarmMetrics`` fields
    its tables show, its own metric first.
    """

    name: str
    description: str
    base: SwarmConfig
    baseline: str
    headline: tuple[str, ...]

    def config(self, **overrides: Any) -> SwarmConfig:
        """The mission's SwarmConfig with ``overrides`` (any field, by its flat name).

        Asked for another ``n_agents`` and not for a drop square (``side`` or a whole
        ``dispersion``), the square scales with the swarm so that the density stays the
        mission's: side = round(base side * sqrt(n_agents / base n_agents)) (the paper's
        runs: 400 * sqrt(N / 350); ``density_side``).
        """
        if not overrides:
            return self.base
        n = overrides.get("n_agents", self.base.n_agents)
        if n != self.base.n_agents and not {"side", "dispersion"} & set(overrides):
            config = self.base.replace(**overrides)  # checks n_agents first
            return config.replace(side=density_side(self.base, config.n_agents))
        return self.base.replace(**overrides)

    def baseline_factory(self) -> Any:
        """The scripted baseline's factory, ``factory(config, **options) -> Policy``."""
        import importlib

        module, _, attr = self.baseline.partition(":")
        return getattr(importlib.import_module(module), attr)


def scaled_steps(base: SwarmConfig, n_agents: int) -> int:
    """``base``'s episode length stretched as its drop's side grows at its density:
    round(max_steps * sqrt(n_agents / base n_agents)), at least 1 (the paper's runs:
    500 steps at 350 robots, 1,195 at 2,000, 2,673 at 10,000).

    At a fixed density the swarm's side grows as sqrt(N), and so do the distances its
    robots must travel to spread out and the time a local controller needs to spread a
    crowd from its edge inward: the paper's scripted controller under perfect sensing holds
    spacing 0.89 at 350 robots in 500 steps, 0.72 at 2,000 and 0.35 at 10,000 in 500
    steps, and 0.91 at 2,000 in 1,195 steps, 0.91 at 10,000 in 2,000 (docs/training.md,
    "Any swarm size"). A command schedule (``retask``) keeps its steps."""
    return max(1, round(base.max_steps * math.sqrt(n_agents / base.n_agents)))


def density_side(base: SwarmConfig, n_agents: int) -> int:
    """The side of the drop square that holds ``n_agents`` at ``base``'s density (its
    ``n_agents`` in a square of its ``side``), inches, at least 1."""
    return max(1, round(base.dispersion.side * math.sqrt(n_agents / base.n_agents)))


def _paper(name: str) -> SwarmConfig:
    return SwarmConfig(sensing=SensingConfig(imperfect="imperfect" in name),
                       death=DeathConfig(enabled="death" in name))


_PAPER_HEADLINE = ("easterly", "efficiency", "spacing_in_tolerance", "y_motion", "alive")

_MISSIONS: dict[str, Mission] = {
    **{name: Mission(name, f"the paper's {name} run (Table 1)", _paper(name),
                     "baselines.mission_baselines:paper", _PAPER_HEADLINE)
       for name in PAPER_RUNS},
    "obstacles": Mission(
        "obstacles",
        "the perfect run for 1000 steps through an obstacle field with patches of terrain",
        _paper("perfect").replace(
            max_steps=1000,
            layers=LayersConfig(obstacle_field=ObstacleField(), terrain_field=TerrainField()),
            task=TaskConfig(metrics=("cohesion",))),
        "baselines.mission_baselines:paper",
        ("cohesion", "easterly", "efficiency", "spacing_in_tolerance", "blocked_moves",
         "alive")),
    "retask": Mission(
        "retask",
        "the perfect run for 750 steps, commanded east, then north, then south-west",
        _paper("perfect").replace(
            max_steps=750, sensors=(*PAPER_SENSORS, "command"),
            task=TaskConfig(commands=((0, "E"), (250, "N"), (500, "SW")),
                            metrics=("command_efficiency",))),
        "baselines.mission_baselines:retask",
        ("command_efficiency", "spacing_in_tolerance", "alive")),
    "perimeter": Mission(
        "perimeter",
        "100 agents form a perimeter on the contour c = 0.28 of one plume",
        SwarmConfig(
            n_agents=100, max_steps=1500, sensors=(*PAPER_SENSORS, "chemical"),
            sensing=SensingConfig(chemical_imperfect=True),
            dispersion=DispersionConfig(side=200),
            layers=LayersConfig(plumes=(Plume(800.0, 100.0, 300.0, 1.0),)),
            task=TaskConfig(metrics=("on_contour", "contour_coverage"))),
        "baselines.mission_baselines:perimeter",
        ("on_contour", "contour_coverage", "spacing_in_tolerance", "alive")),
    "mapping": Mission(
        "mapping",
        "the HAZMAT scenario: 2000 agents map three plumes of contamination",
        SwarmConfig(
            n_agents=2000, max_steps=1500, sensors=(*PAPER_SENSORS, "chemical"),
            sensing=SensingConfig(imperfect=True, chemical_imperfect=True),
            dispersion=DispersionConfig(side=1400),
            layers=LayersConfig(plume_field=PlumeField()),
            task=TaskConfig(metrics=("mapped_fraction",))),
        "baselines.mission_baselines:paper",
        ("mapped_fraction", "swept_area", "easterly", "efficiency", "spacing_in_tolerance",
         "alive")),
}
assert tuple(_MISSIONS) == PAPER_RUNS + MISSION_NAMES == PRESETS

MISSIONS: tuple[Mission, ...] = tuple(_MISSIONS.values())
"""Every mission, the paper's four runs first."""


def mission(name: str) -> Mission:
    """The mission called ``name`` (one of ``PRESETS``); ConfigError otherwise."""
    if name not in _MISSIONS:
        raise ConfigError(f"preset={name!r} is invalid: allowed one of {PRESETS}")
    return _MISSIONS[name]
