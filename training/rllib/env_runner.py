"""An RLlib env runner that samples the swarm's vector env as whole arrays (imports ray).

RLlib's ``SingleAgentEnvRunner`` keeps one ``SingleAgentEpisode`` per sub-env and, every
step, adds one item per robot to it (``add_env_step``), runs per-sub-env callbacks and
unbatches the module's output: ~20 us of Python per robot-step, ten times the env's own
cost. :class:`ArrayEnvRunner` (``config.env_runners(env_runner_cls=ArrayEnvRunner)``)
does, per vector step, one batched forward pass of the module (``forward_exploration`` or
``forward_inference``), samples the actions from ``action_dist_inputs`` with the module's
own action-distribution class (``action_logp`` kept, as RLlib's ``GetActions`` does), one
``env.step`` of the unwrapped vector env (no per-sub-env info dicts), and writes the
results into preallocated slot-major arrays ``(num_envs, steps, ...)``. At the end of
the fragment it builds each robot's episode chunk(s) once, as numpy views of those arrays.

The episodes are those RLlib's runner would return, to the value (same seed, same module
weights, same torch generator; ``tests/test_engine_rllib_runner.py``):

- the same number of vector steps per ``sample()``: it steps until ``num_timesteps``
  robot-steps were added (a slot's reset step adds none);
- NEXT_STEP autoreset: after a slot's episode ends (terminated or truncated) its next
  step is a reset step, whose observation starts its next episode (that step's action,
  reward and flags are dropped);
- an unfinished episode is returned as a chunk and continued in the next ``sample()``
  with the same id, ``t_started`` and a lookback of ``episode_lookback_horizon`` (0 or 1)
  steps, as ``SingleAgentEpisode.cut()`` does, so GAE bootstraps at fragment ends as
  before; chunks with no step yet are not returned;
- columns: observations, actions (int32), rewards (float32), terminated / truncated,
  infos (the vector env's per-slot array entries, ``{"acted": ...}``; ``{}`` for the
  observations of ``env.reset()``), extra model outputs (every module output but the
  actions, e.g. ``action_dist_inputs``, ``action_logp``, and ``weights_seq_no``);
- order: the episodes that ended, by the step they ended at and then by slot, then the
  unfinished chunks by slot;
- metrics: the sampled-step counters and, in ``get_metrics()``, each finished episode's
  length, return and duration (all its chunks), as RLlib logs them
  (``episode_return_mean`` ...; only the last ``window`` episodes are logged, which
  gives the same windowed means, minima and maxima).

Not offered on this path (RLlib's own ``_sample`` runs instead, after a reset of every
sub-env): ``num_episodes`` sampling, ``random_actions``, an env runner without a module.
The per-episode callbacks (``on_episode_created`` / ``start`` / ``step`` / ``end``) are not
called (``on_sample_end`` is); a config that sets them is refused. The module must be
stateless (no recurrent state) and take the recipe's batched observations
(:mod:`training.rllib.connectors`). When a step fails and
``restart_failed_sub_environments`` is set, the fragment so far is dropped and sampling
starts again from a reset.
"""

from __future__ import annotations

import logging
import time
import uuid
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from gymnasium.wrappers.vector import DictInfoToList
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.core.columns import Columns
from ray.rllib.env.env_runner import ENV_STEP_FAILURE, NUM_ENV_STEP_FAILURES_LIFETIME
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.rllib.env.single_agent_episode import _REWARDS_BOX_SPACE, SingleAgentEpisode
from ray.rllib.env.utils.infinite_lookback_buffer import InfiniteLookbackBuffer
from ray.rllib.utils.metrics import (
    ENV_STEP_TIMER,
    RLMODULE_INFERENCE_TIMER,
    WEIGHTS_SEQ_NO,
)
from ray.rllib.utils.numpy import convert_to_numpy
from ray.rllib.utils.spaces.space_utils import get_base_struct_from_space

logger = logging.getLogger(__name__)

_EPISODE_CALLBACKS = ("on_episode_created", "on_episode_start", "on_episode_step",
                      "on_episode_end")


