"""The dense-grid sensing kernel against the hashed one (bit for bit), and its parts."""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference as ref
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from swarm_env import (
    NeighbourDetector,
    SensingConfig,
    SensingContext,
    Swarm,
    SwarmConfig,
    cell_grid,
    kernels,
)


def _context(x: np.ndarray, y: np.ndarray, heading: np.ndarray, visible: np.ndarray,
             key: int, nearest_radius: float | None = None) -> SensingContext:
    n = len(x)
    return SensingContext(x=x, y=y, heading=heading, types=np.arange(n, dtype=np.int64) % 3,
                          observer=np.ones(n, bool), visible=visible,
                          adjacent_occupied=np.zeros((n, 8), bool), key=np.uint64(key),
                          grid_cell=37, nearest_radius=nearest_radius)


def _layout(seed: int, n: int, side: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    flat = rng.choice(side * side, size=n, replace=False)
    x = (flat % side - side // 2).astype(np.int64)
    y = (flat // side - side // 3).astype(np.int64)
    heading = rng.integers(0, 8, n).astype(np.int64)
    visible = rng.random(n) < 0.9
    return x, y, heading, visible


def _observe_alike(sensing: SensingConfig, kernels: tuple[str, str], x: np.ndarray,
                   y: np.ndarray, heading: np.ndarray, visible: np.ndarray, key: int,
                   offsets_seed: int, n_types: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Observe with both kernels on the same context and offsets, assert the same bits;
    returns (the output, the offsets)."""
    detectors = [NeighbourDetector(sensing, n_types=n_types, kernel=k) for k in kernels]
    offsets = detectors[0].init_state(np.random.default_rng(offsets_seed), len(x))
    outs = []
    for det in detectors:
        out = np.zeros((len(x), det.width), np.float32)
        det.observe(_context(x, y, heading, visible, key), offsets, out)
        outs.append(out)
    np.testing.assert_array_equal(*outs)
    return outs[0], offsets


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(2, 400), imperfect=st.booleans(),
       max_range=st.sampled_from([7.5, 30.0, 100.0, 141.42]), n_sectors=st.integers(1, 8),
       key=st.integers(0, 2**64 - 1), max_offset=st.sampled_from([2.0, 30.0, 45.0]))
def test_dense_equals_hashed(seed: int, n: int, imperfect: bool, max_range: float,
                             n_sectors: int, key: int, max_offset: float) -> None:
    """Also with offsets up to a whole sector, so that sectors overlap or leave gaps."""
    side = max(int(math.sqrt(n) * 25), 2)
    x, y, heading, visible = _layout(seed, n, side)
    sensing = SensingConfig(max_range=max_range, imperfect=imperfect, n_sectors=n_sectors,
                            mean_detection_range=25.0, max_offset_deg=max_offset)
    out_dense, _ = _observe_alike(sensing, ("dense", "hashed"), x, y, heading, visible, key,
                                  seed + 1, n_types=3)
    if n >= 50 and max_range >= 30:
        assert out_dense[:, 0::4].any(), "a crowd this dense must see someone"


def test_grid_arrays_end_with_far_sentinels() -> None:
    """The kernel scans runs in whole blocks: after the members come RUN_PAD sentinels,
    out of every member's range."""
    x = np.array([5, -40, 300, 7], np.int64)
    y = np.array([-9, 2, 60, 1000], np.int64)
    member = np.array([True, True, True, False])
    min_cx, min_cy, max_cx, max_cy, count = cell_grid.bounding_cells(x, y, member, np.int64(4),
                                                                     np.int64(7))
    starts, ids, xs, ys = cell_grid.build_dense_grid(x, y, member, np.int64(4), np.int64(7),
                                                     min_cx, min_cy, max_cx - min_cx + 1,
                                                     max_cy - min_cy + 1)
    assert starts[-1] == count == 3
    assert sorted(ids[:3].tolist()) == [0, 1, 2]
    assert ids[3:].tolist() == [-1] * cell_grid.RUN_PAD
    assert (xs[3:] >= 300 + cell_grid.SENTINEL_GAP).all()
    assert (ys[3:] >= 60 + cell_grid.SENTINEL_GAP).all()


@pytest.mark.parametrize("shape", ["column", "few", "row"])
def test_runs_read_past_their_end_harmlessly(shape: str) -> None:
    """Runs that end a row of cells read into the next row's members (in range: duplicates
    of another run's candidates) or into the sentinels; the results stay the hashed ones."""
    rng = np.random.default_rng(3)
    if shape == "column":  # one cell wide: every run is a whole row of cells
        n = 300
        x = rng.integers(0, 16, n).astype(np.int64)
        y = rng.choice(4000, n, replace=False).astype(np.int64)
    elif shape == "few":  # fewer members than a block
        n = 5
        x = np.array([0, 3, -4, 9, 1], np.int64)
        y = np.array([0, 2, 5, -7, 40], np.int64)
    else:  # one row of cells: runs end at the last members
        n = 200
        x = rng.choice(3000, n, replace=False).astype(np.int64)
        y = rng.integers(0, 100, n).astype(np.int64)
    heading = rng.integers(0, 8, n).astype(np.int64)
    visible = np.ones(n, bool)
    for imperfect in (False, True):
        sensing = SensingConfig(max_range=100.0, imperfect=imperfect, mean_detection_range=60.0)
        out, _ = _observe_alike(sensing, ("dense", "hashed"), x, y, heading, visible, 11, 2)
        assert out[:, 0::4].any()
    # The nearest neighbour and the adjacent cells from the same pass, against brute force.
    ctx = SensingContext(x=x, y=y, heading=heading, types=np.zeros(n, np.int64),
                         observer=visible, visible=visible, key=np.uint64(1), grid_cell=100,
                         nearest_radius=36.0, present=visible)
    NeighbourDetector(SensingConfig(max_range=100.0), kernel="dense").observe(
        ctx, np.zeros((n, 5)), np.zeros((n, 20), np.float32))
    d2 = (x[:, None] - x[None, :]) ** 2 + (y[:, None] - y[None, :]) ** 2
    np.fill_diagonal(d2, np.iinfo(np.int64).max)
    nearest = d2.min(axis=1)
    np.testing.assert_array_equal(ctx.nearest_sq, np.where(nearest <= 36 ** 2, nearest, -1))
    from swarm_env.directions import MOVES
    cells = set(zip(x.tolist(), y.tolist()))
    adjacent = [[(int(xi + dx), int(yi + dy)) in cells for dx, dy in MOVES[1:].tolist()]
                for xi, yi in zip(x, y)]
    np.testing.assert_array_equal(ctx.adjacent_occupied, np.array(adjacent, bool))


def test_fused_nearest_equals_the_standalone_kernel() -> None:
    swarm = Swarm(SwarmConfig.preset("death+imperfect", n_agents=600, kind="uniform"))
    swarm.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        _, _, _, _, info = swarm.step(rng.integers(0, 9, 600))
        acted = info["alive"] | info["died"]
        fused = info["reward_terms"]["spacing"].astype(bool)
        standalone = swarm.spacing_ok(observer=info["alive"])
        np.testing.assert_array_equal(fused[info["alive"]], standalone[info["alive"]])
        assert acted.sum() >= info["alive"].sum()
    assert fused.any(), "some agents should be within the spacing band"


def test_dense_grid_budget() -> None:
    """A dense grid fits up to MIN_DENSE_CELLS cells, or MAX_CELLS_PER_AGENT cells a member:
    no more."""
    def fits(cells: int, count: int) -> bool:
        return cell_grid.grid_fits((0, 0, cells - 1, 0, count))

    assert cell_grid.MIN_DENSE_CELLS == 2**14 and cell_grid.MAX_CELLS_PER_AGENT == 16
    assert fits(2**14, 1) and not fits(2**14 + 1, 1)
    assert fits(16 * 2000, 2000) and not fits(16 * 2000 + 1, 2000)
    assert fits(16 * 10**6, 10**6) and not fits(16 * 10**6 + 1, 10**6)
    assert cell_grid.grid_fits((5, -3, 5, -3, 0))  # empty


def test_shift_ladder_and_fitting_shape() -> None:
    """The ladder widens the cells to square, then doubles both sides, to 16 times the first
    height (at most 2**12 inches); the first shape that fits is taken, with its cell bounds
    (floor division, negative coordinates included), and None where none fits."""
    assert cell_grid.shift_ladder((4, 7)) == ((4, 7), (5, 7), (6, 7), (7, 7), (8, 8), (9, 9),
                                              (10, 10), (11, 11))
    assert cell_grid.shift_ladder((0, 0)) == ((0, 0), (1, 1), (2, 2), (3, 3), (4, 4))
    assert cell_grid.shift_ladder((7, 10))[-1] == (12, 12)
    assert cell_grid.shift_ladder((12, 12)) == ((12, 12),)
    # 350 members (a budget of 2**14 cells): over 32,000 x 400 inches, 2,000 x 5 cells of
    # 16 x 128 fit; over 800,000 x 400 (from -5, -10), 50,001 x 5 do not, nor 25,001 x 5,
    # 12,501 x 5 or 6,251 x 5 (32, 64, 128 inches wide), and 256 x 256 cells do: 3,126 x 3.
    assert cell_grid.fitting_shape((0, -10, 31_999, 389, 350), (4, 7)) == (
        (4, 7), (0, -1, 1999, 3, 350))
    shape, bounds = cell_grid.fitting_shape((-5, -10, 799_994, 389, 350), (4, 7))
    assert shape == (8, 8) and bounds == (-1, -1, 3124, 1, 350)
    assert cell_grid.fitting_shape((0, 0, 10**9, 10**9, 350), (4, 7)) is None


def test_an_outlier_takes_coarser_cells_with_the_same_bits() -> None:
    """A swarm with one far outlier senses on a coarser dense grid (not the hashed kernel),
    with the hashed kernel's bits, and the next step's moves use that grid."""
    cfg = SwarmConfig.preset("imperfect", n_agents=300, max_steps=6)
    rng = np.random.default_rng(3)
    cells = rng.choice(400 * 400, size=300, replace=False)
    positions = np.stack([cells % 400, cells // 400], axis=1)
    positions[0] = (40_000, -30_000)
    runs = []
    for kernel in ("auto", "hashed"):
        swarm = Swarm(cfg)
        swarm.sensors[0].kernel = kernel
        swarm.sensors[0]._dense_ok = kernel != "hashed"
        obs = [swarm.reset(seed=5, options={"positions": positions})]
        shapes = []
        actions = np.random.default_rng(4)
        while not swarm.done:
            obs.append(swarm.step(actions.integers(0, 9, 300))[0])
            grid = swarm._state.move_grid
            shapes.append(None if grid is None else grid[0])
        runs.append((obs, swarm.positions.copy(), shapes))
    (auto_obs, auto_pos, auto_shapes), (hashed_obs, hashed_pos, hashed_shapes) = runs
    for u, v in zip(auto_obs, hashed_obs):
        np.testing.assert_array_equal(u, v)
    np.testing.assert_array_equal(auto_pos, hashed_pos)
    assert hashed_shapes == [None] * 6
    assert all(shape is not None and shape != (4, 7) for shape in auto_shapes), auto_shapes


def test_spread_out_swarm_falls_back_to_the_hashed_kernel() -> None:
    """A far outlier makes the dense grid too big; 'auto' must still give the same bits."""
    x, y, heading, visible = _layout(5, 300, 500)
    visible[:] = True
    x[0], y[0] = 10**8, -(10**8)
    bounds = cell_grid.bounding_cells(x, y, visible, np.int64(0), np.int64(0))
    assert cell_grid.fitting_shape(bounds, (4, 7)) is None  # no shape of the ladder fits
    sensing = SensingConfig(imperfect=True)
    _, offsets = _observe_alike(sensing, ("auto", "hashed"), x, y, heading, visible, 9, 0)
    with pytest.raises(ValueError, match="kernel='dense' cannot run here"):
        NeighbourDetector(sensing, kernel="dense").observe(
            _context(x, y, heading, visible, 9), offsets, np.zeros((300, 20), np.float32))


def test_bad_kernel_name() -> None:
    with pytest.raises(ValueError, match="kernel='fast' is invalid"):
        NeighbourDetector(SensingConfig(), kernel="fast")


def test_pseudo_angle_is_monotone_in_the_true_angle() -> None:
    angles = np.linspace(-math.pi, math.pi, 20001, endpoint=False)
    q = np.array([cell_grid.pseudo_angle(math.cos(a), math.sin(a)) for a in angles])
    assert q[0] == pytest.approx(-2.0) and (np.diff(q) > 0).all() and q[-1] < 2.0
    assert cell_grid.pseudo_angle(-1.0, 0.0) == -2.0, "straight behind maps to -2, like -pi"
    xs, ys = np.cos(angles), np.sin(angles)
    np.testing.assert_array_equal(cell_grid.pseudo_angle_array(xs, ys), q)
    for a, expected in ((0.0, 0.0), (math.pi / 2, 1.0), (-math.pi / 2, -1.0)):
        assert cell_grid.pseudo_angle(math.cos(a), math.sin(a)) == pytest.approx(expected)


def test_long_range_takes_the_hashed_kernel() -> None:
    """R >= MAX_RANGE: 'auto' runs the hashed kernel (same bits), 'dense' is refused."""
    x, y, heading, visible = _layout(11, 300, 12000)
    sensing = SensingConfig(max_range=2100.0, imperfect=True, mean_detection_range=3000.0)
    assert sensing.max_range >= cell_grid.MAX_RANGE
    with pytest.raises(ValueError, match="kernel='dense' needs max_range < 1024"):
        NeighbourDetector(sensing, kernel="dense")
    out, _ = _observe_alike(sensing, ("auto", "hashed"), x, y, heading, visible, 77, 2)
    assert (out[:, 1::4] > 1024).any(), "some detections beyond the dense kernel's reach"


def test_dense_kernel_at_its_longest_range_equals_hashed() -> None:
    """Just under MAX_RANGE, where the tables are largest."""
    x, y, heading, visible = _layout(12, 250, 6000)
    sensing = SensingConfig(max_range=1023.9, imperfect=True, mean_detection_range=900.0)
    out, _ = _observe_alike(sensing, ("dense", "hashed"), x, y, heading, visible, 78, 3)
    assert (out[:, 1::4] > 900).any(), "some detections near the end of the range"


def test_dense_kernel_with_nobody_visible_gives_zero_rows() -> None:
    x, y, heading, _ = _layout(3, 10, 50)
    out = np.full((10, 20), 5.0, np.float32)
    NeighbourDetector(SensingConfig(), kernel="dense").observe(
        _context(x, y, heading, np.zeros(10, bool), 1), np.zeros((10, 5)), out)
    assert (out == 0).all()


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(2, 300), walled=st.booleans(),
       dormant=st.booleans(), max_range=st.sampled_from([2.0, 3.5, 100.0]))
def test_adjacent_cells_from_the_dense_pass_equal_the_hash_lookups(
        seed: int, n: int, walled: bool, dormant: bool, max_range: float) -> None:
    """The neighbour detector's pass fills the object detector's cells, walls included,
    exactly as the occupancy-table lookups do; with dormant agents it leaves them alone."""
    from swarm_env import kernels

    side = max(int(math.sqrt(n) * 1.6), 2)  # crowded: most agents have an adjacent one
    x, y, heading, visible = _layout(seed, n, side)
    x -= x.min()
    y -= y.min()
    present = visible | dormant  # without dormant ones, the non-visible are the dead
    observer = visible | (np.random.default_rng(seed).random(n) < 0.5)
    arena = (int(x.max()) + 1, int(y.max()) + 1) if walled else (-1, -1)
    bits = np.int64(kernels.table_bits(n))
    keys, values = kernels.build_occupancy(x, y, present, bits)

    def context() -> SensingContext:
        return SensingContext(x=x, y=y, heading=heading, types=np.zeros(n, np.int64),
                              observer=observer, visible=visible, key=np.uint64(seed),
                              grid_cell=100, present=present, occupancy=(keys, values, bits),
                              arena=arena)

    expected = context().adjacent()
    ctx = context()
    NeighbourDetector(SensingConfig(max_range=max_range), kernel="dense").observe(
        ctx, np.zeros((n, 5)), np.zeros((n, 20), np.float32))
    filled_by_pass = ctx.adjacent_occupied is not None
    assert filled_by_pass == (not (present & ~visible).any())
    np.testing.assert_array_equal(ctx.adjacent(), expected)
    if n >= 20:
        assert expected[observer].any(), "a crowd this dense must have adjacent agents"


def test_observer_order_follows_ids_only_when_they_follow_space() -> None:
    """Row-major ids (the dispersions') are visited in id order, random ids in grid order;
    either way every observer once (results do not depend on the order: tests above)."""
    rng = np.random.default_rng(0)
    side = 300
    flat = np.sort(rng.choice(side * side, size=400, replace=False))
    x, y = (flat % side).astype(np.int64), (flat // side).astype(np.int64)
    observer = rng.random(400) < 0.9
    visible = observer.copy()
    for shuffled in (False, True):
        perm = rng.permutation(400) if shuffled else np.arange(400)
        xp, yp, obs, vis = x[perm], y[perm], observer[perm], visible[perm]
        bounds = cell_grid.bounding_cells(xp, yp, vis, np.int64(4), np.int64(7))
        min_cx, min_cy, max_cx, max_cy, _ = bounds
        starts, ids, _, _ = cell_grid.build_dense_grid(xp, yp, vis, np.int64(4), np.int64(7), min_cx,
                                                  min_cy, max_cx - min_cx + 1,
                                                  max_cy - min_cy + 1)
        ids = ids[:starts[-1]]
        order = cell_grid.observer_order(ids, obs, vis, yp, np.int64(128))
        assert sorted(order.tolist()) == np.flatnonzero(obs).tolist()
        in_id_order = bool((np.diff(order) > 0).all())
        assert in_id_order == (not shuffled)
        if shuffled:
            np.testing.assert_array_equal(order, ids[obs[ids]])


def test_wrap_pi_equals_the_documented_wrap() -> None:
    """``kernels.wrap_pi`` (two selects) == reference.wrap_once (the branches) over
    [-3 pi, 3 pi), the edges and their neighbouring floats included."""
    wrap = njit(lambda a: kernels.wrap_pi(a))
    edges = [-3 * math.pi, -2 * math.pi, -math.pi, 0.0, math.pi, 2 * math.pi]
    angles = [np.nextafter(e, d) for e in edges for d in (-np.inf, np.inf)] + edges
    angles += list(np.random.default_rng(0).uniform(-3 * math.pi, 3 * math.pi, 2000))
    for a in angles:
        if -3 * math.pi <= a < 3 * math.pi:
            got, want = wrap(float(a)), ref.wrap_once(float(a))
            assert got == want and -math.pi <= got < math.pi, a
