"""``swarm table1`` and ``swarm figures`` through the CLI, on small runs."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numba
import numpy as np
import pytest

from baselines import paper_controller, run_episode
from baselines.cli_common import parse_sets, parse_value
from baselines.table1 import COLUMNS, PAPER_TABLE1
from swarm_env import SwarmConfig
from swarm_env.cli import main
from swarm_env.config import PAPER_RUNS

SMALL = ["--n-agents", "30", "--steps", "15", "--quiet", "--threads", "1"]


@pytest.fixture(autouse=True)
def _restore_numba_threads() -> Iterator[None]:
    """--threads 1 (fast on a busy machine) changes numba's global setting: put it back."""
    threads = numba.get_num_threads()
    yield
    numba.set_num_threads(threads)


def test_table1_json_schema_and_means(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "t.json"
    assert main(["table1", "--seeds", "0", "3", "--set", "side=100", "--json", str(path),
                 *SMALL]) == 0
    table = capsys.readouterr().out
    rows = json.loads(path.read_text())["rows"]
    assert [r["config"] for r in rows] == ["perfect", "death", "imperfect", "death+imperfect"]
    for r in rows:
        assert r["seeds"] == [0, 3]
        assert set(COLUMNS) <= set(r) and set(r["std"]) == set(COLUMNS)
        assert all(isinstance(r[c], float) for c in COLUMNS)
    # Each number is the mean over the seeds of the runs themselves.
    config = SwarmConfig.preset("death", n_agents=30, max_steps=15, side=100)
    finals = [run_episode(config, paper_controller(config), s).final for s in (0, 3)]
    death = rows[1]
    for c in COLUMNS:
        assert death[c] == pytest.approx(np.mean([getattr(m, c) for m in finals]))
        assert death["std"][c] == pytest.approx(np.std([getattr(m, c) for m in finals], ddof=1))
        assert death["per_seed"][c] == pytest.approx([getattr(m, c) for m in finals])
    # The printed table carries our rows and the paper's.
    for name in PAPER_RUNS:
        assert f"| {name} (ours) | 2 |" in table
        assert f"| {name} (paper) |" in table
    assert f"{PAPER_TABLE1['imperfect']['easterly']:.1f}" in table
    assert f"{death['easterly']:.1f} ± {death['std']['easterly']:.1f}" in table


def test_table1_json_to_stdout(capsys: pytest.CaptureFixture) -> None:
    assert main(["table1", "--n-seeds", "1", "--configs", "imperfect", "--json", "-",
                 *SMALL]) == 0
    captured = capsys.readouterr()
    document = json.loads(captured.out)
    assert [r["config"] for r in document["rows"]] == ["imperfect"]
    assert document["rows"][0]["seeds"] == [0]
    assert "| imperfect (ours) | 1 |" in captured.err


@pytest.mark.parametrize("args, message", [
    (["--set", "bogus=1"], "unknown configuration field 'bogus'"),
    (["--set", "max_range=-5"], "max_range=-5"),
    (["--set", "n_agents=5"], "use --n-agents"),
    (["--set", "side"], "FIELD=VALUE"),
    (["--seeds", "-1"], "seeds=[-1]"),
    (["--n-seeds", "0"], "seeds=[]"),
    (["--threads", "0"], "--threads=0"),
    (["--set", "max_range=1e19"], "max_range=1e+19 is invalid: allowed a number in (0, 2**30]"),
    (["--json", "/nonexistent/dir/x.json"], "its folder '/nonexistent/dir' does not exist"),
    (["--json", "/proc/x.json"], "--json '/proc/x.json' is invalid: it cannot be written"),
])
def test_table1_bad_input(args: list[str], message: str, capsys: pytest.CaptureFixture) -> None:
    assert main(["table1", *SMALL, *args]) == 2
    assert message in capsys.readouterr().err


def test_set_values_are_parsed() -> None:
    assert parse_value("60") == 60 and parse_value("2.5") == 2.5
    assert parse_value("true") is True and parse_value("None") is None
    assert parse_value("(800, 600)") == (800, 600) and parse_value("[1, 2]") == (1, 2)
    assert parse_value("line") == "line"
    assert parse_sets(["kind=line", "mean-detection-range=60"]) == {
        "kind": "line", "mean_detection_range": 60}


def _png_pixels(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        assert im.format == "PNG"
        return np.asarray(im.convert("L"))


def test_figures_writes_the_pngs_and_the_animation(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "figs"
    assert main(["figures", "--out", str(out), "--n-agents", "40", "--steps", "10",
                 "--set", "side=150", "--frame-every", "5", "--record-every", "2",
                 "--quiet", "--threads", "1"]) == 0
    listed = capsys.readouterr().out.split()
    expected = ["fig3_initial_dispersion.png", "fig4_force_function.png", "fig5_perfect.png",
                "fig6_death.png", "fig7_imperfect.png", "fig8_death_imperfect.png",
                "motion_over_time.png", "animation_perfect.gif"]
    assert [Path(p).name for p in listed] == expected
    for name in expected[:-1]:
        pixels = _png_pixels(out / name)
        assert pixels.shape[0] > 200 and pixels.std() > 5   # drawn, not blank
    from PIL import Image

    with Image.open(out / "animation_perfect.gif") as gif:
        assert gif.n_frames == 3                             # steps 0, 5, 10


def test_figures_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["figures", "--out", str(tmp_path), "--frame-every", "0", *SMALL]) == 2
    assert "--frame-every=0" in capsys.readouterr().err


@pytest.mark.parametrize("out", ["/proc/x", "/proc/x/y"])
def test_figures_refuses_an_out_folder_it_cannot_make(out: str,
                                                     capsys: pytest.CaptureFixture) -> None:
    assert main(["figures", "--out", out, *SMALL]) == 2
    err = capsys.readouterr().err
    assert f"--out {out!r} is invalid: the folder cannot be made" in err, err
