"""An RLlib checkpoint as a :class:`swarm_env.policies.Policy`: ``RllibPolicy(path)``.

``path``: a run directory of ``swarm train-rllib`` (its final ``checkpoint/``) or one of its
checkpoint folders. The shared policy's RLModule is loaded from
``learner_group/learner/rl_module/default_policy`` (``RLModule.from_checkpoint``; no Ray
runtime needed) and run on the same features training fed it: a
:class:`~swarm_env.features.FeaturePipeline` of the run's ``FeatureSpec``, one row per
robot, history cleared by ``reset``. All robots go through the network as one batch.

Actions: ``deterministic=True`` takes the most likely action (argmax of the logits);
otherwise a sample, Gumbel-max on the logits with a generator seeded by ``reset(seed)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from swarm_env.config import SwarmConfig

from ..model_policy import FeaturePolicy
from .loop import RUN_FILE, read_run

MODULE_PATH: tuple[str, ...] = ("learner_group", "learner", "rl_module", "default_policy")
"""Where a PPO checkpoint keeps the shared policy's RLModule."""


def checkpoint_folder(path: str | Path) -> Path:
    """The checkpoint folder of ``path`` (a run directory -> its ``checkpoint/``)."""
    p = Path(path)
    if (p / "checkpoint" / RUN_FILE).is_file():
        return p / "checkpoint"
    if not p.exists():
        raise FileNotFoundError(f"rllib checkpoint path={str(path)!r} not found")
    return p


def load_module(checkpoint: str | Path) -> Any:
    """The shared policy's torch RLModule of an RLlib checkpoint folder (eval mode)."""
    from ray.rllib.core.rl_module.rl_module import RLModule

    folder = Path(checkpoint).joinpath(*MODULE_PATH)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder} not found: allowed an RLlib PPO checkpoint "
                                "written by 'swarm train-rllib'")
    module = RLModule.from_checkpoint(str(folder))
    module.eval()
    return module


def module_logits(module: Any, features: np.ndarray) -> np.ndarray:
    """Action logits (M, 9) float32 of an RLModule on features (M, D) float32."""
    import torch
    from ray.rllib.core.columns import Columns

    with torch.no_grad():
        out = module.forward_inference(
            {Columns.OBS: torch.from_numpy(np.ascontiguousarray(features, dtype=np.float32))})
    return out[Columns.ACTION_DIST_INPUTS].numpy()


class RllibPolicy(FeaturePolicy):
    """A ``swarm train-rllib`` checkpoint behind the Policy interface (module docstring).

    Parameters
    ----------
    path:
        A run directory or a checkpoint folder.
    config:
        The world it will act in (default: the one it was trained on); its sensors must
        give the trained feature width.
    deterministic:
        Most likely action (True) or a seeded sample (False).
    name:
        Shown in tables (default ``"rllib:<run dir>"``).
    """

    def __init__(self, path: str | Path, config: SwarmConfig | None = None,
                 deterministic: bool = True, name: str | None = None) -> None:
        folder = checkpoint_folder(path)
        self.trained_config, recipe, self.metadata = read_run(folder)
        run = folder.parent.parent if folder.parent.name == "checkpoints" else folder.parent
        self.module = load_module(folder)
        super().__init__(recipe.features,
                         config if config is not None else self.trained_config, deterministic,
                         name or (f"rllib:{run.name}" if folder.name == "checkpoint"
                                  else f"rllib:{run.name}/{folder.name}"))
        width = self.module.observation_space.shape
        if width is not None and (self._pipeline.dim,) != tuple(width):
            raise ValueError(f"config gives {self._pipeline.dim} features per robot: allowed "
                             f"the checkpoint's {width[0]} (same sensors and n_types as "
                             "training)")

    def logits(self, features: np.ndarray) -> np.ndarray:
        """Action logits (M, 9) of stacked features (M, D)."""
        return module_logits(self.module, features)
