"""`swarm bench` prints and writes its figures; bad arguments are refused (no timing asserted)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from swarm_env import bench
from swarm_env.cli import main
from swarm_env.sensors import SENSING_PATHS, resolve_sensing_path, sensing_path

_RUNNABLE = set()
for _path in SENSING_PATHS:
    try:
        _RUNNABLE.add(resolve_sensing_path(_path))
    except ValueError:
        pass


@pytest.mark.parametrize("n, repeats, want", [
    (350, 3, (100, 342)),  # 11,428 steps: chunks of 100 (a fresh episode each)
    (2_000, 3, (100, 60)),
    (10_000, 1, (100, 24)),  # 400 steps: a quarter a chunk, at least 24 chunks
    (100_000, 3, (10, 24)),  # 40 steps: chunks of 10, not 8 chunks of 40 (a shaky median)
    (1_000_000, 3, (1, 24)),  # 4 steps: chunks of one step
])
def test_pair_rounds_split_large_n_into_many_short_chunks(n: int, repeats: int,
                                                          want: tuple[int, int]) -> None:
    """A pair runs ``repeats`` times ``measure``'s steps in chunks of at most 100 steps and a
    quarter of those steps, and at least ``MIN_PAIR_ROUNDS`` (24) chunks."""
    assert bench.MIN_PAIR_ROUNDS == 24
    assert bench._pair_rounds(n, 4e6, 3, repeats) == want


def test_bench_writes_every_figure(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    environ = dict(os.environ)
    out = tmp_path / "bench.json"
    assert main(["bench", "--sizes", "40", "120", "--agent-steps", "400", "--min-steps", "2",
                 "--threads", "1", "--repeats", "2", "--presets", "imperfect", "retask",
                 "--json", str(out)]) == 0
    written = json.loads(out.read_text())
    rows = written["rows"]
    assert written["repeats"] == 2 and all(r["repeats"] == 2 for r in rows)
    assert [(r["preset"], r["n_agents"]) for r in rows] == [
        ("imperfect", 40), ("imperfect", 120), ("retask", 40), ("retask", 120)]
    for row in rows:
        assert row["track_coverage"], "the presets come with coverage on"
        for key in ("swarm_step_agent_steps_per_s", "coverage_off_agent_steps_per_s",
                    "scripted_agent_steps_per_s", "parallel_env_agent_steps_per_s",
                    "peak_rss_mib", "step_s"):
            assert row[key] > 0, key
        assert row["coverage_share"] < 1.0
        # measured as a pair in a process of its own, in alternating chunks from fresh episodes
        assert (row["coverage_pair_chunk_steps"], row["coverage_pair_chunks"]) == (
            bench._pair_rounds(row["n_agents"], 400, 2, 2))
        assert row["coverage_off_agent_steps_per_s"] == pytest.approx(
            row["swarm_step_agent_steps_per_s"] / (1.0 - row["coverage_share"]))
        assert row["coverage_pair_on_agent_steps_per_s"] > 0
    # the drop square keeps the paper's density: 400 sqrt(N / 350)
    assert [r["side"] for r in rows[:2]] == [135, 234]
    assert written["machine"]["cpu"] and written["machine"]["threads"] == 1
    assert dict(os.environ) == environ, "bench must leave this process's environment alone"
    printed = capsys.readouterr().out
    assert "Swarm.step" in printed and "coverage off" in printed and " 120 " in printed
    assert written["machine"]["cpu"] in printed.splitlines()[0]
    assert "MAgent2" not in printed
    assert {r["sensing_path"] for r in rows} == {sensing_path()}


def test_bench_times_each_sensing_path_asked(tmp_path: Path) -> None:
    """--sensing-path runs each path in its own rows (the scalar loops run on any CPU)."""
    out = tmp_path / "paths.json"
    assert main(["bench", "--sizes", "50", "--agent-steps", "200", "--min-steps", "2",
                 "--threads", "1", "--skip", "scripted", "parallel_env", "coverage_off",
                 "--sensing-path", "scalar", "auto", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["sensing_path"] for r in rows] == ["scalar", sensing_path()]


def test_bench_relative_to_times_each_preset_against_the_base_in_pairs(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "relative.json"
    assert main(["bench", "--sizes", "60", "--agent-steps", "300", "--min-steps", "2",
                 "--threads", "1", "--skip", "scripted", "parallel_env", "coverage_off",
                 "--presets", "perfect", "perimeter", "--relative-to", "perfect",
                 "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert "step_ratio" not in rows[0], "the base is not timed against itself"
    row = rows[1]
    assert row["relative_to"] == "perfect" and row["step_ratio"] > 0
    assert (row["relative_chunk_steps"], row["relative_chunks"]) == (1, bench.MIN_PAIR_ROUNDS)
    printed = capsys.readouterr().out
    assert "x perfect" in printed.splitlines()[1]
    assert f"{row['step_ratio']:.3f}" in printed.splitlines()[3]


def test_bench_against_magent2(capsys: pytest.CaptureFixture) -> None:
    """With MAgent2 installed its raw world and battle_v4 env are timed beside ours; without
    it, the error says how to install it."""
    from swarm_env import bench_magent2

    argv = ["bench", "--sizes", "60", "--agent-steps", "300", "--min-steps", "2", "--threads",
            "1", "--skip", "scripted", "coverage_off", "--against", "magent2", "--json", "-"]
    if not bench_magent2.available():
        assert main(argv) == 2
        assert bench_magent2.INSTALL in capsys.readouterr().err
        return
    assert main(argv) == 0
    printed = capsys.readouterr().out
    row = json.loads(printed[printed.index("{"):])["rows"][0]
    assert row["magent2_agents"] == 60 and row["magent2_raw_agent_steps_per_s"] > 0
    assert row["magent2_parallel_env_agent_steps_per_s"] > 0
    assert "MAgent2 raw" in printed and "battle_v4 env" in printed
    # each of our figures paired with MAgent2's, alternating chunks in a process of its own
    for key in ("paired_x_magent2_raw", "paired_x_battle_v4_env"):
        assert row[key] > 0 and row[f"{key}_chunks"] >= bench.MIN_PAIR_ROUNDS
        assert row[f"{key}_chunk_steps"] >= 1
    header, line = printed.splitlines()[1], printed.splitlines()[2]
    assert "x raw, paired" in header and "x env, paired" in header
    assert f"{row['paired_x_magent2_raw']:.3f}" in line
    assert f"{row['paired_x_battle_v4_env']:.3f}" in line


class _FakeClock:
    """A clock that each step of its steppers moves on by that stepper's cost; ``calls``
    names the stepper of every step, in order."""

    def __init__(self) -> None:
        self.now = 0.0
        self.calls: list[str] = []

    def __call__(self) -> float:
        return self.now

    def stepper(self, name: str, cost: float, agents: int):
        def step() -> int:
            self.calls.append(name)
            self.now += cost
            return agents
        return step


def test_alternate_runs_the_steppers_in_turn_and_times_each_chunk() -> None:
    """With a clock that each step moves on by its own cost, the chunks' seconds per
    agent-step are exact, and so is the ratio a pair reports."""
    from swarm_env.bench import EPISODE_STEPS, alternate

    clock = _FakeClock()
    calls = clock.calls
    resets: list[int] = []
    ours, theirs = clock.stepper("ours", 2.0, 10), clock.stepper("theirs", 3.0, 5)
    mine, other = alternate([ours, theirs], [lambda: resets.append(len(calls)), None], 40, 5,
                            clock=clock)
    np.testing.assert_array_equal(mine, np.full(5, 0.2))
    np.testing.assert_array_equal(other, np.full(5, 0.6))
    assert np.median(other / mine) == pytest.approx(3.0)
    blocks = [calls[k] for k in range(0, len(calls), 40)]
    assert blocks == ["ours", "theirs", "theirs", "ours", "ours", "theirs", "theirs", "ours",
                      "ours", "theirs"]
    # ours resets before a chunk that would take it past EPISODE_STEPS (100) steps since
    # the last: before its 3rd and 5th chunks (theirs has no reset)
    assert EPISODE_STEPS == 100 and resets == [160, 320]


def test_alternate_takes_a_chunk_for_each_stepper() -> None:
    """Chunks of their own (a big world's few steps beside a small one's many): each chunk
    has its own length, and each stepper resets by its own steps."""
    from swarm_env.bench import alternate

    clock = _FakeClock()
    calls = clock.calls
    resets: list[tuple[str, int]] = []
    big, small = clock.stepper("big", 50.0, 1000), clock.stepper("small", 1.0, 20)
    at_big, at_small = alternate(
        [big, small], [lambda: resets.append(("big", len(calls))),
                       lambda: resets.append(("small", len(calls)))], [2, 60], 4,
        clock=clock)
    np.testing.assert_array_equal(at_big, np.full(4, 0.05))
    np.testing.assert_array_equal(at_small, np.full(4, 0.05))
    # rounds in the order big, small / small, big / big, small / small, big
    assert calls == (["big"] * 2 + ["small"] * 120 + ["big"] * 4 + ["small"] * 120
                     + ["big"] * 2)
    # small resets before each chunk that would take it past 100 steps (its 2nd, 3rd and
    # 4th); big's 8 steps never do
    assert resets == [("small", 62), ("small", 126), ("small", 186)]


def test_bench_relative_size_times_each_n_against_n0_in_pairs(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture
                                                              ) -> None:
    out = tmp_path / "sizes.json"
    assert main(["bench", "--sizes", "300", "600", "--relative-size", "300", "--agent-steps",
                 "3000", "--min-steps", "2", "--threads", "1", "--skip", "scripted",
                 "parallel_env", "coverage_off", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert "size_ratio" not in rows[0], "N0 is not timed against itself"
    assert rows[1]["relative_size"] == 300 and rows[1]["size_ratio"] > 0
    # each pair's chunks hold the same agent-steps: a quarter of each N's measured steps
    assert rows[1]["size_chunk_steps"] == [1, 2] and rows[1]["size_chunks"] >= 24
    printed = capsys.readouterr().out
    assert "x 300 speed" in printed.splitlines()[1]
    assert f"{rows[1]['size_ratio']:.3f}" in printed.splitlines()[3]


@pytest.mark.parametrize("argv,pattern", [
    (["--threads", "0"], "--threads=0 is invalid"),
    (["--sizes", "0"], "--sizes 0 is invalid"),
    (["--sizes", "100000000"], "--sizes 100000000 is invalid: n_agents"),
    (["--json", "/nonexistent/dir/x.json"], "--json '/nonexistent/dir/x.json' is invalid"),
    (["--agent-steps", "-1"], "--agent-steps=-1.0 is invalid"),
    (["--repeats", "0"], "--repeats=0 is invalid"),
    (["--relative-to", "plane"], None),
    (["--relative-size", "0"], "--relative-size 0 is invalid: n_agents"),
    (["--sensing-path", "avx512"], None),  # its steps were removed
    *([(["--sensing-path", "avx2"],
        "--sensing-path avx2: SWARM_SENSING_PATH='avx2' is invalid here")]
      if "avx2" not in _RUNNABLE else []),
])
def test_bench_refuses_bad_arguments(argv: list[str], pattern: str | None,
                                     capsys: pytest.CaptureFixture) -> None:
    if pattern is None:  # argparse's own refusal, naming the allowed choices
        with pytest.raises(SystemExit) as exit_:
            main(["bench", *argv])
        assert exit_.value.code == 2
        err = capsys.readouterr().err
        assert f"invalid choice: '{argv[1]}'" in err and "choose from" in err
        return
    assert main(["bench", *argv]) == 2
    assert pattern in capsys.readouterr().err


def test_the_round_trip_holds_the_latest_step_as_an_rl_loop_does(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """``obs, rewards, ... = env.step(actions)`` keeps the previous step's dicts alive until
    the new ones return (so our env alternates two sets of per-agent objects): the bench's
    round trip holds them the same way, from the reset on, and lets go once replaced."""
    import weakref

    from swarm_env import bench, pettingzoo_env

    class Result:
        pass

    alive_at_step: list[bool] = []

    class FakeEnv:
        def __init__(self) -> None:
            self.agents = ["a", "b"]
            self.last: weakref.ref | None = None

        def _new(self) -> Result:
            result = Result()
            self.last = weakref.ref(result)
            return result

        def reset(self, seed: int | None = None) -> Result:
            return self._new()

        def step(self, actions: dict) -> Result:
            assert set(actions) == {"a", "b"}
            alive_at_step.append(self.last is not None and self.last() is not None)
            return self._new()

    fake = FakeEnv()
    monkeypatch.setattr(pettingzoo_env, "parallel_env", lambda config: fake)
    step, reset = bench.env_round_trip(None, 2)
    assert step() == 2 and step() == 2
    reset()
    first_of_episode = fake.last
    assert step() == 2
    assert alive_at_step == [True, True, True]
    assert first_of_episode() is None  # the reset's result, replaced, is let go
