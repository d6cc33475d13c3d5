"""Each behaviour on hand-built observation rows, and the observation layout."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.behaviours import (
    NO_ACTION,
    CollisionAvoidance,
    GroupFormation,
    Wandering,
    parse_direction,
)
from baselines.forces import ForceFunction
from baselines.layout import ObsLayout
from swarm_env import ACTION_NAMES, SensingConfig, Swarm, SwarmConfig

LAYOUT = ObsLayout.from_config(SwarmConfig())
A = {name: i for i, name in enumerate(ACTION_NAMES)}  # "stay": 0, "E": 1, ..., "SE": 8


def rows(*specs: dict) -> np.ndarray:
    """Observation rows from specs: neighbours [(sector, range, bearing_deg, type)],
    occupied [direction names], heading_deg."""
    obs = np.zeros((len(specs), LAYOUT.obs_dim), dtype=np.float32)
    for i, spec in enumerate(specs):
        for sector, dist, bearing_deg, kind in spec.get("neighbours", ()):
            obs[i, LAYOUT.detected[sector]] = 1
            obs[i, LAYOUT.range[sector]] = dist
            obs[i, LAYOUT.bearing[sector]] = math.radians(bearing_deg)
            obs[i, LAYOUT.type[sector]] = kind
        for name in spec.get("occupied", ()):
            obs[i, LAYOUT.occupied[A[name] - 1]] = 1
        heading = math.radians(spec.get("heading_deg", 0.0))
        obs[i, LAYOUT.heading_cos] = math.cos(heading)
        obs[i, LAYOUT.heading_sin] = math.sin(heading)
    return obs


def acts(*names: str) -> np.ndarray:
    return np.array([A[n] if n != "none" else NO_ACTION for n in names], dtype=np.int64)


# -- layout -------------------------------------------------------------------------------
def test_layout_matches_the_swarms_columns() -> None:
    for sensing in (SensingConfig(), SensingConfig(n_sectors=3, sector_width_deg=60)):
        swarm = Swarm(SwarmConfig(n_agents=5, sensing=sensing))
        layout = ObsLayout.from_columns(swarm.obs_columns)
        np.testing.assert_array_equal(layout.bearing,
                                      ObsLayout.from_config(swarm.config).bearing)
        assert layout.n_sectors == sensing.n_sectors
        assert layout.obs_dim == swarm.obs_dim
        cols = swarm.obs_columns
        assert [cols[i] for i in layout.range] == [f"sector{s}_range"
                                                   for s in range(sensing.n_sectors)]
        assert [cols[i] for i in layout.occupied] == [f"occupied_{d}" for d in ACTION_NAMES[1:]]
        assert cols[layout.heading_sin] == "heading_sin"


def test_layout_rejects_missing_columns() -> None:
    columns = list(Swarm(SwarmConfig(n_agents=2)).obs_columns)
    with pytest.raises(ValueError, match="heading_cos"):
        ObsLayout.from_columns([c for c in columns if c != "heading_cos"])
    with pytest.raises(ValueError, match="sector1_bearing"):
        ObsLayout.from_columns([c for c in columns if c != "sector1_bearing"])
    with pytest.raises(ValueError, match="occupied_NW"):
        ObsLayout.from_columns([c for c in columns if c != "occupied_NW"])
    with pytest.raises(ValueError, match=r"\(N, 30\)"):
        LAYOUT.check(np.zeros((3, 29)))


# -- collision avoidance --------------------------------------------------------------------
@pytest.mark.parametrize("intended, occupied, expected", [
    ("E", [], "E"),                             # free: keep going
    ("E", ["E"], "S"),                          # 90 degrees right of east is south
    ("E", ["E", "S"], "W"),                     # then west
    ("E", ["E", "S", "W"], "N"),                # then north: the full circle
    ("E", ["E", "S", "W", "N"], "stay"),        # all four taken: stay
    ("E", ["E", "S", "W", "N", "NE", "SE"], "stay"),
    ("N", ["N"], "E"),
    ("NE", ["NE"], "SE"),
    ("NE", ["NE", "SE", "SW"], "NW"),
    ("SW", ["SW"], "NW"),
    ("E", ["S", "W", "N", "NE"], "E"),          # only the intended cell matters when free
    ("stay", ["E", "N", "W", "S"], "stay"),     # staying never moves
])
def test_collision_avoidance_turns_right(intended: str, occupied: list[str],
                                         expected: str) -> None:
    obs = rows({"occupied": occupied})
    got = CollisionAvoidance()(obs, LAYOUT, acts(intended))
    assert ACTION_NAMES[int(got[0])] == expected


def test_collision_avoidance_variants_and_pass_through() -> None:
    obs = rows({"occupied": ["E"]}, {"occupied": ["E"]}, {})
    left = CollisionAvoidance(clockwise=False)(obs, LAYOUT, acts("E", "E", "none"))
    assert list(left) == [A["N"], A["N"], NO_ACTION]
    fine = CollisionAvoidance(turn_deg=45)(rows({"occupied": ["E", "SE"]}), LAYOUT, acts("E"))
    assert ACTION_NAMES[int(fine[0])] == "S"
    with pytest.raises(ValueError, match="turn_deg"):
        CollisionAvoidance(turn_deg=60)


def test_collision_avoidance_is_vectorised_row_by_row() -> None:
    rng = np.random.default_rng(3)
    n = 500
    obs = np.zeros((n, LAYOUT.obs_dim), dtype=np.float32)
    obs[:, LAYOUT.occupied] = rng.random((n, 8)) < 0.5
    intended = rng.integers(0, 9, size=n)
    got = CollisionAvoidance()(obs, LAYOUT, intended)
    for i in range(n):                    # the obvious per-agent version
        want = intended[i]
        if want > 0:
            k = want - 1
            for turn in range(4):
                cand = (k - 2 * turn) % 8
                if not obs[i, LAYOUT.occupied[cand]]:
                    want = cand + 1
                    break
            else:
                want = 0
        assert got[i] == want, i


# -- group formation ------------------------------------------------------------------------
def test_neutral_zone_leaves_the_lower_layers_action() -> None:
    f = ForceFunction()
    d_weak = 32.0   # |f(32)| < 5: neutral
    assert abs(float(f(d_weak))) < 5
    obs = rows({"neighbours": [(2, d_weak, 0.0, 0)]}, {}, {"neighbours": [(2, 15.0, 0.0, 0)]})
    got = GroupFormation()(obs, LAYOUT, acts("NE", "S", "NE"))
    assert got[0] == A["NE"]          # neutral zone: untouched
    assert got[1] == A["S"]           # nobody seen: untouched
    assert got[2] == A["W"]           # too close ahead (heading east): pushed west


def test_critical_force_is_strict() -> None:
    f = ForceFunction()
    # one neighbour at the distance where f = +5 exactly (attraction; 36.75 inches)
    d = (1000 - math.sqrt(1000**2 - 4 * 5 * 30000)) / (2 * 5)
    assert float(f(d)) == pytest.approx(5.0)
    obs = rows({"neighbours": [(2, d, 0.0, 0)]})
    below = GroupFormation(critical_force=float(f(d)) + 1e-3)(obs, LAYOUT, acts("N"))
    above = GroupFormation(critical_force=float(f(d)) - 1e-3)(obs, LAYOUT, acts("N"))
    assert below[0] == A["N"] and above[0] == A["E"]


@pytest.mark.parametrize("heading_deg, bearing_deg, expected", [
    (0, 0, "E"), (0, 22, "E"), (0, 23, "NE"), (0, 67, "NE"), (0, 68, "N"), (0, -67, "SE"),
    (0, -68, "S"), (90, 0, "N"), (90, -90, "E"), (180, 44, "SW"), (180, 68, "S"), (45, 0, "NE"),
    (315, -45, "S"), (270, 112, "E"),
])
def test_force_direction_rounds_to_the_nearest_move(heading_deg: float, bearing_deg: float,
                                                     expected: str) -> None:
    # One far neighbour (attraction > 5): move towards it, world direction = heading + bearing.
    obs = rows({"neighbours": [(2, 60.0, bearing_deg, 0)], "heading_deg": heading_deg})
    got = GroupFormation()(obs, LAYOUT, acts("stay"))
    assert ACTION_NAMES[int(got[0])] == expected


def test_forces_add_as_vectors() -> None:
    # Two repelling neighbours at 45 and -45 degrees ahead: the sum points west.
    obs = rows({"neighbours": [(1, 15.0, -45.0, 0), (3, 15.0, 45.0, 0)]})
    assert GroupFormation()(obs, LAYOUT, acts("E"))[0] == A["W"]
    # Equal and opposite pulls cancel: neutral zone despite strong single forces.
    obs = rows({"neighbours": [(0, 60.0, -90.0, 0), (4, 60.0, 90.0, 0)]})
    assert GroupFormation()(obs, LAYOUT, acts("E"))[0] == A["E"]


def test_per_type_force_functions() -> None:
    # A neighbour 20 inches ahead: the paper's function repels (f(20) = -25); a type-1
    # function with equilibrium 10 attracts there (f(20) = -10 + 20 = 10).
    attract = ForceFunction(c1=4000, a1=2, c2=400, a2=1)          # equilibrium 10, f(20) = 10
    assert float(attract(20.0)) > 5
    obs = rows({"neighbours": [(2, 20.0, 0.0, 1)]}, {"neighbours": [(2, 20.0, 0.0, 0)]})
    got = GroupFormation({0: ForceFunction(), 1: attract})(obs, LAYOUT, acts("N", "N"))
    assert list(got) == [A["E"], A["W"]]
    ignore_type1 = GroupFormation({0: ForceFunction()})(obs, LAYOUT, acts("N", "N"))
    assert list(ignore_type1) == [A["N"], A["W"]]


def test_critical_force_validation() -> None:
    for bad in (-1, float("inf"), "5", None):
        with pytest.raises(ValueError, match="critical_force"):
            GroupFormation(critical_force=bad)  # type: ignore[arg-type]


# -- wandering ------------------------------------------------------------------------------
def test_wandering_fills_in_only_where_nobody_decided() -> None:
    obs = rows({}, {}, {})
    got = Wandering()(obs, LAYOUT, acts("none", "S", "stay"))
    assert list(got) == [A["E"], A["S"], A["stay"]]
    assert list(Wandering("NW")(obs, LAYOUT, acts("none", "none", "none"))) == [A["NW"]] * 3
    assert list(Wandering(7)(obs, LAYOUT, acts("none", "none", "none"))) == [7] * 3


def test_random_walk_is_seeded_and_uses_all_moves() -> None:
    obs = np.zeros((4000, LAYOUT.obs_dim), dtype=np.float32)
    none = np.full(4000, NO_ACTION, dtype=np.int64)
    walk = Wandering("random")
    walk.reset(7)
    first = walk(obs, LAYOUT, none)
    walk.reset(7)
    again = walk(obs, LAYOUT, none)
    walk.reset(8)
    other = walk(obs, LAYOUT, none)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    counts = np.bincount(first, minlength=9)
    assert counts[0] == 0 and np.all(counts[1:] > 350)


def test_direction_validation() -> None:
    assert parse_direction("e") == 1 and parse_direction("SE") == 8
    for bad in ("stay", "up", 0, 9, True, 1.0):
        with pytest.raises(ValueError, match="direction"):
            Wandering(bad)  # type: ignore[arg-type]
