"""The RLlib recipe: one PPO policy shared by every robot, sampled through the vector face.

:class:`RllibRecipe` holds how to train (PPO, the network, the env-runner layout, the
observation features); the world is a :class:`swarm_env.SwarmConfig`.
:func:`build_config` turns both into an RLlib ``PPOConfig`` (new API stack):

- env: :func:`make_vector_env`, registered as :data:`ENV_NAME` with
  ``ray.tune.registry.register_env``; RLlib's ``SingleAgentEnvRunner`` calls it with
  ``{"num_envs": n_swarms * N, ...}`` under ``gym_env_vectorize_mode="vector_entry_point"``,
  so each env runner steps ``n_swarms`` whole swarms as arrays, one robot per sub-env;
- env runner (``array_runner``, default): :class:`training.rllib.env_runner.ArrayEnvRunner`
  steps the vector env with whole arrays (one forward pass, one ``env.step`` per step)
  and builds each robot's episode chunks once per fragment, the same episodes RLlib's
  ``SingleAgentEnvRunner`` would build item by item (``--no-array-runner``: that one);
- connectors: :mod:`training.rllib.connectors` replaces RLlib's default per-item
  env-to-module and module-to-env pipelines (they split every step into one item per
  robot and batch them back) by two batched pieces (used by RLlib's runner; the array
  runner does the same work inline), and (``batched_learner``, default) PPO's learner
  pipeline by :class:`~training.rllib.connectors.PPOTrainBatch`, the same train batch
  (one bootstrap step per chunk, GAE with RLlib's ``compute_value_targets``) in one pass;
- network: RLlib's default PPO module, separate policy and value MLPs of ``net_arch``
  (``vf_share_layers=False``), as ``swarm train``'s default.

Defaults follow :class:`training.hparams.HyperParams` (the SB3 recipe) where the two mean
the same thing; RLlib's PPO has no linear learning-rate decay here (constant rate).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

from swarm_env.config import SwarmConfig
from swarm_env.features import FRAMES, FeatureSpec

from ..hparams import (
    ACTIVATIONS,
    HyperParams,
    _doc,
    _parse_arch,
    fields_from_dict,
    is_int,
    is_real,
)

ENV_NAME = "swarm_env_vector"
"""The name :func:`make_vector_env` is registered under (``register_env``)."""

_SB3 = HyperParams()


@dataclass(frozen=True)
class RllibRecipe:
    """How to train the shared policy with RLlib's PPO (each field is a ``--flag``)."""

    num_env_runners: int = _doc(0, "Ray actors that sample, each stepping its own swarms "
                                   "(0: sample in the driver).")
    n_swarms: int = _doc(1, "Swarms per env runner; each runner has n_swarms * N sub-envs "
                            "(one robot each).")
    rollout_fragment_length: int = _doc(_SB3.n_steps, "Steps per robot per env runner and "
                                                      "iteration; an iteration trains on "
                                                      "max(1, runners) * n_swarms * N * this "
                                                      "agent-samples.")
    minibatches: int = _doc(4, "Minibatches per epoch (minibatch = train batch / this).")
    num_epochs: int = _doc(_SB3.n_epochs, "Passes over each train batch.")
    learning_rate: float = _doc(_SB3.learning_rate, "Adam step size (constant).")
    gamma: float = _doc(_SB3.gamma, "Discount factor per step.")
    gae_lambda: float = _doc(_SB3.gae_lambda, "GAE lambda.")
    clip_param: float = _doc(_SB3.clip_range, "PPO's policy-ratio clip.")
    entropy_coeff: float = _doc(_SB3.ent_coef, "Entropy bonus weight.")
    vf_loss_coeff: float = _doc(_SB3.vf_coef, "Value-loss weight.")
    grad_clip: float = _doc(_SB3.max_grad_norm, "Gradient-norm clip.")
    net_arch: str = _doc(_SB3.net_arch, "Hidden layer sizes of the policy and of the value "
                                        "network (separate), comma-separated.")
    activation: str = _doc(_SB3.activation, f"Hidden activation, one of {ACTIVATIONS}.")
    stagger: bool = _doc(_SB3.stagger, "Cut the swarms' first episodes short at different "
                                       "steps (vector_env(stagger=True)).")
    frame: str = _doc(_SB3.frame, f"Observation features' frame, one of {FRAMES}.")
    n_stack: int = _doc(_SB3.n_stack, "Most recent observation frames stacked.")
    band: bool = _doc(_SB3.band, "Add each sector's range relative to the spacing band.")
    threads: int = _doc(1, "Torch and numba threads of the driver and of each env runner.")
    array_runner: bool = _doc(True, "Sample with training.rllib.env_runner.ArrayEnvRunner "
                                    "(whole arrays per step, episodes built once per "
                                    "fragment); --no-array-runner: RLlib's "
                                    "SingleAgentEnvRunner (same episodes, slower).")
    batched_learner: bool = _doc(True, "Build PPO's train batch in one pass "
                                       "(training.rllib.connectors.PPOTrainBatch); "
                                       "--no-batched-learner: RLlib's default learner "
                                       "pipeline (same batch, slower).")

    def __post_init__(self) -> None:
        def check(ok: bool, name: str, allowed: str) -> None:
            if not ok:
                flag = "--" + name.replace("_", "-")
                raise ValueError(f"{flag}={getattr(self, name)!r} is invalid: allowed {allowed}")

        check(is_int(self.num_env_runners) and self.num_env_runners >= 0, "num_env_runners",
              "an int >= 0")
        for name in ("n_swarms", "num_epochs", "minibatches", "threads"):
            check(is_int(getattr(self, name)) and getattr(self, name) >= 1, name,
                  "an int >= 1")
        check(is_int(self.rollout_fragment_length) and self.rollout_fragment_length >= 2,
              "rollout_fragment_length", "an int >= 2")
        check(is_real(self.learning_rate) and self.learning_rate > 0, "learning_rate",
              "a number > 0")
        for name in ("gamma", "gae_lambda"):
            check(is_real(getattr(self, name)) and 0 <= getattr(self, name) <= 1, name,
                  "a number in [0, 1]")
        for name in ("clip_param", "grad_clip"):
            check(is_real(getattr(self, name)) and getattr(self, name) > 0, name,
                  "a number > 0")
        for name in ("entropy_coeff", "vf_loss_coeff"):
            check(is_real(getattr(self, name)) and getattr(self, name) >= 0, name,
                  "a number >= 0")
        check(isinstance(self.net_arch, str) and bool(_parse_arch(self.net_arch)), "net_arch",
              "comma-separated ints >= 1, e.g. '128,128'")
        check(self.activation in ACTIVATIONS, "activation", f"one of {ACTIVATIONS}")
        check(self.frame in FRAMES, "frame", f"one of {FRAMES}")
        check(is_int(self.n_stack) and 1 <= self.n_stack <= 64, "n_stack", "an int in 1..64")
        for name in ("stagger", "band", "array_runner", "batched_learner"):
            check(isinstance(getattr(self, name), bool), name, "True or False")

    @property
    def features(self) -> FeatureSpec:
        """The observation features the network reads."""
        return FeatureSpec(frame=self.frame, n_stack=self.n_stack, band=self.band)

    @property
    def hidden_layers(self) -> list[int]:
        return _parse_arch(self.net_arch) or []

    def robots_per_runner(self, config: SwarmConfig) -> int:
        """Sub-envs of one env runner: n_swarms * N."""
        return self.n_swarms * config.n_agents

    def train_batch(self, config: SwarmConfig) -> int:
        """Agent-samples per iteration: max(1, runners) * n_swarms * N * fragment."""
        return (max(1, self.num_env_runners) * self.robots_per_runner(config)
                * self.rollout_fragment_length)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> RllibRecipe:
        """Build from a dict (a saved run); unknown keys are an error."""
        return fields_from_dict(cls, values, "recipe field")

    def replace(self, **changes: Any) -> RllibRecipe:
        return dataclasses.replace(self, **changes)


