"""The learned policy's observation features; they live in :mod:`swarm_env.features` (no
stable-baselines3 or torch needed) and are re-exported here under their old names."""

from swarm_env.features import FRAMES, FeaturePipeline, FeatureSpec

__all__ = ["FRAMES", "FeaturePipeline", "FeatureSpec"]
