"""Coverage: covered_area and SweptArea against a set-of-cells reference."""

from __future__ import annotations

import numpy as np
import pytest
import reference as ref
from conftest import FAST, cells
from hypothesis import given
from hypothesis import strategies as st

from swarm_env import Swarm, SwarmConfig, coverage
from swarm_env.coverage import CoverageError, SweptArea, covered_area, disc_offsets

pytestmark = pytest.mark.usefixtures("one_numba_thread")

RADII = (0.5, 1.0, 1.5, 2.0, 3.7, 5.0, 15.0)


@FAST
@given(st.sampled_from(RADII + (7.25, 30.0, 0.2)))
def test_disc_offsets(radius: float) -> None:
    disc = disc_offsets(radius)
    assert {tuple(d) for d in disc.tolist()} == ref.disc_cells(0, 0, radius)
    assert len(disc) == len(ref.disc_cells(0, 0, radius))


def test_disc_area_radius_15() -> None:
    # The SPEC's 15-inch disc: 709 cells (lattice points within radius 15), ~ pi * 225.
    assert len(disc_offsets(15.0)) == len(ref.disc_cells(0, 0, 15.0)) == 709


@FAST
@given(cells(min_agents=1, max_agents=60, max_side=40), st.sampled_from(RADII), st.data())
def test_covered_area_matches_reference(layout, radius: float, data) -> None:
    x, y, _ = layout
    member = np.array(data.draw(st.lists(st.booleans(), min_size=len(x), max_size=len(x))))
    want = ref.covered_cells(zip(x[member].tolist(), y[member].tolist()), radius)
    assert covered_area(x, y, member, disc_offsets(radius)) == len(want)


@FAST
@given(st.lists(cells(min_agents=1, max_agents=20, max_side=15), min_size=1, max_size=6),
       st.sampled_from(RADII), st.integers(-3000, 3000), st.integers(-3000, 3000))
def test_swept_area_matches_reference(batches, radius: float, jump_x: int, jump_y: int) -> None:
    """Stamps far apart (the bitmap must grow in every direction) and overlapping ones."""
    swept = SweptArea(radius)
    want: set[tuple[int, int]] = set()
    for k, (x, y, _) in enumerate(batches):
        x, y = x + k * jump_x, y - k * jump_y
        member = np.arange(len(x)) % 3 != 1
        new = ref.covered_cells(zip(x[member].tolist(), y[member].tolist()), radius) - want
        want |= new
        assert swept.add(x, y, member) == len(new)
        assert swept.total == len(want)
    assert swept.add(np.array([0]), np.array([0]), np.array([False])) == 0
    swept = SweptArea(radius)
    assert swept.total == 0
    x, y, _ = batches[-1]
    assert swept.add(x, y, np.ones(len(x), bool)) == len(
        ref.covered_cells(zip(x.tolist(), y.tolist()), radius))


def test_swept_area_far_march() -> None:
    """One agent marching 5,000 cells east then north: a corridor, stamped step by step."""
    swept = SweptArea(2.0)
    want: set[tuple[int, int]] = set()
    x, y = 0, 0
    for t in range(10_000):
        if t < 5000:
            x += 1
        else:
            y += 1
        if t % 97 == 0 or t in (4999, 5000, 9999):
            # Occasionally jump back to the start: nothing new there.
            swept.add(np.array([0]), np.array([0]), np.array([True]))
            want |= ref.disc_cells(0, 0, 2.0)
        new = swept.add(np.array([x]), np.array([y]), np.array([True]))
        cells_now = ref.disc_cells(x, y, 2.0)
        assert new == len(cells_now - want)
        want |= cells_now
    assert swept.total == len(want)


def test_swarm_coverage_metrics_when_moving_far() -> None:
    """A line of agents marching east 300 steps: swept and covered against the reference."""
    n = 12
    cfg = SwarmConfig(n_agents=n, max_steps=300).replace(kind="line", line_spacing=9,
                                                         origin=(-50, -40), coverage_radius=6.0)
    swarm = Swarm(cfg)
    swarm.reset(seed=0)
    want = ref.covered_cells(map(tuple, swarm.positions.tolist()), 6.0)
    rng = np.random.default_rng(0)
    while not swarm.done:
        actions = np.where(rng.random(n) < 0.8, 1, rng.integers(0, 9, n))
        swarm.step(actions)
        now = ref.covered_cells(map(tuple, swarm.positions.tolist()), 6.0)
        want |= now
        if swarm.t % 25 == 0:
            m = swarm.metrics()
            assert m.covered_area == len(now)
            assert m.swept_area == len(want)
    assert swarm.positions[:, 0].max() > 100


def test_swept_area_off_when_not_tracked() -> None:
    swarm = Swarm(SwarmConfig(n_agents=5, max_steps=3, track_coverage=False))
    swarm.reset(seed=0)
    swarm.step(np.ones(5, np.int64))
    m = swarm.metrics()
    assert m.swept_area == 0 and m.covered_area == 0  # both off: a spread swarm must not fail


