"""A trained model as a :class:`swarm_env.policies.Policy`: ``ModelPolicy(path)``.

(:class:`LearnedPolicy` is the same over a model in memory, e.g. during training.)

It loads a model saved by ``swarm train`` (the ``.zip``, or its run
directory), its metadata sidecar (observation features, whether it is a
MaskablePPO) and its VecNormalize statistics if any, and maps raw
observations (N, obs_dim) to actions (N,) exactly as training fed the network:
the same :class:`~swarm_env.features.FeaturePipeline` (its frame history is kept
per agent and cleared by ``reset``), the same normalisation. A masked model
gets its action masks from the observation's object-detector columns (a move
into an occupied cell is illegal), so it needs nothing beyond the Policy
interface.

Actions: ``deterministic=True`` takes the most likely action; otherwise the
action is sampled from the policy's distribution with a generator seeded by
``reset(seed)`` (Gumbel-max on the logits), so a run is reproducible.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from swarm_env.config import SwarmConfig
from swarm_env.core import Swarm
from swarm_env.directions import N_ACTIONS
from swarm_env.features import FeaturePipeline, FeatureSpec

from .hparams import HyperParams
from .pretrained import resolve as resolve_pretrained
from .run_files import ModelFileError, check_model_files, sidecar_paths

OCCUPANCY_COLUMNS: tuple[str, ...] = tuple(
    f"occupied_{d}" for d in ("E", "NE", "N", "NW", "W", "SW", "S", "SE"))


class FeaturePolicy:
    """A network's action logits on the learned-policy features, behind the Policy
    interface: the per-agent frame history (a :class:`FeaturePipeline` of ``spec``, cleared
    by ``reset``), the seeded Gumbel-max sampling and the choice of action. Subclasses give
    :meth:`logits` and may forbid moves (:meth:`legal`).

    ``config``: the world it acts in; ``deterministic``: most likely action (True) or a
    seeded sample (False); ``name``: shown in tables.
    """

    def __init__(self, spec: FeatureSpec, config: SwarmConfig, deterministic: bool,
                 name: str) -> None:
        self.spec = spec
        self.config = config
        self.deterministic = bool(deterministic)
        self.name = name
        self._columns = Swarm(config).obs_columns
        self._pipeline = self._new_pipeline(config.n_agents)
        self._rng = np.random.default_rng()

    def _new_pipeline(self, n_rows: int) -> FeaturePipeline:
        return FeaturePipeline.for_config(self.spec, self.config, self._columns, n_rows)

    def reset(self, seed: int | None = None) -> None:
        """Start of an episode: clear the frame history, reseed the action sampling."""
        self._pipeline.clear()
        self._rng = np.random.default_rng(seed)

    def logits(self, features: np.ndarray) -> np.ndarray:
        """Action logits (M, 9) of stacked features (M, dim)."""
        raise NotImplementedError

    def legal(self, obs: np.ndarray) -> np.ndarray | None:
        """(N, 9) bool of the moves allowed given the raw obs (N, obs_dim), or None (all)."""
        return None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """obs (N, obs_dim) float32 -> actions (N,) int64 in 0..8."""
        obs = np.asarray(obs, dtype=np.float32)
        if len(obs) != self._pipeline.n_rows:
            self._pipeline = self._new_pipeline(len(obs))
        logits = self.logits(self._pipeline.push(obs)).astype(np.float64)
        legal = self.legal(obs)
        if legal is not None:
            logits = np.where(legal, logits, -np.inf)
        if not self.deterministic:
            logits = logits + self._rng.gumbel(size=logits.shape)
        return np.argmax(logits, axis=1).astype(np.int64)


class LearnedPolicy(FeaturePolicy):
    """An SB3 policy in memory behind the Policy interface (module docstring).

    Parameters
    ----------
    model:
        The trained PPO/MaskablePPO.
    hparams:
        Its training hyper-parameters (observation features, masking).
    config:
        The world it will act in; it fixes the observation layout, which must
        match training's.
    normalizer:
        The VecNormalize whose observation statistics training used, or None.
    deterministic:
        Most likely action (True, the default: it keeps formations steadier than
        sampling) or a seeded sample (False).
    name:
        Shown in tables.
    """

    def __init__(self, model: Any, hparams: HyperParams, config: SwarmConfig,
                 normalizer: Any = None, deterministic: bool = True,
                 name: str = "model") -> None:
        import torch

        super().__init__(hparams.features, config, deterministic, name)
        self.model = model
        self.hparams = hparams
        self._torch = torch
        self._norm = normalizer
        self._occupied = np.array([self._columns.index(c) for c in OCCUPANCY_COLUMNS],
                                  dtype=np.int64)
        expected = model.observation_space.shape
        if (self._pipeline.dim,) != expected:
            raise ValueError(f"config gives {self._pipeline.dim} features per agent: allowed "
                             f"the model's {expected[0]} (same sensors and n_types as training)")

    def logits(self, features: np.ndarray) -> np.ndarray:
        """Action logits (M, 9) float32 of stacked features (M, dim)."""
        torch = self._torch
        if self._norm is not None:
            features = self._norm.normalize_obs(features)
        with torch.no_grad():
            obs = torch.as_tensor(np.asarray(features, dtype=np.float32))
            dist = self.model.policy.get_distribution(obs)
            return dist.distribution.logits.numpy()

    def legal(self, obs: np.ndarray) -> np.ndarray | None:
        """A masked model's moves into free cells (the object detector's columns)."""
        if not self.hparams.masked:
            return None
        legal = np.ones((len(obs), N_ACTIONS), dtype=bool)
        legal[:, 1:] = obs[:, self._occupied] < 0.5
        return legal


class ModelPolicy(LearnedPolicy):
    """A model saved by ``swarm train``, loaded behind the Policy interface.

    Parameters
    ----------
    path:
        The model's ``.zip`` (or a run directory holding ``model.zip``), or
        ``"pretrained:NAME"`` for a policy shipped with the package (:mod:`training.pretrained`).
    config:
        The world it will act in (default: the one it was trained on).
    deterministic:
        Most likely action (True, the default) or a seeded sample (False).
    name:
        Shown in tables (default: ``"model:<run dir>/<file stem>"``).
    """

    def __init__(self, path: str | Path, config: SwarmConfig | None = None,
                 deterministic: bool = True, name: str | None = None) -> None:
        import pickle

        from .train import algorithm_class

        path = resolve_pretrained(path)
        zip_path, _, norm_path = sidecar_paths(path)
        if not zip_path.exists():
            raise FileNotFoundError(f"model path={str(path)!r}: {zip_path} not found")
        meta = check_model_files(zip_path)  # whole files, before torch reads them
        hparams: HyperParams = meta["hparams"]
        self.trained_config: SwarmConfig = meta["config"]
        normalizer = None
        if hparams.normalize_obs or hparams.normalize_reward:  # as the run says, not as
            try:  # whatever file an earlier run left there
                with open(norm_path, "rb") as handle:
                    normalizer = pickle.load(handle)
                normalizer.training = False
            except (EOFError, OSError, pickle.UnpicklingError, AttributeError, ImportError,
                    IndexError, TypeError, ValueError) as err:
                raise ModelFileError(f"{norm_path} is invalid: not VecNormalize statistics "
                                     f"({type(err).__name__}: {err})") from err
        try:
            model = algorithm_class(hparams).load(zip_path, device="cpu")
        except Exception as err:  # SB3 and torch raise many kinds for a damaged archive
            raise ModelFileError(f"{zip_path} is invalid: stable-baselines3 cannot load it "
                                 f"({type(err).__name__}: {err})") from err
        super().__init__(model, hparams, config if config is not None else self.trained_config,
                         normalizer, deterministic,
                         name or f"model:{zip_path.parent.name}/{zip_path.stem}")
