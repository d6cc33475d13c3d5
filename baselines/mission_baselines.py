"""The scripted baseline of every mission (SPEC.md, "Missions"), one factory each.

A factory is ``factory(config, **options) -> SubsumptionController``; options are those of
:func:`~baselines.controller.paper_controller` (``residual_decay``, ``angle_gain``, ...).
``swarm_env.missions`` names each mission's factory (``Mission.baseline``), and
:func:`baseline_for` builds it from a config.

- ``paper``: the paper's controller unchanged (the four runs, ``obstacles``: collision
  avoidance handles obstacles, the object detector reports them; ``mapping``: the
  formation sweeps east).
- ``retask``: wandering towards the commanded direction (:class:`CommandWandering`,
  from the command sensor's columns, rounded to the 8 moves).
- ``perimeter``: wandering replaced by run-and-tumble towards the contour
  (:class:`RunAndTumble`, from the chemical sensor's column).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarm_env import libm
from swarm_env.config import SwarmConfig
from swarm_env.directions import action_of_angle
from swarm_env.missions import MISSIONS

from .behaviours import NO_ACTION, STAY
from .controller import SubsumptionController, paper_controller
from .layout import ObsLayout


class CommandWandering:
    """Move in the operator's commanded direction (``command_cos``, ``command_sin``
    columns, world frame) rounded to the nearest of the 8 moves, where no layer above acts."""

    name = "wandering"

    def reset(self, seed: int | None = None) -> None:
        return None

    def __call__(self, obs: np.ndarray, layout: ObsLayout, proposed: np.ndarray) -> np.ndarray:
        c = obs[:, layout.index("command_cos")].astype(np.float64)
        s = obs[:, layout.index("command_sin")].astype(np.float64)
        mine = action_of_angle(libm.arctan2(s, c))
        return np.where(proposed == NO_ACTION, mine, proposed)

    def __repr__(self) -> str:
        return "CommandWandering()"


class RunAndTumble:
    """Run-and-tumble towards the contour c = ``level`` (SPEC.md, ``perimeter``).

    Per agent, from the ``chemical`` column: inside the band ``band`` (0.26..0.30), stay
    (group formation, above, may still move it); else keep the heading while the reading
    moves towards ``level`` (its distance to ``level`` fell since the last step), otherwise
    turn 90 degrees left or right (drawn at random from ``reset(seed)``'s stream). The first
    step after a reset keeps the heading. The memory (the last reading) is per row: call it
    with the full (N, obs_dim) batch every step (ValueError if N changes).
    """

    name = "wandering"

    def __init__(self, level: float = 0.28, band: tuple[float, float] = (0.26, 0.30),
                 seed: int | None = None) -> None:
        if not (np.isfinite(level) and level > 0):
            raise ValueError(f"level={level!r} is invalid: allowed a finite number > 0")
        if not (len(band) == 2 and band[0] <= level <= band[1]):
            raise ValueError(f"band={band!r} is invalid: allowed (lo, hi) with lo <= level="
                             f"{level} <= hi")
        self.level = float(level)
        self.band = (float(band[0]), float(band[1]))
        self._rng = np.random.default_rng(seed)
        self._last: np.ndarray | None = None

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        self._last = None

    def __call__(self, obs: np.ndarray, layout: ObsLayout, proposed: np.ndarray) -> np.ndarray:
        n = len(obs)
        reading = obs[:, layout.index("chemical")].astype(np.float64)
        if self._last is None:
            self._last = reading.copy()  # no change yet: keep the heading
            towards = np.ones(n, dtype=bool)
        else:
            if self._last.shape != (n,):
                raise ValueError(f"RunAndTumble was called with {n} rows after {len(self._last)}:"
                                 f" it remembers each row's last reading, so it needs the full "
                                 f"(N, obs_dim) batch every step (reset() for a new N)")
            towards = np.abs(reading - self.level) < np.abs(self._last - self.level)
            self._last = reading.copy()
        heading = action_of_angle(layout.heading_angle(obs))  # 1..8
        turn = np.where(self._rng.random(n) < 0.5, 2, -2)  # +-90 degrees, in octants
        tumbled = (heading - 1 + turn) % 8 + 1
        inside = (reading >= self.band[0]) & (reading <= self.band[1])
        mine = np.where(inside, STAY, np.where(towards, heading, tumbled))
        return np.where(proposed == NO_ACTION, mine, proposed)

    def __repr__(self) -> str:
        return f"RunAndTumble(level={self.level}, band={self.band})"


def paper(config: SwarmConfig, **options: Any) -> SubsumptionController:
    """The paper's controller for the sensors ``config`` names."""
    return paper_controller(config, **options)


def retask(config: SwarmConfig, **options: Any) -> SubsumptionController:
    """The paper's controller with wandering towards the commanded direction."""
    controller = paper_controller(config, **{"name": "paper+command", **options})
    return controller.replaced("wandering", CommandWandering())


def perimeter(config: SwarmConfig, **options: Any) -> SubsumptionController:
    """The paper's controller with wandering replaced by run-and-tumble towards the contour
    c = ``config.task.contour_level`` (band +/- 0.02)."""
    controller = paper_controller(config, **{"name": "paper+run-and-tumble", **options})
    level = config.task.contour_level
    tumble = RunAndTumble(level, (level - 0.02, level + 0.02))
    controller = controller.replaced("wandering", tumble)
    controller.reset(options.get("seed"))
    return controller


def baseline_for(config: SwarmConfig, mission_name: str | None = None,
                 **options: Any) -> SubsumptionController:
    """The scripted baseline of ``mission_name`` (default: the mission whose sensors and
    task the config carries: ``retask`` with commands, ``perimeter`` with contour metrics,
    else the paper's controller) for ``config``."""
    if mission_name is not None:
        factory = {m.name: m for m in MISSIONS}[mission_name].baseline_factory()
        return factory(config, **options)
    if config.task.commands and "command" in config.sensors:
        return retask(config, **options)
    if {"on_contour", "contour_coverage"} & set(config.task.metrics) \
            and "chemical" in config.sensors:
        return perimeter(config, **options)
    return paper(config, **options)
