"""float64 exp, log, cos, sin, arctan2 and powers with the same bits on every CPU.

numpy picks its float64 loops for these by the CPU it runs on: on a CPU with AVX-512
(numpy's ``X86_V4`` targets), ``np.exp`` and ``np.log`` run numpy's own AVX-512 code and
``np.power``, ``np.arctan2`` (and more) Intel's SVML, which round differently from the C
library that the other CPUs use. So an observation, a force or a chemical reading computed
with them could differ in its last bits between two machines, and a rollout with it.
(Seen on a CPU with AVX2 but not AVX-512, numpy 2.4: float32 ``np.exp`` and ``np.cos``
already give different bits with numpy's AVX2 loops turned off,
``NPY_DISABLE_CPU_FEATURES=X86_V3``; the float64 ones do not.)

These are numpy ufuncs (broadcasting; float64 out, float32 for ``arctan2_float32``) compiled
by numba around the C library's scalar functions (``math.exp`` and so on), one value at a
time, on every CPU; each is compiled (or loaded from numba's cache) on its first call. They
equal Python's ``math`` (the C library) value for value (``tests/test_libm.py``), and on a
CPU where numpy uses the C library too (AVX2 and older) numpy's results. Everything that
feeds the world or a policy's decision uses them; rendering may use numpy's.

numba would vectorise these loops with SVML only where Intel's SVML runtime (``icc_rt``)
is installed; this project does not install it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import vectorize


def _compiled_on_first_call(signature: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Make ``kernel`` a numpy ufunc of ``signature`` compiled (or loaded from numba's cache)
    on its first call, not on import (loading each one costs about 0.1 s)."""
    def wrap(kernel: Callable[..., Any]) -> Callable[..., Any]:
        @functools.cache
        def ufunc() -> Any:
            return vectorize([signature], cache=True)(kernel)

        @functools.wraps(kernel)
        def call(*args: Any) -> Any:
            return ufunc()(*args)

        return call

    return wrap


@_compiled_on_first_call("float64(float64)")
def exp(x):
    """e**x (the C library's ``exp``)."""
    return math.exp(x)


@_compiled_on_first_call("float64(float64)")
def log(x):
    """Natural logarithm (the C library's ``log``: nan below 0, -inf at 0)."""
    return math.log(x)


@_compiled_on_first_call("float64(float64)")
def cos(x):
    """Cosine of x radians (the C library's ``cos``)."""
    return math.cos(x)


@_compiled_on_first_call("float64(float64)")
def sin(x):
    """Sine of x radians (the C library's ``sin``)."""
    return math.sin(x)


@_compiled_on_first_call("float64(float64, float64)")
def arctan2(y, x):
    """Angle of (x, y) in radians, -pi..pi (the C library's ``atan2``)."""
    return math.atan2(y, x)


@_compiled_on_first_call("float32(float32, float32)")
def arctan2_float32(y, x):
    """float32 angle of (x, y) in radians (the C library's ``atan2f``), as numpy's
    ``np.arctan2`` of two float32 arrays."""
    return math.atan2(y, x)


@_compiled_on_first_call("float64(float64, float64)")
def power(x, y):
    """x**y (the C library's ``pow``), as numpy's ``x ** y`` for an array ``y``."""
    return math.pow(x, y)


def scalar_power(x: np.ndarray | float, p: float) -> np.ndarray:
    """x**p for one exponent p, float64 of x's shape, as numpy's ``x ** p`` computes it:
    its exact forms for p = -1, 0.5 and 2 (reciprocal, square root, square: correctly
    rounded on every CPU) and the C library's ``pow`` for any other p."""
    x = np.asarray(x, dtype=np.float64)
    p = float(p)
    if p == -1.0:
        return np.reciprocal(x)
    if p == 0.5:
        return np.sqrt(x)
    if p == 2.0:
        return np.square(x)
    return power(x, p)
