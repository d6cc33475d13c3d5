"""Bad model files given to ``swarm compare --model`` and ``swarm train --resume``: one
clear line naming the file and what is wrong, exit 2, before any episode or training."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
import torch

from swarm_env import SwarmConfig
from swarm_env.cli import main
from training.callbacks import save_model
from training.hparams import HyperParams
from training.train import make_env, make_model

N = 20
WORLD = ["--n-agents", str(N), "--max-steps", "10"]
HPARAMS = HyperParams(n_steps=8, batch_size=80, n_swarms=1, net_arch="16", stagger=False,
                      normalize_obs=True)
TRAIN = [*WORLD, "--n-steps", "8", "--batch-size", "80", "--n-swarms", "1", "--net-arch",
         "16", "--no-stagger", "--normalize-obs", "--total-timesteps", "100000", "--eval-every", "0",
         "--checkpoint-every", "0", "--no-progress"]


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    """A real saved model (.zip + .json + .vecnormalize.pkl)."""
    torch.set_num_threads(1)
    config = SwarmConfig.preset("imperfect", n_agents=N, max_steps=10)
    model = make_model(make_env(config, HPARAMS, seed=0), HPARAMS, seed=0)
    model.learn(8 * N)
    return save_model(model, tmp_path_factory.mktemp("good") / "model.zip", config, HPARAMS)


def _copy(good: Path, folder: Path) -> Path:
    for suffix in (".zip", ".json", ".vecnormalize.pkl"):
        shutil.copy(good.with_name("model" + suffix), folder / ("model" + suffix))
    return folder / "model.zip"


def random_zip_minimal_sidecar(good: Path, folder: Path) -> tuple[Path, str]:
    path = folder / "model.zip"
    path.write_bytes(os.urandom(4096))
    (folder / "model.json").write_text(json.dumps({"format": 1}))
    return path, "model.zip is invalid: not a whole zip file"


def random_zip_real_sidecar(good: Path, folder: Path) -> tuple[Path, str]:
    path = _copy(good, folder)
    path.write_bytes(os.urandom(4096))
    return path, "model.zip is invalid: not a whole zip file"


def truncated_zip(good: Path, folder: Path) -> tuple[Path, str]:
    path = _copy(good, folder)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path, "model.zip is invalid"  # not a zip, or (torch's inner archives) no 'data'


def zip_without_sidecar(good: Path, folder: Path) -> tuple[Path, str]:
    path = _copy(good, folder)
    (folder / "model.json").unlink()
    return path, "model.json not found"


def real_zip_minimal_sidecar(good: Path, folder: Path) -> tuple[Path, str]:
    path = _copy(good, folder)
    (folder / "model.json").write_text(json.dumps({"format": 1}))
    return path, "model.json is invalid: it has no 'config'"


def sidecar_not_json(good: Path, folder: Path) -> tuple[Path, str]:
    path = _copy(good, folder)
    (folder / "model.json").write_text('{"format": 1, "config": {')
    return path, "model.json is invalid: not JSON"


def sidecar_bad_config(good: Path, folder: Path) -> tuple[Path, str]:
    path = _copy(good, folder)
    meta = json.loads((folder / "model.json").read_text())
    meta["config"]["n_agents"] = -4
    (folder / "model.json").write_text(json.dumps(meta))
    return path, "its 'config' is invalid: n_agents=-4 is invalid"


def zip_of_something_else(good: Path, folder: Path) -> tuple[Path, str]:
    import zipfile

    path = _copy(good, folder)
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("notes.txt", "not a model")
    return path, "it has no 'data' member, so it is truncated or not a model"


def damaged_member(good: Path, folder: Path) -> tuple[Path, str]:
    path = _copy(good, folder)
    data = bytearray(path.read_bytes())
    at = data.find(b"PK\x03\x04")  # the first member's bytes, past its local header
    data[at + 100] ^= 0xFF
    path.write_bytes(bytes(data))
    return path, "model.zip is invalid"


def no_vecnormalize(good: Path, folder: Path) -> tuple[Path, str]:
    path = _copy(good, folder)
    (folder / "model.vecnormalize.pkl").unlink()
    return path, "model.vecnormalize.pkl not found"


BAD_FILES: list[Callable[[Path, Path], tuple[Path, str]]] = [
    random_zip_minimal_sidecar, random_zip_real_sidecar, real_zip_minimal_sidecar,
    truncated_zip, zip_without_sidecar,
    sidecar_not_json, sidecar_bad_config, zip_of_something_else, damaged_member,
    no_vecnormalize,
]


def _one_line(printed: pytest.CaptureFixture, fragment: str, path: Path) -> None:
    captured = printed.readouterr()
    text = (captured.out + captured.err).strip()
    assert len(text.splitlines()) == 1, text
    assert fragment in text and str(path.parent) in text, text
    assert "Traceback" not in text


@pytest.mark.parametrize("make_bad", BAD_FILES, ids=lambda f: f.__name__)
def test_compare_refuses_a_bad_model_before_any_episode(make_bad, good: Path, tmp_path: Path,
                                                         capsys, monkeypatch) -> None:
    from training import evaluation

    def no_episodes(*args, **kwargs):
        raise AssertionError("an episode ran before the model was checked")

    monkeypatch.setattr(evaluation, "run_policy", no_episodes)
    monkeypatch.setattr("training.compare.run_policy", no_episodes)
    path, fragment = make_bad(good, tmp_path)
    assert main(["compare", *WORLD, "--seeds", "1", "--no-figure", "--model", str(path)]) == 2
    _one_line(capsys, fragment, path)


@pytest.mark.parametrize("make_bad", BAD_FILES, ids=lambda f: f.__name__)
def test_resume_refuses_a_bad_checkpoint_before_training(make_bad, good: Path, tmp_path: Path,
                                                          capsys, monkeypatch) -> None:
    import training.train as train_module

    def no_training(*args, **kwargs):
        raise AssertionError("training started before the checkpoint was checked")

    monkeypatch.setattr(train_module, "train", no_training)
    path, fragment = make_bad(good, tmp_path)
    assert main(["train", *TRAIN, "--out", str(tmp_path / "out"), "--resume", str(path)]) == 2
    _one_line(capsys, fragment, path)


def test_resume_run_dir_without_a_complete_checkpoint(good: Path, tmp_path: Path,
                                                      capsys) -> None:
    """A run directory whose only model lost its sidecar: the message names the folder
    and the missing sidecar."""
    path, _ = zip_without_sidecar(good, tmp_path)
    assert main(["train", *TRAIN, "--resume", str(tmp_path)]) == 2
    _one_line(capsys, "no checkpoint to resume from", path)


def test_compare_refuses_a_missing_model_at_once(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["compare", *WORLD, "--model", str(tmp_path / "nonexistent.zip")]) == 2
    _one_line(capsys, "nonexistent.zip not found", tmp_path / "x")
    assert not list(tmp_path.iterdir()), "nothing written (no runs/ folder either)"


@pytest.mark.parametrize("flag,path,fragment", [
    ("--json", "/proc/x/y.json", "cannot be made"),
    ("--figure", "/proc/x.png", "cannot be written"),
])
def test_compare_refuses_an_output_it_cannot_write(flag: str, path: str, fragment: str,
                                                   capsys) -> None:
    assert main(["compare", *WORLD, "--seeds", "1", "--policies", "east", flag, path]) == 2
    text = capsys.readouterr().out.strip()
    assert len(text.splitlines()) == 1 and flag in text and fragment in text, text