# -- the env, as RLlib builds it on every env runner --------------------------------------------
def env_config(config: SwarmConfig, recipe: RllibRecipe, seed: int | None) -> dict[str, Any]:
    """What :func:`make_vector_env` receives (RLlib adds ``num_envs`` and its worker index)."""
    return {"config": config, "features": recipe.features, "stagger": recipe.stagger,
            "seed": seed, "threads": recipe.threads}


def make_vector_env(ctx: dict[str, Any]) -> Any:
    """RLlib's env creator: ``swarm_env.vector_env`` of ``ctx["num_envs"]`` robots.

    ``ctx``: :func:`env_config`'s keys plus ``num_envs`` (RLlib's
    ``num_envs_per_env_runner``) and, on an env runner, ``worker_index`` (an
    ``EnvContext`` attribute; 0 for the driver's runner). Sets this process's numba and
    torch threads to ``ctx["threads"]``. The env is wrapped so that runner ``w``'s swarm
    ``k`` is seeded ``seed + w * n_swarms + k`` (RLlib hands runner ``w`` the seed
    ``seed + w``, which would give two runners overlapping swarm seeds).
    """
    import numba
    import torch

    from swarm_env import vector_env

    threads = int(ctx.get("threads", 1))
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    torch.set_num_threads(threads)
    config: SwarmConfig = ctx["config"]
    env = vector_env(config, num_envs=int(ctx["num_envs"]), features=ctx["features"],
                     stagger=bool(ctx["stagger"]))
    worker = int(getattr(ctx, "worker_index", ctx.get("worker_index", 0)) or 0)
    return _runner_seeds(env, ctx.get("seed"), worker, int(ctx["num_envs"]) // config.n_agents)


def _runner_seeds(env: Any, seed: int | None, worker: int, n_swarms: int) -> Any:
    """``env`` whose ``reset(seed=s)`` (RLlib's ``seed + worker``) seeds its swarms from
    ``seed + worker * n_swarms`` instead (disjoint across runners)."""
    import gymnasium as gym

    class RunnerSeeds(gym.vector.VectorWrapper):
        def reset(self, *, seed: int | list[int] | None = None,
                  options: dict[str, Any] | None = None) -> Any:
            if isinstance(seed, int) and base is not None:
                seed = base + worker * n_swarms
            return self.env.reset(seed=seed, options=options)

    base = seed
    return RunnerSeeds(env)


# -- the PPO config -------------------------------------------------------------------------------
def build_config(config: SwarmConfig, recipe: RllibRecipe, seed: int | None = 0) -> Any:
    """The ``PPOConfig`` (new API stack) of a world and a recipe; registers the env."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.tune.registry import register_env

    from . import connectors

    register_env(ENV_NAME, make_vector_env)
    batch = recipe.train_batch(config)
    runner: dict[str, Any] = {}
    if recipe.array_runner:
        from .env_runner import ArrayEnvRunner

        runner["env_runner_cls"] = ArrayEnvRunner
    learner: dict[str, Any] = {}
    if recipe.batched_learner:
        learner = {"learner_connector": functools.partial(
                       connectors.learner, gamma=recipe.gamma, lambda_=recipe.gae_lambda),
                   "add_default_connectors_to_learner_pipeline": False}
    ppo = (
        PPOConfig()
        .environment(ENV_NAME, env_config=env_config(config, recipe, seed))
        .env_runners(
            num_env_runners=recipe.num_env_runners,
            num_envs_per_env_runner=recipe.robots_per_runner(config),
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length=recipe.rollout_fragment_length,
            num_cpus_per_env_runner=1,
            add_default_connectors_to_env_to_module_pipeline=False,
            add_default_connectors_to_module_to_env_pipeline=False,
            env_to_module_connector=connectors.env_to_module,
            module_to_env_connector=connectors.module_to_env,
            **runner,
        )
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=batch,
            minibatch_size=max(1, batch // recipe.minibatches),
            num_epochs=recipe.num_epochs, lr=recipe.learning_rate, gamma=recipe.gamma,
            lambda_=recipe.gae_lambda, clip_param=recipe.clip_param,
            entropy_coeff=recipe.entropy_coeff, vf_loss_coeff=recipe.vf_loss_coeff,
            grad_clip=recipe.grad_clip, grad_clip_by="global_norm", **learner,
        )
        .rl_module(model_config=DefaultModelConfig(
            fcnet_hiddens=recipe.hidden_layers, fcnet_activation=recipe.activation,
            vf_share_layers=False))
        .debugging(seed=seed)
    )
    return ppo
