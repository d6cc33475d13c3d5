"""The plain-user route through SuperSuit, and the throughput comparison with ours.

:func:`make_supersuit_vec_env` builds what a PettingZoo user would write:
``parallel_env(config)`` -> (the same observation features, per agent, with
``observation_lambda_v0`` and ``frame_stack_v1``) -> ``black_death_v3`` ->
``pettingzoo_env_to_vec_env_v1`` -> ``concat_vec_envs_v1(n_swarms,
base_class="stable_baselines3")``. It trains, with SuperSuit 3.11's known
defects: ``PPO(seed=...)`` crashes on it (so :func:`supersuit_model` seeds
torch and the env by hand), ``black_death`` adds an empty step after each
time-limit end, ``TimeLimit.truncated`` is never set (no bootstrapping at the
limit), and ``env_method``/``get_attr``/``get_images`` are missing.

:func:`compare_throughput` trains PPO with the same world, features and
hyper-parameters on both routes, one after the other in this process, and
reports agent-samples per second of each whole ``learn()`` loop. Command::

    swarm train --compare-supersuit --total-timesteps 200000
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm_env.config import SwarmConfig
from swarm_env.features import FeaturePipeline, FeatureSpec

from .hparams import HyperParams


def make_supersuit_vec_env(config: SwarmConfig, n_swarms: int, features: FeatureSpec) -> Any:
    """The SuperSuit route's SB3 VecEnv over ``n_swarms`` copies of ``parallel_env(config)``."""
    import supersuit as ss
    from gymnasium import spaces

    from swarm_env.pettingzoo_env import parallel_env

    env: Any = parallel_env(config)
    if features.frame != "raw":
        one = FeatureSpec(frame=features.frame, n_stack=1, band=features.band)
        agent0 = env.possible_agents[0]
        columns = env.swarm.obs_columns
        pipe = FeaturePipeline.for_config(one, config, columns, 1)
        low, high = pipe.bounds()
        space = spaces.Box(low, high, dtype=np.float32)

        def change_obs(obs: np.ndarray, obs_space: Any) -> np.ndarray:
            return pipe.frame(obs[None, :])[0]

        def change_space(obs_space: Any) -> Any:
            return space

        env = ss.observation_lambda_v0(env, change_obs, change_space)
        assert env.observation_space(agent0).shape == space.shape
    if features.n_stack > 1:
        env = ss.frame_stack_v1(env, features.n_stack)
    env = ss.black_death_v3(env)
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    return ss.concat_vec_envs_v1(venv, n_swarms, num_cpus=0, base_class="stable_baselines3")


def supersuit_model(venv: Any, hparams: HyperParams, seed: int | None) -> Any:
    """PPO on the SuperSuit VecEnv, with our hyper-parameters and SB3's own rollout buffer.

    ``PPO(seed=...)`` would crash on this VecEnv (its ``seed()`` is missing), so torch and
    numpy are seeded by hand and the swarms through one seeded reset of the inner
    ConcatVecEnv; SB3's own (unseeded) reset then continues those generators.
    """
    from stable_baselines3.common.utils import set_random_seed

    from .train import make_model

    if hparams.masked:
        raise ValueError("masked=True is invalid on the SuperSuit route (its VecEnv has no "
                         "env_method): allowed masked=False")
    if seed is not None:
        set_random_seed(seed)
        venv.venv.reset(seed=seed)
    model = make_model(venv, hparams, None, live_slots=False)
    if seed is not None:
        model.action_space.seed(seed)
    return model


@dataclass(frozen=True)
class Throughput:
    """Agent-samples per second of each route's whole training loop (same process, in turn)."""

    ours: float
    supersuit: float
    timesteps: int
    """Agent-samples each route trained on."""
    n_slots: int
    """VecEnv slots (n_swarms * n_agents) of each."""

    @property
    def ratio(self) -> float:
        return self.ours / self.supersuit if self.supersuit > 0 else float("inf")


def _timed_learn(model: Any, timesteps: int, callback: Any = None) -> float:
    start = time.perf_counter()
    model.learn(timesteps, callback=callback, reset_num_timesteps=model._last_obs is None)
    return model.num_timesteps / (time.perf_counter() - start)


def compare_throughput(config: SwarmConfig, hparams: HyperParams, timesteps: int,
                       seed: int = 0) -> Throughput:
    """Train ``timesteps`` agent-samples on each route; return both rates (agent-samples/s)."""
    from .live_slots import LiveSlotCallback
    from .train import make_env, make_model

    if not (isinstance(timesteps, int) and timesteps >= 1):
        raise ValueError(f"timesteps={timesteps!r} is invalid: allowed an int >= 1")
    ours_env = make_env(config, hparams, seed)
    ours = _timed_learn(make_model(ours_env, hparams, seed), timesteps, LiveSlotCallback())
    ours_env.close()
    theirs_env = make_supersuit_vec_env(config, hparams.n_swarms, hparams.features)
    theirs = _timed_learn(supersuit_model(theirs_env, hparams, seed), timesteps)
    theirs_env.close()
    return Throughput(ours, theirs, timesteps, hparams.n_swarms * config.n_agents)


def format_throughput(result: Throughput) -> str:
    """Two lines and the ratio, for the terminal."""
    return (f"agent-samples/s over {result.timesteps:,} samples each, "
            f"{result.n_slots} slots:\n"
            f"  ours (SwarmVecEnv):  {result.ours:10,.0f}\n"
            f"  SuperSuit route:     {result.supersuit:10,.0f}\n"
            f"  ratio:               {result.ratio:10.2f}x")
