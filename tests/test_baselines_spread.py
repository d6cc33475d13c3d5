"""``swarm spread`` and ``run_spread``, on small runs, against direct episodes."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator
from pathlib import Path

import numba
import numpy as np
import pytest

from baselines import paper_controller, run_episode, spread
from baselines.spread import COLUMNS, first_step_at_least, run_spread
from swarm_env import SwarmConfig
from swarm_env.cli import main

N, T = 40, 40
"""Agents and steps of the small runs: side 300 reaches 90 % in both seeds, 400 in one."""
SMALL = ["--n-agents", str(N), "--steps", str(T), "--quiet", "--threads", "1"]


@pytest.fixture(autouse=True)
def _restore_numba_threads() -> Iterator[None]:
    """--threads 1 changes numba's global setting: put it back."""
    threads = numba.get_num_threads()
    yield
    numba.set_num_threads(threads)


def _first_90_by_counting(steps: np.ndarray, fraction: np.ndarray, n: int) -> int | None:
    """The slow way: the first step with at least ceil(0.9 n) agents in tolerance."""
    need = math.ceil(0.9 * n)
    for t, f in zip(steps, fraction):
        if round(f * n) >= need:
            return int(t)
    return None


def test_first_step_at_least_on_hand_made_series() -> None:
    steps = np.array([0, 5, 10, 15, 20])
    assert first_step_at_least(steps, np.array([0.0, 0.5, 0.9, 0.85, 0.95])) == 10
    assert first_step_at_least(steps, np.array([0.0, 0.5, 0.89, 0.85, 0.95])) == 20
    assert first_step_at_least(steps, np.array([0.95, 0.5, 0.2, 0.1, 0.0])) == 0
    assert first_step_at_least(steps, np.array([0.0, 0.5, 0.89, 0.85, 0.8])) is None
    # 315 of 350 agents is 90 % exactly, whatever the rounding of the division.
    assert first_step_at_least(steps[:3], np.array([314, 315, 316]) / 350) == 5
    assert first_step_at_least(steps[:3], np.array([0.1, 0.6, 0.7]), threshold=0.5) == 5
    with pytest.raises(ValueError, match="shapes"):
        first_step_at_least(steps, np.zeros(4))


def test_spread_command_matches_direct_runs(tmp_path: Path,
                                            capsys: pytest.CaptureFixture) -> None:
    path, figure = tmp_path / "spread.json", tmp_path / "spread.png"
    assert main(["spread", "--sides", "300", "400", "--seeds", "0", "1", "--json", str(path),
                 "--figure", str(figure), *SMALL]) == 0
    table = capsys.readouterr().out
    document = json.loads(path.read_text())
    assert document["preset"] == "perfect"
    assert (document["n_agents"], document["steps"], document["seeds"]) == (N, T, [0, 1])
    assert document["threshold"] == 0.9
    rows = document["rows"]
    assert [r["side"] for r in rows] == [300, 400]
    step_90s = []
    for row in rows:
        assert row["seeds"] == [0, 1]
        assert set(COLUMNS) <= set(row) and set(row["std"]) == set(COLUMNS)
        assert all(len(row["per_seed"][c]) == 2 for c in COLUMNS)
        config = SwarmConfig.preset("perfect", n_agents=N, max_steps=T, side=row["side"])
        direct = [run_episode(config, paper_controller(config), s, record_every=1)
                  for s in (0, 1)]
        for c in ("efficiency", "spacing_in_tolerance", "easterly"):
            values = [getattr(d.final, c) for d in direct]
            assert row["per_seed"][c] == pytest.approx(values)
            assert row[c] == pytest.approx(np.mean(values))
            assert row["std"][c] == pytest.approx(np.std(values, ddof=1))
        expected = [_first_90_by_counting(d.series["step"], d.series["spacing_in_tolerance"], N)
                    for d in direct]
        assert row["per_seed"]["step_90"] == expected
        reached = [s for s in expected if s is not None]
        assert row["step_90_reached"] == len(reached)
        assert row["step_90"] == (pytest.approx(np.mean(reached)) if reached else None)
        step_90s += expected
        curve = row["spacing_curve"]
        assert curve["step"] == list(range(T + 1))
        series = np.stack([d.series["spacing_in_tolerance"] for d in direct])
        assert curve["mean"] == pytest.approx(series.mean(axis=0))
        assert curve["std"] == pytest.approx(series.std(axis=0, ddof=1))
    # The small runs cover both cases: a seed that reaches 90 % and one that never does.
    assert None in step_90s and any(s is not None for s in step_90s)
    for row in rows:
        assert f"| {row['side']} | 2 | {row['efficiency']:.2f} ± {row['std']['efficiency']:.2f} |" \
            in table
    if rows[1]["step_90_reached"] == 1:
        assert f"| {rows[1]['step_90']:.0f} (1/2; 1 never) |" in table
    data = figure.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000


