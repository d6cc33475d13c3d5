"""What a training run writes next to a saved model, and how it is read back.

A model saved at ``PATH.zip`` has a sidecar ``PATH.json`` (the world it was
trained on, the hyper-parameters, the observation features, the timesteps
done) and, when VecNormalize was used, ``PATH.vecnormalize.pkl``. Plain JSON,
so a run can be inspected with any tool.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from swarm_env import config as swarm_config
from swarm_env.config import SwarmConfig

from .hparams import HyperParams

FORMAT_VERSION = 1
config_to_dict = swarm_config.config_to_dict
"""A JSON-able dict of a :class:`SwarmConfig` (``swarm_env.config.config_to_dict``)."""
config_from_dict = swarm_config.config_from_dict
"""Inverse of :func:`config_to_dict` (``swarm_env.config.config_from_dict``)."""


def sidecar_paths(model_path: str | Path) -> tuple[Path, Path, Path]:
    """(model .zip, metadata .json, VecNormalize .pkl) paths of a model path (with or
    without ``.zip``) or of a run directory (its ``model.zip``)."""
    path = Path(model_path)
    if path.is_dir():
        path = path / "model.zip"
    stem = path.with_suffix("") if path.suffix == ".zip" else path
    return (stem.with_suffix(".zip"), stem.with_name(stem.name + ".json"),
            stem.with_name(stem.name + ".vecnormalize.pkl"))


def write_metadata(model_path: str | Path, config: SwarmConfig, hparams: HyperParams,
                   timesteps: int, extra: dict[str, Any] | None = None) -> Path:
    """Write the ``.json`` sidecar of a saved model; returns its path."""
    _, meta, _ = sidecar_paths(model_path)
    data = {"format": FORMAT_VERSION, "config": config_to_dict(config),
            "hparams": hparams.as_dict(), "timesteps": int(timesteps), **(extra or {})}
    meta.write_text(json.dumps(data, indent=2) + "\n")
    return meta


def read_metadata(model_path: str | Path) -> dict[str, Any]:
    """The sidecar of a model: ``config`` (SwarmConfig), ``hparams`` (HyperParams), the rest
    as written. Raises FileNotFoundError naming the missing file."""
    _, meta, _ = sidecar_paths(model_path)
    if not meta.exists():
        raise FileNotFoundError(f"{meta} not found: a model saved by 'swarm train' has its "
                                "metadata next to it")
    data = json.loads(meta.read_text())
    if data.get("format") != FORMAT_VERSION:
        raise ValueError(f"{meta}: format={data.get('format')!r} is invalid: allowed "
                         f"{FORMAT_VERSION}")
    data["config"] = config_from_dict(data["config"])
    data["hparams"] = HyperParams.from_dict(data["hparams"])
    return data
