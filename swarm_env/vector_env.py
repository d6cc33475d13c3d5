"""A Gymnasium vector env over the array core: one robot = one sub-environment.

``vector_env("imperfect", n_swarms=4)`` is a :class:`gymnasium.vector.VectorEnv` of
``num_envs = n_swarms * N`` sub-environments (N = ``n_agents``): slot ``i`` is robot
``i % N`` of swarm ``i // N``. A single-agent learner that takes a Gymnasium vector env
(RLlib's single-agent env runners, CleanRL-style scripts) then trains one shared policy
for every robot, stepping the swarms' arrays directly. The slot logic is
:class:`swarm_env.slots.SwarmSlots`, the same as stable-baselines3's
:class:`training.vec_env.SwarmVecEnv`.

- spaces: ``single_observation_space`` is ``Box((D,), float32)``, the learned-policy
  features of ``features`` (``FeatureSpec()``: world frame, 4 stacked frames;
  ``FeatureSpec(frame="raw", n_stack=1)`` gives the core's own observation);
  ``single_action_space`` is ``Discrete(9)``; the batched spaces are
  ``Box((num_envs, D))`` and ``MultiDiscrete([9] * num_envs)``;
- episodes: a robot's death is a termination; the time limit (``max_steps``, or a
  staggered first one) a truncation. A swarm's episode ends at its limit or when every
  robot is done; its slots all end then, and the swarm resets as a whole;
- dead and dormant slots: after its death, a robot's slot starts a new (empty) episode:
  observation zeros, reward 0, its action ignored, until its swarm's episode ends, when
  it is truncated with the others. A dormant robot's slot is the same until it wakes.
  ``infos["acted"]`` ((num_envs,) bool) says which slots' actions were used, for learners
  that can drop the others from their loss;
- autoreset (``metadata["autoreset_mode"]``): ``NEXT_STEP`` (Gymnasium's default, what
  RLlib assumes): the step after a swarm's episode ended resets it (the actions of its
  slots are ignored, rewards 0, observations the new episode's first); a robot's death is
  followed by its empty episode, whose first step is that reset step. ``SAME_STEP``: an
  ended swarm is reset within the step; the ended slots' last observations are in
  ``infos["final_obs"]`` (an object array, None elsewhere; mask ``"_final_obs"``), with
  ``infos["final_info"]``. ``DISABLED`` is refused: a swarm's robots cannot be reset one
  by one. One approximation, ``NEXT_STEP`` only: a robot that dies the step before its
  swarm's episode ends is at its reset step then, so its empty episode is not truncated
  and runs on into its next life (one zero-reward step from a zero observation);
- seeding: ``reset(seed=s)`` seeds swarm ``k`` with ``s + k`` (a list: one seed per slot,
  the same for every slot of a swarm); later (automatic) resets continue each swarm's own
  generator, so the same seed and actions give the same run, to the bit.
  ``reset(options=d)`` passes ``d`` to every swarm (``swarm_env.RESET_OPTIONS``);
- ``render()`` (``render_mode="rgb_array"``): one frame per swarm, side by side.

Registered as ``"swarm_env/Swarm-v0"``:
``gymnasium.make_vec("swarm_env/Swarm-v0", num_envs=K * N, config="imperfect",
n_agents=N)`` builds K swarms (``num_envs`` must be a multiple of N).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from .config import SwarmConfig
from .directions import N_ACTIONS
from .features import FeatureSpec
from .pettingzoo_env import _build_config
from .sensors import Sensor
from .slots import SwarmSlots, check_n_swarms

VECTOR_ENV_ID: str = "swarm_env/Swarm-v0"
"""The id under which :func:`vector_env` is registered with Gymnasium (``make_vec``)."""

AUTORESET_MODES: dict[str, AutoresetMode] = {
    "next_step": AutoresetMode.NEXT_STEP, AutoresetMode.NEXT_STEP.value: AutoresetMode.NEXT_STEP,
    "same_step": AutoresetMode.SAME_STEP, AutoresetMode.SAME_STEP.value: AutoresetMode.SAME_STEP,
}
"""Allowed ``autoreset_mode`` names (besides the two ``AutoresetMode`` members)."""

RENDER_MODES: tuple[str | None, ...] = (None, "rgb_array")
"""Allowed ``render_mode`` values."""


def _check_autoreset(mode: Any) -> AutoresetMode:
    value = mode.value if isinstance(mode, AutoresetMode) else mode
    if not isinstance(value, str) or value not in AUTORESET_MODES:
        raise ValueError(f"autoreset_mode={mode!r} is invalid: allowed one of "
                         f"{tuple(AUTORESET_MODES)} or AutoresetMode.NEXT_STEP / SAME_STEP "
                         "(DISABLED cannot be honoured: a swarm resets as a whole)")
    return AUTORESET_MODES[value]


def _count(name: str, value: Any) -> int:
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{name}={value!r} is invalid: allowed an int >= 1")
    return int(value)


class SwarmVectorEnv(VectorEnv):
    """``n_swarms`` swarms as a Gymnasium vector env of robots (module docstring).

    Build it with :func:`vector_env`. Parameters as there, with ``config`` a
    :class:`SwarmConfig`.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10,
                                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, config: SwarmConfig, n_swarms: int = 1,
                 features: FeatureSpec | None = None, stagger: bool = False,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 render_mode: str | None = None,
                 sensors: Sequence[Sensor] | None = None) -> None:
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode={render_mode!r} is invalid: allowed one of "
                             f"{RENDER_MODES}")
        self.autoreset_mode = _check_autoreset(autoreset_mode)
        self.slots = SwarmSlots(config, n_swarms, features, stagger, sensors)
        self.config = config
        self.n_swarms = self.slots.n_swarms
        self.n_agents = config.n_agents
        self.num_envs = self.slots.num_envs
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.single_observation_space = spaces.Box(self.slots.obs_low, self.slots.obs_high,
                                                   dtype=np.float32)
        self.single_action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = spaces.Box(
            np.broadcast_to(self.slots.obs_low, (self.num_envs, self.slots.obs_dim)),
            np.broadcast_to(self.slots.obs_high, (self.num_envs, self.slots.obs_dim)),
            dtype=np.float32)
        self.action_space = spaces.MultiDiscrete(np.full(self.num_envs, N_ACTIONS))
        self._pending = np.zeros(self.n_swarms, dtype=bool)
        """Swarms whose episode ended in the last step (NEXT_STEP: reset at the next)."""
        self._fresh = np.zeros(self.num_envs, dtype=bool)
        """Slots whose robot died in the last step (NEXT_STEP: this step is their reset)."""
        self._ready = False

    # -- views --------------------------------------------------------------------------------
    @property
    def swarms(self) -> list[Any]:
        """The ``n_swarms`` :class:`~swarm_env.core.Swarm` worlds (slot ``i``: robot
        ``i % N`` of ``swarms[i // N]``)."""
        return self.slots.swarms

    @property
    def acted(self) -> np.ndarray:
        """(num_envs,) bool: slots whose action was used in the last step (a copy)."""
        return self.slots.acted.copy()

    def action_masks(self) -> np.ndarray:
        """(num_envs, 9) bool: legal moves of every slot for the next step (stay always
        legal; a dead slot's are all legal and ignored)."""
        return self.slots.action_masks()

    # -- reset --------------------------------------------------------------------------------
    def _swarm_seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        """One seed per swarm from ``reset``'s ``seed`` (checked)."""
        if seed is None:
            return [None] * self.n_swarms
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            if seed < 0:
                raise ValueError(f"seed={seed!r} is invalid: allowed None, an int >= 0 or a "
                                 f"list of {self.num_envs} such seeds")
            return [int(seed) + k for k in range(self.n_swarms)]
        if isinstance(seed, (list, tuple, np.ndarray)) and len(seed) == self.num_envs:
            out: list[int | None] = []
            for k in range(self.n_swarms):
                group = list(seed[self.slots.slots(k)])
                first = group[0]
                if any(s != first for s in group):
                    raise ValueError(f"seed[{k * self.n_agents}:{(k + 1) * self.n_agents}] "
                                     "is invalid: the slots of one swarm share one seed "
                                     "(allowed the same int >= 0 or None for all of them)")
                if first is not None:
                    out.extend(self._swarm_seeds(first)[:1])
                else:
                    out.append(None)
            return out
        raise ValueError(f"seed={seed!r:.80} is invalid: allowed None, an int >= 0 or a list "
                         f"of {self.num_envs} seeds (one per slot, the same within a swarm)")

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every swarm; returns (obs (num_envs, D) float32, infos)."""
        seeds = self._swarm_seeds(seed)
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options={options!r:.80} is invalid: allowed None or a dict of "
                             "reset options (swarm_env.RESET_OPTIONS)")
        if options and "reset_mask" in options:
            raise ValueError("options['reset_mask'] is invalid: a swarm resets as a whole "
                             "(autoreset_mode DISABLED is not offered); allowed the options "
                             "of swarm_env.RESET_OPTIONS")
        if isinstance(seed, (int, np.integer)):
            super().reset(seed=int(seed))
        obs = np.empty((self.num_envs, self.slots.obs_dim), dtype=np.float32)
        for k in range(self.n_swarms):
            obs[self.slots.slots(k)] = self.slots.reset_swarm(k, seeds[k], options)
        self.slots.limits = self.slots.first_limits()
        self.slots.acted[:] = False
        self._pending[:] = False
        self._fresh[:] = False
        self._ready = True
        return obs, {}

    # -- step ---------------------------------------------------------------------------------
    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        """One step of every swarm: (obs (num_envs, D) float32, rewards (num_envs,) float32,
        terminations, truncations (num_envs,) bool, infos)."""
        if not self._ready:
            raise RuntimeError("step() called before reset()")
        actions = self.slots.check_actions(actions)
        n = self.num_envs
        obs = np.empty((n, self.slots.obs_dim), dtype=np.float32)
        rewards = np.zeros(n, dtype=np.float32)
        terminations = np.zeros(n, dtype=bool)
        truncations = np.zeros(n, dtype=bool)
        final_rows: list[tuple[slice | np.ndarray, np.ndarray]] = []
        same_step = self.autoreset_mode is AutoresetMode.SAME_STEP
        for k in range(self.n_swarms):
            sl = self.slots.slots(k)
            if self._pending[k]:  # NEXT_STEP: the reset step of an ended swarm
                obs[sl] = self.slots.end_swarm(k)
                self.slots.acted[sl] = False
                self._pending[k] = False
                self._fresh[sl] = False
                continue
            out = self.slots.step_swarm(k, actions[sl])
            rewards[sl] = out.rewards
            terminations[sl] = out.terminated
            if out.ended:
                ending = ~out.terminated
                if not same_step:
                    ending &= ~self._fresh[sl]  # at their own reset step (module docstring)
                truncations[sl] = ending
            if same_step:
                done = out.terminated | truncations[sl]
                if out.ended:
                    final_rows.append((sl, out.features))
                    obs[sl] = self.slots.end_swarm(k)
                else:
                    if done.any():
                        final_rows.append((sl.start + np.flatnonzero(done),
                                           out.features[done]))
                    out.features[out.terminated] = 0.0
                    obs[sl] = out.features
            else:
                obs[sl] = out.features
                self._pending[k] = out.ended
                self._fresh[sl] = out.terminated
        infos: dict[str, Any] = {"acted": self.slots.acted.copy(),
                                 "_acted": np.ones(n, dtype=bool)}
        if final_rows:
            infos.update(self._final_infos(final_rows))
        return obs, rewards, terminations, truncations, infos

    def _final_infos(self, rows: list[tuple[slice | np.ndarray, np.ndarray]]) -> dict[str, Any]:
        """SAME_STEP's ``final_obs`` / ``final_info`` entries (and their masks)."""
        final_obs = np.full(self.num_envs, None, dtype=object)
        mask = np.zeros(self.num_envs, dtype=bool)
        for where, feats in rows:
            index = np.arange(self.num_envs)[where]
            final_obs[index] = list(feats)
            mask[index] = True
        return {"final_obs": final_obs, "_final_obs": mask,
                "final_info": {}, "_final_info": mask.copy()}

    # -- rendering and closing ----------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """(H, W * n_swarms, 3) uint8: one frame per swarm, side by side (None without
        ``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array":
            return None
        return np.concatenate(self.slots.frames(), axis=1)

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release (the swarms live in this process)."""
        self._ready = False


def vector_env(config: SwarmConfig | str | None = None, n_swarms: int | None = None, *,
               num_envs: int | None = None, features: FeatureSpec | None = None,
               stagger: bool = False,
               autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
               render_mode: str | None = None, sensors: Sequence[Sensor] | None = None,
               **overrides: Any) -> SwarmVectorEnv:
    """The Gymnasium vector env of robots (module docstring).

    ``config``: a :class:`SwarmConfig`, a preset name (``swarm_env.PRESETS``) or None;
    ``overrides``: ``SwarmConfig`` fields (a preset keeps its density when ``n_agents``
    changes unless ``side`` is given). Give ``n_swarms`` or ``num_envs`` (a multiple of
    ``n_agents``: ``n_swarms = num_envs // n_agents``); neither: one swarm.
    """
    cfg = _build_config(config, overrides)
    if n_swarms is not None and num_envs is not None:
        raise ValueError(f"n_swarms={n_swarms!r} and num_envs={num_envs!r}: allowed one of them "
                         "(num_envs = n_swarms * n_agents)")
    if num_envs is not None:
        total = _count("num_envs", num_envs)
        if total % cfg.n_agents:
            raise ValueError(f"num_envs={num_envs!r} is invalid: allowed a multiple of n_agents="
                             f"{cfg.n_agents} (one sub-environment per robot)")
        n_swarms = total // cfg.n_agents
    n_swarms = 1 if n_swarms is None else check_n_swarms(n_swarms)
    return SwarmVectorEnv(cfg, n_swarms, features=features, stagger=stagger,
                          autoreset_mode=autoreset_mode, render_mode=render_mode,
                          sensors=sensors)


def _single_env(**_: Any) -> gymnasium.Env:
    raise gymnasium.error.Error(
        f"{VECTOR_ENV_ID} is a vector env of robots, not a single env: use "
        f"gymnasium.make_vec({VECTOR_ENV_ID!r}, num_envs=K * n_agents, ...) or "
        "swarm_env.vector_env(...), or swarm_env.parallel_env(...) for the PettingZoo form")


def _register() -> None:
    if VECTOR_ENV_ID not in gymnasium.registry:
        gymnasium.register(VECTOR_ENV_ID, entry_point=_single_env,
                           vector_entry_point=vector_env)


_register()
