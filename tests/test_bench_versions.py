"""``swarm bench-versions``: a commit taken out as a package of its own, the two versions'
bits compared, the pair timed, and the command's input checks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import swarm_env
from swarm_env import bench_versions
from swarm_env.cli import main


@pytest.fixture(scope="module")
def root() -> Path:
    try:
        return bench_versions.project_root()
    except ValueError as err:  # an installed copy: no history to take versions from
        pytest.skip(str(err))


def test_the_package_is_renamed_where_it_is_a_name_and_nowhere_else() -> None:
    text = ("from swarm_env import libm\nfrom swarm_env.config import SwarmConfig\n"
            "import swarm_env\nPACKAGES = (\"swarm_env\", \"baselines\")\n"
            "x = swarm_env_other + my_swarm_env\n")
    assert bench_versions.rewrite_imports(text, "swarm_env_abc") == (
        "from swarm_env_abc import libm\nfrom swarm_env_abc.config import SwarmConfig\n"
        "import swarm_env_abc\nPACKAGES = (\"swarm_env_abc\", \"baselines\")\n"
        "x = swarm_env_other + my_swarm_env\n")


def test_a_copy_outside_a_checkout_or_inside_another_has_no_history(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    installed = tmp_path / "site-packages" / "swarm_env"
    installed.mkdir(parents=True)
    monkeypatch.setattr(bench_versions, "__file__", str(installed / "bench_versions.py"))
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))
    with pytest.raises(ValueError, match="is not in a git checkout"):
        bench_versions.project_root()
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    with pytest.raises(ValueError, match="is not at the top of the git checkout"):
        bench_versions.project_root()


def test_a_revision_that_names_no_commit_is_refused_with_the_option(root: Path) -> None:
    for rev in ("no-such-branch-xyz", "", "--all"):
        with pytest.raises(ValueError, match=r"--head .* is invalid: allowed a commit"):
            bench_versions.resolve_commit(rev, root, "--head")
    head = bench_versions.resolve_commit("HEAD", root)
    assert len(head) == 40 and int(head, 16) >= 0


@pytest.fixture(scope="module")
def head_copy(root: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple:
    commit = bench_versions.resolve_commit("HEAD", root)
    cache = tmp_path_factory.mktemp("versions")
    folder = bench_versions.take_out(commit, root, cache)
    name = bench_versions.version_name(commit)
    package = bench_versions.import_version(folder, name)
    yield commit, cache, folder, package
    sys.path.remove(str(folder))


def test_a_taken_out_commit_is_a_package_of_its_own(head_copy: tuple) -> None:
    commit, _, folder, package = head_copy
    assert package.__name__ == f"swarm_env_{commit[:12]}"
    assert Path(package.__file__).parent == folder / package.__name__
    assert package.Swarm is not swarm_env.Swarm
    # its absolute imports (features.py's) were rewritten: it uses its own modules
    features = sys.modules.get(f"{package.__name__}.features") or __import__(
        f"{package.__name__}.features", fromlist=["x"])
    assert features.SwarmConfig is package.SwarmConfig
    assert not any(line.startswith(("from swarm_env ", "from swarm_env.", "import swarm_env\n"))
                   for path in folder.rglob("*.py") for line in path.read_text().splitlines())


def test_a_commit_taken_out_once_is_reused(root: Path, head_copy: tuple) -> None:
    commit, cache, folder, _ = head_copy
    marker = folder / "reused.txt"
    marker.write_text("kept")
    assert bench_versions.take_out(commit, root, cache) == folder
    assert marker.read_text() == "kept"  # not taken out again (which would replace it)
    assert [p.name for p in cache.iterdir()] == [commit]  # no staging folder left behind


def test_same_bits_tells_two_worlds_apart() -> None:
    make = bench_versions.stepper
    _, _, imperfect = make(swarm_env, "imperfect", 80)
    _, _, again = make(swarm_env, "imperfect", 80)
    _, _, perfect = make(swarm_env, "perfect", 80)
    assert bench_versions.same_bits((imperfect, again), 80)
    assert not bench_versions.same_bits((imperfect, perfect), 80)


def test_the_head_commit_against_the_working_tree(root: Path, head_copy: tuple, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture) -> None:
    _, cache, _, _ = head_copy
    monkeypatch.setenv(bench_versions.CACHE_ENV, str(cache))
    path = tmp_path / "versions.json"
    assert main(["bench-versions", "--base", "HEAD", "--sizes", "60", "--rounds", "3",
                 "--agent-steps", "900", "--threads", "1", "--json", str(path)]) == 0
    document = json.loads(path.read_text())
    (row,) = document["rows"]
    assert row["n_agents"] == 60 and row["rounds"] == 3 and row["chunk_steps"] == 5
    assert row["head_over_base"] > 0 and row["base_s_per_step"] > 0
    low, high = row["quartiles"]
    assert low <= row["head_over_base"] <= high
    assert document["base"].endswith("(HEAD)") and document["machine"]["threads"] == 1
    out = capsys.readouterr().out
    assert "head/base" in out and "imperfect" in out
    assert row["same_bits"] == out.splitlines()[-1].endswith(" yes")
    clean = subprocess.run(["git", "-C", str(root), "diff", "--quiet", "HEAD", "--",
                            "swarm_env"], check=False).returncode == 0
    if clean:  # the working tree's swarm_env is HEAD's: the same bits
        assert row["same_bits"]


@pytest.mark.parametrize("argv, message", [
    (["--rounds", "0"], "--rounds=0 is invalid: allowed an int >= 1"),
    (["--sizes", "0"], "--sizes 0 is invalid: allowed ints >= 1"),
    (["--threads", "0"], "--threads=0 is invalid: allowed 1.."),
    (["--agent-steps", "0"], "--agent-steps=0.0 is invalid: allowed a number > 0"),
    (["--json", "/no/such/folder/x.json"], "--json '/no/such/folder/x.json' is invalid"),
    (["--base", "nope-xyz"], "--base 'nope-xyz' is invalid: allowed a commit"),
])
def test_bad_arguments_are_refused_before_anything_is_timed(
        root: Path, argv: list[str], message: str, capsys: pytest.CaptureFixture) -> None:
    args = ["bench-versions", "--base", "HEAD", *argv]
    if "--base" in argv:
        args = ["bench-versions", *argv]
    assert main(args) == 2
    captured = capsys.readouterr()
    assert message in captured.err
    assert captured.out == ""


def test_chunks_fit_the_agent_steps_between_one_step_and_an_episode() -> None:
    assert bench_versions.chunk_steps(2000, 4e6, 21) == 95
    assert bench_versions.chunk_steps(1_000_000, 4e6, 21) == 1
    assert bench_versions.chunk_steps(10, 4e6, 21) == 100
    assert bench_versions.chunk_steps(1, 1.0, 1) == 1
