"""Swarms as slots: one robot = one sub-environment, for single-agent learners.

:class:`SwarmSlots` runs ``n_swarms`` independent :class:`~swarm_env.core.Swarm`
worlds side by side; slot ``i`` is robot ``i % N`` of swarm ``i // N``
(N = ``config.n_agents``), so ``num_envs = n_swarms * N``. It is the one
implementation of the slot logic behind both vector faces:
:class:`swarm_env.vector_env.SwarmVectorEnv` (Gymnasium) and
:class:`training.vec_env.SwarmVecEnv` (stable-baselines3). Each face decides how
an ended episode is reported and when its swarm is reset; this module does the
rest, in arrays (the only Python loops are over swarms):

- features: the raw observation through a :class:`~swarm_env.features.FeaturePipeline`
  per swarm (frame transform and stacking); a dead or dormant robot's row is zeros;
- rewards: the core's, or its reward terms re-weighted (:meth:`set_reward_weight`);
- time limits: ``config.max_steps``, or with ``stagger`` a shorter first episode for
  swarm ``k`` (``(k + 1) * max_steps // n_swarms`` steps), so the swarms' episodes run
  out of phase;
- per-slot episode return and length (steps acted) since the swarm's last reset;
- the metrics of every full-length swarm episode (:attr:`episode_metrics`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import SwarmConfig
from .core import Swarm
from .directions import N_ACTIONS
from .features import FeaturePipeline, FeatureSpec
from .metrics import SwarmMetrics
from .rewards import REWARD_TERMS as TERMS
from .rewards import TERM_NAMES
from .sensors import Sensor

REWARD_TERMS: tuple[str, ...] = TERM_NAMES
"""The core's reward terms (``info["reward_terms"]``, :mod:`swarm_env.rewards`), weighted by
``RewardConfig``."""


@dataclass(frozen=True)
class SwarmStep:
    """What one swarm's step gave its N slots (rows are robots)."""

    features: np.ndarray
    """(N, D) float32: the stacked features after the step; a robot that died in this step
    has its last features here (its final observation), one dead before has zeros."""
    rewards: np.ndarray
    """(N,) float32."""
    terminated: np.ndarray
    """(N,) bool: robots that died in this step."""
    truncated: np.ndarray
    """(N,) bool: robots alive at the swarm's (possibly staggered) time limit."""
    acted: np.ndarray
    """(N,) bool: robots that were alive and acting in this step (their action was used)."""
    ended: bool
    """The swarm's episode is over (time limit, or every robot done): call
    :meth:`SwarmSlots.end_swarm` before its next step."""


def check_n_swarms(n_swarms: Any) -> int:
    """``n_swarms`` as an int, or ValueError naming it and the allowed values."""
    if not (isinstance(n_swarms, (int, np.integer)) and not isinstance(n_swarms, bool)
            and n_swarms >= 1):
        raise ValueError(f"n_swarms={n_swarms!r} is invalid: allowed an int >= 1")
    return int(n_swarms)


def check_features(features: Any) -> None:
    """ValueError unless ``features`` is None or a :class:`FeatureSpec`."""
    if features is not None and not isinstance(features, FeatureSpec):
        raise ValueError(f"features={features!r:.60} is invalid: allowed None or a "
                         "swarm_env.features.FeatureSpec")


