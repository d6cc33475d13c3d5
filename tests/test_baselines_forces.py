"""Force functions: values, equilibrium, validation, per-type fields, the net force."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from baselines.forces import ForceField, ForceFunction, net_force
from baselines.layout import ObsLayout
from swarm_env import SwarmConfig

LAYOUT = ObsLayout.from_config(SwarmConfig())


def test_paper_values() -> None:
    f = ForceFunction()
    assert (f.c1, f.a1, f.c2, f.a2) == (30000, 2, 1000, 1)
    d = np.array([10.0, 20.0, 30.0, 60.0, 100.0])
    expected = -30000 / d**2 + 1000 / d
    np.testing.assert_allclose(f(d), expected)
    assert f(10.0) == pytest.approx(-200.0)
    assert f(60.0) == pytest.approx(1000 / 60 - 30000 / 3600)


def test_equilibrium_is_thirty_and_the_sign_changes_there() -> None:
    f = ForceFunction()
    assert f.equilibrium == pytest.approx(30.0)
    assert f(29.9) < 0 < f(30.1)
    assert abs(float(f(f.equilibrium))) < 1e-9


@given(c1=st.floats(1, 1e5), c2=st.floats(1, 1e4), a2=st.floats(0.2, 3),
       gap=st.floats(0.2, 3))
def test_equilibrium_formula_is_a_root(c1: float, c2: float, a2: float, gap: float) -> None:
    f = ForceFunction(c1=c1, a1=a2 + gap, c2=c2, a2=a2)
    d = f.equilibrium
    assert d == pytest.approx((c1 / c2) ** (1 / gap))
    if 1e-3 < d < 1e6:
        assert float(f(d * 0.99)) < 0 < float(f(d * 1.01))


def test_equilibrium_edge_cases() -> None:
    assert ForceFunction(c2=0).equilibrium == math.inf
    assert ForceFunction(c1=0).equilibrium == 0.0
    assert math.isnan(ForceFunction(c1=0, c2=0).equilibrium)


@pytest.mark.parametrize("kwargs, field", [
    ({"c1": -1}, "c1"), ({"c2": -0.5}, "c2"), ({"a2": 0}, "a2"), ({"a2": -1, "a1": 2}, "a2"),
    ({"a1": 1, "a2": 1}, "a1"), ({"a1": 0.5, "a2": 1}, "a1"), ({"c1": float("nan")}, "c1"),
    ({"c2": "1000"}, "c2"), ({"a1": True}, "a1"),
])
def test_validation_names_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=rf"\b{field}="):
        ForceFunction(**kwargs)


def test_non_positive_distance_is_rejected() -> None:
    with pytest.raises(ValueError, match="d must be > 0"):
        ForceFunction()(np.array([10.0, 0.0]))


def test_force_field_per_type_and_default() -> None:
    strong = ForceFunction(c1=1000, a1=2, c2=100, a2=1)   # equilibrium 10
    field = ForceField(by_type={1: strong})
    d = np.array([[20.0, 20.0, 20.0]])
    kind = np.array([[0, 1, 7]])
    out = field(d, kind)
    np.testing.assert_allclose(out, [[ForceFunction()(20.0), strong(20.0),
                                      ForceFunction()(20.0)]])
    only = ForceField.of({1: strong})                    # unlisted types exert nothing
    np.testing.assert_allclose(only(d, kind), [[0.0, strong(20.0), 0.0]])
    assert ForceField.of(strong).default is strong


@pytest.mark.parametrize("bad", [{-1: ForceFunction()}, {0: "f"}, {1.5: ForceFunction()}])
def test_force_field_validation(bad: dict) -> None:
    with pytest.raises((ValueError, TypeError), match="by_type"):
        ForceField(by_type=bad)
    with pytest.raises((ValueError, TypeError), match="force="):
        ForceField.of(3.0)  # type: ignore[arg-type]


def _row(neighbours: list[tuple[int, float, float, int]], heading_deg: float = 0.0) -> np.ndarray:
    row = np.zeros((1, LAYOUT.obs_dim), dtype=np.float32)
    for sector, dist, bearing_deg, kind in neighbours:
        row[0, LAYOUT.detected[sector]] = 1
        row[0, LAYOUT.range[sector]] = dist
        row[0, LAYOUT.bearing[sector]] = math.radians(bearing_deg)
        row[0, LAYOUT.type[sector]] = kind
    row[0, LAYOUT.heading_cos] = math.cos(math.radians(heading_deg))
    row[0, LAYOUT.heading_sin] = math.sin(math.radians(heading_deg))
    return row


def test_net_force_is_the_vector_sum_in_the_world_frame() -> None:
    f = ForceFunction()
    # Heading north (90 deg); a neighbour dead ahead at 20 (repels: force points south)
    # and one at relative bearing -90 (east in the world frame) at 60 (attracts: east).
    obs = _row([(2, 20.0, 0.0, 0), (0, 60.0, -90.0, 0)], heading_deg=90.0)
    got = net_force(LAYOUT, obs, ForceField.of(f))[0]
    np.testing.assert_allclose(got, [f(60.0), f(20.0)], atol=1e-4)
    assert got[1] < 0 < got[0]


def test_undetected_sectors_contribute_nothing() -> None:
    obs = _row([(1, 25.0, -40.0, 0)])
    obs[0, LAYOUT.range[3]] = 12.0   # garbage in a sector that detected nothing
    obs[0, LAYOUT.bearing[3]] = 0.7
    one = net_force(LAYOUT, obs, ForceField.of(ForceFunction()))
    expected = ForceFunction()(25.0) * np.array([math.cos(math.radians(-40)),
                                                 math.sin(math.radians(-40))])
    np.testing.assert_allclose(one[0], expected, rtol=1e-5)
    assert np.all(net_force(LAYOUT, _row([]), ForceField.of(ForceFunction())) == 0)


@pytest.mark.parametrize("columns", range(1, 10))
def test_row_sums_are_numpys_bit_for_bit(columns: int) -> None:
    """Column by column below 8 columns (numpy's order there), numpy itself from 8 on."""
    from baselines.forces import _row_sums

    rng = np.random.default_rng(columns)
    a = rng.normal(size=(3000, columns)) * 10.0 ** rng.uniform(-8, 8, size=(3000, columns))
    np.testing.assert_array_equal(_row_sums(a).view(np.int64), a.sum(axis=1).view(np.int64))
