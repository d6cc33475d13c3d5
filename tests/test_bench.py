"""`swarm bench` prints and writes its figures; bad arguments are refused (no timing asserted)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from swarm_env.cli import main


def test_bench_writes_every_figure(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    environ = dict(os.environ)
    out = tmp_path / "bench.json"
    assert main(["bench", "--sizes", "40", "120", "--agent-steps", "400", "--min-steps", "2",
                 "--threads", "1", "--repeats", "2", "--json", str(out)]) == 0
    written = json.loads(out.read_text())
    rows = written["rows"]
    assert written["repeats"] == 2 and all(r["repeats"] == 2 for r in rows)
    assert [r["n_agents"] for r in rows] == [40, 120]
    for row in rows:
        for key in ("swarm_step_agent_steps_per_s", "scripted_agent_steps_per_s",
                    "parallel_env_agent_steps_per_s", "peak_rss_mib", "step_s"):
            assert row[key] > 0, key
    assert dict(os.environ) == environ, "bench must leave this process's environment alone"
    printed = capsys.readouterr().out
    assert "Swarm.step" in printed and "\n      120 " in printed


@pytest.mark.parametrize("argv,pattern", [
    (["--threads", "0"], "--threads=0 is invalid"),
    (["--sizes", "0"], "--sizes 0 is invalid"),
    (["--agent-steps", "-1"], "--agent-steps=-1.0 is invalid"),
    (["--repeats", "0"], "--repeats=0 is invalid"),
])
def test_bench_refuses_bad_arguments(argv: list[str], pattern: str,
                                     capsys: pytest.CaptureFixture) -> None:
    assert main(["bench", *argv]) == 2
    assert pattern in capsys.readouterr().err
