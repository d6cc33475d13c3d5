"""A real ``swarm train`` killed (SIGKILL, then SIGINT) and resumed: nothing is lost.

One tiny run (30 agents, 16-unit network) is killed with SIGKILL once it has written a
few checkpoints and a ``best.zip``; every file it left must be whole, the newest
checkpoint no older than ``--checkpoint-every``; ``--resume RUN_DIR`` goes on from that
checkpoint, keeps every ``progress.csv`` row and lets only a better policy replace
``best.zip``. A second resume is stopped with SIGINT: it saves ``model.zip`` and exits
with one line, no traceback. Two resumes from the same checkpoint train the same weights.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from training.atomic_files import TEMP_MARK
from training.run_files import check_model_files, newest_checkpoint

REPO = Path(__file__).resolve().parents[1]
WORLD = ["--n-agents", "30", "--max-steps", "20", "--reward-spacing", "2.0"]
SMALL = ["--n-steps", "8", "--batch-size", "240", "--net-arch", "16", "--threads", "1"]
EVERY = 500
"""--checkpoint-every of the runs; a rollout is 8 steps x 2 swarms x 30 agents = 480."""
RUN = [*WORLD, *SMALL, "--seed", "3", "--checkpoint-every", str(EVERY), "--eval-every", "960",
       "--min-easterly", "-1000", "--no-progress"]
FOREVER = ["--total-timesteps", "100000000"]


def _env() -> dict[str, str]:
    path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "PYTHONPATH": path}


def start(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "swarm_env.cli", "train", *args], cwd=cwd,
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def wait_for(done, proc: subprocess.Popen, timeout: float = 240.0) -> None:
    """Poll ``done()`` until true; fails if the process ends first or time runs out."""
    deadline = time.monotonic() + timeout
    while not done():
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"training ended early ({proc.returncode}): {err[-3000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("training made no progress in time")
        time.sleep(0.05)


def checkpoints(run: Path) -> list[Path]:
    return sorted((run / "checkpoints").glob("step_*.zip"))


def progress_rows(run: Path) -> list[dict[str, str]]:
    with open(run / "progress.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def timesteps(path: Path) -> int:
    return json.loads(path.with_suffix(".json").read_text())["timesteps"]


def best_spacing(run: Path) -> float:
    return json.loads((run / "best.json").read_text())["selected_by"]["spacing_in_tolerance"]


def assert_every_file_whole(run: Path) -> None:
    """Each model under its final name loads its metadata and passes the zip check; the
    VecNormalize-free run has no .pkl; only temporary names may be partial."""
    for zip_path in [*run.glob("*.zip"), *checkpoints(run)]:
        meta = check_model_files(zip_path)
        assert meta["timesteps"] > 0, zip_path
    for meta_path in [*run.glob("*.json"), *(run / "checkpoints").glob("*.json")]:
        json.loads(meta_path.read_text())  # whole JSON


@pytest.fixture(scope="module")
def killed(tmp_path_factory) -> dict:
    """The run after SIGKILL: its directory and what it held at that moment."""
    root = tmp_path_factory.mktemp("kill")
    run = root / "run"
    proc = start(*RUN, *FOREVER, "--out", "run", cwd=root)
    wait_for(lambda: len(checkpoints(run)) >= 3 and (run / "best.json").exists(), proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    return {"root": root, "run": run, "rows": progress_rows(run),
            "best": best_spacing(run), "newest": newest_checkpoint(run)}


def test_sigkill_leaves_whole_files_and_a_recent_checkpoint(killed) -> None:
    run = killed["run"]
    assert not (run / "model.zip").exists(), "SIGKILL leaves no final model"
    assert_every_file_whole(run)
    newest = killed["newest"]
    assert newest == checkpoints(run)[-1]
    logged = max(float(r["time/total_timesteps"]) for r in killed["rows"])
    assert timesteps(newest) >= logged - EVERY, "the newest checkpoint is at most EVERY old"


def test_resume_run_dir_keeps_rows_and_best(killed) -> None:
    run, before = killed["run"], killed["rows"]
    start_steps = timesteps(killed["newest"])
    total = start_steps + 1500
    proc = start(*RUN, "--total-timesteps", str(total), "--resume", "run", cwd=killed["root"])
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]
    assert f"resuming from {Path('run') / 'checkpoints' / killed['newest'].name}" in out
    assert timesteps(run / "model.zip") >= total
    after = progress_rows(run)
    assert len(after) > len(before)
    for old, new in zip(before, after):  # every row there before, as it was
        assert {k: new[k] for k in old} == old
    resumed = [float(r["time/total_timesteps"]) for r in after[len(before):]]
    assert min(resumed) > start_steps and max(resumed) >= total
    best = best_spacing(run)
    assert best >= killed["best"], "best.zip replaced only by a better policy"
    if best != killed["best"]:
        assert json.loads((run / "best.json").read_text())["timesteps"] > start_steps
    assert not [p for p in run.rglob(f"*{TEMP_MARK}*")], "a killed run's temporaries removed"
    assert (run / "learning_curve.png").stat().st_size > 0


def test_sigint_saves_the_model_and_says_so_in_one_line(killed) -> None:
    run = killed["run"]
    newest_before = timesteps(newest_checkpoint(run))
    proc = start(*RUN, *FOREVER, "--resume", "run", cwd=killed["root"])
    wait_for(lambda: timesteps(newest_checkpoint(run)) > newest_before + EVERY, proc)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-3000:]
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "stopped by SIGINT" in lines[0] and "model.zip" in lines[0], err
    meta = json.loads((run / "model.json").read_text())
    assert meta["stopped_by"] == "SIGINT"
    assert meta["timesteps"] >= timesteps(checkpoints(run)[-1])
    assert newest_checkpoint(run) == run / "model.zip"
    assert_every_file_whole(run)
    from training.model_policy import ModelPolicy

    assert ModelPolicy(run).trained_config.n_agents == 30


def test_two_resumes_from_one_checkpoint_train_the_same_weights(killed) -> None:
    """What a resumed run reproduces exactly: the same checkpoint, seed and options give the
    same weights, to the bit (the swarms and torch are seeded from resume_seed). Each in a
    fresh process, as ``swarm train --resume`` runs."""
    import torch

    from training.model_policy import ModelPolicy

    checkpoint = checkpoints(killed["run"])[0]
    total = str(timesteps(checkpoint) + 960)
    weights = []
    for name in ("a", "b"):
        proc = start(*RUN, "--total-timesteps", total, "--eval-every", "0", "--resume",
                     str(checkpoint), "--out", name, cwd=killed["root"])
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-3000:]
        weights.append(ModelPolicy(killed["root"] / name).model.policy.state_dict())
    assert weights[0].keys() == weights[1].keys()
    for key in weights[0]:
        assert torch.equal(weights[0][key], weights[1][key]), key