def _overrides_episode_callbacks(callbacks: list[Any], config: Any) -> list[str]:
    """Names of the per-episode callbacks ``config`` sets (functions or overridden methods)."""
    names = [n for n in _EPISODE_CALLBACKS if getattr(config, f"callbacks_{n}", None)]
    for cb in callbacks:
        names += [n for n in _EPISODE_CALLBACKS
                  if getattr(type(cb), n, None) is not getattr(RLlibCallback, n)]
    return sorted(set(names))


def _buffer(data: Any, lookback: int, space: Any = None,
            struct: Any = None) -> InfiniteLookbackBuffer:
    """``InfiniteLookbackBuffer(data, lookback, space)`` without recomputing the space's
    struct (``struct``: ``get_base_struct_from_space(space)``) for every buffer."""
    buf = InfiniteLookbackBuffer.__new__(InfiniteLookbackBuffer)
    buf.data = data
    buf.lookback = min(lookback, len(data))
    buf.finalized = not isinstance(data, list)
    buf._space = space
    buf._space_struct = struct
    return buf


class _EpisodeFactory:
    """Builds ``SingleAgentEpisode`` chunks from numpy views as its constructor does
    (``len_lookback_buffer=lookback``, finalized buffers, infos a list), ~10 x faster:
    the spaces' structs are computed once, not nine times per episode. The tests check
    that the result has the attributes, data and lookbacks of RLlib's own episodes."""

    def __init__(self, observation_space: Any, action_space: Any) -> None:
        self.spaces = {name: (space, get_base_struct_from_space(space))
                       for name, space in (("obs", observation_space),
                                           ("actions", action_space),
                                           ("rewards", _REWARDS_BOX_SPACE), ("none", None))}

    def __call__(self, id_: str, obs: np.ndarray, infos: list[dict[str, Any]],
                 actions: np.ndarray, rewards: np.ndarray, extras: dict[str, np.ndarray],
                 terminated: bool, truncated: bool, t_started: int,
                 lookback: int) -> SingleAgentEpisode:
        """obs (L + 1 + lookback, ...), infos (same length), actions / rewards / each
        extra (L + lookback, ...): one chunk of L steps."""
        spaces = self.spaces
        ep = SingleAgentEpisode.__new__(SingleAgentEpisode)
        ep.id_ = id_
        ep.agent_id = ep.module_id = ep.multi_agent_episode_id = None
        ep.observations = _buffer(obs, lookback, *spaces["obs"])
        ep._observation_space = spaces["obs"][0]
        ep.infos = _buffer(infos, lookback, *spaces["none"])
        ep.actions = _buffer(actions, lookback, *spaces["actions"])
        ep._action_space = spaces["actions"][0]
        ep.rewards = _buffer(rewards, lookback, *spaces["rewards"])
        ep.is_terminated = terminated
        ep.is_truncated = truncated
        ep.extra_model_outputs = {k: _buffer(v, lookback, *spaces["none"])
                                  for k, v in extras.items()}
        ep.t_started = t_started
        ep.t = len(ep.rewards) + t_started
        ep._custom_data = {}
        ep._start_time = ep._last_step_time = None
        ep._last_added_observation = ep._last_added_infos = None
        return ep