@FAST
@given(cells(min_agents=1, max_agents=30, max_side=12), st.sampled_from(RADII))
def test_coverage_counts_only_cells_inside_the_arena(layout, radius: float) -> None:
    x, y, _ = layout
    x, y = x - x.min(), y - y.min()  # agents stand inside the arena
    member = np.ones(len(x), bool)
    arena = (int(x.max()) + 1, int(y.max()) + 1)
    want = ref.covered_cells(zip(x.tolist(), y.tolist()), radius, arena)
    assert covered_area(x, y, member, disc_offsets(radius), arena) == len(want)
    swept = SweptArea(radius, arena)
    assert swept.add(x, y, member) == len(want) <= arena[0] * arena[1]


def test_too_spread_is_refused_before_the_world_changes(monkeypatch) -> None:
    """A step whose moves would need too big a swept bitmap raises and changes nothing."""
    monkeypatch.setattr(coverage, "MAX_BITMAP_CELLS", 10_000)
    swarm = Swarm(SwarmConfig(n_agents=2, max_steps=100))
    swarm.reset(seed=0, options={"positions": [[0, 0], [0, 200]]})
    with pytest.raises(CoverageError, match="track_coverage=False"):
        for _ in range(100):
            before, t = swarm.state(), swarm.t
            swarm.step(np.array([1, 1]))
    assert 5 < t < 99
    np.testing.assert_array_equal(swarm.state(), before)
    assert swarm.t == t and isinstance(CoverageError("x"), ValueError)
    with pytest.raises(CoverageError):
        swarm.reset(seed=1, options={"positions": [[0, 0], [0, 5000]]})
    np.testing.assert_array_equal(swarm.state(), before)


def test_growth_near_the_size_limit_keeps_a_margin(monkeypatch) -> None:
    """Where an eighth more on each side would pass MAX_BITMAP_CELLS, the bitmap still grows
    with the widest margin that fits, not to the bare box (which reallocated the whole
    bitmap whenever an agent went a tile further), and the swept cells stay right."""
    monkeypatch.setattr(coverage, "MAX_BITMAP_CELLS", 40_000)
    swept = SweptArea(2.0)
    x, y = np.array([0, 160]), np.array([0, 160])  # discs in 22 x 22 tiles: 30,976 cells
    want = ref.covered_cells(zip(x.tolist(), y.tolist()), 2.0)
    assert swept.add(x, y, np.ones(2, bool)) == len(want)
    tiles = swept._bitmap.tiles
    held = (tiles[2] - tiles[0]) * (tiles[3] - tiles[1]) * 64
    assert 30_976 < held <= 40_000  # a margin of a tile (8 tiles each side: 92,416 cells)
    words = swept._bitmap.words
    x2, y2 = x + np.array([0, 7]), y + np.array([0, 7])  # a tile further: no reallocation
    new = swept.add(x2, y2, np.ones(2, bool))
    assert swept._bitmap.words is words
    assert new == len(ref.covered_cells(zip(x2.tolist(), y2.tolist()), 2.0) - want)


@pytest.mark.parametrize("arena", [None, (70, 60)])
def test_crescent_stamps_sweep_what_whole_discs_would(arena) -> None:
    """A step stamps only the crescent a move uncovers (a waking agent its whole disc): the
    swept area and the reward's new cells equal the reference union of whole discs, with
    walls, deaths, agents waking at different steps, and a state moved by hand
    (``restore(rebuild=True)`` stamps the discs of the agents where they now stand)."""
    n, radius = 14, 5.0
    cfg = SwarmConfig(n_agents=n, max_steps=120, arena=arena).replace(
        kind="uniform", spread_side=40, coverage_radius=radius, enabled=True,
        mean_lifetime=60.0, coverage=1.0)
    swarm = Swarm(cfg)
    swarm.reset(seed=2, options={"activation_step": np.arange(n) % 4 * 15})
    want = ref.covered_cells(map(tuple, swarm.positions[swarm.alive].tolist()), radius, arena)
    assert swarm.metrics().swept_area == len(want)
    rng = np.random.default_rng(1)
    while not swarm.done:
        before = len(want)
        _, _, _, _, info = swarm.step(rng.integers(0, 9, n))
        want |= ref.covered_cells(map(tuple, swarm.positions[swarm.alive].tolist()), radius,
                                  arena)
        assert swarm.metrics().swept_area == len(want)
        terms = info["reward_terms"]["coverage"]
        acted = info["alive"] | info["died"]
        assert np.isclose(terms[acted].sum(), len(want) - before, atol=1e-3) or not acted.any()
        if swarm.t == 50:  # move an agent by hand, far from where it stood
            state = swarm.snapshot()
            i = int(np.flatnonzero(state.active)[0])
            state.x[i], state.y[i] = 3, 55
            swarm.restore(state, rebuild=True)
            want |= ref.covered_cells([(3, 55)], radius, arena)
            assert swarm.metrics().swept_area == len(want)
    assert swarm.metrics().deaths > 0 and not swarm.dormant.any()
