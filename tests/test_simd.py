"""The 8-lane steps of the dense kernel (``swarm_env.simd``) against the scalar loops."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_script_prints_ok
from numba import njit

from swarm_env import NeighbourDetector, SensingConfig, SensingContext, cell_grid, simd

NONE = int(cell_grid.NONE)


@njit
def _scan_scalar(xs, ys, ids, runs, xi, yi, r2, nn_r2, ikey, thresholds, imperfect, keys,
                 offsets):
    """The scalar path of the dense kernel over these runs: (kept, nearest key, adjacency)."""
    n = np.int64(0)
    nn_best = cell_grid.NONE
    bits = np.int64(0)
    for r in range(runs.shape[0]):
        a, b = runs[r, 0], runs[r, 1]
        c = a + ((b - a + cell_grid.RUN_PAD - 1) // cell_grid.RUN_PAD) * cell_grid.RUN_PAD
        nn_best, bits = cell_grid._scan_run(xs[a:c], ys[a:c], ids[a:c], xi, yi, r2, nn_r2,
                                            nn_best, bits, keys[n:n + c - a],
                                            offsets[n:n + c - a])
        n += b - a
    kept = cell_grid._keep_detected(n, keys, offsets, ikey, imperfect, thresholds,
                                    np.empty(keys.shape[0], np.int64))
    return kept, nn_best, bits


@njit
def _scan_vector(xs, ys, ids, runs, xi, yi, r2, nn_r2, ikey, thresholds, imperfect, keys,
                 offsets):
    """The same with ``simd.scan_run_detected`` / ``scan_run_in_range``."""
    acc = np.empty(2 * simd.LANES, np.int64)
    acc[:simd.LANES] = cell_grid.NONE
    acc[simd.LANES:] = 0
    kept = np.int64(0)
    for r in range(runs.shape[0]):
        a, b = runs[r, 0], runs[r, 1]
        if imperfect:
            kept = simd.scan_run_detected(xs, ys, ids, a, b - a, xi, yi, r2, nn_r2, ikey,
                                          thresholds, keys, offsets, kept, acc)
        else:
            kept = simd.scan_run_in_range(xs, ys, ids, a, b - a, xi, yi, r2, nn_r2, ikey,
                                          thresholds, keys, offsets, kept, acc)
    nn_best = cell_grid.NONE
    bits = np.int64(0)
    for k in range(simd.LANES):
        nn_best = min(nn_best, acc[k])
        bits |= acc[simd.LANES + k]
    return kept, nn_best, bits


@njit
def _in_span(offsets, keys, n, hc, hs, lo, hi, q):
    return simd.pseudo_angles_in_span(offsets, keys, n, hc, hs, lo, hi, q)


@njit
def _minima(q, keys, n, bounds, best, wide):
    simd.sector_minima(q, keys, n, bounds, cell_grid.EDGE_Q, best, wide)


def _candidates(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, keys, extra), each with 8 slots past n: about 70 % in range."""
    d2 = rng.integers(1, 14000, n + 8)
    keys = np.where(d2 <= 10000, (d2 << 32) | rng.integers(0, 5000, n + 8), NONE)
    q = rng.uniform(-2.0, 2.0, n + 8)
    extra = rng.integers(-2**62, 2**62, n + 8)
    return q, keys.astype(np.int64), extra


def test_constants_shared_with_cell_grid() -> None:
    assert simd._ADJACENT_DIRECTION == int(cell_grid.ADJACENT_DIRECTION)
    assert simd._OFFSET_BIAS == int(cell_grid.OFFSET_BIAS)
    assert simd._NONE == NONE