def test_run_spread_function_rows() -> None:
    rows = run_spread([300], [1], n_agents=N, steps=T)
    (row,) = rows
    assert row["side"] == 300 and row["seeds"] == [1]
    assert all(row["std"][c] == 0.0 for c in COLUMNS)  # one seed
    config = SwarmConfig.preset("perfect", n_agents=N, max_steps=T, side=300)
    direct = run_episode(config, paper_controller(config), 1, record_every=1)
    assert row["efficiency"] == pytest.approx(direct.final.efficiency)
    assert row["spacing_curve"]["mean"] == pytest.approx(direct.series["spacing_in_tolerance"])


@pytest.fixture
def no_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any episode run fails the test: bad arguments must be refused before the first."""
    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("an episode ran before the arguments were checked")
    monkeypatch.setattr(spread, "run_episode", refuse)


@pytest.mark.parametrize("args, message", [
    (["--sides", "6"], "--sides=[6] is invalid: allowed one or more ints >= 7"),
    (["--sides", "300", "0"], "--sides=[300, 0]"),
    (["--sides", "-200"], "--sides=[-200]"),
    (["--n-seeds", "0"], "seeds=[]"),
    (["--seeds", "0", "-1"], "seeds=[0, -1]"),
    (["--n-agents", "0"], "--n-agents=0"),
    (["--steps", "0"], "--steps=0"),
    (["--threads", "0"], "--threads=0"),
    (["--json", "{tmp}/missing/s.json"], "--json={tmp}/missing/s.json is invalid (is in a"),
    (["--json", "{tmp}"], "--json={tmp} is invalid (is a folder)"),
    (["--figure", "{tmp}/missing/s.png"], "--figure={tmp}/missing/s.png is invalid"),
    (["--figure", "{tmp}/s.txt"], "allowed a file path ending in .png/.pdf/.svg"),
])
def test_spread_bad_input_refused_up_front(args: list[str], message: str, tmp_path: Path,
                                           no_episodes: None,
                                           capsys: pytest.CaptureFixture) -> None:
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    assert main(["spread", *SMALL, *args]) == 2
    err = capsys.readouterr().err
    assert message.replace("{tmp}", str(tmp_path)) in err
    assert err.startswith("swarm spread: error: ") and err.count("\n") == 1
    assert not (tmp_path / "s.json").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_spread_unwritable_folder_refused(tmp_path: Path, no_episodes: None,
                                          capsys: pytest.CaptureFixture) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert main(["spread", *SMALL, "--figure", str(locked / "s.png")]) == 2
    finally:
        locked.chmod(0o700)
    assert "is not writable" in capsys.readouterr().err


def test_run_spread_refuses_bad_sides_before_running(no_episodes: None) -> None:
    with pytest.raises(ValueError, match="--sides=\\[5\\] is invalid"):
        run_spread([5], [0], n_agents=N, steps=T)
    with pytest.raises(ValueError, match="seeds=\\[\\]"):
        run_spread([300], [], n_agents=N, steps=T)
