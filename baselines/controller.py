"""The subsumption controller: a stack of behaviours, highest priority first.

``SubsumptionController(layout, behaviours)`` is a :class:`swarm_env.policies.Policy`:
``controller(obs)`` maps observations (N, obs_dim) to actions (N,) int64 for
all agents at once. The layers run from the lowest priority up; each passes up
the action from below or suppresses it with its own (Brooks' subsumption, the
paper's section 3.4.1). Where no layer has an opinion the agent stays.

``paper_controller(config)`` builds the paper's stack for the default sensors:
collision avoidance > group formation > wandering east; its options
``residual_decay`` and ``angle_gain`` turn on the remedies for imperfect
sensing (SPEC.md), a PairForceField as ``force`` gives force constants per
(own type, neighbour type) pair.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from typing import Any

import numpy as np

from swarm_env.config import SwarmConfig
from swarm_env.policies import Policy

from .behaviours import (
    NO_ACTION,
    STAY,
    Behaviour,
    CollisionAvoidance,
    GroupFormation,
    Wandering,
)
from .forces import ForceFunction
from .layout import ObsLayout


class SubsumptionController:
    """Behaviours in priority order (``behaviours[0]`` highest), deciding from obs only.

    Build a variant with :meth:`without`, :meth:`with_behaviour` or
    :meth:`replaced`; each returns a new controller and leaves this one alone.
    """

    def __init__(self, layout: ObsLayout, behaviours: Sequence[Behaviour],
                 name: str = "subsumption") -> None:
        if not isinstance(layout, ObsLayout):
            raise TypeError(f"layout={layout!r} is invalid: allowed an ObsLayout "
                             f"(ObsLayout.from_columns(swarm.obs_columns))")
        behaviours = tuple(behaviours)
        for b in behaviours:
            if not isinstance(b, Behaviour):
                raise TypeError(f"behaviour {b!r} is invalid: allowed objects with name, "
                                 f"reset(seed) and __call__(obs, layout, proposed)")
        names = [b.name for b in behaviours]
        if len(set(names)) != len(names):
            raise ValueError(f"behaviours have repeated names {names}: allowed distinct names")
        self.layout = layout
        self.behaviours = behaviours
        self.name = name

    @property
    def names(self) -> tuple[str, ...]:
        """Behaviour names, highest priority first."""
        return tuple(b.name for b in self.behaviours)

    def reset(self, seed: int | None = None) -> None:
        """Reseed every behaviour, each from its own stream of ``seed``."""
        seeds = np.random.SeedSequence(seed).generate_state(len(self.behaviours), np.uint32) \
            if seed is not None else [None] * len(self.behaviours)
        for behaviour, s in zip(self.behaviours, seeds):
            behaviour.reset(None if s is None else int(s))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """obs (N, obs_dim) -> actions (N,) int64 in 0..8."""
        obs = self.layout.check(obs)
        actions = np.full(len(obs), NO_ACTION, dtype=np.int64)
        for behaviour in reversed(self.behaviours):
            actions = behaviour(obs, self.layout, actions)
        return np.where(actions == NO_ACTION, STAY, actions).astype(np.int64, copy=False)

    # -- variants ---------------------------------------------------------------------------
    def _index(self, name: str) -> int:
        if name not in self.names:
            raise ValueError(f"behaviour {name!r} not in the stack: allowed one of {self.names}")
        return self.names.index(name)

    def without(self, name: str) -> SubsumptionController:
        """The stack with behaviour ``name`` removed."""
        i = self._index(name)
        return SubsumptionController(self.layout, self.behaviours[:i] + self.behaviours[i + 1:],
                                     self.name)

    def with_behaviour(self, behaviour: Behaviour, priority: int = 0) -> SubsumptionController:
        """The stack with ``behaviour`` inserted at position ``priority`` (0 = highest)."""
        if not 0 <= priority <= len(self.behaviours):
            raise ValueError(f"priority={priority!r} is invalid: allowed 0..{len(self.behaviours)}")
        stack = list(self.behaviours)
        stack.insert(priority, behaviour)
        return SubsumptionController(self.layout, stack, self.name)

    def replaced(self, name: str, behaviour: Behaviour) -> SubsumptionController:
        """The stack with behaviour ``name`` replaced, at the same priority."""
        stack = list(self.behaviours)
        stack[self._index(name)] = behaviour
        return SubsumptionController(self.layout, stack, self.name)

    def reordered(self, names: Sequence[str]) -> SubsumptionController:
        """The same behaviours in the priority order ``names`` (highest first)."""
        if sorted(names) != sorted(self.names):
            raise ValueError(f"names={list(names)} is invalid: allowed a permutation of "
                             f"{list(self.names)}")
        return SubsumptionController(self.layout, [self.behaviours[self._index(n)] for n in names],
                                     self.name)

    def __repr__(self) -> str:
        return f"SubsumptionController({self.name!r}, {list(self.behaviours)!r})"


PAPER_OPTIONS: tuple[str, ...] = (
    "force", "critical_force", "wander", "turn_deg", "clockwise", "columns", "name", "seed",
    "residual_decay", "angle_gain")
"""Keyword options of :func:`paper_controller`."""


def paper_controller(config: SwarmConfig | None = None, **options: Any) -> SubsumptionController:
    """The paper's controller for the default sensors of ``config``.

    Collision avoidance > group formation > wandering. Options (defaults are
    the paper's): ``force`` (ForceFunction, ForceField or mapping type ->
    ForceFunction; ``ForceFunction()``), ``critical_force`` (5.0), ``wander``
    (a direction ``"E"``.. or 1..8, or ``"random"``; ``"E"``), ``turn_deg`` (90),
    ``clockwise`` (True), ``columns`` (observation column names, e.g.
    ``Swarm.obs_columns``, when the sensors are not the default ones), ``name``
    (``"paper"``), ``seed`` (of the random walk; ``reset(seed)`` reseeds),
    ``residual_decay`` (lambda in [0, 1): the force acted on is the moving average
    F_used(t) = (1 - lambda) F(t) + lambda F_used(t - 1); 0), ``angle_gain`` (k in
    [-1, 1]: f(d, theta) = f(d) (1 + k cos theta); 0). With ``residual_decay`` > 0
    the controller is stateful: call it with the full (N, obs_dim) batch every step
    (see :class:`~baselines.behaviours.GroupFormation`). A ``force`` keyed by
    (own type, neighbour type) pairs needs an ``own_type`` column (ValueError
    otherwise).
    """
    config = config if config is not None else SwarmConfig()
    if not isinstance(config, SwarmConfig):
        raise TypeError(f"config={config!r} is invalid: allowed a SwarmConfig")
    unknown = sorted(set(options) - set(PAPER_OPTIONS))
    if unknown:
        raise ValueError(f"unknown paper_controller option(s) {unknown}: allowed "
                         f"{list(PAPER_OPTIONS)}")
    layout = (ObsLayout.from_columns(options["columns"]) if "columns" in options
              else ObsLayout.from_config(config))
    formation = GroupFormation(options.get("force", ForceFunction()),
                               critical_force=options.get("critical_force", 5.0),
                               residual_decay=options.get("residual_decay", 0.0),
                               angle_gain=options.get("angle_gain", 0.0))
    if formation.needs_own_type and layout.own_type is None:
        raise ValueError("force: a PairForceField (constants per (own type, neighbour type)) "
                         "needs an 'own_type' observation column, and these columns have none:"
                         " pass columns= of sensors that observe the agent's own type")
    controller = SubsumptionController(layout, [
        CollisionAvoidance(turn_deg=options.get("turn_deg", 90),
                           clockwise=options.get("clockwise", True)),
        formation,
        Wandering(options.get("wander", "E")),
    ], name=options.get("name", "paper"))
    controller.reset(options.get("seed"))
    return controller


def act_on_dict(policy: Policy, observations: Mapping[Hashable, np.ndarray],
                agents: Sequence[Hashable] | None = None) -> dict[Hashable, int]:
    """PettingZoo form: {agent: obs (obs_dim,)} -> {agent: action int}, one batched call.

    ``agents``: every agent that may appear (``env.possible_agents``), in a fixed order:
    the batch then has one row per possible agent, in that order, zeros for those absent
    (dead), so a controller with memory per row (``residual_decay`` > 0, run-and-tumble)
    sees the same rows every step, as the Swarm gives them. None: only the present agents.
    """
    present = list(observations)
    if not present:
        return {}
    rows = [np.asarray(observations[a]) for a in present]
    if rows[0].ndim != 1:
        raise ValueError(f"observations: each value must be a 1-D observation row; got shape "
                         f"{rows[0].shape}")
    if agents is None:
        batch = np.stack(rows)
        actions = np.asarray(policy(batch))
        return {agent: int(a) for agent, a in zip(present, actions)}
    index = {agent: k for k, agent in enumerate(agents)}
    unknown = [a for a in present if a not in index]
    if unknown:
        raise ValueError(f"observations: agent {unknown[0]!r} is not one of the {len(index)} "
                         f"possible agents given")
    batch = np.zeros((len(index), rows[0].shape[0]), dtype=rows[0].dtype)
    slots = np.array([index[a] for a in present], dtype=np.int64)
    batch[slots] = np.stack(rows)
    actions = np.asarray(policy(batch))
    return {agent: int(actions[k]) for agent, k in zip(present, slots)}


class DictPolicy:
    """Wrap a Policy for PettingZoo dict observations: ``DictPolicy(p)(obs_dict) -> actions``.

    ``agents``: ``env.possible_agents``, for controllers with memory per row (see
    :func:`act_on_dict`); None batches the present agents only.
    """

    def __init__(self, policy: Policy, agents: Sequence[Hashable] | None = None) -> None:
        self.policy = policy
        self.agents = None if agents is None else list(agents)
        self.name = getattr(policy, "name", type(policy).__name__)

    def reset(self, seed: int | None = None) -> None:
        self.policy.reset(seed)

    def __call__(self, observations: Mapping[Hashable, np.ndarray]) -> dict[Hashable, int]:
        return act_on_dict(self.policy, observations, self.agents)