@pytest.mark.parametrize(("imperfect", "mean_range"), [(True, 40.0), (True, 1e6), (False, 40.0)])
def test_fused_scan_equals_the_scalar_scan_and_compaction(imperfect: bool,
                                                          mean_range: float) -> None:
    """Runs of any length (0, not a multiple of 8, ending at the sentinels), members in
    range, out of it, adjacent and at the observer's own cell: the same kept keys and
    offsets in the same order, nearest key and adjacency bits; detection draws as
    ``pair_uniform``'s (a mean range of 1e6 detects nearly all)."""
    rng = np.random.default_rng(int(mean_range))
    r2, nn_r2 = np.int64(10000), np.int64(1296)
    thresholds = cell_grid.detection_thresholds(10001, mean_range)
    kept_any = unseen_any = 0
    for trial in range(200):
        m = int(rng.integers(0, 120))
        xi, yi = np.int64(rng.integers(-50, 50)), np.int64(rng.integers(-50, 50))
        spread = int(rng.choice([3, 60, 150]))  # 3: many adjacent members
        xs = np.concatenate([xi + rng.integers(-spread, spread + 1, m),
                             np.full(cell_grid.RUN_PAD, 10**6)]).astype(np.int64)
        ys = np.concatenate([yi + rng.integers(-spread, spread + 1, m),
                             np.full(cell_grid.RUN_PAD, 10**6)]).astype(np.int64)
        ids = np.concatenate([rng.permutation(m), np.full(cell_grid.RUN_PAD, -1)]).astype(
            np.int64)
        cuts = np.sort(rng.integers(0, m + 1, 2 * int(rng.integers(0, 4))))
        runs = cuts.reshape(-1, 2).astype(np.int64)  # disjoint, in order, maybe empty
        ikey = np.uint64(rng.integers(0, 2**63))
        got = []
        for scan in (_scan_scalar, _scan_vector):
            keys = np.full(m + cell_grid.RUN_PAD, -5, np.int64)
            offsets = np.full(m + cell_grid.RUN_PAD, -5, np.int64)
            kept, nn_best, bits = scan(xs, ys, ids, runs, xi, yi, r2, nn_r2, ikey,
                                       thresholds, imperfect, keys, offsets)
            got.append((kept, nn_best, bits, keys[:kept].tolist(), offsets[:kept].tolist()))
        assert got[0] == got[1], trial
        in_range = sum(int(((xs[a:b] - xi) ** 2 + (ys[a:b] - yi) ** 2 <= r2).sum()
                           - ((xs[a:b] == xi) & (ys[a:b] == yi)).sum()) for a, b in runs)
        kept = got[0][0]
        assert kept == in_range if not imperfect else kept <= in_range
        kept_any += kept
        unseen_any += in_range - kept
    assert kept_any > 0
    if imperfect and mean_range == 40.0:
        assert unseen_any > 0, "at d2 up to 10,000 and a mean range of 40, some go unseen"


def test_pseudo_angles_in_span_equal_the_scalar_loop_then_a_filter() -> None:
    """The same pseudo-angles as ``cell_grid._pseudo_angles`` (bit for bit), keeping in
    order the candidates with span_lo <= q < span_hi, with their keys; any count."""
    rng = np.random.default_rng(9)
    for trial in range(300):
        n = int(rng.integers(0, 40))
        dx = rng.integers(-100, 101, n + 8)
        dy = rng.integers(-100, 101, n + 8)
        offsets = ((dx + cell_grid.OFFSET_BIAS) | ((dy + cell_grid.OFFSET_BIAS) << 32)).astype(
            np.int64)
        keys = rng.integers(0, 2**40, n + 8).astype(np.int64)
        angle = rng.uniform(-np.pi, np.pi)
        hc, hs = np.cos(angle), np.sin(angle)
        lo, hi = np.sort(rng.uniform(-2.5, 2.5, 2))
        if trial % 10 == 0:
            lo, hi = -np.inf, np.inf
        want_q = np.empty(n + 8)
        cell_grid._pseudo_angles(n, offsets, hc, hs, want_q)
        inside = (want_q[:n] >= lo) & (want_q[:n] < hi)
        q = np.full(n + 8, np.nan)
        got_keys = keys.copy()
        kept = _in_span(offsets, got_keys, n, hc, hs, lo, hi, q)
        assert kept == int(inside.sum()), trial
        np.testing.assert_array_equal(q[:kept].view(np.int64), want_q[:n][inside].view(np.int64))
        np.testing.assert_array_equal(got_keys[:kept], keys[:n][inside])


