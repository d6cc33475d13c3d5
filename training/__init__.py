"""Shared-parameter PPO for the swarm, and the comparison of policies.

The names below are imported lazily, so that ``swarm --help`` (which imports
the sub-command modules) does not pay for torch and stable-baselines3.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    "FeaturePipeline": "swarm_env.features",
    "FeatureSpec": "swarm_env.features",
    "HyperParams": "training.hparams",
    "LiveSlotCallback": "training.live_slots",
    "LiveSlotRolloutBuffer": "training.live_slots",
    "MaskableLiveSlotRolloutBuffer": "training.live_slots",
    "ModelPolicy": "training.model_policy",
    "SwarmVecEnv": "training.vec_env",
}

__all__ = ["FeaturePipeline", "FeatureSpec", "HyperParams", "LiveSlotCallback",
           "LiveSlotRolloutBuffer", "MaskableLiveSlotRolloutBuffer", "ModelPolicy", "SwarmVecEnv"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'training' has no attribute {name!r}")
