"""Privileged observations: the world as the same sensors would report it without error.

``PerfectView(config).observe(swarm)`` -> obs (N, obs_dim) float32, the columns of the
swarm's own observation (``Swarm.obs_columns``), read by the sensors of
:func:`perfect_config` (no offset or detection errors on the neighbour sensors, no noise on
the chemical sensor) from the swarm's state now. The swarm does not change and its random
stream is not drawn from, so a rollout is the same bits with or without a view beside it.

For a teacher that sees what the learner cannot (``training.imitation``), or a critic
given more than the actor.
"""

from __future__ import annotations

import numpy as np

from .config import SwarmConfig
from .core import Swarm
from .sensors import default_sensors


def perfect_config(config: SwarmConfig) -> SwarmConfig:
    """``config`` with every sensing error off (``imperfect``, ``chemical_imperfect``)."""
    return config.replace(imperfect=False, chemical_imperfect=False)


class PerfectView:
    """The error-free sensors of a world (:func:`perfect_config`), reading a :class:`Swarm`.

    ``config``: the world the swarms to observe were built with (their default sensors).
    """

    def __init__(self, config: SwarmConfig) -> None:
        self.config = perfect_config(config)
        self.sensors = default_sensors(self.config)
        self.columns: tuple[str, ...] = tuple(c for s in self.sensors for c in s.columns())
        # Error-free sensors draw nothing: their states are the same for any generator.
        rng = np.random.default_rng(0)
        self.states = tuple(s.init_state(rng, config.n_agents) for s in self.sensors)

    def observe(self, swarm: Swarm) -> np.ndarray:
        """obs (N, obs_dim) float32 of ``swarm`` now, rows of inactive agents zero.

        ValueError unless ``swarm`` has this view's agents and observation columns."""
        if swarm.n_agents != self.config.n_agents or swarm.obs_columns != self.columns:
            raise ValueError(f"swarm is invalid for this view: allowed a Swarm of "
                             f"{self.config.n_agents} agents with the columns of "
                             f"default_sensors(config) ({len(self.columns)} columns); got "
                             f"{swarm.n_agents} agents, {len(swarm.obs_columns)} columns")
        return swarm.observe_with(self.sensors, self.states)