def test_sector_minima_equal_the_per_sector_loops() -> None:
    """Sure and maybe-inside minima for up to 8 sectors, the seam, NaN (the observer)."""
    rng = np.random.default_rng(5)
    for trial in range(300):
        n = int(rng.integers(0, 30))
        n_sectors = int(rng.integers(1, 9))
        q, keys, _ = _candidates(rng, n)
        q[rng.random(n + 8) < 0.1] = np.nan
        q[rng.random(n + 8) < 0.1] = rng.choice([2.0 - 1e-10, -2.0, 1.9999999995])
        edges = np.sort(rng.uniform(-2.3, 2.3, (n_sectors, 2)), axis=1)
        bounds = np.empty((5, simd.LANES))
        bounds[0:3:2] = np.inf
        bounds[1:4:2] = -np.inf
        bounds[4] = 0.0
        expected_best, expected_wide = [], []
        for s, (lo, hi) in enumerate(edges):
            lo_in, hi_in, lo_out, hi_out, touches = cell_grid._sector_bounds(lo, hi)
            bounds[:, s] = lo_in, hi_in, lo_out, hi_out, float(touches)
            seam = (q[:n] <= -cell_grid.EDGE_Q) | (q[:n] >= cell_grid.EDGE_Q)
            sure = (q[:n] > lo_in) & (q[:n] < hi_in) & ~(seam & touches)
            maybe = (q[:n] >= lo_out) & (q[:n] < hi_out) | (seam & touches)
            expected_best.append(keys[:n][sure].min(initial=NONE))
            expected_wide.append(keys[:n][maybe].min(initial=NONE))
        best = np.empty(simd.LANES, np.int64)
        wide = np.empty(simd.LANES, np.int64)
        _minima(q, keys, n, bounds, best, wide)
        assert best[:n_sectors].tolist() == expected_best, trial
        assert wide[:n_sectors].tolist() == expected_wide, trial
        assert (best[n_sectors:] == NONE).all() and (wide[n_sectors:] == NONE).all()


def test_row_copies_equal_the_scalar_kernels() -> None:
    """The object detector's, the heading sensor's and the action mask's row copies: into
    views of a wider observation (rows 30 floats apart), some rows not observers (left as
    they were), against kernels.copy_observer_rows / copy_table_rows / action_mask."""
    from swarm_env import kernels
    from swarm_env.sensors import HEADING_CS_F32

    rng = np.random.default_rng(4)
    for n in (0, 1, 7, 300):
        adjacent = rng.random((n, 8)) < 0.3
        observer = rng.random(n) < 0.7
        active = rng.random(n) < 0.8
        heading = rng.integers(0, 8, n).astype(np.int64)
        base = rng.uniform(-5, 5, (n, 30)).astype(np.float32)  # rows left alone keep this
        want, got = base.copy(), base.copy()
        kernels.copy_observer_rows(want[:, 20:28], adjacent, observer)
        simd.bool_rows_as_float32(got[:, 20:28], adjacent, observer)
        kernels.copy_table_rows(want[:, 28:30], HEADING_CS_F32, heading, observer)
        simd.table_pairs(got[:, 28:30], HEADING_CS_F32, heading, observer)
        np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))
        mask_want, mask_got = np.empty((n, 9), bool), np.empty((n, 9), bool)
        kernels.action_mask(active, adjacent, mask_want)
        simd.mask_rows(active, adjacent, mask_got)
        np.testing.assert_array_equal(mask_got, mask_want)
        if n == 300:
            assert (got[~observer] == base[~observer]).all() and observer.sum() < n


def _observe(vector_steps: bool, sensing: SensingConfig, x, y, heading, key: int):
    n = len(x)
    det = NeighbourDetector(sensing, kernel="dense")
    det.vector_steps = vector_steps
    offsets = det.init_state(np.random.default_rng(key), n)
    ctx = SensingContext(x=x, y=y, heading=heading, types=np.arange(n, dtype=np.int64) % 2,
                         observer=np.ones(n, bool), visible=np.ones(n, bool),
                         key=np.uint64(key), grid_cell=100, nearest_radius=36.0,
                         present=np.ones(n, bool))
    out = np.zeros((n, det.width), np.float32)
    det.observe(ctx, offsets, out)
    return out, ctx.nearest_sq, ctx.adjacent_occupied


