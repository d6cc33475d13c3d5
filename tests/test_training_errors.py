"""Bad command-line input to `swarm train` / `swarm compare` gets one clear line, exit 2."""

from __future__ import annotations

import pytest

from swarm_env.cli import main
from training.hparams import HyperParams

WORLD = ["--n-agents", "20", "--max-steps", "10"]


@pytest.mark.parametrize("argv,pattern", [
    (["train", *WORLD, "--total-timesteps", "0"], "total_timesteps=0 is invalid"),
    (["train", *WORLD, "--seed", "-3"], "seed=-3 is invalid"),
    (["train", *WORLD, "--checkpoint-every", "-5"], "checkpoint_every=-5 is invalid"),
    (["train", *WORLD, "--resume", "no/such/run"], "resume='no/such/run'"),
    (["train", *WORLD, "--out", "/proc/x"], "--out '/proc/x' is invalid: the folder cannot"),
    (["train", *WORLD, "--reward-spacing", "1e300"], "spacing=1e+300 is invalid"),
    (["compare", *WORLD, "--model", "/nonexistent.zip"], "/nonexistent.zip not found"),
    (["compare", *WORLD, "--json", "/proc/x/c.json"], "--json '/proc/x/c.json' is invalid"),
    (["train", *WORLD, "--batch-size", "1"], "batch_size=1 is invalid"),
    (["compare", *WORLD, "--threads", "0"], "--threads=0 is invalid"),
    (["compare", *WORLD, "--policies", "math:pi"], "math.pi is a float"),
])
def test_bad_input_is_one_clear_line(argv: list[str], pattern: str, tmp_path,
                                     capsys: pytest.CaptureFixture, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    printed = capsys.readouterr()
    assert pattern in printed.out + printed.err
    assert not list(tmp_path.iterdir()), "nothing written for a refused command"


def test_batch_size_needs_two() -> None:
    with pytest.raises(ValueError, match="batch_size"):
        HyperParams(batch_size=1)
