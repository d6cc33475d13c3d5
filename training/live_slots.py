"""Keep dead robots' slots out of PPO's loss.

SB3 has no per-sample mask, but it lets one replace the rollout buffer
(``PPO(rollout_buffer_class=...)``) and watch every step (callbacks).
:class:`LiveSlotCallback` records, at each step, which slots of the
:class:`~training.vec_env.SwarmVecEnv` belonged to a robot that was alive and
acting (``acted_slots``); :class:`LiveSlotRolloutBuffer` then samples its
minibatches from those entries only, so the transitions of dead (and dormant)
slots never enter the policy, value or entropy loss nor the advantage
normalisation. GAE is unaffected: a death reports ``done``, so no live
entry's advantage reads past it.

What is left: dead slots still cost a forward pass during collection, their
(all-zero) observations still update ``VecNormalize``'s running statistics,
and ``train/explained_variance`` is computed over every entry.
"""

from __future__ import annotations

from collections.abc import Generator
from typing import Any

import numpy as np
from sb3_contrib.common.maskable.buffers import MaskableRolloutBuffer
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback

_BASE_TENSORS: tuple[str, ...] = ("observations", "actions", "values", "log_probs",
                                  "advantages", "returns")


class _LiveSlotMixin:
    """Adds ``live`` (buffer_size, n_envs) bool and samples only the live entries."""

    _tensor_names: tuple[str, ...] = _BASE_TENSORS
    buffer_size: int
    n_envs: int
    full: bool
    generator_ready: bool
    pos: int

    def reset(self) -> None:
        super().reset()  # type: ignore[misc]
        self.live = np.ones((self.buffer_size, self.n_envs), dtype=bool)
        self._live_flat: np.ndarray | None = None

    def mark_live(self, live: np.ndarray) -> None:
        """Set which slots of the entry about to be added (``pos``) are live: (n_envs,) bool."""
        live = np.asarray(live, dtype=bool)
        if live.shape != (self.n_envs,):
            raise ValueError(f"live has shape {live.shape}: allowed ({self.n_envs},)")
        if self.pos >= self.buffer_size:
            raise RuntimeError("mark_live() called on a full buffer")
        self.live[self.pos] = live

    @property
    def n_live(self) -> int:
        """Number of live entries stored so far."""
        return int(self.live[: self.pos if not self.full else self.buffer_size].sum())

    def get(self, batch_size: int | None = None) -> Generator[Any, None, None]:
        assert self.full, "the rollout buffer is not full"
        if not self.generator_ready:
            for name in self._tensor_names:
                self.__dict__[name] = self.swap_and_flatten(self.__dict__[name])  # type: ignore[attr-defined]
            self._live_flat = self.live.swapaxes(0, 1).reshape(-1)
            self.generator_ready = True
        live_idx = np.flatnonzero(self._live_flat)
        if live_idx.size == 0:  # every slot dead for the whole rollout: sample all entries
            live_idx = np.arange(self.buffer_size * self.n_envs)
        indices = live_idx[np.random.permutation(live_idx.size)]
        if batch_size is None:
            batch_size = indices.size
        for start in range(0, indices.size, batch_size):
            yield self._get_samples(indices[start:start + batch_size])  # type: ignore[attr-defined]


class LiveSlotRolloutBuffer(_LiveSlotMixin, RolloutBuffer):
    """PPO's rollout buffer, sampling only live entries (pair with :class:`LiveSlotCallback`)."""


class MaskableLiveSlotRolloutBuffer(_LiveSlotMixin, MaskableRolloutBuffer):
    """sb3-contrib MaskablePPO's rollout buffer, sampling only live entries."""

    _tensor_names = (*_BASE_TENSORS, "action_masks")


class LiveSlotCallback(BaseCallback):
    """Tells a live-slot rollout buffer which slots acted in each collected step.

    Needs a training env exposing ``acted_slots`` (a :class:`SwarmVecEnv`, possibly under
    VecEnv wrappers such as VecNormalize); does nothing if the model's buffer is a plain one.
    """

    def _on_training_start(self) -> None:
        self._buffer = getattr(self.model, "rollout_buffer", None)
        if not isinstance(self._buffer, _LiveSlotMixin):
            self._buffer = None
        elif not hasattr(self.training_env, "acted_slots"):
            raise ValueError("LiveSlotCallback needs a training env with 'acted_slots' "
                             "(a SwarmVecEnv); allowed: SwarmVecEnv under VecEnv wrappers")

    def _on_step(self) -> bool:
        if self._buffer is not None:
            self._buffer.mark_live(self.training_env.acted_slots)  # type: ignore[union-attr]
        return True