@dataclass
class _Carry:
    """Per-slot state between two ``sample()`` calls (n = num_envs).

    A slot is ``ongoing`` when its current episode has its first observation (``obs``);
    otherwise its episode ended at the last step and the next step is its reset step.
    """

    ongoing: np.ndarray
    """(n,) bool."""
    obs: np.ndarray
    """(n, D) float32: the latest observation of every slot."""
    info: dict[str, tuple[np.ndarray, np.ndarray]]
    """Info entries of ``obs``: key -> (values (n,), present (n,) bool)."""
    has_lookback: np.ndarray
    """(n,) bool: the ongoing episode has a one-step lookback (the step before ``obs``)."""
    lookback_obs: np.ndarray
    """(n, D) float32: the observation before ``obs`` (where ``has_lookback``)."""
    lookback_step: dict[str, np.ndarray]
    """The step before ``obs``: "actions", "rewards", each extra model output: (n, ...)."""
    lookback_info: dict[str, tuple[np.ndarray, np.ndarray]]
    """Info entries of ``lookback_obs``."""
    ids: list[str]
    """Episode id of every slot's ongoing episode."""
    t: np.ndarray
    """(n,) int64: steps of the ongoing episode in earlier chunks (its next ``t_started``)."""
    ret: np.ndarray
    """(n,) float64: its return in earlier chunks."""
    duration: np.ndarray
    """(n,) float64: its seconds in earlier chunks."""
    start: np.ndarray
    """(n,) float64: ``perf_counter`` of its reset if in this chunk, else NaN (the
    chunk's clock starts at its first step, as RLlib's does)."""

    @classmethod
    def after_reset(cls, obs: np.ndarray, now: float) -> _Carry:
        n = len(obs)
        return cls(ongoing=np.ones(n, dtype=bool), obs=obs, info={},
                   has_lookback=np.zeros(n, dtype=bool), lookback_obs=np.zeros_like(obs),
                   lookback_step={}, lookback_info={},
                   ids=[uuid.uuid4().hex for _ in range(n)], t=np.zeros(n, dtype=np.int64),
                   ret=np.zeros(n), duration=np.zeros(n), start=np.full(n, now))


