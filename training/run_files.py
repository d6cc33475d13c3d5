"""What a training run writes next to a saved model, and how it is read back.

A model saved at ``PATH.zip`` has a sidecar ``PATH.json`` (the world it was
trained on, the hyper-parameters, the observation features, the timesteps
done) and, when VecNormalize was used, ``PATH.vecnormalize.pkl``. Plain JSON,
so a run can be inspected with any tool. The sidecar is written last (see
``callbacks.save_model``): a ``.zip`` with its ``.json`` is a complete save.

A run directory holds ``model.zip`` (the final or interrupted model),
``checkpoints/step_<timesteps>.zip`` and ``best.zip``, each with its sidecars;
:func:`newest_checkpoint` finds the one to resume from. A file that is not what a
saved model should be raises :class:`ModelFileError`, one line naming the file and
what is wrong with it (a missing file: ``FileNotFoundError``, also naming it).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

from swarm_env import config as swarm_config
from swarm_env.config import SwarmConfig

from .atomic_files import write_text
from .hparams import HyperParams

FORMAT_VERSION = 1
config_to_dict = swarm_config.config_to_dict
"""A JSON-able dict of a :class:`SwarmConfig` (``swarm_env.config.config_to_dict``)."""
config_from_dict = swarm_config.config_from_dict
"""Inverse of :func:`config_to_dict` (``swarm_env.config.config_from_dict``)."""

MODEL_ZIP_MEMBERS: tuple[str, ...] = ("data", "policy.pth")
"""Members every SB3 model archive has (its class parameters and the policy's weights)."""


class ModelFileError(ValueError):
    """A saved model's file that cannot be used; the message names the file and why."""


def sidecar_paths(model_path: str | Path) -> tuple[Path, Path, Path]:
    """(model .zip, metadata .json, VecNormalize .pkl) paths of a model path (with or
    without ``.zip``) or of a run directory (its ``model.zip``)."""
    path = Path(model_path)
    if path.is_dir():
        path = path / "model.zip"
    stem = path.with_suffix("") if path.suffix == ".zip" else path
    return (stem.with_suffix(".zip"), stem.with_name(stem.name + ".json"),
            stem.with_name(stem.name + ".vecnormalize.pkl"))


def metadata_text(config: SwarmConfig, hparams: HyperParams, timesteps: int,
                  extra: dict[str, Any] | None = None) -> str:
    """The ``.json`` sidecar's text of a model trained ``timesteps`` agent-samples."""
    data = {"format": FORMAT_VERSION, "config": config_to_dict(config),
            "hparams": hparams.as_dict(), "timesteps": int(timesteps), **(extra or {})}
    return json.dumps(data, indent=2) + "\n"


def write_metadata(model_path: str | Path, config: SwarmConfig, hparams: HyperParams,
                   timesteps: int, extra: dict[str, Any] | None = None) -> Path:
    """Write the ``.json`` sidecar of a saved model (atomically); returns its path."""
    _, meta, _ = sidecar_paths(model_path)
    return write_text(meta, metadata_text(config, hparams, timesteps, extra))


def read_metadata(model_path: str | Path) -> dict[str, Any]:
    """The sidecar of a model: ``config`` (SwarmConfig), ``hparams`` (HyperParams),
    ``timesteps`` (int), the rest as written. FileNotFoundError naming a missing sidecar,
    ModelFileError naming one that is not valid."""
    zip_path, meta, _ = sidecar_paths(model_path)
    if not meta.is_file():
        raise FileNotFoundError(f"{zip_path}: its metadata {meta} not found (a model saved "
                                "by 'swarm train' has its .json next to it)")
    try:
        data = json.loads(meta.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelFileError(f"{meta} is invalid: not JSON ({err})") from err
    if not isinstance(data, dict):
        raise ModelFileError(f"{meta} is invalid: allowed a JSON object, got "
                             f"{type(data).__name__}")
    if data.get("format") != FORMAT_VERSION:
        raise ModelFileError(f"{meta}: format={data.get('format')!r} is invalid: allowed "
                             f"{FORMAT_VERSION}")
    missing = [k for k in ("config", "hparams", "timesteps") if k not in data]
    if missing:
        raise ModelFileError(f"{meta} is invalid: it has no {missing[0]!r} (allowed a sidecar "
                             "written by 'swarm train': config, hparams, timesteps)")
    timesteps = data["timesteps"]
    if isinstance(timesteps, bool) or not isinstance(timesteps, int) or timesteps < 0:
        raise ModelFileError(f"{meta}: timesteps={timesteps!r} is invalid: allowed an int >= 0")
    for key, parse in (("config", config_from_dict), ("hparams", HyperParams.from_dict)):
        try:
            if not isinstance(data[key], dict):
                raise TypeError(f"a JSON object, got {type(data[key]).__name__}")
            data[key] = parse(data[key])
        except (TypeError, ValueError, KeyError) as err:
            raise ModelFileError(f"{meta}: its {key!r} is invalid: {err}") from err
    return data


def check_model_zip(zip_path: str | Path) -> Path:
    """The path, once it is known to be a whole SB3 model archive: a zip file whose
    members read back intact and include ``MODEL_ZIP_MEMBERS``. FileNotFoundError if it
    is missing, ModelFileError (naming it and what is wrong) otherwise."""
    path = Path(zip_path)
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found")
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
            absent = [m for m in MODEL_ZIP_MEMBERS if m not in names]
            if absent:
                raise ModelFileError(f"{path} is invalid: it has no {absent[0]!r} member, so "
                                     "it is truncated or not a model saved by 'swarm train' "
                                     "(stable-baselines3)")
            broken = archive.testzip()
    except (zipfile.BadZipFile, EOFError, OSError) as err:
        raise ModelFileError(f"{path} is invalid: not a whole zip file ({err}); truncated or "
                             "not a model") from err
    if broken is not None:
        raise ModelFileError(f"{path} is invalid: its member {broken!r} is damaged (CRC "
                             "mismatch); truncated or overwritten")
    return path


def check_model_files(model_path: str | Path) -> dict[str, Any]:
    """Check a saved model's files (the .zip, its sidecar, the VecNormalize statistics the
    sidecar says it has) before any work; returns the metadata (:func:`read_metadata`)."""
    zip_path, _, norm_path = sidecar_paths(model_path)
    check_model_zip(zip_path)
    meta = read_metadata(zip_path)
    hparams: HyperParams = meta["hparams"]
    if (hparams.normalize_obs or hparams.normalize_reward) and not norm_path.is_file():
        raise FileNotFoundError(f"{zip_path}: its {norm_path} not found (the run used "
                                "VecNormalize)")
    return meta


def newest_checkpoint(run_dir: str | Path) -> Path:
    """The ``.zip`` of the complete save in a run directory with the most timesteps done:
    ``model.zip`` or ``checkpoints/step_*.zip`` (``best.zip`` is a selection, not
    progress). Saves without a readable sidecar are passed over; FileNotFoundError naming
    the folder when none is left."""
    folder = Path(run_dir)
    candidates = [folder / "model.zip", *sorted((folder / "checkpoints").glob("step_*.zip"))]
    found: list[tuple[int, float, Path]] = []
    skipped: list[str] = []
    for path in candidates:
        if not path.is_file():
            continue
        try:
            timesteps = read_metadata(path)["timesteps"]
        except (FileNotFoundError, ModelFileError) as err:
            skipped.append(str(err))
            continue
        found.append((timesteps, path.stat().st_mtime, path))
    if not found:
        why = f" ({skipped[0]})" if skipped else ""
        raise FileNotFoundError(f"{folder}: no checkpoint to resume from: neither model.zip nor "
                                f"checkpoints/step_*.zip with its .json sidecar{why}")
    return max(found)[2]


def resume_source(path: str | Path) -> Path:
    """The model .zip that ``--resume PATH`` continues from: a run directory's newest
    checkpoint (:func:`newest_checkpoint`), or the given .zip (``.zip`` optional)."""
    if Path(path).is_dir():
        return newest_checkpoint(path)
    zip_path = sidecar_paths(path)[0]
    if not zip_path.is_file():
        raise FileNotFoundError(f"resume={str(path)!r}: {zip_path} not found")
    return zip_path


def run_dir_of(path: str | Path) -> Path:
    """The run directory a model path belongs to: the folder itself, the parent of a
    ``checkpoints/step_*.zip``'s folder, else the .zip's folder."""
    path = Path(path)
    if path.is_dir():
        return path
    zip_path = sidecar_paths(path)[0]
    return zip_path.parent.parent if zip_path.parent.name == "checkpoints" else zip_path.parent
