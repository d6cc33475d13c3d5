"""A BenchMARL task over :class:`swarm_env.torchrl_env.SwarmTorchRLEnv` (BenchMARL 1.5).

One task per preset of ``swarm_env.PRESETS`` (``SwarmTask.DEATH_IMPERFECT`` is
``"death+imperfect"``), one agent group ``"robots"``, discrete actions (Categorical(9)) with
the core's action mask. BenchMARL's ``num_envs`` becomes the env's ``n_swarms`` (the env is
batched: no SerialEnv), its seed ``env.set_seed(seed)`` (swarm k: seed + k).

    from benchmarl.algorithms import IppoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from training.benchmarl_task import SwarmTask

    task = SwarmTask.DEATH_IMPERFECT.get_task({"n_agents": 50, "max_steps": 100})
    Experiment(task=task, algorithm_config=IppoConfig.get_from_yaml(),
               model_config=MlpConfig.get_from_yaml(), seed=0,
               config=ExperimentConfig.get_from_yaml()).run()

The task's config (:class:`SwarmTaskConfig`, a dict to ``get_task``; missing keys take the
dataclass defaults): ``n_agents``, ``max_steps`` (the episode's time limit, steps),
``features`` (None for the core's raw observations, or a dict of
:class:`swarm_env.features.FeatureSpec` fields, e.g. ``{"frame": "world", "n_stack": 4}``)
and ``overrides`` (any other ``SwarmConfig`` field by its flat name, e.g.
``{"mean_lifetime": 200.0}``). ``get_from_yaml()`` gives the defaults: BenchMARL's own yaml
folder holds no swarm task, so the hydra command line (``benchmarl/run.py task=...``) does not
know it; use the Python API above.

The robots' ``"mask"`` (who acts) is left out of the model's inputs; BenchMARL's losses do not
read it, so dead robots' rows (zero observation, zero reward, done) enter the loss as
BenchMARL's other tasks with varying agents do. ``log_info`` adds the fraction of robots
acting and deaths per collected frame.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from benchmarl.environments.common import Task, TaskClass
from tensordict import TensorDictBase
from torchrl.data import Composite
from torchrl.envs import EnvBase

from swarm_env.config import PRESETS
from swarm_env.features import FeatureSpec
from swarm_env.torchrl_env import GROUP, SwarmTorchRLEnv


@dataclass
class SwarmTaskConfig:
    """The config of a swarm task (the preset is the task's name)."""

    n_agents: int = 50
    """Robots per swarm (the preset keeps its density: the drop square grows with N)."""
    max_steps: int = 100
    """Time limit of an episode, steps (truncates every robot not dead)."""
    features: dict[str, Any] | None = None
    """None: the core's raw observations; else FeatureSpec fields (frame, n_stack, band)."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Other SwarmConfig fields by flat name (``SwarmConfig.replace``)."""


def _preset_of(task_name: str) -> str:
    """'DEATH_IMPERFECT' -> 'death+imperfect'."""
    for preset in PRESETS:
        if preset.upper().replace("+", "_") == task_name.upper():
            return preset
    raise ValueError(f"task {task_name!r} is invalid: allowed one of "
                     f"{[p.upper().replace('+', '_') for p in PRESETS]}")


class SwarmTaskClass(TaskClass):
    """BenchMARL's view of one swarm preset (module docstring)."""

    def __init__(self, name: str, config: dict[str, Any] | None) -> None:
        given = dict(config or {})
        allowed = {f.name for f in fields(SwarmTaskConfig)}
        unknown = sorted(set(given) - allowed)
        if unknown:
            raise ValueError(f"unknown swarm task config key(s) {unknown}: allowed "
                             f"{sorted(allowed)}")
        _preset_of(name)
        super().__init__(name=name, config=asdict(SwarmTaskConfig(**given)))

    @property
    def preset(self) -> str:
        return _preset_of(self.name)

    def make_env(self, num_envs: int = 1, seed: int | None = None,
                 device: Any = "cpu") -> SwarmTorchRLEnv:
        """The env: ``num_envs`` swarms of this task's world."""
        config = copy.deepcopy(self.config)
        features = FeatureSpec(**config["features"]) if config["features"] is not None else None
        env = SwarmTorchRLEnv(self.preset, n_swarms=num_envs, features=features, device=device,
                              n_agents=config["n_agents"], max_steps=config["max_steps"],
                              **config["overrides"])
        if seed is not None:
            env.set_seed(seed)
        return env

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], EnvBase]:
        if continuous_actions:
            raise ValueError("the swarm task has discrete actions only (Categorical(9))")
        return lambda: self.make_env(num_envs, seed, device)

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def max_steps(self, env: EnvBase) -> int:
        return int(self.config["max_steps"])

    def has_render(self, env: EnvBase) -> bool:
        return False

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def _only(self, env: EnvBase, keep: str) -> Composite:
        spec = env.full_observation_spec_unbatched.clone()
        for key in list(spec[GROUP].keys()):
            if key != keep:
                del spec[GROUP][key]
        return spec

    def observation_spec(self, env: EnvBase) -> Composite:
        """``("robots", "observation")`` only (the model's input), per swarm (unbatched)."""
        return self._only(env, "observation")

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return self._only(env, "action_mask")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return None

    def state_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    @staticmethod
    def env_name() -> str:
        return "swarm"

    @staticmethod
    def log_info(batch: TensorDictBase) -> dict[str, float]:
        """Fraction of robots acting, and robots' deaths per collected frame (swarm step)."""
        nxt = batch.get("next")
        mask = nxt.get((GROUP, "mask"))
        terminated = nxt.get((GROUP, "terminated"))[..., 0]
        before = batch.get((GROUP, "terminated"))[..., 0]
        deaths = (terminated & ~before).sum().item()
        return {"collection/robots/acting_fraction": mask.float().mean().item(),
                "collection/robots/deaths_per_frame": deaths / max(1, batch.numel())}


class SwarmTask(Task):
    """The swarm's BenchMARL tasks: one per preset (``swarm_env.PRESETS``)."""

    PERFECT = None
    DEATH = None
    IMPERFECT = None
    DEATH_IMPERFECT = None
    OBSTACLES = None
    RETASK = None
    PERIMETER = None
    MAPPING = None

    @staticmethod
    def associated_class() -> type[SwarmTaskClass]:
        return SwarmTaskClass

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        """The task with :class:`SwarmTaskConfig`'s defaults (or a yaml file's config)."""
        if path is None:
            return self.get_task(config={})
        from benchmarl.utils import _read_yaml_config

        return self.get_task(config=_read_yaml_config(path))