class _Fragment:
    """Preallocated slot-major arrays of one ``sample()`` call (T steps, capacity ``cap``).

    Observations and infos by observation position ``p`` (0: the call's first, ``p``:
    after step ``p - 1``) at index ``p + 1``; per-step columns (actions, rewards, flags,
    extra model outputs) of step ``t`` at index ``t + 1``; index 0 holds the carried
    lookback step.
    """

    def __init__(self, carry: _Carry, cap: int) -> None:
        n, d = carry.obs.shape
        self.n, self.cap = n, cap
        self.obs = np.empty((n, cap + 2, d), dtype=carry.obs.dtype)
        self.obs[:, 0] = carry.lookback_obs
        self.obs[:, 1] = carry.obs
        self.steps: dict[str, np.ndarray] = {}
        for key, row in carry.lookback_step.items():
            self._alloc_step(key, row.dtype, row.shape[1:])[:, 0] = row
        self.term = np.zeros((n, cap + 1), dtype=bool)
        self.trunc = np.zeros((n, cap + 1), dtype=bool)
        self.stepped = np.zeros((n, cap), dtype=bool)
        self.times = np.zeros(cap)
        self.info: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for pos, entries in ((0, carry.lookback_info), (1, carry.info)):
            for key, (values, present) in entries.items():
                vals, has = self._alloc_info(key, values.dtype)
                vals[:, pos] = values
                has[:, pos] = present

    def _alloc_step(self, key: str, dtype: Any, shape: tuple[int, ...]) -> np.ndarray:
        if key not in self.steps:
            self.steps[key] = np.zeros((self.n, self.cap + 1, *shape), dtype=dtype)
        return self.steps[key]

    def _alloc_info(self, key: str, dtype: Any) -> tuple[np.ndarray, np.ndarray]:
        if key not in self.info:
            self.info[key] = (np.zeros((self.n, self.cap + 2), dtype=dtype),
                              np.zeros((self.n, self.cap + 2), dtype=bool))
        return self.info[key]

    def grow(self) -> None:
        """Double the step capacity (a fragment with many reset steps)."""
        extra = self.cap

        def wider(a: np.ndarray) -> np.ndarray:
            pad = np.zeros((a.shape[0], extra, *a.shape[2:]), dtype=a.dtype)
            return np.concatenate([a, pad], axis=1)

        self.obs = wider(self.obs)
        self.steps = {k: wider(v) for k, v in self.steps.items()}
        self.term, self.trunc, self.stepped = (wider(self.term), wider(self.trunc),
                                               wider(self.stepped))
        self.times = np.concatenate([self.times, np.zeros(extra)])
        self.info = {k: (wider(v), wider(h)) for k, (v, h) in self.info.items()}
        self.cap += extra

    def write(self, t: int, stepped: np.ndarray, outputs: dict[str, np.ndarray],
              obs: np.ndarray, rewards: np.ndarray, terminated: np.ndarray,
              truncated: np.ndarray, infos: dict[str, Any], now: float) -> None:
        """Record step ``t``: the module's outputs (actions and extras, (n, ...)) and the
        env's results ((n, D) obs, (n,) rewards and flags, its vector infos)."""
        self.stepped[:, t] = stepped
        for key, value in outputs.items():
            self._alloc_step(key, value.dtype, value.shape[1:])[:, t + 1] = value
        self._alloc_step(Columns.REWARDS, rewards.dtype, ())[:, t + 1] = rewards
        self.term[:, t + 1] = terminated
        self.trunc[:, t + 1] = truncated
        self.obs[:, t + 2] = obs
        self.times[t] = now
        for key, value in infos.items():
            if key.startswith("_") or not isinstance(value, np.ndarray) or len(value) != self.n:
                continue
            vals, has = self._alloc_info(key, value.dtype)
            vals[:, t + 2] = value
            mask = infos.get("_" + key)
            has[:, t + 2] = True if mask is None else mask

    def infos(self, slot: int, lo: int, hi: int) -> list[dict[str, Any]]:
        """Info dicts of slot ``slot`` at observation indices ``lo:hi``."""
        if not self.info:
            return [{} for _ in range(hi - lo)]
        if len(self.info) == 1:
            ((key, (vals, has)),) = self.info.items()
            present = has[slot, lo:hi]
            values = vals[slot, lo:hi].tolist()
            if present.all():
                return [{key: v} for v in values]
            return [{key: v} if p else {} for v, p in zip(values, present.tolist())]
        out: list[dict[str, Any]] = [{} for _ in range(hi - lo)]
        for key, (vals, has) in self.info.items():
            for j, (v, p) in enumerate(zip(vals[slot, lo:hi].tolist(),
                                           has[slot, lo:hi].tolist())):
                if p:
                    out[j][key] = v
        return out

    def info_rows(self, index: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Every slot's info entries at observation index ``index`` (copies)."""
        return {k: (v[:, index].copy(), h[:, index].copy()) for k, (v, h) in self.info.items()}


class ArrayEnvRunner(SingleAgentEnvRunner):
    """``SingleAgentEnvRunner`` whose ``sample(num_timesteps=...)`` steps the vector env
    with whole arrays and builds the episodes once per fragment (module docstring)."""

    spare_steps: int = 2
    """Vector steps allocated beyond the rollout fragment (reset steps add none, so a
    fragment takes a step or two more); a longer one grows the arrays."""

    def __init__(self, *, config: Any, **kwargs: Any) -> None:
        super().__init__(config=config, **kwargs)
        horizon = self.config.episode_lookback_horizon
        if horizon not in (0, 1):
            raise ValueError(f"episode_lookback_horizon={horizon!r} is invalid for "
                             "ArrayEnvRunner: allowed 0 or 1")
        set_callbacks = _overrides_episode_callbacks(self._callbacks, self.config)
        if set_callbacks:
            raise ValueError(f"callbacks {set_callbacks} are not called by ArrayEnvRunner: "
                             "allowed none of the per-episode callbacks (use RLlib's "
                             "SingleAgentEnvRunner)")
        self._horizon = int(horizon)
        self._carry: _Carry | None = None
        fragment = int(self.config.get_rollout_fragment_length(self.worker_index))
        self._cap = max(1, fragment + self.spare_steps)
        self._finished: list[np.ndarray] = []
        """(k, 3) float64 blocks: length, return, seconds of the episodes that ended."""

    # -- the env, without the per-sub-env info dicts ---------------------------------------------
    @property
    def _array_env(self) -> Any:
        env = self.env
        return env.env if isinstance(env, DictInfoToList) else env

    def _try_array_step(self, actions: np.ndarray) -> Any:
        """``env.step`` of the vector env (infos as arrays); ENV_STEP_FAILURE as RLlib's."""
        try:
            with self.metrics.log_time(ENV_STEP_TIMER):
                results = self._array_env.step(actions)
            self._log_env_steps(metric=self._metrics_num_try_env_step, num_steps=1)
            return results
        except Exception as err:
            self.metrics.log_value(NUM_ENV_STEP_FAILURES_LIFETIME, 1, reduce="lifetime_sum")
            if self.config.restart_failed_sub_environments:
                logger.exception("ArrayEnvRunner: env step failed; recreating the env and "
                                 "sampling again from a reset")
                self.make_env()
                return ENV_STEP_FAILURE
            raise RuntimeError(f"ArrayEnvRunner: env step failed: {err}") from err

    def _reset_carry(self) -> _Carry:
        obs, _ = self._try_env_reset(seed=self._seed if self._needs_initial_reset else None,
                                     options=None)
        self._needs_initial_reset = False
        self._shared_data = {}
        self._ongoing_episodes_for_metrics.clear()
        self._carry = _Carry.after_reset(np.asarray(obs), time.perf_counter())
        return self._carry

    # -- sampling ---------------------------------------------------------------------------------
    def _sample(self, *, num_timesteps: int | None = None, num_episodes: int | None = None,
                explore: bool, random_actions: bool = False,
                force_reset: bool = False) -> list[SingleAgentEpisode]:
        if num_timesteps is None or random_actions or self.module is None:
            self._carry = None  # RLlib's path, from a reset; ours resets after it
            return super()._sample(num_timesteps=num_timesteps, num_episodes=num_episodes,
                                   explore=explore, random_actions=random_actions,
                                   force_reset=True)
        if force_reset or self._needs_initial_reset or self._carry is None:
            self._reset_carry()
        while True:
            out = self._sample_arrays(int(num_timesteps), bool(explore))
            if out is not None:
                return out
            self._reset_carry()  # an env step failed and the env was recreated

    def _actions(self, obs: np.ndarray, explore: bool, ts: int) -> dict[str, np.ndarray]:
        """One batched forward pass on obs (n, D): actions (n,) int32 and every extra model
        output (n, ...) as numpy, as RLlib's GetActions + TensorToNumpy give them."""
        batch = {Columns.OBS: torch.from_numpy(obs)}
        with torch.no_grad():
            if explore:
                runners = self.config.num_env_runners or 1
                t = (self.num_env_steps_sampled_lifetime // runners + ts) * runners
                with self.metrics.log_time(RLMODULE_INFERENCE_TIMER):
                    out = self.module.forward_exploration(batch, t=t)
                dist_cls = self.module.get_exploration_action_dist_cls()
            else:
                with self.metrics.log_time(RLMODULE_INFERENCE_TIMER):
                    out = self.module.forward_inference(batch)
                dist_cls = self.module.get_inference_action_dist_cls()
            if Columns.ACTIONS not in out:
                dist = dist_cls.from_logits(out[Columns.ACTION_DIST_INPUTS])
                if not explore:
                    dist = dist.to_deterministic()
                out[Columns.ACTIONS] = dist.sample()
                if Columns.ACTION_LOGP not in out:
                    out[Columns.ACTION_LOGP] = dist.logp(out[Columns.ACTIONS])
        return convert_to_numpy(out)

    def _sample_arrays(self, num_timesteps: int, explore: bool) -> list[SingleAgentEpisode] | None:
        """Step until ``num_timesteps`` robot-steps are added; the episodes (None: an env
        step failed and the env was recreated)."""
        carry = self._carry
        assert carry is not None
        frag = _Fragment(carry, self._cap)
        ongoing = carry.ongoing.copy()
        obs = carry.obs
        was_training = self.module.training
        self.module.eval()  # forward_* set eval mode per call otherwise (a module walk)
        try:
            t, ts, ongoing, failed = self._steps(frag, num_timesteps, explore, ongoing, obs)
        finally:
            if was_training:
                self.module.train()
        if failed:
            return None
        self._cap = max(self._cap, t + 1)
        episodes, done = self._episodes(frag, t, ongoing)
        self._log_env_steps(metric=self._metrics_num_env_steps_sampled, num_steps=ts)
        self._increase_sampled_metrics(ts, done)
        return episodes

    def _steps(self, frag: _Fragment, num_timesteps: int, explore: bool, ongoing: np.ndarray,
               obs: np.ndarray) -> tuple[int, int, np.ndarray, bool]:
        """The stepping loop: (vector steps, robot-steps added, ongoing (n,) bool after the
        last step, whether a step failed)."""
        ts = t = 0
        while ts < num_timesteps:
            if t == frag.cap:
                frag.grow()
            outputs = self._actions(obs, explore, ts)
            actions = outputs[Columns.ACTIONS]
            to_env = outputs.pop(Columns.ACTIONS_FOR_ENV, actions)
            results = self._try_array_step(to_env)
            if results is ENV_STEP_FAILURE:
                return t, ts, ongoing, True
            obs_next, rewards, terminated, truncated, infos = results
            outputs[WEIGHTS_SEQ_NO] = np.full(self.num_envs, self._weights_seq_no,
                                              dtype=np.int64)
            frag.write(t, ongoing, outputs, obs_next, rewards, terminated, truncated, infos,
                       time.perf_counter())
            ts += int(np.count_nonzero(ongoing))
            ongoing = ~(ongoing & (terminated | truncated))
            obs = obs_next
            t += 1
        return t, ts, ongoing, False

    # -- building the episodes, once per fragment --------------------------------------------------
    def _episodes(self, frag: _Fragment, steps: int,
                  ongoing_end: np.ndarray) -> tuple[list[SingleAgentEpisode], int]:
        """The episode chunks of a fragment of ``steps`` vector steps, and the number that
        ended; sets the carry for the next call."""
        carry = self._carry
        assert carry is not None
        T = steps
        n = frag.n
        stepped = frag.stepped[:, :T]
        ended = stepped & (frag.term[:, 1:T + 1] | frag.trunc[:, 1:T + 1])
        # pieces: first observation position a, last b (steps a .. b-1); starts and ends
        # alternate within a slot, so sorting both by (slot, position) pairs them
        r_slot, r_t = np.nonzero(~stepped)
        c_slot = np.flatnonzero(carry.ongoing)
        st_slot = np.concatenate([c_slot, r_slot])
        st_a = np.concatenate([np.zeros(len(c_slot), dtype=np.int64), r_t + 1])
        order = np.lexsort((st_a, st_slot))
        st_slot, st_a = st_slot[order], st_a[order]
        d_slot, d_t = np.nonzero(ended)
        f_slot = np.flatnonzero(ongoing_end)
        en_slot = np.concatenate([d_slot, f_slot])
        en_b = np.concatenate([d_t + 1, np.full(len(f_slot), T, dtype=np.int64)])
        en_done = np.concatenate([np.ones(len(d_slot), bool), np.zeros(len(f_slot), bool)])
        order = np.lexsort((en_b, en_slot))
        en_slot, en_b, en_done = en_slot[order], en_b[order], en_done[order]
        if not np.array_equal(st_slot, en_slot) or np.any(en_b < st_a):
            raise RuntimeError("ArrayEnvRunner: episode starts and ends do not pair up")
        slot, a, b, done = st_slot, st_a, en_b, en_done
        cont = a == 0  # continues the carried episode
        lookback = (cont & carry.has_lookback[slot]).astype(np.int64)
        rewards = frag.steps[Columns.REWARDS][:, 1:T + 1]
        csum = np.zeros((n, T + 1))
        np.cumsum(rewards, axis=1, dtype=np.float64, out=csum[:, 1:])
        piece_ret = csum[slot, b] - csum[slot, a]
        ret = piece_ret + np.where(cont, carry.ret[slot], 0.0)
        length = (b - a) + np.where(cont, carry.t[slot], 0)
        times = frag.times[:T]
        start = np.where(a > 0, times[np.maximum(a - 1, 0)],
                         np.where(np.isnan(carry.start[slot]), times[0], carry.start[slot]))
        last = times[np.maximum(b - 1, 0)]
        piece_dur = np.where(b > a, last - start, 0.0)
        dur = piece_dur + np.where(cont, carry.duration[slot], 0.0)

        ids = [carry.ids[i] if c else uuid.uuid4().hex
               for i, c in zip(slot.tolist(), cont.tolist())]
        factory = _EpisodeFactory(self.env.single_observation_space,
                                  self.env.single_action_space)
        step_keys = [k for k in frag.steps if k not in (Columns.ACTIONS, Columns.REWARDS)]
        actions, rewards_all = frag.steps[Columns.ACTIONS], frag.steps[Columns.REWARDS]
        term, trunc, carry_t = frag.term, frag.trunc, carry.t
        built: list[SingleAgentEpisode | None] = []
        for k, (i, lo, hi, lb, d, c) in enumerate(zip(slot.tolist(), a.tolist(), b.tolist(),
                                                      lookback.tolist(), done.tolist(),
                                                      cont.tolist())):
            if hi == lo and not d:  # reset at the last step: nothing to return yet
                built.append(None)
                continue
            s0, s1 = lo + 1 - lb, hi + 1  # step indices (lookback included)
            episode = factory(
                ids[k], frag.obs[i, lo + 1 - lb:hi + 2], frag.infos(i, lo + 1 - lb, hi + 2),
                actions[i, s0:s1], rewards_all[i, s0:s1],
                {key: frag.steps[key][i, s0:s1] for key in step_keys},
                bool(term[i, hi]) if d else False, bool(trunc[i, hi]) if d else False,
                int(carry_t[i]) if c else 0, lb)
            episode._start_time = float(start[k])
            episode._last_step_time = float(last[k])
            built.append(episode)

        # finished episodes: by the step they ended at, then slot; then the open chunks
        done_idx = np.flatnonzero(done)
        done_idx = done_idx[np.lexsort((slot[done_idx], b[done_idx]))]
        open_idx = np.flatnonzero(~done)  # already by slot
        episodes = [built[k] for k in done_idx.tolist()]
        episodes += [built[k] for k in open_idx.tolist() if built[k] is not None]
        if len(done_idx):
            self._finished.append(np.stack([length[done_idx], ret[done_idx], dur[done_idx]],
                                           axis=1).astype(np.float64))

        # the carry: every slot's latest observation; the open piece's id, steps, return
        f = open_idx  # one open piece per slot in f_slot, in slot order
        fs = slot[f]
        steps_in = b[f] - a[f]
        new = _Carry(
            ongoing=ongoing_end.copy(), obs=frag.obs[:, T + 1].copy(),
            info=frag.info_rows(T + 1),
            has_lookback=np.zeros(n, dtype=bool), lookback_obs=frag.obs[:, T].copy(),
            lookback_step={key: v[:, T].copy() for key, v in frag.steps.items()},
            lookback_info=frag.info_rows(T),
            ids=list(carry.ids), t=np.zeros(n, dtype=np.int64), ret=np.zeros(n),
            duration=np.zeros(n), start=np.full(n, np.nan))
        new.has_lookback[fs] = (steps_in >= 1) & (self._horizon >= 1)
        new.t[fs] = length[f]
        new.ret[fs] = ret[f]
        new.duration[fs] = dur[f]
        new.start[fs] = np.nan  # the next chunk's clock starts at its first step
        for i, k in zip(fs.tolist(), f.tolist()):
            new.ids[i] = ids[k]
        self._carry = new
        return episodes, len(done_idx)

    # -- metrics ----------------------------------------------------------------------------------
    def get_metrics(self) -> Any:
        """RLlib's metrics, with the episodes that ended on the array path logged first."""
        if self._finished:
            rows = np.concatenate(self._finished)
            self._finished.clear()
            window = max(1, int(np.ceil(self.config.metrics_num_episodes_for_smoothing
                                        / (self.config.num_env_runners or 1))))
            for length, ret, seconds in rows[-window:].tolist():
                self._log_episode_metrics(int(length), ret, seconds)
        return super().get_metrics()
