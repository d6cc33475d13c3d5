"""One controller interface for scripted and learned policies.

A policy maps observations (N, obs_dim) float32 to actions (N,) int64 in
0..8, for all N agents at once; rows of dead or dormant agents are ignored by
the world. ``reset(seed)`` is called at the start of each episode with a seed
of its own, so a stochastic policy is reproducible. Evaluation
(``training.compare``) treats every policy through this interface alone.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .directions import N_ACTIONS


@runtime_checkable
class Policy(Protocol):
    """Observation arrays to action arrays."""

    name: str

    def reset(self, seed: int | None = None) -> None:
        """Start of an episode: reseed any randomness, clear any memory."""
        ...

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """obs (N, obs_dim) float32 -> actions (N,) int64 in 0..8."""
        ...


class RandomPolicy:
    """Uniform random moves (0..8), from its own seeded generator."""

    name = "random"

    def __init__(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self._rng.integers(0, N_ACTIONS, size=len(obs), dtype=np.int64)


class ConstantPolicy:
    """Always the same action; ``ConstantPolicy(1)`` always moves east ("march")."""

    def __init__(self, action: int = 1, name: str | None = None) -> None:
        if not (isinstance(action, (int, np.integer)) and 0 <= action < N_ACTIONS):
            raise ValueError(f"action={action!r} is invalid: allowed an int in 0..{N_ACTIONS - 1}")
        self.action = int(action)
        self.name = name or ("east" if self.action == 1 else f"constant{self.action}")

    def reset(self, seed: int | None = None) -> None:
        return None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.full(len(obs), self.action, dtype=np.int64)
