"""The missions (SPEC.md, "Missions"): full episodes at reduced size, and their metrics on
hand-built cases computed by hand."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import reference as ref

from swarm_env import Swarm, SwarmConfig
from swarm_env.layers import Plume

pytestmark = pytest.mark.usefixtures("one_numba_thread")

REDUCED = {
    "obstacles": {"n_agents": 80, "max_steps": 150},
    "retask": {"n_agents": 60},  # the full 750 steps: all three commands
    "perimeter": {"n_agents": 40, "max_steps": 200},
    "mapping": {"n_agents": 200, "side": 450, "max_steps": 60},
}
FRACTIONS = ("spacing_in_tolerance", "cohesion", "on_contour", "contour_coverage",
             "mapped_fraction")
MISSION_METRICS = {
    "obstacles": ("cohesion",),
    "retask": ("command_efficiency",),
    "perimeter": ("on_contour", "contour_coverage"),
    "mapping": ("mapped_fraction",),
}

# The perimeter: one plume at (800, 100), sigma 300, a = 1; the contour c = 0.28.
CENTRE = (800.0, 100.0)
R_STAR = 300.0 * math.sqrt(2.0 * math.log(1.0 / 0.28))


@pytest.mark.parametrize("name", list(REDUCED))
def test_mission_runs_a_full_episode(name: str) -> None:
    cfg = SwarmConfig.preset(name, **REDUCED[name])
    swarm = Swarm(cfg)
    obs = swarm.reset(seed=2)
    rng = np.random.default_rng(2)
    steps = 0
    while not swarm.done:
        obs, rewards, *_ = swarm.step(rng.integers(0, 9, swarm.n_agents))
        steps += 1
        assert np.isfinite(obs).all() and np.isfinite(rewards).all()
    assert steps == cfg.max_steps
    m = swarm.metrics()
    for metric in MISSION_METRICS[name]:
        value = getattr(m, metric)
        assert isinstance(value, float) and math.isfinite(value), metric
    for field in FRACTIONS:
        value = getattr(m, field)
        if field in MISSION_METRICS[name] or field == "spacing_in_tolerance":
            assert 0.0 <= value <= 1.0, (field, value)
        else:
            assert value is None, field  # only the mission's own metrics are computed
    if name == "retask":
        assert -1.0 <= m.command_efficiency <= 1.0
    if name == "obstacles":
        assert m.blocked_moves > 0
    if name == "perimeter":
        assert obs.shape[1] == 31 and swarm.obs_columns[-1] == "chemical"


# -- cohesion -----------------------------------------------------------------------------------
def cohesion_of(positions) -> float:
    cfg = SwarmConfig(n_agents=len(positions), max_steps=2).replace(metrics=("cohesion",))
    swarm = Swarm(cfg)
    swarm.reset(seed=0, options={"positions": positions})
    return swarm.metrics().cohesion


def test_cohesion_of_separated_clusters() -> None:
    """Agents are linked within 60 inches (inclusive), groups are connected components."""
    far = [[1000, 0], [1000, 50]]
    assert cohesion_of([[0, 0], [60, 0], [120, 0], [181, 0], *far]) == 3 / 6
    assert cohesion_of([[0, 0], [60, 0], [120, 0], [180, 0], *far]) == 4 / 6
    assert cohesion_of([[0, 0], [36, 48], [72, 96], *far]) == 3 / 5  # diagonal links of 60
    assert cohesion_of([[0, 0], [36, 49], *far]) == 2 / 4
    assert cohesion_of([[0, 0]]) == 1.0
    assert cohesion_of([[100 * k, 0] for k in range(5)]) == 1 / 5
    # Two clusters of 10 and 7 agents, 500 inches apart.
    a = [[3 * k, 0] for k in range(10)]
    b = [[500 + 3 * k, 500] for k in range(7)]
    assert cohesion_of(a + b) == 10 / 17


# -- command efficiency -------------------------------------------------------------------------
def command_efficiency_of(commands, action: int | list[int], steps: int,
                          arena=None, positions=None) -> float:
    n = 1 if isinstance(action, int) else len(action)
    positions = positions if positions is not None else [[500 * k + 50, 50] for k in range(n)]
    cfg = SwarmConfig(n_agents=n, max_steps=steps, arena=arena).replace(
        commands=commands, metrics=("command_efficiency",))
    swarm = Swarm(cfg)
    swarm.reset(seed=0, options={"positions": positions})
    for _ in range(steps):
        swarm.step(np.full(n, action) if isinstance(action, int) else np.array(action))
    return swarm.metrics().command_efficiency


def test_command_efficiency_by_hand() -> None:
    east = ((0, "E"),)
    assert command_efficiency_of(east, 1, 10) == 1.0  # straight along the command
    assert command_efficiency_of(east, 5, 10) == -1.0  # straight against it
    assert command_efficiency_of(east, 3, 10) == 0.0  # across it
    assert command_efficiency_of(east, 2, 10) == pytest.approx(1 / math.sqrt(2))  # diagonal
    assert command_efficiency_of(east, 0, 10) == 0.0  # never moved
    assert command_efficiency_of(east, [1, 0], 10) == 0.5  # the mean over agents
    assert command_efficiency_of(((0, "SW"),), 6, 10) == pytest.approx(1.0)
    assert command_efficiency_of(((0, 90.0),), 3, 10) == pytest.approx(1.0)
    # Phases: east for steps 0..4, north from step 5.
    phases = ((0, "E"), (5, "N"))
    assert command_efficiency_of(phases, 1, 10) == 0.5
    assert command_efficiency_of(phases, 2, 10) == pytest.approx(1 / math.sqrt(2))
    assert command_efficiency_of(phases, 3, 10) == 0.5
    # Blocked moves are no path: an agent against the east wall moving east scores 0, and
    # one that moves once then is blocked scores 1.
    arena = (10, 10)
    assert command_efficiency_of(east, 1, 5, arena, [[9, 5]]) == 0.0
    assert command_efficiency_of(east, 1, 5, arena, [[8, 5]]) == 1.0


# -- the perimeter's metrics ----------------------------------------------------------------------
def perimeter_metrics(positions) -> tuple[float, float]:
    cfg = SwarmConfig.preset("perimeter", n_agents=len(positions), max_steps=5)
    swarm = Swarm(cfg)
    swarm.reset(seed=0, options={"positions": positions})
    m = swarm.metrics()
    return m.on_contour, m.contour_coverage


def on_circle(radius: float, degrees) -> list[list[int]]:
    """Distinct cells nearest the points of the circle around CENTRE at these angles."""
    out: list[list[int]] = []
    for d in degrees:
        a = math.radians(d)
        cell = [round(CENTRE[0] + radius * math.cos(a)), round(CENTRE[1] + radius * math.sin(a))]
        if cell not in out:
            out.append(cell)
    return out


def coverage_by_hand(positions, band: float = 15.0) -> float:
    """Fraction of the 360 contour points (one a degree) within ``band`` of some agent."""
    hits = 0
    for d in range(360):
        a = math.radians(d)
        px, py = CENTRE[0] + R_STAR * math.cos(a), CENTRE[1] + R_STAR * math.sin(a)
        hits += any(math.hypot(px - x, py - y) <= band for x, y in positions)
    return hits / 360


def test_contour_radius_is_about_479() -> None:
    assert R_STAR == pytest.approx(479.0, abs=0.5)


def test_agents_on_the_contour() -> None:
    positions = on_circle(R_STAR, range(360))
    assert perimeter_metrics(positions) == (1.0, 1.0)
    half = on_circle(R_STAR, range(0, 180, 3))
    on, coverage = perimeter_metrics(half)
    assert on == 1.0
    assert coverage == coverage_by_hand(half)
    assert 0.49 < coverage < 0.52  # degrees -1..178: agents from 0 to 177, 3 apart


def test_agents_far_from_the_contour() -> None:
    for radius in (R_STAR + 40, R_STAR - 40, 50.0):
        assert perimeter_metrics(on_circle(radius, range(0, 360, 10))) == (0.0, 0.0)


def test_the_contour_band_edges() -> None:
    """Agents due east of the plume at distance d: on the contour iff |d - r*| <= 15."""
    for d in (463, 464, 493, 494):
        on, coverage = perimeter_metrics([[800 + d, 100]])
        assert on == (1.0 if abs(d - R_STAR) <= 15 else 0.0), d
        assert coverage == coverage_by_hand([[800 + d, 100]])
    # One agent exactly on the contour at 0 degrees covers the points within 15 inches:
    # an arc of 2 asin(7.5 / r*) each side, i.e. degrees -1..1 (3 points).
    assert perimeter_metrics([[800 + 479, 100]]) == (1.0, 3 / 360)


# -- the mapping metric -------------------------------------------------------------------------
def test_mapped_fraction_rises_as_agents_sweep() -> None:
    """A line of 13 agents 15 inches apart sweeps east across one plume (sigma 30 at
    (150, 0): contaminated within 30 sqrt(2 ln 20) ~ 73 inches): the mapped fraction is 0
    before the plume, never falls, equals a count by hand, and reaches 1 past it."""
    positions = [[0, 15 * k] for k in range(-6, 7)]
    box = (0, -100, 300, 100)
    cfg = SwarmConfig.preset("mapping", n_agents=len(positions), max_steps=260).replace(
        plume_field=None, plumes=(Plume(150.0, 0.0, 30.0),), mapping_box=box,
        imperfect=False)
    swarm = Swarm(cfg)
    swarm.reset(seed=0, options={"positions": positions})
    plumes = [(150.0, 0.0, 30.0, 1.0)]
    contaminated = {(cx, cy) for cx in range(box[0], box[2] + 1)
                    for cy in range(box[1], box[3] + 1)
                    if ref.concentration(cx, cy, plumes) >= 0.05}
    assert 12000 < len(contaminated) < 18000  # ~ pi 73^2
    fractions = [swarm.metrics().mapped_fraction]
    assert fractions[0] == 0.0
    visited = {tuple(p) for p in positions}
    for t in range(1, 261):
        *_, info = swarm.step(np.ones(len(positions), np.int64))  # all east
        assert info["moved"].all()
        visited |= {tuple(p) for p in swarm.positions.tolist()}
        fractions.append(swarm.metrics().mapped_fraction)
        if t in (100, 150, 200):
            swept = ref.covered_cells(visited, 15.0)
            assert fractions[-1] == len(contaminated & swept) / len(contaminated), t
    assert (np.diff(fractions) >= 0).all()
    assert 0.0 < fractions[120] < fractions[150] < 1.0
    assert fractions[-1] == 1.0


def test_command_sensor_reports_the_command_in_force() -> None:
    """The observation after step t carries the command in force at step t (the next
    move's), as (cos, sin), the same for every agent."""
    cfg = SwarmConfig(n_agents=3, max_steps=8).replace(
        sensors=("heading", "command"), commands=((0, "E"), (3, "N"), (5, "SW")))
    swarm = Swarm(cfg)
    assert swarm.obs_columns[-2:] == ("command_cos", "command_sin")
    obs = swarm.reset(seed=0)
    seen = [obs[:, -2:]]
    while not swarm.done:
        seen.append(swarm.step(np.zeros(3, np.int64))[0][:, -2:])
    for t, rows in enumerate(seen):
        degrees = 0.0 if t < 3 else 90.0 if t < 5 else 225.0
        want = np.float32([math.cos(math.radians(degrees)), math.sin(math.radians(degrees))])
        assert (rows == want).all(), t


def test_set_command_changes_the_mission_while_it_runs() -> None:
    """An operator's command mid-episode replaces the schedule from that step: the command
    sensor reports it from the next observation, the metric counts it from the next step,
    a snapshot carries it; bad directions and worlds without commands are refused."""
    from baselines.mission_baselines import baseline_for

    config = SwarmConfig.preset("retask", n_agents=1, max_steps=20,
                                commands=((0, "E"), (15, "S")))
    swarm = Swarm(config)
    obs = swarm.reset(seed=0)
    controller = baseline_for(config)
    controller.reset(0)
    start = swarm.positions
    for _ in range(5):
        obs, *_ = swarm.step(controller(obs))
    with pytest.raises(ValueError, match="direction='up' is invalid"):
        swarm.set_command("up")
    swarm.set_command("N")
    assert swarm.command() == pytest.approx((0.0, 1.0))
    obs, *_ = swarm.step(controller(obs))  # acted on the old observation: one more step east
    cols = [swarm.obs_columns.index("command_cos"), swarm.obs_columns.index("command_sin")]
    assert obs[0, cols] == pytest.approx([0.0, 1.0], abs=1e-7)
    snap = swarm.snapshot()
    while not swarm.done:
        obs, *_ = swarm.step(controller(obs))
    # 6 steps east, then 14 north: the schedule's "S" at step 15 was replaced.
    assert (swarm.positions - start).tolist() == [[6, 14]]
    assert swarm.metrics().command_efficiency == pytest.approx(19 / 20)
    again = Swarm(config)
    again.reset(seed=0)
    again.restore(snap)
    assert again.command() == pytest.approx((0.0, 1.0))
    with pytest.raises(ValueError, match="no operator commands"):
        plain = Swarm(SwarmConfig(n_agents=3))
        plain.reset(seed=0)
        plain.set_command("N")


@pytest.mark.parametrize("name", ["perfect", "death+imperfect", "obstacles", "perimeter",
                                  "mapping"])
@pytest.mark.parametrize("n", [10, 2_000, 100_000])
def test_a_preset_keeps_its_density_at_any_size(name: str, n: int) -> None:
    """Asked for n agents, a preset's drop square scales to keep the mission's density
    (the paper's: 400 x sqrt(N / 350)), unless the side or the dispersion is given."""
    base = SwarmConfig.preset(name)
    config = SwarmConfig.preset(name, n_agents=n)
    density = base.n_agents / base.dispersion.side ** 2
    assert config.dispersion.side == round(base.dispersion.side * math.sqrt(n / base.n_agents))
    assert config.n_agents / config.dispersion.side ** 2 == pytest.approx(density, rel=0.05)
    assert SwarmConfig.preset(name, n_agents=n, side=333).dispersion.side == 333
    given = dataclasses.replace(base.dispersion, side=77)
    assert SwarmConfig.preset(name, n_agents=n, dispersion=given).dispersion.side == 77
    assert SwarmConfig.preset(name, max_steps=5).dispersion.side == base.dispersion.side


def test_paper_density_side_at_2000_agents() -> None:
    assert SwarmConfig.preset("imperfect", n_agents=2000).dispersion.side == 956  # 400 sqrt(40/7)


def test_episodes_compute_mission_metrics_at_the_ends_only() -> None:
    """run_episode's intermediate rows skip the mission metrics (None), which can cost a pass
    over the whole map; the first and last rows have them, and Swarm.metrics(mission=False)
    leaves every other field as it is."""
    from baselines import paper_controller, run_episode

    cfg = SwarmConfig.preset("mapping", n_agents=60, side=200, max_steps=20)
    result = run_episode(cfg, paper_controller(cfg), seed=3, record_every=5)
    mapped = result.series["mapped_fraction"]
    assert mapped[0] is not None and mapped[-1] is not None
    assert all(v is None for v in mapped[1:-1]) and len(mapped) == 5
    assert result.final.mapped_fraction == mapped[-1]
    swarm = Swarm(cfg)
    swarm.reset(seed=3)
    full, light = swarm.metrics(), swarm.metrics(mission=False)
    assert light.mapped_fraction is None and full.mapped_fraction is not None
    assert dataclasses.replace(light, mapped_fraction=full.mapped_fraction) == full
