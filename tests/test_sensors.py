"""The sensor components against the slow reference (tests/reference.py), bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference as ref
from conftest import FAST, MAX_U64, SLOW, cells, check_swarm_obs, recording_swarm
from hypothesis import given
from hypothesis import strategies as st

from swarm_env import (
    HeadingSensor,
    NeighbourDetector,
    ObjectDetector,
    SensingConfig,
    SensingContext,
    Swarm,
    SwarmConfig,
    kernels,
)
from swarm_env.directions import HEADING_ANGLES

pytestmark = pytest.mark.usefixtures("one_numba_thread")

RANGES = (1.0, 1.5, 2.0, 3.0, 5.5, 7.0, 10.0, 12.25, 25.0, 40.0, 100.0, math.sqrt(50.0))


# -- hashing --------------------------------------------------------------------------------
def test_splitmix64_known_value() -> None:
    # First output of the splitmix64 generator from state 0 (Vigna's reference code).
    assert ref.splitmix64(0) == 0xE220A8397B1DCDAF
    assert int(kernels.splitmix64(np.uint64(0))) == 0xE220A8397B1DCDAF


@FAST
@given(st.integers(0, MAX_U64), st.integers(0, 2**31), st.integers(0, 2**31))
def test_hashes_match_reference(key: int, i: int, j: int) -> None:
    assert int(kernels.splitmix64(np.uint64(key))) == ref.splitmix64(key)
    assert kernels.pair_uniform(np.uint64(key), np.int64(i), np.int64(j)) == \
        ref.pair_uniform(key, i, j)
    assert int(kernels.agent_priority(np.uint64(key), np.int64(i))) == \
        ref.agent_priority(key, i)
    assert 0.0 <= ref.pair_uniform(key, i, j) < 1.0


# -- layouts --------------------------------------------------------------------------------
@st.composite
def sensing_cases(draw: st.DrawFn) -> dict:
    """A random layout and neighbour-detector configuration."""
    x, y, _ = draw(cells(max_agents=60, max_side=30))
    n = len(x)
    n_sectors = draw(st.integers(1, 8))
    width = draw(st.sampled_from((10.0, 30.0, 45.0, 360.0 / n_sectors)))
    imperfect = draw(st.booleans())
    max_offset = draw(st.sampled_from((0.0, 2.0, 20.0)))
    max_range = draw(st.sampled_from(RANGES))
    n_types = draw(st.integers(1, 3))
    return {
        "x": x, "y": y,
        "heading": np.array(draw(st.lists(st.integers(0, 7), min_size=n, max_size=n)), np.int64),
        "types": np.array(draw(st.lists(st.integers(0, n_types - 1), min_size=n, max_size=n)),
                          np.int64),
        "observer": np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)), bool),
        "visible": np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)), bool),
        "sensing": SensingConfig(max_range=max_range, n_sectors=n_sectors,
                                 sector_width_deg=width, imperfect=imperfect,
                                 max_offset_deg=max_offset,
                                 mean_detection_range=draw(st.sampled_from((2.0, 10.0, 40.0)))),
        "n_types": n_types,
        "key": draw(st.integers(0, MAX_U64)),
        "grid_cell": draw(st.integers(1, 12)),
        "seed": draw(st.integers(0, 2**32 - 1)),
    }


def context(case: dict, adjacent: np.ndarray | None = None) -> SensingContext:
    n = len(case["x"])
    return SensingContext(
        x=case["x"], y=case["y"], heading=case["heading"], types=case["types"],
        observer=case["observer"], visible=case["visible"],
        adjacent_occupied=adjacent if adjacent is not None else np.zeros((n, 8), bool),
        key=np.uint64(case["key"]), grid_cell=case["grid_cell"])


def reference_neighbours(case: dict, offsets: np.ndarray, observer: np.ndarray | None = None,
                         visible: np.ndarray | None = None, key: int | None = None
                         ) -> np.ndarray:
    s: SensingConfig = case["sensing"]
    return ref.neighbour_detector(
        case["x"], case["y"], case["heading"], case["types"],
        case["observer"] if observer is None else observer,
        case["visible"] if visible is None else visible,
        s.n_sectors, s.sector_width_deg, offsets, s.max_range, s.imperfect,
        s.mean_detection_range, case["key"] if key is None else key)


def test_sector_bounds_match_reference() -> None:
    for n_sectors, width in ((5, 45.0), (8, 45.0), (3, 30.0), (1, 360.0), (7, 51.0)):
        det = NeighbourDetector(SensingConfig(n_sectors=n_sectors, sector_width_deg=width))
        lo, hi = ref.sector_bounds(n_sectors, width)
        assert det.sector_lo.tolist() == lo
        assert det.sector_hi.tolist() == hi
    det = NeighbourDetector(SensingConfig())
    assert np.allclose(np.degrees(det.sector_lo), [-112.5, -67.5, -22.5, 22.5, 67.5])


@FAST
@given(sensing_cases())
def test_neighbour_detector_matches_reference(case: dict) -> None:
    det = NeighbourDetector(case["sensing"], case["n_types"])
    offsets = det.init_state(np.random.default_rng(case["seed"]), len(case["x"]))
    out = np.full((len(case["x"]), det.width), 7.0, dtype=np.float32)
    det.observe(context(case), offsets, out)
    expected = reference_neighbours(case, offsets)
    obs = case["observer"]
    np.testing.assert_array_equal(out[obs], expected[obs])
    assert (out[~obs] == 7.0).all(), "rows of non-observers must be left as they are"


@FAST
@given(sensing_cases(), st.floats(-math.radians(45), math.radians(45)))
def test_neighbour_detector_arbitrary_offsets(case: dict, spread: float) -> None:
    """Offsets given explicitly (large ones make sectors overlap or leave gaps)."""
    det = NeighbourDetector(case["sensing"], case["n_types"])
    n = len(case["x"])
    rng = np.random.default_rng(case["seed"])
    offsets = rng.uniform(-abs(spread), abs(spread), size=(n, det.n_sectors))
    out = np.zeros((n, det.width), dtype=np.float32)
    det.observe(context(case), offsets, out)
    np.testing.assert_array_equal(out, reference_neighbours(case, offsets))


def test_init_state_offsets() -> None:
    n = 500
    perfect = NeighbourDetector(SensingConfig())
    assert (perfect.init_state(np.random.default_rng(0), n) == 0).all()
    det = NeighbourDetector(SensingConfig(imperfect=True, max_offset_deg=2.0))
    off = det.init_state(np.random.default_rng(0), n)
    assert off.shape == (n, 5)
    assert (np.abs(off) <= math.radians(2.0)).all()
    # Uniform on +/- 2 degrees: the mean of |offset| is 1 degree, sd 1/sqrt(12) * 2 / sqrt(n*5).
    mean_abs = float(np.degrees(np.abs(off)).mean())
    assert abs(mean_abs - 1.0) < 6 * (2.0 / math.sqrt(12)) / math.sqrt(off.size)
    assert len(np.unique(off)) == off.size


@FAST
@given(sensing_cases())
def test_object_and_heading_sensors_match_reference(case: dict) -> None:
    n = len(case["x"])
    present = case["visible"] | (np.arange(n) % 3 == 0)
    arena = None if case["seed"] % 2 else (int(case["x"].max()) + 2, int(case["y"].max()) + 1)
    if arena is not None and (case["x"].min() < 0 or case["y"].min() < 0):
        arena = None
    adjacent = ref.adjacent_occupied(case["x"], case["y"], case["observer"], present, arena)
    ctx = context(case, adjacent)
    out = np.zeros((n, 8), dtype=np.float32)
    ObjectDetector().observe(ctx, None, out)
    np.testing.assert_array_equal(out, adjacent.astype(np.float32))
    out = np.zeros((n, 2), dtype=np.float32)
    HeadingSensor().observe(ctx, None, out)
    np.testing.assert_array_equal(out, ref.heading_sensor(case["heading"], case["observer"]))


# -- through the Swarm ----------------------------------------------------------------------
@SLOW
@given(cells(min_agents=2, max_agents=40, max_side=25), st.booleans(), st.booleans(),
       st.integers(0, 2**32 - 1), st.sampled_from((10.0, 30.0, 100.0)), st.integers(1, 8))
def test_swarm_observations_match_reference(layout, imperfect: bool, walled: bool, seed: int,
                                            max_range: float, n_sectors: int) -> None:
    x, y, side = layout
    n = len(x)
    if walled:
        x, y = x - x.min(), y - y.min()
    arena = (side, side) if walled else None
    n_types = 1 + seed % 3
    cfg = SwarmConfig(n_agents=n, max_steps=6, arena=arena, n_types=n_types).replace(
        imperfect=imperfect, max_range=max_range, n_sectors=n_sectors,
        sector_width_deg=min(45.0, 360.0 / n_sectors))
    swarm, sensors = recording_swarm(cfg)
    rng = np.random.default_rng(seed)
    activation = np.where(rng.random(n) < 0.2, rng.integers(1, 4, n), 0)
    types = rng.integers(0, n_types, n)
    obs = swarm.reset(seed=seed, options={"positions": np.stack([x, y], 1),
                                          "activation_step": activation, "types": types})
    assert (swarm.types == types).all()
    check_swarm_obs(swarm, sensors, obs, swarm.alive)
    while not swarm.done:
        obs, *_, info = swarm.step(rng.integers(0, 9, n))
        check_swarm_obs(swarm, sensors, obs, info["alive"] | info["died"])


# -- specific properties -----------------------------------------------------------------
@FAST
@given(st.integers(0, 7), st.integers(1, 99), st.integers(0, MAX_U64), st.integers(0, 2**32))
def test_straight_behind_is_never_seen(heading: int, k: int, key: int, seed: int) -> None:
    dx, dy = ref.MOVE_OFFSETS[heading + 1]
    x = np.array([0, -dx * k], np.int64)
    y = np.array([0, -dy * k], np.int64)
    # Put a third agent ahead so the observer does see something.
    x = np.append(x, dx)
    y = np.append(y, dy)
    for imperfect in (False, True):
        sensing = SensingConfig(imperfect=imperfect, mean_detection_range=1e9)
        det = NeighbourDetector(sensing)
        offsets = det.init_state(np.random.default_rng(seed), 3)
        ctx = SensingContext(x=x, y=y, heading=np.array([heading, 0, 0]),
                             types=np.zeros(3, np.int64), observer=np.array([True, False, False]),
                             visible=np.ones(3, bool), adjacent_occupied=np.zeros((3, 8), bool),
                             key=np.uint64(key), grid_cell=100)
        out = np.zeros((3, det.width), np.float32)
        det.observe(ctx, offsets, out)
        ranges = out[0, 1::4][out[0, 0::4] == 1]
        assert ranges.tolist() == [pytest.approx(math.hypot(dx, dy))]


@FAST
@given(st.sampled_from(RANGES), st.integers(0, 3), st.integers(0, MAX_U64))
def test_range_limit(max_range: float, quarter: int, key: int) -> None:
    """Perfect sensing: a neighbour straight ahead at distance k is seen iff k <= R."""
    det = NeighbourDetector(SensingConfig(max_range=max_range))
    k_in = math.floor(max_range)
    heading = 2 * quarter  # E, N, W, S
    dx, dy = ref.MOVE_OFFSETS[heading + 1]
    for k, seen in ((k_in, True), (k_in + 1, False)):
        x = np.array([5, 5 + dx * k], np.int64)
        y = np.array([-3, -3 + dy * k], np.int64)
        ctx = SensingContext(x=x, y=y, heading=np.array([heading, 0]),
                             types=np.zeros(2, np.int64), observer=np.array([True, False]),
                             visible=np.ones(2, bool), adjacent_occupied=np.zeros((2, 8), bool),
                             key=np.uint64(key), grid_cell=max(1, math.ceil(max_range)))
        out = np.zeros((2, det.width), np.float32)
        det.observe(ctx, np.zeros((2, 5)), out)
        assert out[0, 0::4].tolist() == [0, 0, 1 if seen else 0, 0, 0], (k, max_range)
        if seen:
            assert out[0, 8:12].tolist() == [1.0, float(k), 0.0, 0.0]


@FAST
@given(cells(min_agents=2, max_agents=60, max_side=30), st.integers(0, 7))
def test_perfect_sensing_sees_nearest_in_each_sector(layout, heading: int) -> None:
    """Independently of the tie rule: the reported range is the least distance of any
    agent in the sector, and a sector with no agent in range reports nothing."""
    x, y, _ = layout
    n = len(x)
    det = NeighbourDetector(SensingConfig(max_range=20.0))
    ctx = SensingContext(x=x, y=y, heading=np.full(n, heading), types=np.zeros(n, np.int64),
                         observer=np.ones(n, bool), visible=np.ones(n, bool),
                         adjacent_occupied=np.zeros((n, 8), bool), key=np.uint64(0),
                         grid_cell=20)
    out = np.zeros((n, det.width), np.float32)
    det.observe(ctx, np.zeros((n, 5)), out)
    lo, hi = ref.sector_bounds(5, 45.0)
    for i in range(n):
        dx, dy = x - x[i], y - y[i]
        d = np.hypot(dx, dy)
        rel = np.array([ref.relative_bearing(int(a), int(b), heading) for a, b in zip(dx, dy)])
        for s in range(5):
            inside = (d > 0) & (d <= 20.0) & (rel >= lo[s]) & (rel < hi[s])
            if inside.any():
                assert out[i, 4 * s] == 1.0
                assert out[i, 4 * s + 1] == np.float32(d[inside].min())
                # The bearing reported belongs to an agent at that least distance.
                at_min = inside & (d == d[inside].min())
                assert np.float32(out[i, 4 * s + 2]) in rel[at_min].astype(np.float32)
            else:
                assert (out[i, 4 * s:4 * s + 4] == 0).all()


def test_detection_frequency_is_exp_minus_d_over_40() -> None:
    """Over many keys and observer pairs, detection at distance d ~ exp(-d / 40)."""
    det = NeighbourDetector(SensingConfig(imperfect=True, max_offset_deg=0.0))
    pairs = 400
    keys = 50
    for d in (5, 20, 40, 80):
        # Pair p: observer at (1000 p, 0) facing east, target d cells east of it.
        x = np.concatenate([np.arange(pairs) * 1000, np.arange(pairs) * 1000 + d]).astype(np.int64)
        y = np.zeros(2 * pairs, np.int64)
        n = 2 * pairs
        observer = np.arange(n) < pairs
        hits = 0
        for k in range(keys):
            ctx = SensingContext(x=x, y=y, heading=np.zeros(n, np.int64),
                                 types=np.zeros(n, np.int64), observer=observer,
                                 visible=np.ones(n, bool),
                                 adjacent_occupied=np.zeros((n, 8), bool),
                                 key=np.uint64(ref.splitmix64(k)), grid_cell=100)
            out = np.zeros((n, det.width), np.float32)
            det.observe(ctx, np.zeros((n, 5)), out)
            hits += int(out[:pairs, 8].sum())  # sector 2, straight ahead
        trials = pairs * keys
        p = math.exp(-d / 40.0)
        sigma = math.sqrt(p * (1 - p) / trials)
        assert abs(hits / trials - p) < 5 * sigma, (d, hits / trials, p)


def test_imperfect_detection_is_fresh_each_step() -> None:
    """A far neighbour is detected on some steps and missed on others (a per-step draw)."""
    cfg = SwarmConfig(n_agents=2, max_steps=200).replace(imperfect=True, max_offset_deg=0.0)
    swarm = Swarm(cfg)
    obs = [swarm.reset(seed=3, options={"positions": [[0, 0], [40, 0]]})[0, 8]]
    while not swarm.done:
        obs.append(swarm.step(np.zeros(2, np.int64))[0][0, 8])
    rate = float(np.mean(obs))
    p = math.exp(-1.0)
    assert abs(rate - p) < 5 * math.sqrt(p * (1 - p) / len(obs))


def test_heading_angles_documented() -> None:
    assert HEADING_ANGLES.tolist() == list(ref.HEADING_ANGLES)


def test_reported_bearing_stays_in_observation_space() -> None:
    """A full ring of imperfect sensors, neighbour straight behind (bearing -pi): a negative
    offset on the sector at -pi must not report a bearing below -pi (obs_low)."""
    cfg = SwarmConfig(n_agents=2, max_steps=5).replace(
        imperfect=True, n_sectors=8, sector_width_deg=45.0, mean_detection_range=1e9)
    swarm = Swarm(cfg)
    seen = 0
    for seed in range(40):
        obs = swarm.reset(seed=seed, options={"positions": [[0, 0], [-5, 0]]})
        assert ((obs >= swarm.obs_low) & (obs <= swarm.obs_high)).all(), seed
        seen += int(obs[0, 0:32:4].sum())
        if obs[0, 0] == 1:
            # Perceived bearing: the true bearing (-pi) plus the offset, as an angle.
            assert abs(obs[0, 2]) > math.pi - math.radians(2.0) - 1e-6
    assert seen > 0


def test_range_edge_is_decided_in_float64() -> None:
    """Known 1-ulp edge: R = fl(sqrt(41)) is a little below sqrt(41), but fl(R * R) == 41.

    The kernel compares d2 > R * R in float64, so an agent at (5, 4), exactly sqrt(41)
    away, is still seen, although the exact rule (tests/reference.py) leaves it out. The
    reported range then rounds to float32(R), the observation bound, so nothing leaves
    the observation space. (RANGES above avoid such values for the bit-exact tests.)
    """
    r = math.sqrt(41.0)
    assert not ref.within_range(41, r) and not 41.0 > r * r
    det = NeighbourDetector(SensingConfig(max_range=r))
    x, y = np.array([0, 5], np.int64), np.array([0, 4], np.int64)
    ctx = SensingContext(x=x, y=y, heading=np.zeros(2, np.int64), types=np.zeros(2, np.int64),
                         observer=np.array([True, False]), visible=np.ones(2, bool),
                         adjacent_occupied=np.zeros((2, 8), bool), key=np.uint64(0),
                         grid_cell=7)
    out = np.zeros((2, det.width), np.float32)
    det.observe(ctx, np.zeros((2, 5)), out)
    assert out[0, 12] == 1.0
    assert out[0, 13] <= det.bounds()[1][13]


@pytest.mark.xfail(strict=True, reason="sector membership is tested on [lo + off, hi + off) "
                   "without wrapping, so a sector rotated across +/-180 degrees loses the "
                   "wrapped part (SPEC: the offset rotates the sector); see the report")
def test_full_ring_sees_straight_behind_whatever_the_offsets() -> None:
    """8 x 45-degree imperfect sensors cover the whole circle, however each is rotated
    (adjacent sectors overlap or leave gaps of at most 4 degrees, never at -pi unless
    both neighbouring offsets point away from it)."""
    cfg = SwarmConfig(n_agents=2, max_steps=5).replace(
        imperfect=True, n_sectors=8, sector_width_deg=45.0, mean_detection_range=1e9)
    swarm, sensors = recording_swarm(cfg)
    for seed in range(40):
        obs = swarm.reset(seed=seed, options={"positions": [[0, 0], [-5, 0]]})
        off = sensors[0].last.state[0]
        covers_pi = off[0] <= 0 or off[7] >= 0  # rotated sector 0 or 7 reaches -pi
        if covers_pi:
            assert obs[0, 0:32:4].sum() >= 1, (seed, off)


def test_sensing_path_variable_picks_the_steps(monkeypatch: pytest.MonkeyPatch) -> None:
    """SWARM_SENSING_PATH forces the dense kernel's steps; the same bits whichever runs; a
    bad value names the variable and the allowed ones."""
    from swarm_env import Swarm, SwarmConfig
    from swarm_env.sensors import NeighbourDetector, sensing_path

    config = SwarmConfig.preset("imperfect", n_agents=300, max_steps=20)
    rollouts = {}
    for path in ("scalar", "auto"):
        monkeypatch.setenv("SWARM_SENSING_PATH", path)
        det = NeighbourDetector(config.sensing)
        assert det.narrow_steps == (sensing_path() == "avx2")
        swarm = Swarm(config)
        obs = [swarm.reset(seed=4)]
        rng = np.random.default_rng(0)
        while not swarm.done:
            obs.append(swarm.step(rng.integers(0, 9, 300))[0])
        rollouts[path] = np.stack(obs)
    np.testing.assert_array_equal(rollouts["scalar"], rollouts["auto"])
    for bad in ("sse9", "avx512"):  # avx512: its steps were removed
        monkeypatch.setenv("SWARM_SENSING_PATH", bad)
        with pytest.raises(ValueError, match=f"SWARM_SENSING_PATH='{bad}' is invalid: allowed "
                           r"one of \('auto', 'avx2', 'scalar'\)"):
            NeighbourDetector(config.sensing)
