"""The run directory's files: atomic writes, the appending progress log, the newest
checkpoint, best.zip's row on resume, and the signal handler (no training here)."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

from swarm_env import SwarmConfig
from training.atomic_files import TEMP_MARK, remove_stale_temps, write_files, write_text
from training.callbacks import EVAL_SEEDS, LOGGED_METRICS, previous_best
from training.curves import read_curve
from training.hparams import HyperParams
from training.interrupt import StopOnSignal
from training.progress_log import AppendingCSVOutputFormat
from training.run_files import newest_checkpoint, run_dir_of, write_metadata

CONFIG = SwarmConfig.preset("perfect", n_agents=4)


def test_write_files_leaves_the_old_files_when_a_write_fails(tmp_path: Path) -> None:
    first, second = tmp_path / "a.zip", tmp_path / "a.json"
    write_files({first: b"old zip", second: b"old json"})
    with pytest.raises(TypeError):
        write_files({first: b"new zip", second: None})  # type: ignore[dict-item]
    assert first.read_bytes() == b"old zip" and second.read_bytes() == b"old json"
    assert not list(tmp_path.glob(f".*{TEMP_MARK}*")), "temporaries removed"


def test_written_files_get_the_mode_open_gives(tmp_path: Path) -> None:
    # mkstemp makes its files 0600; a run's model must be as readable as any file written
    # with open() under the same umask (a shared machine, a shipped pretrained policy).
    mask = os.umask(0o027)
    try:
        write_text(tmp_path / "model.json", "{}")
        with open(tmp_path / "plain.json", "w") as handle:
            handle.write("{}")
    finally:
        os.umask(mask)
    assert (tmp_path / "model.json").stat().st_mode & 0o777 == 0o640
    assert ((tmp_path / "model.json").stat().st_mode & 0o777
            == (tmp_path / "plain.json").stat().st_mode & 0o777)


def test_remove_stale_temps_only_removes_temporaries(tmp_path: Path) -> None:
    write_text(tmp_path / "keep.json", "{}")
    stale = tmp_path / f".model.zip{TEMP_MARK}abc"
    stale.write_bytes(b"half")
    assert remove_stale_temps(tmp_path) == [stale]
    assert [p.name for p in tmp_path.iterdir()] == ["keep.json"]


def _log(path: Path, append: bool, rows: list[dict]) -> None:
    out = AppendingCSVOutputFormat(path, append=append)
    for row in rows:
        out.write(row, {}, 0)
    out.close()


def test_progress_log_appends_on_resume_and_drops_a_half_written_line(tmp_path: Path) -> None:
    path = tmp_path / "progress.csv"
    _log(path, False, [{"time/total_timesteps": 100, "a": 1}, {"time/total_timesteps": 200,
                                                               "a": 2}])
    with open(path, "a") as handle:
        handle.write("300,3")  # killed in the middle of a row: no newline
    _log(path, True, [{"time/total_timesteps": 150, "a": 5, "eval/b": 0.5}])
    lines = path.read_text().splitlines()
    assert lines == ["a,time/total_timesteps,eval/b", "1,100,", "2,200,", "5,150,0.5"]
    _log(path, False, [{"time/total_timesteps": 1, "a": 0}])  # a new run starts afresh
    assert path.read_text().splitlines() == ["a,time/total_timesteps", "0,1"]


def test_learning_curve_follows_the_resumed_run(tmp_path: Path) -> None:
    path = tmp_path / "progress.csv"
    key = "swarm/spacing_in_tolerance"
    rows = [{"time/total_timesteps": t, key: v}
            for t, v in ((100, 0.1), (200, 0.2), (300, 0.3), (200, 0.25), (400, 0.4))]
    _log(path, False, rows)
    curve = read_curve(path)
    assert curve["time/total_timesteps"].tolist() == [100, 200, 400]
    assert curve[key].tolist() == [0.1, 0.25, 0.4]


def _save(path: Path, timesteps: int, **extra) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"zip")  # the file's content does not matter to the search
    write_metadata(path, CONFIG, HyperParams(), timesteps, extra)
    return path


def test_newest_checkpoint_is_the_complete_save_with_most_timesteps(tmp_path: Path) -> None:
    _save(tmp_path / "checkpoints" / "step_00000000500.zip", 500)
    newest = _save(tmp_path / "checkpoints" / "step_00000001000.zip", 1000)
    _save(tmp_path / "model.zip", 800)
    (tmp_path / "checkpoints" / "step_00000001500.zip").write_bytes(b"no sidecar")
    _save(tmp_path / "best.zip", 5000)  # a selection, not progress
    assert newest_checkpoint(tmp_path) == newest
    _save(tmp_path / "model.zip", 1200, stopped_by="SIGINT")
    assert newest_checkpoint(tmp_path) == tmp_path / "model.zip"
    assert run_dir_of(newest) == tmp_path and run_dir_of(tmp_path / "best.zip") == tmp_path


def test_newest_checkpoint_names_the_folder_when_there_is_none(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="no checkpoint to resume from"):
        newest_checkpoint(tmp_path)


def _row(spacing: float, easterly: float = 500.0) -> dict:
    return {"timesteps": 960.0, **{m: 0.0 for m in LOGGED_METRICS},
            "spacing_in_tolerance": spacing, "easterly": easterly}


def test_previous_best_restores_the_row_to_beat(tmp_path: Path) -> None:
    best = tmp_path / "best.zip"
    assert previous_best(best) is None
    _save(best, 960, selected_by={"seeds": list(EVAL_SEEDS), "min_easterly": 300.0,
                                  **_row(0.25)})
    assert previous_best(best, EVAL_SEEDS, 300.0)["spacing_in_tolerance"] == 0.25
    assert previous_best(best, (1, 2), 300.0) is None, "chosen on other seeds"
    assert previous_best(best, EVAL_SEEDS, 600.0) is None, "no longer qualifies"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_the_first_signal_is_recorded_the_second_interrupts(sig: signal.Signals) -> None:
    before = signal.getsignal(sig)
    with StopOnSignal() as stop:
        os.kill(os.getpid(), sig)
        assert stop.received == sig.name
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), sig)
    assert signal.getsignal(sig) is before, "the previous handler is back"


def test_metadata_is_json_with_the_timesteps(tmp_path: Path) -> None:
    meta = write_metadata(tmp_path / "m.zip", CONFIG, HyperParams(), 7)
    assert json.loads(meta.read_text())["timesteps"] == 7