@pytest.mark.parametrize("layout", ["random", "lattice"])
def test_kernel_with_and_without_vector_steps_gives_the_same_bits(layout: str) -> None:
    """On a lattice with 90-degree sectors many candidates lie exactly on an edge (the
    exact rule settles them; also on the edges of a 180-degree span, beyond which the
    vector path drops candidates), on random layouts few do; offsets 0 and 2 degrees."""
    rng = np.random.default_rng(1)
    if layout == "lattice":
        side = 30
        x = (np.arange(side * side) % side * 7).astype(np.int64)
        y = (np.arange(side * side) // side * 7).astype(np.int64)
        configs = [{"n_sectors": 4, "sector_width_deg": 90.0, "max_offset_deg": 0.0},
                   {"n_sectors": 8, "sector_width_deg": 45.0, "max_offset_deg": 0.0},
                   # 180 degrees: the span's own edges (+/-90) on the lattice too
                   {"n_sectors": 4, "sector_width_deg": 45.0, "max_offset_deg": 0.0}]
    else:
        flat = rng.choice(1500 * 1500, size=2500, replace=False)
        x, y = (flat % 1500).astype(np.int64), (flat // 1500).astype(np.int64)
        configs = [{}, {"max_offset_deg": 30.0, "mean_detection_range": 200.0}]
    heading = rng.integers(0, 8, len(x)).astype(np.int64)
    for extra in configs:
        for imperfect in (False, True):
            sensing = SensingConfig(max_range=100.0, imperfect=imperfect, **extra)
            scalar = _observe(False, sensing, x, y, heading, 7)
            vector = _observe(True, sensing, x, y, heading, 7)
            for a, b in zip(scalar, vector):
                np.testing.assert_array_equal(a.view(np.uint8), b.view(np.uint8))
            assert scalar[0][:, 0::4].sum() > len(x) / 2


def test_vector_steps_compile_for_a_cpu_without_avx512(tmp_path) -> None:
    """Numba compiling for an AVX2 CPU (no AVX-512): VECTOR_STEPS is off, and the steps
    still compile (LLVM's generic compress) and give the scalar results."""
    script = (
        "import numpy as np\n"
        "from swarm_env import simd\n"
        "assert not simd.VECTOR_STEPS\n"
        "import tests.test_simd as t\n"
        "t.test_fused_scan_equals_the_scalar_scan_and_compaction(True, 40.0)\n"
        "t.test_sector_minima_equal_the_per_sector_loops()\n"
        "t.test_row_copies_equal_the_scalar_kernels()\n"
        "t.test_pseudo_angles_in_span_equal_the_scalar_loop_then_a_filter()\n"
        "print('ok')\n")
    assert_script_prints_ok(script, 600, NUMBA_CPU_NAME="haswell",
                            NUMBA_CACHE_DIR=str(tmp_path))


def test_without_the_jit_the_vector_steps_are_off(tmp_path) -> None:
    """NUMBA_DISABLE_JIT=1 (debugging the kernels as Python): intrinsics cannot run as
    Python, so VECTOR_STEPS and ROW_COPIES are off and a step still works."""
    script = (
        "import numpy as np, warnings\n"
        "warnings.simplefilter('ignore')\n"
        "from swarm_env import Swarm, SwarmConfig, simd\n"
        "assert not simd.VECTOR_STEPS and not simd.ROW_COPIES\n"
        "swarm = Swarm(SwarmConfig.preset('death+imperfect', n_agents=30, kind='uniform'))\n"
        "swarm.reset(seed=0)\n"
        "obs = swarm.step(np.ones(30, np.int64))[0]\n"
        "assert obs[:, 0::4][:, :5].any()\n"
        "print('ok')\n")
    assert_script_prints_ok(script, 600, NUMBA_DISABLE_JIT="1")
