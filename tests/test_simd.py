"""The 8-lane steps of the dense kernel (``swarm_env.simd``) against the scalar loops."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from numba import njit

from swarm_env import NeighbourDetector, SensingConfig, SensingContext, cell_grid, simd

NONE = int(cell_grid.NONE)


@njit
def _compact_vector(n, keys, extra, ikey, thresholds, imperfect):
    kept = np.int64(0)
    t_max = np.int64(thresholds.shape[0] - 1)
    for start in range(0, n, simd.LANES):
        if imperfect:
            kept = simd.keep_detected_block(keys, extra, ikey, thresholds, start, n, kept, t_max)
        else:
            kept = simd.keep_in_range_block(keys, extra, start, n, kept)
    return kept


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


@pytest.mark.parametrize(("imperfect", "mean_range"), [(True, 40.0), (True, 1e6), (False, 40.0)])
def test_vector_compaction_equals_the_scalar_loop(imperfect: bool, mean_range: float) -> None:
    """Any count (not a multiple of 8 too); detection draws as ``pair_uniform``'s (a mean
    range of 1e6 detects nearly all); perfect sensing keeps every candidate in range."""
    rng = np.random.default_rng(int(mean_range))
    thresholds = cell_grid.detection_thresholds(10001, mean_range)
    kept_any = 0
    for n in [*range(20), 61, 64, 97]:
        _, keys, extra = _candidates(rng, n)
        ikey = np.uint64(rng.integers(0, 2**63))
        ka, ea = keys.copy(), extra.copy()
        kb, eb = keys.copy(), extra.copy()
        a = cell_grid._keep_detected(n, ka, ea, ikey, imperfect, thresholds, None,
                                     np.empty(n + 8, np.int64))
        b = _compact_vector(n, kb, eb, ikey, thresholds, imperfect)
        assert a == b, n
        np.testing.assert_array_equal(ka[:a], kb[:b])
        np.testing.assert_array_equal(ea[:a], eb[:b])
        in_range = int((keys[:n] != NONE).sum())
        assert a == in_range if not imperfect else a <= in_range
        if imperfect and mean_range == 40.0 and n >= 61:
            assert a < in_range, "at d2 up to 10,000 and a mean range of 40, some go unseen"
        kept_any += a
    assert kept_any > 0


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
    exact rule settles them), on random layouts few do; offsets 0 and 2 degrees."""
    rng = np.random.default_rng(1)
    if layout == "lattice":
        side = 30
        x = (np.arange(side * side) % side * 7).astype(np.int64)
        y = (np.arange(side * side) // side * 7).astype(np.int64)
        configs = [{"n_sectors": 4, "sector_width_deg": 90.0, "max_offset_deg": 0.0},
                   {"n_sectors": 8, "sector_width_deg": 45.0, "max_offset_deg": 0.0}]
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
        "t.test_vector_compaction_equals_the_scalar_loop(True, 40.0)\n"
        "t.test_sector_minima_equal_the_per_sector_loops()\n"
        "print('ok')\n")
    env = dict(os.environ, NUMBA_CPU_NAME="haswell", NUMBA_CACHE_DIR=str(tmp_path))
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    done = subprocess.run([sys.executable, "-c", script], env=env, cwd=root,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), done.stderr[-2000:]


def test_without_the_jit_the_vector_steps_are_off(tmp_path) -> None:
    """NUMBA_DISABLE_JIT=1 (debugging the kernels as Python): intrinsics cannot run as
    Python, so VECTOR_STEPS is off and a step still works."""
    script = (
        "import numpy as np, warnings\n"
        "warnings.simplefilter('ignore')\n"
        "from swarm_env import Swarm, SwarmConfig, simd\n"
        "assert not simd.VECTOR_STEPS\n"
        "swarm = Swarm(SwarmConfig.preset('death+imperfect', n_agents=30, kind='uniform'))\n"
        "swarm.reset(seed=0)\n"
        "obs = swarm.step(np.ones(30, np.int64))[0]\n"
        "assert obs[:, 0::4][:, :5].any()\n"
        "print('ok')\n")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    done = subprocess.run([sys.executable, "-c", script], env=env, cwd=root,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), done.stderr[-2000:]
