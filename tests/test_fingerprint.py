"""`swarm fingerprint` hashes whole rollouts and compares them with a file from another run."""

from __future__ import annotations

import json
import platform
from pathlib import Path

import pytest

from swarm_env.cli import main
from swarm_env.sensors import resolve_sensing_path, sensing_path

SMALL = ["--n-agents", "40", "--steps", "15", "--worlds", "imperfect", "perimeter"]


def test_fingerprints_repeat_and_check(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    first = tmp_path / "a.json"
    assert main(["fingerprint", *SMALL, "--json", str(first)]) == 0
    written = json.loads(first.read_text())
    assert set(written["worlds"]) == {"imperfect", "perimeter"}
    assert written["n_agents"] == 40 and written["steps"] == 15 and written["machine"]["cpu"]
    assert all(len(h) == 64 for h in written["worlds"].values())
    assert written["worlds"]["imperfect"] != written["worlds"]["perimeter"]
    capsys.readouterr()
    assert main(["fingerprint", *SMALL, "--check", str(first)]) == 0  # the same bits again
    assert capsys.readouterr().out.count("  same") == 2


def test_a_different_rollout_is_named(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "a.json"
    assert main(["fingerprint", *SMALL, "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    data["worlds"]["perimeter"] = "0" * 64
    path.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["fingerprint", *SMALL, "--check", str(path)]) == 1
    captured = capsys.readouterr()
    assert "perimeter" in captured.err and "DIFFERS" in captured.out
    assert main(["fingerprint", "--n-agents", "41", "--steps", "15", "--worlds", "imperfect",
                 "--check", str(path)]) == 0  # other settings: not compared
    assert "not in --check's file" in capsys.readouterr().out


def test_the_seed_changes_the_fingerprint(tmp_path: Path) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["fingerprint", *SMALL, "--json", str(a)]) == 0
    assert main(["fingerprint", *SMALL, "--seed", "8", "--json", str(b)]) == 0
    assert json.loads(a.read_text())["worlds"] != json.loads(b.read_text())["worlds"]


@pytest.mark.parametrize("argv,pattern", [
    (["--n-agents", "1"], "--n-agents=1 is invalid"),
    (["--steps", "0"], "--steps=0 is invalid"),
    (["--check", "/nonexistent.json"], "--check '/nonexistent.json' is invalid"),
    (["--json", "/nonexistent/dir/x.json"], "--json '/nonexistent/dir/x.json' is invalid"),
])
def test_bad_arguments_are_refused(argv: list[str], pattern: str,
                                   capsys: pytest.CaptureFixture) -> None:
    assert main(["fingerprint", *argv]) == 2
    assert pattern in capsys.readouterr().err


def test_a_file_without_fingerprints_is_refused(tmp_path: Path,
                                                capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "bad.json"
    path.write_text("[1, 2]")
    assert main(["fingerprint", *SMALL, "--check", str(path)]) == 2
    assert "no 'worlds' mapping" in capsys.readouterr().err


def test_the_project_file_is_for_the_default_settings() -> None:
    data = json.loads((Path(__file__).resolve().parents[1] / "docs" / "fingerprints.json")
                      .read_text())
    assert (data["n_agents"], data["steps"], data["seed"]) == (300, 120, 7)
    assert len(data["worlds"]) == 8 and data["machine"]["llvm_cpu"]


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc",
                    reason="the file was written with glibc's libm; another C library's exp, "
                           "cos, ... may round otherwise")
@pytest.mark.parametrize("path", ["auto", "scalar"])
def test_this_machine_gives_the_project_fingerprints(path: str, monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture) -> None:
    """Every preset's scripted rollout has the bits of docs/fingerprints.json on whatever
    CPU runs the suite (written on a znver1; the same on a znver3 and on a znver5 with
    AVX-512), with the default sensing path and with the scalar loops: the same-bits rule,
    checked on every CI machine (Linux, glibc: the bits also depend on the C library's
    libm, ``swarm_env.libm``)."""
    monkeypatch.setenv("SWARM_SENSING_PATH", path)
    assert sensing_path() == (resolve_sensing_path("auto") if path == "auto" else "scalar")
    project_file = Path(__file__).resolve().parents[1] / "docs" / "fingerprints.json"
    assert main(["fingerprint", "--check", str(project_file)]) == 0, capsys.readouterr().out
    out = capsys.readouterr().out
    assert out.count(" same") == 8, out
