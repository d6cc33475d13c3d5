"""swarm_env.libm gives the C library's bits, and the world's code uses it, not numpy's."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from swarm_env import libm

ROOT = Path(__file__).resolve().parents[1]
RNG = np.random.default_rng(12)
X = np.concatenate([RNG.uniform(-40.0, 40.0, 4000), RNG.uniform(-1e3, 1e3, 1000),
                    [0.0, -0.0, 1.0, -1.0, math.pi, -math.pi, 1e-300, 700.0]])
Y = RNG.permutation(X)


@pytest.mark.parametrize(("name", "scalar"), [("exp", math.exp), ("cos", math.cos),
                                              ("sin", math.sin)])
def test_one_argument_functions_are_the_c_librarys(name: str, scalar: object) -> None:
    x = np.clip(X, -700.0, 700.0)  # exp stays finite
    got = getattr(libm, name)(x)
    assert got.dtype == np.float64 and got.shape == x.shape
    want = np.array([scalar(v) for v in x.tolist()])  # Python's math calls the C library
    np.testing.assert_array_equal(got, want)


def test_log_is_the_c_librarys_with_its_edges() -> None:
    x = np.abs(X) + 1e-12
    np.testing.assert_array_equal(libm.log(x), [math.log(v) for v in x.tolist()])
    with np.errstate(divide="ignore", invalid="ignore"):
        edges = libm.log(np.array([0.0, -1.0, np.inf]))
    assert edges[0] == -np.inf and np.isnan(edges[1]) and edges[2] == np.inf


def test_arctan2_and_power_are_the_c_librarys() -> None:
    np.testing.assert_array_equal(libm.arctan2(Y, X),
                                  [math.atan2(y, x) for y, x in zip(Y.tolist(), X.tolist())])
    d = np.abs(X) + 0.5
    exponents = RNG.uniform(-3.0, 3.0, d.shape)
    np.testing.assert_array_equal(libm.power(d, exponents),
                                  [math.pow(a, b) for a, b in zip(d.tolist(), exponents.tolist())])


def test_arctan2_float32_stays_float32_within_an_ulp() -> None:
    y, x = Y.astype(np.float32), X.astype(np.float32)
    got = libm.arctan2_float32(y, x)
    assert got.dtype == np.float32
    want = np.array([math.atan2(b, a) for b, a in zip(y.tolist(), x.tolist())], np.float32)
    np.testing.assert_array_max_ulp(got, want, maxulp=1)


@pytest.mark.parametrize("p", [-1.0, 0.5, 2.0, -2.0, 1.0, 0.0, -0.5, 1.5, 3.0])
def test_scalar_power_is_numpys_exact_form_or_the_c_librarys_pow(p: float) -> None:
    d = np.abs(X) + 1e-3
    got = libm.scalar_power(d, p)
    exact = {-1.0: 1.0 / d, 0.5: np.sqrt(d), 2.0: d * d}
    want = exact.get(p, np.array([math.pow(v, p) for v in d.tolist()]))
    np.testing.assert_array_equal(got, want)


def test_broadcasting_and_scalars() -> None:
    assert libm.exp(0.0) == 1.0
    assert libm.power(np.full((3, 1), 2.0), np.array([1.0, 2.0, 3.0])).tolist() == [
        [2.0, 4.0, 8.0]] * 3


NUMPY_TRANSCENDENTAL = re.compile(
    r"\bnp\.(exp|expm1|exp2|log|log2|log10|log1p|cos|sin|tan|arccos|arcsin|arctan|arctan2|"
    r"sinh|cosh|tanh|power|float_power|cbrt)\(")
DRAWING_ONLY = {"swarm_env/render.py"}
"""Modules that only draw pictures: numpy's own bits are fine there."""


def test_no_world_or_policy_code_calls_numpys_transcendental_functions() -> None:
    sources = [p for package in ("swarm_env", "baselines", "training")
               for p in sorted((ROOT / package).rglob("*.py"))]
    assert len(sources) > 40
    offenders = [f"{p.relative_to(ROOT)}:{i}: {line.strip()}"
                 for p in sources if str(p.relative_to(ROOT)) not in DRAWING_ONLY
                 for i, line in enumerate(p.read_text().splitlines(), 1)
                 if NUMPY_TRANSCENDENTAL.search(line) and not line.lstrip().startswith("#")]
    assert offenders == [], "use swarm_env.libm (the same bits on every CPU):\n" + "\n".join(
        offenders)
