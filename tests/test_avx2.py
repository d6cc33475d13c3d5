"""The int32 (AVX2) steps of the dense kernel (``swarm_env.avx2``) against the scalar loops."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_script_prints_ok

from swarm_env import NeighbourDetector, SensingConfig, SensingContext, avx2, cell_grid


def _observe(narrow: bool, sensing: SensingConfig, x, y, heading, key: int,
             visible=None, nearest_radius: float = 36.0):
    """One observation with the int32 steps (narrow) or the scalar loops."""
    n = len(x)
    det = NeighbourDetector(sensing, kernel="dense")
    det.narrow_steps = narrow
    offsets = det.init_state(np.random.default_rng(key), n)
    ctx = SensingContext(x=x, y=y, heading=heading, types=np.arange(n, dtype=np.int64) % 2,
                         observer=np.ones(n, bool),
                         visible=np.ones(n, bool) if visible is None else visible,
                         key=np.uint64(key), grid_cell=100, nearest_radius=nearest_radius,
                         present=np.ones(n, bool))
    out = np.zeros((n, det.width), np.float32)
    det.observe(ctx, offsets, out)
    return out, ctx.nearest_sq, ctx.adjacent_occupied


def _assert_same(got: tuple, want: tuple) -> None:
    for a, b in zip(got, want):
        assert (a is None) == (b is None)
        if a is not None:
            np.testing.assert_array_equal(a.view(np.uint8), b.view(np.uint8))


def test_compress_tables_list_the_selected_lanes_in_order() -> None:
    for m in range(256):
        lanes = [k for k in range(8) if m >> k & 1]
        assert avx2.COMPRESS_8[m, :len(lanes)].tolist() == lanes
    for m in range(16):
        pairs = [p for k in range(4) if m >> k & 1 for p in (2 * k, 2 * k + 1)]
        assert avx2.COMPRESS_4[m, :len(pairs)].tolist() == pairs


def test_narrow_grid_packs_coordinate_pairs_or_gives_up() -> None:
    """Low half (x - origin_x) mod 2**16, high half (y - origin_y) mod 2**16: a world wider
    than int16 wraps, and the int16 differences of two members under 2**15 apart are still
    the true ones; ids must fit."""
    xs = np.array([5, 9, 4 + 65_530, 4 + 65_540], np.int64)
    ys = np.array([7, 3, 3 + 100_000, 3 + 99_990], np.int64)
    ids = np.array([0, 1, 2, -1], np.int64)
    xys, id32 = avx2.narrow_grid(xs, ys, ids, np.int64(4), np.int64(3))
    assert xys.dtype == np.int32 and id32.dtype == np.int32
    pairs = xys.view(np.int16).reshape(-1, 2)
    assert pairs[:, 0].tolist() == [1, 5, -6, 4]
    assert pairs[:, 1].tolist() == [4, 0, 100_000 - 2 * 65_536, 99_990 - 2 * 65_536]
    assert id32.tolist() == [0, 1, 2, -1]
    assert (pairs[3] - pairs[2]).tolist() == [10, -10]  # int16 arithmetic wraps
    too_big = np.array([0, avx2.NARROW_LIMIT], np.int64)
    assert avx2.narrow_grid(xs[:2], ys[:2], too_big, np.int64(0), np.int64(0))[0].shape == (0,)


@pytest.mark.parametrize("layout", ["random", "lattice", "clustered", "strip"])
def test_kernel_with_and_without_narrow_steps_gives_the_same_bits(layout: str) -> None:
    """Lattices put many candidates exactly on sector edges (the exact rule settles them);
    a strip 140,000 inches long wraps the narrow scan's int16 coordinates twice (its
    differences stay exact);
    8 x 45 degrees reach straight behind (the seam); clustered agents share cells and stand
    next to each other (adjacency, d2 ties, the nearest); offsets 0, 2 and 30 degrees. The
    narrow scan drops candidates behind the sectors' reach (``behind_cones``): a cone of
    135 degrees (the paper's), 180 (4 x 45), wider than 180 (2 x 60) and none (7 x 50
    with offsets of 6 degrees reach all round, as do 4 x 90 and 8 x 45)."""
    rng = np.random.default_rng(3)
    if layout == "lattice":
        side = 30
        x = (np.arange(side * side) % side * 7).astype(np.int64)
        y = (np.arange(side * side) // side * 7).astype(np.int64)
        configs = [{"n_sectors": 4, "sector_width_deg": 90.0, "max_offset_deg": 0.0},
                   {"n_sectors": 8, "sector_width_deg": 45.0, "max_offset_deg": 0.0},
                   {"n_sectors": 4, "sector_width_deg": 45.0, "max_offset_deg": 0.0}]
    elif layout == "clustered":
        x = rng.integers(0, 60, 1500).astype(np.int64)
        y = rng.integers(-30, 30, 1500).astype(np.int64)
        configs = [{}, {"max_offset_deg": 30.0, "mean_detection_range": 20.0}]
    elif layout == "strip":
        flat = rng.choice(140_000 * 40, size=3000, replace=False)
        x, y = (flat % 140_000).astype(np.int64), (flat // 140_000 - 20).astype(np.int64)
        configs = [{}, {"max_offset_deg": 30.0, "mean_detection_range": 200.0}]
    else:
        flat = rng.choice(1500 * 1500, size=2500, replace=False)
        x, y = (flat % 1500 - 700).astype(np.int64), (flat // 1500 + 10**6).astype(np.int64)
        configs = [{}, {"max_offset_deg": 30.0, "mean_detection_range": 200.0},
                   {"max_range": 300.0}, {"n_sectors": 2, "sector_width_deg": 60.0},
                   {"n_sectors": 7, "sector_width_deg": 50.0, "max_offset_deg": 6.0}]
    heading = rng.integers(0, 8, len(x)).astype(np.int64)
    visible = rng.random(len(x)) < 0.9
    for extra in configs:
        extra = {"max_range": 100.0, **extra}
        for imperfect in (False, True):
            sensing = SensingConfig(imperfect=imperfect, **extra)
            scalar = _observe(False, sensing, x, y, heading, 7, visible)
            narrow = _observe(True, sensing, x, y, heading, 7, visible)
            _assert_same(narrow, scalar)
            assert scalar[0][:, 0::4].sum() > len(x) / 4
            assert (scalar[1] >= 0).any()


def test_parallel_kernel_with_narrow_steps_gives_the_same_bits() -> None:
    """Above ``parallel``'s threshold the kernel runs over chunks of observers in threads."""
    rng = np.random.default_rng(4)
    n = 25_000
    flat = rng.choice(4000 * 4000, size=n, replace=False)
    x, y = (flat % 4000).astype(np.int64), (flat // 4000).astype(np.int64)
    heading = rng.integers(0, 8, n).astype(np.int64)
    sensing = SensingConfig(max_range=100.0, imperfect=True)
    scalar = _observe(False, sensing, x, y, heading, 11)
    narrow = _observe(True, sensing, x, y, heading, 11)
    _assert_same(narrow, scalar)
    assert narrow[2] is not None


def test_narrow_steps_compile_and_agree_without_avx2(tmp_path) -> None:
    """Numba compiling for a CPU without AVX2 (generic x86-64): AVX2_STEPS is off, the
    detector takes the scalar loops, and the intrinsics' portable form (lane by lane
    permutes, LLVM's generic gather) still compiles and gives the same bits."""
    script = (
        "import numpy as np\n"
        "from swarm_env import avx2, SensingConfig, NeighbourDetector\n"
        "assert not avx2.AVX2_STEPS\n"
        "assert not NeighbourDetector(SensingConfig()).narrow_steps\n"
        "import tests.test_avx2 as t\n"
        "rng = np.random.default_rng(0)\n"
        "x = rng.integers(0, 400, 600).astype(np.int64)\n"
        "y = rng.integers(0, 400, 600).astype(np.int64)\n"
        "h = rng.integers(0, 8, 600).astype(np.int64)\n"
        "for imperfect in (False, True):\n"
        "    s = SensingConfig(imperfect=imperfect)\n"
        "    t._assert_same(t._observe(True, s, x, y, h, 3), t._observe(False, s, x, y, h, 3))\n"
        "print('ok')\n")
    assert_script_prints_ok(script, 900, NUMBA_CPU_NAME="x86-64",
                            NUMBA_CACHE_DIR=str(tmp_path))


def test_constants_shared_with_cell_grid() -> None:
    """Kept offsets fit the narrow packing; a run's offsets fit in int16 and its d2 in
    int32; the copies of
    cell_grid's constants (avx2 cannot import it) agree."""
    assert avx2._NONE == int(cell_grid.NONE)
    assert avx2._ADJACENT_DIRECTION == int(cell_grid.ADJACENT_DIRECTION)
    assert avx2.OFFSET_BIAS32 >= cell_grid.MAX_RANGE and 2 * avx2.OFFSET_BIAS32 <= 2**16
    assert (1 << cell_grid.NARROW_SHIFT_MAX) + cell_grid.MAX_RANGE < 2**15  # int16 offsets
    assert 2 * ((1 << cell_grid.NARROW_SHIFT_MAX) + cell_grid.MAX_RANGE) ** 2 < 2**31


MASK64 = (1 << 64) - 1


def _splitmix64(z: int) -> int:
    z = (z + 0x9E3779B97F4A7C15) & MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return z ^ (z >> 31)


def _unshift(z: int, shift: int) -> int:
    """The inverse of z ^ (z >> shift) on 64 bits."""
    value = z
    for _ in range(64 // shift + 1):
        value = z ^ (value >> shift)
    return value & MASK64


def _splitmix64_inverse(h: int) -> int:
    z = _unshift(h, 31)
    z = (z * pow(0x94D049BB133111EB, -1, 1 << 64)) & MASK64
    z = _unshift(z, 27)
    z = (z * pow(0xBF58476D1CE4E5B9, -1, 1 << 64)) & MASK64
    z = _unshift(z, 30)
    return (z - 0x9E3779B97F4A7C15) & MASK64


@pytest.mark.skipif(not avx2.AVX2_STEPS, reason="the int32 steps need AVX2")
def test_detection_draws_whose_top_bits_tie_with_the_threshold_take_the_exact_test() -> None:
    """The narrow draw first compares the top 32 bits of draw and threshold; a tie (odds
    2**-32) must fall to the 53-bit test. Lane 0's hash is made to tie (splitmix64 is a
    bijection: its inverse gives the key), its low bits one below, equal to and one above
    the threshold's; the other lanes draw at random. Checked against the scalar rule."""
    from numba import njit

    @njit
    def detect(offsets, ids, ikey, thresholds, high):
        nearest = np.empty(8, np.int64)
        n = offsets.shape[0] - 8
        kept = avx2.detect_narrow(ids, offsets, n, ikey, 0, thresholds.shape[0] - 1,
                                  thresholds, high, avx2.COMPRESS_8, nearest)
        return ids[:kept].copy()

    def packed(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        bias = avx2.OFFSET_BIAS32
        return ((dx + bias) | ((dy + bias) << 16)).astype(np.int32)

    thresholds = cell_grid.detection_thresholds(10001, 40.0)
    high = avx2.thresholds_high(thresholds)
    assert np.array_equal(high.view(np.uint32)[1:], thresholds[1:] >> 21)
    assert _splitmix64(_splitmix64_inverse(0x0123456789ABCDEF)) == 0x0123456789ABCDEF
    rng = np.random.default_rng(5)
    ties = 0
    # lane 0's offsets: d2 = 1, 2, 50, 761, 1600, 5000, 9901, 10000
    for dx0, dy0 in ((1, 0), (-1, 1), (7, -1), (20, 19), (0, -40), (-70, -10), (99, 10),
                     (100, 0)):
        d2 = dx0 * dx0 + dy0 * dy0
        t = int(thresholds[d2])
        for low in (-1, 0, 1):
            draw = t + low  # same top 32 of 53 bits as t (t's low 21 bits are not all 0 or 1)
            if draw >> 21 != t >> 21:
                continue
            ties += 1
            ids = np.concatenate([[7], rng.integers(0, 2**28, 10), np.zeros(8)]).astype(np.int32)
            dx = np.concatenate([[dx0], rng.integers(-70, 71, 10), np.zeros(8)]).astype(np.int64)
            dy = np.concatenate([[dy0], rng.integers(1, 71, 10), np.zeros(8)]).astype(np.int64)
            ikey = _splitmix64_inverse((draw << 11) | int(rng.integers(0, 2**11))) ^ 7
            want = [int(j) for j, a, b in zip(ids[:11], dx[:11], dy[:11])
                    if _splitmix64(ikey ^ int(j)) >> 11 < int(thresholds[a * a + b * b])]
            got = detect(packed(dx, dy), ids, np.uint64(ikey), thresholds, high)  # in place
            assert got.tolist() == want, (d2, low)
            assert (7 in want) == (low < 0)
    assert ties >= 20
