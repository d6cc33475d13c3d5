"""The CI smoke test: ``swarm train`` in a subprocess (a few thousand steps), resume,
checkpoints, logs, then ``swarm compare`` on the saved model."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

WORLD = ["--n-agents", "30", "--max-steps", "20"]
SMALL = ["--n-steps", "8", "--batch-size", "240", "--net-arch", "16", "--threads", "1"]


REPO = Path(__file__).resolve().parents[1]


def swarm(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    # PYTHONPATH: the repository's packages, whatever state an editable install is in.
    path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "PYTHONPATH": path}
    return subprocess.run([sys.executable, "-m", "swarm_env.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300, check=False)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("train")
    done = swarm("train", *WORLD, *SMALL, "--total-timesteps", "3000", "--seed", "1",
                 "--out", "run", "--checkpoint-every", "1000", "--eval-every", "1500",
                 "--no-progress", "--reward-spacing", "2.0", "--min-easterly", "-100",
                 "--eval-seeds", "3", cwd=root)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "agent-samples/s" in done.stdout and "validation episodes" in done.stdout
    return root / "run"


def test_train_writes_model_logs_and_checkpoints(run_dir):
    meta = json.loads((run_dir / "model.json").read_text())
    assert meta["timesteps"] >= 3000
    assert meta["config"]["n_agents"] == 30 and meta["config"]["rewards"]["spacing"] == 2.0
    assert meta["hparams"]["n_steps"] == 8
    assert len(list((run_dir / "checkpoints").glob("step_*.zip"))) >= 2
    rows = list(csv.DictReader((run_dir / "progress.csv").open()))
    assert rows and "time/agent_samples_per_s" in rows[-1]
    assert any(r.get("swarm/spacing_in_tolerance") for r in rows), "swarm metrics logged"
    evals = [r for r in rows if r.get("eval/spacing_in_tolerance")]
    assert len(evals) >= 2, "held-out evaluations every 1500 steps and at the end"
    assert float(evals[-1]["time/total_timesteps"]) >= 3000
    assert list(run_dir.glob("events.out.tfevents.*")), "TensorBoard events written"
    assert (run_dir / "learning_curve.png").stat().st_size > 0
    assert (run_dir / "learning_curve_minutes.png").stat().st_size > 0
    best = json.loads((run_dir / "best.json").read_text())
    assert best["selected_by"]["seeds"] == [999_999, 999_998, 999_997]
    assert best["timesteps"] <= meta["timesteps"]


def test_resume_continues_to_the_total(run_dir):
    checkpoint = min((run_dir / "checkpoints").glob("step_*.zip"))
    done = swarm("train", *WORLD, *SMALL, "--total-timesteps", "4000", "--seed", "1",
                 "--out", str(run_dir.parent / "resumed"), "--resume", str(checkpoint),
                 "--checkpoint-every", "0", "--no-progress", cwd=run_dir.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    meta = json.loads((run_dir.parent / "resumed" / "model.json").read_text())
    assert 4000 <= meta["timesteps"] < 4000 + 2 * 8 * 30


def test_compare_on_the_saved_model(run_dir):
    out = run_dir.parent
    done = swarm("compare", "--policies", "east", "random", "--model", str(run_dir),
                 *WORLD, "--seeds", "3", "4", "--json", "cmp.json", "--figure", "cmp.png",
                 cwd=out)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "| model:run |" in done.stdout
    data = json.loads((out / "cmp.json").read_text())
    table = data["presets"]["imperfect"]
    assert set(table) == {"east", "random", "model:run"}
    assert len(table["east"]["easterly"]["values"]) == 2
    assert table["east"]["efficiency"]["mean"] == pytest.approx(1.0, abs=0.05)
    assert (out / "cmp.png").stat().st_size > 0


def test_bad_flags_are_refused_with_the_field_name(tmp_path):
    done = swarm("train", *WORLD, "--n-swarms", "0", "--total-timesteps", "10", cwd=tmp_path)
    assert done.returncode == 2 and "n_swarms=0" in done.stdout
    done = swarm("compare", "--policies", "nosuch", "--no-figure", *WORLD, cwd=tmp_path)
    assert done.returncode == 2 and "nosuch" in done.stdout


def test_bad_selection_is_refused_before_training(tmp_path):
    done = swarm("train", *WORLD, "--select-by", "cohesion", "--total-timesteps", "10",
                 cwd=tmp_path)
    assert done.returncode == 2 and "--select-by='cohesion' is invalid" in done.stdout
    assert not (tmp_path / "runs").exists()
    done = swarm("train", *WORLD, "--min-easterly", "far", cwd=tmp_path)
    assert done.returncode == 2 and "'far' is invalid" in done.stderr


def test_set_changes_the_world_trained_on_and_refuses_what_it_cannot():
    from swarm_env.cli import build_parser
    from training.train import config_from_args

    parse = build_parser().parse_args
    config = config_from_args(parse(["train", "--set", "side=280", "--set",
                                     "mean_detection_range=60"]))
    assert config.dispersion.side == 280 and config.sensing.mean_detection_range == 60
    for item, message in [("n_agents=5", "use --n-agents"), ("max_steps=5", "use --max-steps"),
                          ("residual_decay=0.9", "option of the scripted controller"),
                          ("coverage=1", "use --reward-coverage"),
                          ("nosuch=1", "unknown configuration field 'nosuch'"),
                          ("side", "FIELD=VALUE")]:
        with pytest.raises(ValueError, match=message):
            config_from_args(parse(["train", "--set", item]))


def test_coverage_tracking_stays_on_where_the_mission_metric_needs_it():
    from swarm_env.cli import build_parser
    from training.train import config_from_args

    parse = build_parser().parse_args
    assert not config_from_args(parse(["train"])).track_coverage
    assert config_from_args(parse(["train", "--reward-coverage", "0.1"])).track_coverage
    assert config_from_args(parse(["train", "--preset", "mapping"])).track_coverage


def test_eval_seeds_count_down_from_999999_and_bad_counts_are_refused(tmp_path):
    from training.callbacks import EVAL_SEEDS, eval_seeds

    assert eval_seeds(3) == (999_999, 999_998, 999_997) and EVAL_SEEDS == eval_seeds(2)
    assert not set(eval_seeds(64)) & set(range(1000, 1005)), "never a test seed"
    done = swarm("train", *WORLD, "--eval-seeds", "0", "--total-timesteps", "10", cwd=tmp_path)
    assert done.returncode == 2 and "--eval-seeds=0 is invalid: allowed an int in 1..64" \
        in done.stdout
    assert not (tmp_path / "runs").exists()