class SwarmSlots:
    """``n_swarms`` swarms as ``n_swarms * N`` slots (module docstring).

    Parameters
    ----------
    config:
        The world of every swarm.
    n_swarms:
        Number of independent swarms (>= 1).
    features:
        Observation transform and stacking (``FeatureSpec()``: world frame, 4 frames).
    stagger:
        Cut swarm ``k``'s first episode short after ``(k + 1) * max_steps // n_swarms``
        steps (a truncation).
    sensors:
        Optional sensor components for every swarm (``Swarm(config, sensors)``).
    """

    def __init__(self, config: SwarmConfig, n_swarms: int = 1,
                 features: FeatureSpec | None = None, stagger: bool = False,
                 sensors: Sequence[Sensor] | None = None) -> None:
        if not isinstance(config, SwarmConfig):
            raise TypeError(f"config must be a SwarmConfig, got {type(config).__name__}")
        n_swarms = check_n_swarms(n_swarms)
        check_features(features)
        if stagger is not True and stagger is not False:
            raise ValueError(f"stagger={stagger!r} is invalid: allowed True or False")
        self.config = config
        self.n_swarms = n_swarms
        self.n_agents = config.n_agents
        self.num_envs = self.n_swarms * self.n_agents
        self.features = features if features is not None else FeatureSpec()
        self.stagger = stagger
        self.swarms = [Swarm(config, sensors) for _ in range(self.n_swarms)]
        columns = self.swarms[0].obs_columns
        self.pipelines = [FeaturePipeline.for_config(self.features, config, columns,
                                                     self.n_agents)
                          for _ in range(self.n_swarms)]
        self.obs_low, self.obs_high = self.pipelines[0].bounds()
        self.obs_dim = int(self.obs_low.shape[0])
        self.acted = np.zeros(self.num_envs, dtype=bool)
        """(num_envs,) bool: slots whose robot acted in the last step."""
        self.episode_return = np.zeros(self.num_envs, dtype=np.float64)
        """(num_envs,) return of each slot's robot since its swarm's last reset."""
        self.episode_length = np.zeros(self.num_envs, dtype=np.int64)
        """(num_envs,) steps each slot's robot acted since its swarm's last reset."""
        self.limits = self.first_limits()
        self.episode_metrics: list[SwarmMetrics] = []
        """Metrics of each full-length swarm episode that ended (appended in order)."""
        self._weights: dict[str, float] | None = None
        self._renderers: list[Any] = []

    # -- layout -------------------------------------------------------------------------------
    def slots(self, k: int) -> slice:
        """The slots of swarm ``k``."""
        return slice(k * self.n_agents, (k + 1) * self.n_agents)

    def first_limits(self) -> list[int]:
        """Each swarm's step limit for its first episode (staggered or ``max_steps``)."""
        steps = self.config.max_steps
        if not self.stagger:
            return [steps] * self.n_swarms
        return [max(1, (k + 1) * steps // self.n_swarms) for k in range(self.n_swarms)]

    @property
    def live(self) -> np.ndarray:
        """(num_envs,) bool: slots whose robot will act on the next step."""
        return np.concatenate([s.alive for s in self.swarms])

    def action_masks(self) -> np.ndarray:
        """(num_envs, 9) bool: legal moves of every slot for the next step (stay always legal)."""
        return np.concatenate([s.action_mask for s in self.swarms])

    def frames(self) -> list[np.ndarray]:
        """One (H, W, 3) uint8 frame of each swarm (a renderer per swarm, made on first use)."""
        from .render import SwarmRenderer

        if not self._renderers:
            self._renderers = [SwarmRenderer() for _ in range(self.n_swarms)]
        frames = []
        for swarm, renderer in zip(self.swarms, self._renderers):
            xy = swarm.positions
            frames.append(renderer.render(xy[:, 0], xy[:, 1], swarm.alive, swarm.dormant))
        return frames

    # -- reset --------------------------------------------------------------------------------
    def reset_swarm(self, k: int, seed: int | None = None,
                    options: Mapping[str, Any] | None = None) -> np.ndarray:
        """Reset swarm ``k`` (``seed`` None: its own generator goes on); returns its first
        stacked features (N, D) float32. :attr:`acted` keeps the last step's rows."""
        raw = self.swarms[k].reset(seed=seed, options=dict(options) if options else None)
        sl = self.slots(k)
        self.episode_return[sl] = 0.0
        self.episode_length[sl] = 0
        pipe = self.pipelines[k]
        pipe.clear()
        return pipe.push(raw)

    def end_swarm(self, k: int, seed: int | None = None,
                  options: Mapping[str, Any] | None = None) -> np.ndarray:
        """Close swarm ``k``'s ended episode (its metrics are kept if it ran full length),
        give it the full time limit and reset it (:meth:`reset_swarm`); returns its first
        features (N, D)."""
        swarm = self.swarms[k]
        if swarm.t >= self.config.max_steps or swarm.done:
            self.episode_metrics.append(swarm.metrics())
        self.limits[k] = self.config.max_steps
        return self.reset_swarm(k, seed, options)

    # -- step ---------------------------------------------------------------------------------
    def check_actions(self, actions: Any) -> np.ndarray:
        """(num_envs,) int64 from ``actions`` ((num_envs,) or any shape of num_envs integers in
        0..8), or ValueError naming the first bad entry."""
        array = np.asarray(actions)
        if array.size == self.num_envs:
            array = array.reshape(-1)
        if array.shape != (self.num_envs,) or array.dtype.kind not in "iu":
            raise ValueError(f"actions has shape {array.shape} and dtype {array.dtype}: "
                             f"allowed ({self.num_envs},) integers in 0..{N_ACTIONS - 1}")
        bad = (array < 0) | (array >= N_ACTIONS)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"actions[{i}]={int(array[i])} is invalid: allowed "
                             f"0..{N_ACTIONS - 1}")
        return array.astype(np.int64, copy=False)

    def step_swarm(self, k: int, actions: np.ndarray) -> SwarmStep:
        """Step swarm ``k`` with its robots' (N,) int64 actions (checked by
        :meth:`check_actions`); the robots that died have their feature history cleared,
        so their rows are zeros from the next step on."""
        swarm = self.swarms[k]
        sl = self.slots(k)
        acted = swarm.alive
        self.acted[sl] = acted
        raw, reward, terminated, truncated, info = swarm.step(actions)
        if self._weights is not None:
            terms = info["reward_terms"]
            reward = sum(np.float32(w) * terms[name] for name, w in self._weights.items())
        reward = np.asarray(reward, dtype=np.float32)
        pipe = self.pipelines[k]
        features = pipe.push(raw)
        at_limit = swarm.t >= self.limits[k]
        if at_limit:
            truncated = swarm.alive  # the (possibly staggered) time limit
        self.episode_return[sl] += reward
        self.episode_length[sl] += acted
        if terminated.any():
            pipe.clear(terminated)
        return SwarmStep(features, reward, terminated, truncated, acted,
                         bool(at_limit or swarm.done))

    # -- rewards ------------------------------------------------------------------------------
    @property
    def reward_weights(self) -> dict[str, float]:
        """Weight of each reward term (``RewardConfig``'s names) used for the rewards now."""
        if self._weights is not None:
            return dict(self._weights)
        w = self.config.rewards
        return {name: float(getattr(w, name)) for name in REWARD_TERMS}

    def set_reward_weight(self, name: str, value: float) -> None:
        """Change one reward term's weight from the next step on (e.g. a constraint's
        multiplier); the world's RewardConfig is untouched, metrics are unaffected."""
        if name not in REWARD_TERMS:
            raise ValueError(f"reward term {name!r} is invalid: allowed one of {REWARD_TERMS}")
        if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                and np.isfinite(value)):
            raise ValueError(f"{name} weight={value!r} is invalid: allowed a finite number")
        if value != 0 and name not in self.swarms[0].computed_terms:
            needs = next(t.needs for t in TERMS if t.name == name)
            why = ("the swarms do not track coverage (SwarmConfig.track_coverage=False)"
                   if needs == "coverage" else f"the world's weights of the {needs} terms are "
                   "all 0 (the core computes a mission term only where its world weighs it)")
            raise ValueError(f"{name} weight={value!r} is invalid: allowed 0 when {why}")
        weights = self.reward_weights
        weights[name] = float(value)
        self._weights = weights

    def pop_episode_metrics(self) -> list[SwarmMetrics]:
        """The metrics of the swarm episodes ended since the last call (and forget them)."""
        out, self.episode_metrics = self.episode_metrics, []
        return out
