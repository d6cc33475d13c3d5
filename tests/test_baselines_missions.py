"""The missions' scripted baselines: their behaviours against the definitions (SPEC.md,
"Missions") on hand-built observations, and each mission's full episode through
``swarm table1 --configs`` at reduced size."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from baselines.behaviours import NO_ACTION, STAY
from baselines.layout import ObsLayout
from baselines.mission_baselines import CommandWandering, RunAndTumble, baseline_for
from swarm_env import MISSION_NAMES, Swarm, SwarmConfig, mission
from swarm_env.cli import main
from swarm_env.sensors import default_sensors

RETASK = SwarmConfig.preset("retask", n_agents=6)
PERIMETER = SwarmConfig.preset("perimeter", n_agents=6)


def layout_of(config: SwarmConfig) -> ObsLayout:
    return ObsLayout.from_columns([c for s in default_sensors(config) for c in s.columns()])


def rows(layout: ObsLayout, n: int, **columns: list[float]) -> np.ndarray:
    """(n, obs_dim) zeros with the named columns set, heading east unless given."""
    obs = np.zeros((n, layout.obs_dim), dtype=np.float32)
    obs[:, layout.heading_cos] = 1.0
    for name, values in columns.items():
        obs[:, layout.index(name)] = values
    return obs


def test_command_wandering_rounds_the_command_to_the_nearest_move() -> None:
    layout = layout_of(RETASK)
    angles = np.radians([0.0, 44.0, 46.0, 90.0, 225.0, -100.0])
    obs = rows(layout, 6, command_cos=list(np.cos(angles)), command_sin=list(np.sin(angles)))
    proposed = np.full(6, NO_ACTION)
    got = CommandWandering()(obs, layout, proposed)
    assert got.tolist() == [1, 2, 2, 3, 6, 7]  # E, NE, NE, N, SW, S
    # A layer below with an opinion is passed up unchanged.
    assert CommandWandering()(obs, layout, np.full(6, 5)).tolist() == [5] * 6


def test_run_and_tumble_against_its_definition() -> None:
    """Inside 0.26..0.30: stay; reading moving towards 0.28: keep the heading; else turn
    90 degrees left or right; the first step keeps the heading."""
    layout = layout_of(PERIMETER)
    tumble = RunAndTumble(0.28, (0.26, 0.30))
    tumble.reset(0)
    proposed = np.full(6, NO_ACTION)
    first = rows(layout, 6, chemical=[0.10, 0.50, 0.27, 0.0, 0.20, 0.40])
    assert tumble(first, layout, proposed).tolist() == [1, 1, STAY, 1, 1, 1]
    # Agents 0, 1 move towards 0.28; agent 3 stays at 0 (not towards); agent 4 moves away
    # (0.20 -> 0.10); agent 5 overshoots from 0.40 to 0.45; agent 2 still inside the band.
    second = rows(layout, 6, chemical=[0.20, 0.35, 0.29, 0.0, 0.10, 0.45])
    got = tumble(second, layout, proposed)
    assert got[:3].tolist() == [1, 1, STAY]
    for a in got[3:]:
        assert a in (3, 7)  # east turned 90 degrees: north or south
    # The turn's side is drawn at random: both appear over many agents.
    many = RunAndTumble(0.28, (0.26, 0.30))
    many.reset(1)
    far = rows(layout, 200, chemical=[0.1] * 200)
    many(far, layout, np.full(200, NO_ACTION))
    turned = many(far, layout, np.full(200, NO_ACTION))
    assert set(turned.tolist()) == {3, 7}
    assert 60 < int(np.count_nonzero(turned == 3)) < 140
    # Its memory is per row: another N is refused until reset.
    with pytest.raises(ValueError, match="full"):
        tumble(rows(layout, 3, chemical=[0.1] * 3), layout, np.full(3, NO_ACTION))


def test_baseline_for_finds_each_missions_baseline() -> None:
    for name in MISSION_NAMES:
        config = SwarmConfig.preset(name, n_agents=20)
        names = [type(b).__name__ for b in baseline_for(config).behaviours]
        expected = {"retask": "CommandWandering", "perimeter": "RunAndTumble"}.get(
            name, "Wandering")
        assert names[-1] == expected, (name, names)
        assert [type(b).__name__ for b in baseline_for(config, name).behaviours] == names
        assert mission(name).baseline_factory()(config).names == baseline_for(config).names


def test_retask_baseline_follows_each_command() -> None:
    """A lone agent (no neighbours: group formation is silent) moves along each phase's
    command: command efficiency 1."""
    config = SwarmConfig.preset("retask", n_agents=1, max_steps=30,
                                commands=((0, "E"), (10, "N"), (20, "SW")))
    swarm = Swarm(config)
    obs = swarm.reset(seed=0)
    start = swarm.positions
    controller = baseline_for(config)
    controller.reset(0)
    while not swarm.done:
        obs, *_ = swarm.step(controller(obs))
    # 10 steps east, 10 north, 10 south-west: back where it started.
    assert swarm.positions.tolist() == start.tolist()
    final = swarm.metrics()
    assert final.command_efficiency == pytest.approx(1.0)
    assert final.x_motion == 20 and final.y_motion == 20


@pytest.mark.parametrize("name", MISSION_NAMES)
def test_each_mission_through_table1(name: str, tmp_path: Path) -> None:
    """`swarm table1 --configs NAME` at reduced size runs the mission's own baseline and
    reports its metrics in the JSON and the table."""
    path = tmp_path / "t.json"
    extra = ["--set", "side=300"] if name in ("mapping", "perimeter") else []
    assert main(["table1", "--configs", name, "--n-agents", "40", "--steps", "30",
                 "--seeds", "0", "--json", str(path), "--quiet", "--threads", "1",
                 *extra]) == 0
    row = json.loads(path.read_text())["rows"][0]
    assert row["config"] == name
    for metric in SwarmConfig.preset(name).task.metrics:
        assert metric in row and math.isfinite(row[metric]) and 0.0 <= row[metric] <= 1.0
        assert len(row["per_seed"][metric]) == 1
