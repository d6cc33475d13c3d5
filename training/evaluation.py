"""Run interchangeable policies on the same worlds and seeds; aggregate the metrics.

Every policy is a :class:`swarm_env.policies.Policy` (observations (N,
obs_dim) -> actions (N,)), built for a world by a *factory* ``config ->
Policy``. The built-in names (:data:`POLICIES`): ``paper`` (the scripted SPF
controller, ``baselines.paper_controller``, with a mission's wandering where the mission
says so: ``baselines.mission_baselines.baseline_for``), ``random``, ``east`` (always
move east); ``paper:residual_decay=0.9,angle_gain=-0.5`` is ``paper`` with the paper's
remedies for noisy sensing (any of the two options); ``model:PATH`` loads a trained model (:class:`ModelPolicy`),
``pretrained:NAME`` one shipped with the package (:mod:`training.pretrained`), ``rllib:PATH``
an RLlib checkpoint of ``swarm train-rllib`` (:class:`training.rllib.policy.RllibPolicy`);
``package.module:function`` calls ``function(config)`` for a user's own
policy; :func:`register_policy` adds a name.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from swarm_env.config import METRIC_NAMES, SwarmConfig
from swarm_env.metrics import SwarmMetrics
from swarm_env.policies import ConstantPolicy, Policy, RandomPolicy

PolicyFactory = Callable[[SwarmConfig], Policy]

TABLE_METRICS: tuple[str, ...] = (
    "easterly", "efficiency", "spacing_in_tolerance", "covered_area", "swept_area",
    "blocked_moves", "deaths",
)
"""The comparison's columns (SwarmMetrics fields at the end of the episode)."""

CURVE_METRICS: tuple[str, ...] = ("spacing_in_tolerance", "efficiency", "easterly")
"""Metrics kept over time for the figure."""


def _paper(config: SwarmConfig) -> Policy:
    """The scripted baseline of the world: the paper's controller, or a mission's (retask:
    wandering towards the command; perimeter: run-and-tumble; ``baseline_for``)."""
    from baselines.mission_baselines import baseline_for

    return baseline_for(config)


POLICIES: dict[str, PolicyFactory] = {
    "paper": _paper,
    "random": lambda config: RandomPolicy(),
    "east": lambda config: ConstantPolicy(1),
}
"""Built-in policy names -> factories."""


def _paper_with(spec: str) -> PolicyFactory:
    """The factory of ``paper:NAME=VALUE,...``: the world's scripted baseline with the
    paper's remedies as options (``residual_decay``, ``angle_gain``); ValueError naming the
    spec and the allowed options."""
    from baselines.cli_common import CONTROLLER_OPTIONS, parse_value

    options: dict[str, object] = {}
    for item in spec[len("paper:"):].split(","):
        name, sep, text = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or name not in CONTROLLER_OPTIONS or name in options:
            raise ValueError(f"policy {spec!r} is invalid: allowed 'paper:NAME=VALUE,...' with "
                             f"each NAME once, one of {list(CONTROLLER_OPTIONS)}")
        options[name] = parse_value(text)

    def build(config: SwarmConfig) -> Policy:
        from baselines.mission_baselines import baseline_for

        return baseline_for(config, **options)

    build(SwarmConfig())  # a bad value is refused now, naming the option, not mid-run
    return build


def register_policy(name: str, factory: PolicyFactory) -> None:
    """Make ``name`` usable wherever a policy name is (e.g. ``swarm compare --policies``)."""
    if not isinstance(name, str) or not name or ":" in name:
        raise ValueError(f"policy name={name!r} is invalid: allowed a non-empty name without ':'")
    POLICIES[name] = factory


