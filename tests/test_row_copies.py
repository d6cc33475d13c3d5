"""The row copies of the small sensors and the action mask (``swarm_env.row_copies``)
against the scalar kernels."""

from __future__ import annotations

import numpy as np
from conftest import assert_script_prints_ok

from swarm_env import row_copies


def test_row_copies_equal_the_scalar_kernels() -> None:
    """The object detector's, the heading sensor's and the action mask's row copies: into
    views of a wider observation (rows 30 floats apart), some rows not observers (left as
    they were), against kernels.copy_observer_rows / copy_table_rows / action_mask; serial and
    threaded, in one chunk and in several."""
    from swarm_env import kernels
    from swarm_env.sensors import HEADING_CS_F32

    rng = np.random.default_rng(4)
    assert 2 * row_copies.ROWS_PER_CHUNK < 70_000  # the last size takes three chunks
    for n in (0, 1, 7, 300, 70_000):
        adjacent = rng.random((n, 8)) < 0.3
        observer = rng.random(n) < 0.7
        active = rng.random(n) < 0.8
        heading = rng.integers(0, 8, n).astype(np.int64)
        base = rng.uniform(-5, 5, (n, 30)).astype(np.float32)  # rows left alone keep this
        want = base.copy()
        kernels.copy_observer_rows(want[:, 20:28], adjacent, observer)
        kernels.copy_table_rows(want[:, 28:30], HEADING_CS_F32, heading, observer)
        mask_want = np.empty((n, 9), bool)
        kernels.action_mask(active, adjacent, mask_want)
        for variant in ("serial", "threaded"):
            got = base.copy()
            getattr(row_copies.bool_rows_as_float32, variant)(got[:, 20:28], adjacent, observer)
            getattr(row_copies.table_pairs, variant)(got[:, 28:30], HEADING_CS_F32, heading,
                                                     observer)
            np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))
            mask_got = np.empty((n, 9), bool)
            getattr(row_copies.mask_rows, variant)(active, adjacent, mask_got)
            np.testing.assert_array_equal(mask_got, mask_want)
            if n >= 300:
                assert (got[~observer] == base[~observer]).all() and observer.sum() < n


def test_zero_fill_zeroes_every_entry() -> None:
    """Both variants zero a flat array of several chunks to its last entry."""
    for variant in ("serial", "threaded"):
        for n in (0, 5, 3 * 32 * row_copies.ROWS_PER_CHUNK + 3):
            flat = np.full(n, 7.5, np.float32)
            getattr(row_copies.zero_fill, variant)(flat)
            assert not flat.any()


def test_without_the_jit_the_row_copies_are_off() -> None:
    """NUMBA_DISABLE_JIT=1 (debugging the kernels as Python): intrinsics cannot run as
    Python, so ROW_COPIES and the AVX2 steps are off and a step still works."""
    script = (
        "import numpy as np, warnings\n"
        "warnings.simplefilter('ignore')\n"
        "from swarm_env import Swarm, SwarmConfig, avx2, row_copies\n"
        "assert not avx2.AVX2_STEPS and not row_copies.ROW_COPIES\n"
        "swarm = Swarm(SwarmConfig.preset('death+imperfect', n_agents=30, kind='uniform'))\n"
        "swarm.reset(seed=0)\n"
        "obs = swarm.step(np.ones(30, np.int64))[0]\n"
        "assert obs[:, 0::4][:, :5].any()\n"
        "print('ok')\n")
    assert_script_prints_ok(script, 600, NUMBA_DISABLE_JIT="1")
