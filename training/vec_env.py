"""A stable-baselines3 VecEnv over the array core: one robot = one slot.

``SwarmVecEnv(config, n_swarms)`` runs ``n_swarms`` independent
:class:`swarm_env.Swarm` worlds side by side (for decorrelation); slot ``i``
is robot ``i % N`` of swarm ``i // N`` (N = ``config.n_agents``), so
``num_envs = n_swarms * N``. Steps go straight to the arrays: the only Python
loops are over swarms, and over the slots whose episode just ended.

Episode semantics per slot (what SB3 sees):

- **death is a termination**: the step a robot dies, its slot reports
  ``done=True``, ``infos[i]["TimeLimit.truncated"] = False`` and its last
  observation in ``infos[i]["terminal_observation"]`` (no bootstrapping);
- **the time limit is a truncation**: at ``config.max_steps`` every robot
  still alive reports ``done=True``, ``TimeLimit.truncated = True`` and its
  ``terminal_observation``, so SB3 bootstraps its value; the swarm is reset
  at once and the slot's observation is the first one of the new episode;
- **dead slots**: after its death, until its swarm resets, a slot is *dead*:
  observation all zeros, reward 0, ``done=False``, its action ignored. It
  does not report a second ``done`` at the swarm's reset (one episode per life,
  so episode counts and returns stay right). Dormant robots' slots behave the
  same until they wake. :attr:`acted_slots` says which slots' actions were
  used in the last step; :class:`training.live_slots.LiveSlotCallback` with
  :class:`training.live_slots.LiveSlotRolloutBuffer` drop the others from
  PPO's loss (plain SB3 PPO would train on them as zero-reward transitions);
- ``infos[i]["episode"] = {"r", "l", "t"}`` at the end of each robot's episode
  (return, steps acted, seconds since the VecEnv was built), as
  ``VecMonitor`` would write it, for SB3's ``ep_rew_mean``.

Seeding: ``seed(s)`` (or ``PPO(seed=s)``) seeds swarm ``k`` with ``s + k`` at
the next ``reset()``; later episodes continue each swarm's own generator, so
the same seed and the same actions give the same run, to the bit.
``set_options(d)`` passes ``d`` (of slot ``k * N``) to swarm ``k``'s next reset.

``get_attr`` / ``set_attr`` / ``env_method`` act on slot ``i``'s swarm, through
a :class:`SwarmHandle` (which forwards unknown names to the ``Swarm``); each
swarm is visited once per call and its result repeated for each of its slots,
except per-agent methods (:func:`per_agent`, e.g. ``action_masks``), whose
(N, ...) result is split into one row per slot. ``env_is_wrapped`` is False
for every slot (a swarm is not a gym env, nothing wraps it).

Rewards are the core's (``RewardConfig``'s weights) unless
:meth:`SwarmVecEnv.set_reward_weight` changes a weight during training (the
terms come from the core's ``info["reward_terms"]``).

Rendering: ``render_mode="rgb_array"``; ``get_images()`` returns one frame per
*swarm* (not per slot) and ``render()`` tiles them, so ``VecVideoRecorder``
records all swarms side by side.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from swarm_env.config import SwarmConfig
from swarm_env.core import Swarm
from swarm_env.directions import N_ACTIONS
from swarm_env.features import FeatureSpec
from swarm_env.metrics import SwarmMetrics
from swarm_env.sensors import Sensor
from swarm_env.slots import REWARD_TERMS, SwarmSlots

__all__ = ["RENDER_MODES", "REWARD_TERMS", "SwarmHandle", "SwarmVecEnv", "per_agent"]

RENDER_MODES: tuple[str | None, ...] = (None, "rgb_array")
"""Allowed ``render_mode`` values."""

_F = TypeVar("_F", bound=Callable[..., Any])


def per_agent(method: _F) -> _F:
    """Mark a :class:`SwarmHandle` method whose result has one row per robot (N, ...)."""
    method._per_agent = True  # type: ignore[attr-defined]
    return method


class SwarmHandle:
    """What ``get_attr``/``set_attr``/``env_method`` reach for the slots of one swarm.

    Unknown attribute names are looked up on the wrapped :class:`Swarm`.
    """

    def __init__(self, swarm: Swarm, index: int, render_mode: str | None) -> None:
        self.swarm = swarm
        self.index = index
        """Which swarm of the VecEnv (0..n_swarms-1)."""
        self.render_mode = render_mode

    def __getattr__(self, name: str) -> Any:
        if name == "swarm":  # not set yet (unpickling): avoid infinite recursion
            raise AttributeError(name)
        return getattr(self.swarm, name)

    @per_agent
    def action_masks(self) -> np.ndarray:
        """(N, 9) bool: legal moves of each robot for the next step (sb3-contrib's name)."""
        return self.swarm.action_mask


class SwarmVecEnv(VecEnv):
    """SB3 VecEnv of ``n_swarms`` independent swarms; one robot per slot (module docstring).

    The slot logic is :class:`swarm_env.slots.SwarmSlots` (shared with the Gymnasium face,
    :class:`swarm_env.vector_env.SwarmVectorEnv`); this class adds SB3's reporting.

    Parameters
    ----------
    config:
        The world of every swarm (``SwarmConfig()`` by default).
    n_swarms:
        Number of independent swarms side by side (>= 1).
    features:
        Observation transform and stacking (:class:`FeatureSpec`; world frame, 4 frames).
    stagger:
        True: swarm ``k``'s first episode is cut short (a truncation) after
        ``(k + 1) * max_steps // n_swarms`` steps, so the swarms' episodes are
        out of phase and every rollout mixes early and late episode steps.
    render_mode:
        None or ``"rgb_array"``.
    sensors:
        Optional sensor components for every swarm (``Swarm(config, sensors)``).
    """

    def __init__(self, config: SwarmConfig | None = None, n_swarms: int = 1,
                 features: FeatureSpec | None = None, stagger: bool = False,
                 render_mode: str | None = None,
                 sensors: Sequence[Sensor] | None = None) -> None:
        config = config if config is not None else SwarmConfig()
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode={render_mode!r} is invalid: allowed one of "
                             f"{RENDER_MODES}")
        self.slots = SwarmSlots(config, n_swarms, features, bool(stagger), sensors)
        self.config = config
        self.n_swarms = self.slots.n_swarms
        self.n_agents = config.n_agents
        self.features = self.slots.features
        self.stagger = self.slots.stagger
        self.swarms = self.slots.swarms
        self._handles = [SwarmHandle(s, k, render_mode) for k, s in enumerate(self.swarms)]
        observation_space = spaces.Box(self.slots.obs_low, self.slots.obs_high,
                                       dtype=np.float32)
        super().__init__(self.slots.num_envs, observation_space, spaces.Discrete(N_ACTIONS))
        self.metadata["render_fps"] = 10
        self._actions: np.ndarray | None = None
        self._started = time.perf_counter()
        self._ready = False

    # -- layout -------------------------------------------------------------------------------
    def _slots(self, k: int) -> slice:
        return self.slots.slots(k)

    @property
    def episode_metrics(self) -> list[SwarmMetrics]:
        """Metrics of each full-length swarm episode that ended (appended in order)."""
        return self.slots.episode_metrics

    @property
    def acted_slots(self) -> np.ndarray:
        """(num_envs,) bool: slots whose robot was alive and acting in the last step (a copy)."""
        return self.slots.acted.copy()

    @property
    def live_slots(self) -> np.ndarray:
        """(num_envs,) bool: slots whose robot will act on the next step."""
        return self.slots.live

    def action_masks(self) -> np.ndarray:
        """(num_envs, 9) bool: legal moves of every slot for the next step (stay always legal)."""
        return self.slots.action_masks()

    # -- seeding and reset --------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed swarm ``k`` with ``seed + k`` at the next reset; returns each slot's seed."""
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"seed={seed!r} is invalid: allowed None or an int >= 0")
        self._seeds = [int(seed) + i // self.n_agents for i in range(self.num_envs)]
        return list(self._seeds)

    def _reset_swarm(self, k: int, ended: bool = False) -> np.ndarray:
        """Reset swarm k (after its episode ``ended``: closing it) with its pending seed and
        options, which apply once (SB3's contract: later automatic resets carry the swarm's
        own stream on); returns its stacked features."""
        sl = self._slots(k)
        reset = self.slots.end_swarm if ended else self.slots.reset_swarm
        feats = reset(k, self._seeds[sl.start], self._options[sl.start])
        for i in range(sl.start, sl.stop):
            self._seeds[i] = None
            self._options[i] = {}
        return feats

    def reset(self) -> np.ndarray:
        """Reset every swarm; returns obs (num_envs, obs_dim) float32."""
        obs = np.empty((self.num_envs, self.observation_space.shape[0]), dtype=np.float32)
        for k in range(self.n_swarms):
            obs[self._slots(k)] = self._reset_swarm(k)
        self.slots.limits = self.slots.first_limits()
        self.slots.acted[:] = False
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._ready = True
        return obs

    # -- step ---------------------------------------------------------------------------------
    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if not self._ready:
            raise RuntimeError("step() called before reset()")
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        actions = self.slots.check_actions(self._actions)
        self._actions = None
        obs = np.empty((self.num_envs, self.observation_space.shape[0]), dtype=np.float32)
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for k in range(self.n_swarms):
            sl = self._slots(k)
            out = self.slots.step_swarm(k, actions[sl])
            rewards[sl] = out.rewards
            ended = out.terminated | out.truncated
            dones[sl] = ended
            self._end_episodes(k, np.flatnonzero(ended), out.features, out.truncated, infos)
            if out.ended:
                obs[sl] = self._reset_swarm(k, ended=True)
            else:
                out.features[out.terminated] = 0.0
                obs[sl] = out.features
        return obs, rewards, dones, infos

    def _end_episodes(self, k: int, rows: np.ndarray, feats: np.ndarray, truncated: np.ndarray,
                      infos: list[dict[str, Any]]) -> None:
        """Fill the infos of the slots of swarm k whose robot's episode ended this step."""
        base = k * self.n_agents
        elapsed = round(time.perf_counter() - self._started, 6)
        ret, length = self.slots.episode_return, self.slots.episode_length
        for j in rows.tolist():
            i = base + j
            infos[i] = {
                "terminal_observation": feats[j].copy(),
                "TimeLimit.truncated": bool(truncated[j]),
                "episode": {"r": float(ret[i]), "l": int(length[i]), "t": elapsed},
            }

    @property
    def reward_weights(self) -> dict[str, float]:
        """Weight of each reward term (``RewardConfig``'s names) used for the rewards now."""
        return self.slots.reward_weights

    def set_reward_weight(self, name: str, value: float) -> None:
        """Change one reward term's weight from the next step on (e.g. a constraint's
        multiplier); the world's RewardConfig is untouched, metrics are unaffected."""
        self.slots.set_reward_weight(name, value)

    def pop_episode_metrics(self) -> list[SwarmMetrics]:
        """The metrics of the swarm episodes ended since the last call (and forget them)."""
        return self.slots.pop_episode_metrics()

    # -- the VecEnv attribute API -------------------------------------------------------------
    def _groups(self, indices: VecEnvIndices) -> tuple[list[int], dict[int, list[int]]]:
        """Requested slot indices (validated) and, per swarm, the positions among them."""
        idx = list(self._get_indices(indices))
        groups: dict[int, list[int]] = {}
        for pos, i in enumerate(idx):
            if not isinstance(i, (int, np.integer)) or not 0 <= i < self.num_envs:
                raise ValueError(f"indices contains {i!r}: allowed ints in 0..{self.num_envs - 1}")
            groups.setdefault(int(i) // self.n_agents, []).append(pos)
        return idx, groups

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of each requested slot's swarm handle (one look-up per swarm)."""
        idx, groups = self._groups(indices)
        out: list[Any] = [None] * len(idx)
        for k, positions in groups.items():
            value = getattr(self._handles[k], attr_name)
            for pos in positions:
                out[pos] = value
        return out

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` on the handle of every swarm that owns a requested slot."""
        _, groups = self._groups(indices)
        for k in groups:
            setattr(self._handles[k], attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        """Call a handle method once per swarm; per-agent results are split into slot rows."""
        idx, groups = self._groups(indices)
        out: list[Any] = [None] * len(idx)
        for k, positions in groups.items():
            method = getattr(self._handles[k], method_name)
            result = method(*method_args, **method_kwargs)
            if getattr(method, "_per_agent", False):
                rows = [int(idx[p]) - k * self.n_agents for p in positions]
                for pos, row in zip(positions, np.asarray(result)[rows]):
                    out[pos] = row
            else:
                for pos in positions:
                    out[pos] = result
        return out

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        """False for every slot: swarms are arrays, not gym envs, and nothing wraps them."""
        idx, _ = self._groups(indices)
        return [False] * len(idx)

    # -- rendering ----------------------------------------------------------------------------
    def get_images(self) -> Sequence[np.ndarray | None]:
        """One (H, W, 3) uint8 frame per swarm (not per slot); Nones if render_mode is None."""
        if self.render_mode != "rgb_array":
            return [None] * self.n_swarms
        return self.slots.frames()

    def close(self) -> None:
        """Nothing to release (the swarms live in this process)."""
        self._ready = False
