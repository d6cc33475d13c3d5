"""``swarm bench-stages``: the truncated copies of the dense kernel cut where they say, the
whole copy is the kernel, and the command's input checks."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from swarm_env import avx2, cell_grid, kernel_stages
from swarm_env.cli import main

needs_avx2 = pytest.mark.skipif(not avx2.AVX2_STEPS,
                                reason="the stages are those of the AVX2 build")


def test_every_cut_marker_is_in_the_kernel_once() -> None:
    source = kernel_stages.kernel_source()
    for name, _, edit in kernel_stages.STAGES:
        if edit is not None:
            assert source.count(edit[0]) == 1, name
    assert kernel_stages.STAGES[-1][2] is None  # the last stage is the whole kernel


def test_unknown_stages_are_refused_with_the_allowed_names() -> None:
    with pytest.raises(ValueError, match="stage='warp' is invalid: allowed one of"):
        kernel_stages.truncated_kernel("warp")
    with pytest.raises(ValueError, match=r"stages=\['warp'\] are invalid: allowed"):
        kernel_stages.measure((), ["scan", "warp"])


@pytest.fixture(scope="module")
def captured() -> tuple:
    if not avx2.AVX2_STEPS:
        pytest.skip("the stages are those of the AVX2 build")
    return kernel_stages.capture_arguments("imperfect", 300)


@needs_avx2
def test_the_whole_copy_gives_the_kernels_bits(captured: tuple) -> None:
    whole = kernel_stages.outputs_of(kernel_stages.truncated_kernel("outputs"), captured)
    real = kernel_stages.outputs_of(cell_grid.sense_dense.serial, captured)
    observers = captured[kernel_stages._position("order")]
    assert np.array_equal(whole["out"][observers].view(np.uint32),
                          real["out"][observers].view(np.uint32))
    assert np.array_equal(whole["nn_out"][observers], real["nn_out"][observers])
    assert np.array_equal(whole["adjacent"], real["adjacent"])
    assert real["out"][observers, 0].any()  # something was detected: the check compares data


@needs_avx2
def test_a_cut_copy_stops_each_observer_where_its_stage_ends(captured: tuple) -> None:
    args = list(captured)
    out, nn_out, adjacent = (args[k] for k in kernel_stages.OUTPUTS.values())
    out.fill(-7.0)
    nn_out.fill(-9)
    adjacent.fill(True)
    real = kernel_stages.outputs_of(cell_grid.sense_dense.serial, tuple(args))
    assert not real["adjacent"].all()
    after_scan = kernel_stages.outputs_of(kernel_stages.truncated_kernel("scan"), tuple(args))
    assert after_scan["adjacent"].all() and (after_scan["out"] == -7.0).all()
    after_adjacency = kernel_stages.outputs_of(kernel_stages.truncated_kernel("adjacency"),
                                               tuple(args))
    assert np.array_equal(after_adjacency["adjacent"], real["adjacent"])
    assert (after_adjacency["out"] == -7.0).all() and (after_adjacency["nn_out"] == -9).all()


@needs_avx2
def test_measure_gives_a_row_a_stage_in_the_kernels_order(captured: tuple) -> None:
    rows = kernel_stages.measure(captured, ["outputs", "scan"], rounds=1, calls=1)
    assert [row["stage"] for row in rows] == ["scan", "outputs"]
    assert rows[0]["stage_ns"] == rows[0]["cumulative_ns"] > 0
    # one round: the stage's cost is its cut's time less the previous cut's
    assert rows[1]["stage_ns"] == pytest.approx(rows[1]["cumulative_ns"]
                                                - rows[0]["cumulative_ns"])
    assert all(math.isfinite(row["stage_ns"]) for row in rows)


@needs_avx2
def test_the_command_prints_and_writes_the_figures(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "stages.json"
    assert main(["bench-stages", "--n-agents", "300", "--stages", "scan", "outputs",
                 "--rounds", "1", "--calls", "1", "--json", str(path)]) == 0
    printed = capsys.readouterr().out
    assert "N = 300 (300 observers)" in printed and "scan" in printed
    figures = json.loads(path.read_text())
    assert figures["preset"] == "imperfect"
    assert [row["stage"] for row in figures["sizes"][0]["rows"]] == ["scan", "outputs"]


@pytest.mark.parametrize("argv, message", [
    (["--preset", "warp"], "--preset='warp' is invalid: allowed one of"),
    (["--n-agents", "1"], "--n-agents=1 is invalid: allowed ints >= 2"),
    (["--rounds", "0"], "--rounds=0 is invalid: allowed ints >= 1"),
    (["--stages", "scan", "warp"], "--stages warp is invalid: allowed scan, adjacency"),
    (["--json", "/no/such/folder/stages.json"],
     "--json '/no/such/folder/stages.json' is invalid: allowed a file in an existing folder"),
])
def test_the_command_refuses_bad_arguments(argv: list[str], message: str,
                                           capsys: pytest.CaptureFixture) -> None:
    assert main(["bench-stages", *argv]) == 2
    assert message in capsys.readouterr().err