def policy_factory(spec: str, deterministic: bool = True) -> tuple[str, PolicyFactory]:
    """(display name, factory) of a policy spec: a name of POLICIES,
    ``paper:OPTION=VALUE,...`` (the remedies: ``residual_decay``, ``angle_gain``), ``model:PATH``,
    ``pretrained:NAME`` (a policy shipped with the package), ``rllib:PATH`` (a ``swarm
    train-rllib`` run or checkpoint) or ``module:function``."""
    if spec in POLICIES:
        return spec, POLICIES[spec]
    if spec.startswith("paper:"):
        return spec, _paper_with(spec)
    if spec.startswith("model:"):
        path = spec[len("model:"):]

        def load(config: SwarmConfig) -> Policy:
            from .model_policy import ModelPolicy

            return ModelPolicy(path, config=config, deterministic=deterministic)

        return _model_name(path), load
    if spec.startswith("pretrained:"):
        from .pretrained import resolve

        shipped = resolve(spec)  # ValueError naming the shipped ones

        def load_pretrained(config: SwarmConfig) -> Policy:
            from .model_policy import ModelPolicy

            return ModelPolicy(shipped, config=config, deterministic=deterministic, name=spec)

        return spec, load_pretrained
    if spec.startswith("rllib:"):
        rllib_path = spec[len("rllib:"):]

        def load_rllib(config: SwarmConfig) -> Policy:
            from .rllib.policy import RllibPolicy

            return RllibPolicy(rllib_path, config=config, deterministic=deterministic)

        return f"rllib:{_rllib_name(rllib_path)}", load_rllib
    if ":" in spec:
        module_name, _, attr = spec.partition(":")
        try:
            factory = getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError) as err:
            raise ValueError(f"policy {spec!r} is invalid: {err}") from err
        if not callable(factory):
            raise ValueError(f"policy {spec!r} is invalid: {module_name}.{attr} is a "
                             f"{type(factory).__name__}, allowed a callable config -> Policy")
        return attr, factory
    raise ValueError(f"policy {spec!r} is invalid: allowed one of {sorted(POLICIES)}, "
                     "'model:PATH', 'pretrained:NAME', 'rllib:PATH' or 'module:function'")


def _model_name(path: str) -> str:
    """``model:<run>`` for ``<run>/model.zip`` or a run dir, ``model:<run>/<stem>`` for another
    .zip of the run (``best.zip``, a checkpoint)."""
    from pathlib import Path

    p = Path(path)
    if p.name in ("model.zip", "model"):
        return f"model:{p.parent.name}"
    if p.suffix != ".zip":
        return f"model:{p.name}"
    run = p.parent.parent if p.parent.name == "checkpoints" else p.parent
    return f"model:{run.name}/{p.stem}"


def _rllib_name(path: str) -> str:
    """``<run>`` for a ``swarm train-rllib`` run dir or its final ``checkpoint``,
    ``<run>/<iter_n>`` for one of its ``checkpoints/``."""
    from pathlib import Path

    p = Path(path)
    if p.name == "checkpoint":
        return p.parent.name
    if p.parent.name == "checkpoints":
        return f"{p.parent.parent.name}/{p.name}"
    return p.name


@dataclass
class PolicyRuns:
    """One policy on one world over several seeds."""

    policy: str
    seeds: list[int]
    finals: list[SwarmMetrics] = field(default_factory=list)
    """Final metrics, one per seed."""
    steps: np.ndarray | None = None
    """(T,) steps at which the curves were recorded."""
    curves: dict[str, np.ndarray] = field(default_factory=dict)
    """Metric -> (n_seeds, T) values over time."""
    final_positions: list[np.ndarray] = field(default_factory=list)
    """(M, 2) positions of the agents present at the end, one per seed."""

    def metric_names(self) -> tuple[str, ...]:
        """``TABLE_METRICS`` and the mission metrics the world computes (``cohesion``, ...)."""
        extra = tuple(m for m in METRIC_NAMES
                      if self.finals and getattr(self.finals[0], m) is not None)
        return (*TABLE_METRICS, *extra)

    def summary(self) -> dict[str, dict[str, float | list[float]]]:
        """Metric -> {"mean", "std", "values"} over seeds (std: population, ddof=0)."""
        out: dict[str, dict[str, float | list[float]]] = {}
        for name in self.metric_names():
            values = np.array([float(getattr(m, name)) for m in self.finals])
            out[name] = {"mean": float(values.mean()), "std": float(values.std()),
                         "values": values.tolist()}
        return out


def run_policy(name: str, factory: PolicyFactory, config: SwarmConfig, seeds: Sequence[int],
               record_every: int = 10) -> PolicyRuns:
    """One episode per seed of ``factory(config)`` on ``config`` (baselines.run_episode)."""
    from baselines import run_episode

    if len(seeds) == 0:
        raise ValueError("seeds is empty: allowed one or more ints >= 0")
    policy = factory(config)
    if not isinstance(policy, Policy):
        raise TypeError(f"policy {name!r}: {policy!r} does not implement swarm_env.policies."
                        "Policy (name, reset(seed), __call__(obs))")
    runs = PolicyRuns(policy=name, seeds=[int(s) for s in seeds])
    series_list = []
    for seed in runs.seeds:
        result = run_episode(config, policy, seed, record_every=record_every)
        runs.finals.append(result.final)
        runs.final_positions.append(result.snapshots[-1][1])
        series_list.append(result.series)
    runs.steps = series_list[0]["step"]
    for metric in CURVE_METRICS:
        runs.curves[metric] = np.stack([s[metric] for s in series_list]).astype(np.float64)
    return runs
