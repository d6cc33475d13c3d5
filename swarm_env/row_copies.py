"""Row copies of the observation's small sensors and the action mask (numba intrinsics).

Numba's loops over (N, 8) rows with a per-row condition stay scalar (the compiler cannot
rule out that source and destination overlap); these write each row with one vector
store, on any CPU: the object detector's columns (``bool_rows_as_float32``), the heading
sensor's (``table_pairs``) and the action mask (``mask_rows``). The IR is target
independent. Each is a ``parallel.KernelPair`` over chunks of ``ROWS_PER_CHUNK`` rows (as is
``zero_fill``): at a million agents each pass is several milliseconds of memory traffic.
They cannot run as plain Python (``ROW_COPIES`` is off under NUMBA_DISABLE_JIT; the callers
then take the scalar kernels of ``kernels``).
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
from llvmlite import ir
from numba import prange, types
from numba.core import cgutils, config
from numba.extending import intrinsic

from .parallel import serial_and_threaded

ROW_COPIES = not config.DISABLE_JIT
"""Whether the row copies can run (any CPU; not as plain Python)."""

_I8 = ir.IntType(8)
_I64 = ir.IntType(64)


def _arrays(context, builder, signature, args):
    return [context.make_array(t)(context, builder, v) for t, v in zip(signature.args, args)]


def _row_pointer(builder: ir.IRBuilder, array, row: ir.Value, vector_type: ir.Type) -> ir.Value:
    """Pointer to row ``row`` of a 2-D array (its own row stride, in bytes) as vector_type*."""
    stride = builder.extract_value(array.strides, 0)
    address = builder.add(builder.ptrtoint(array.data, _I64), builder.mul(row, stride))
    return builder.inttoptr(address, vector_type.as_pointer())


@contextmanager
def _observer_rows(builder: ir.IRBuilder, observer, n: ir.Value):
    """Emit the body once per row i < n with observer[i] set (yields i)."""
    with cgutils.for_range(builder, n) as loop:
        flag = builder.load(builder.gep(observer.data, [loop.index]))
        with builder.if_then(builder.icmp_unsigned("!=", flag, ir.Constant(flag.type, 0))):
            yield loop.index


def rows_contiguous(array: np.ndarray, dtype: type, width: int) -> bool:
    """Whether array is (N, width) of dtype with each row contiguous (the row copies' out)."""
    return (array.dtype == dtype and array.ndim == 2 and array.shape[1] == width
            and array.strides[1] == array.itemsize)


def c_contiguous(array: np.ndarray, dtype: type) -> bool:
    """Whether array is C-contiguous of dtype (the row copies' other arrays)."""
    return array.dtype == dtype and array.flags.c_contiguous


@intrinsic
def _bool_rows_as_float32(typingctx, out, source, observer):
    sig = types.void(out, source, observer)

    def codegen(context, builder, signature, args):
        out_a, source_a, observer_a = _arrays(context, builder, signature, args)
        n = builder.extract_value(out_a.shape, 0)
        row_bytes = ir.VectorType(_I8, 8)
        row_floats = ir.VectorType(ir.FloatType(), 8)
        with _observer_rows(builder, observer_a, n) as i:
            bits = builder.load(_row_pointer(builder, source_a, i, row_bytes), align=1)
            builder.store(builder.uitofp(bits, row_floats),
                          _row_pointer(builder, out_a, i, row_floats), align=4)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _table_pairs(typingctx, out, table, index, observer):
    sig = types.void(out, table, index, observer)

    def codegen(context, builder, signature, args):
        out_a, table_a, index_a, observer_a = _arrays(context, builder, signature, args)
        n = builder.extract_value(out_a.shape, 0)
        pair = ir.VectorType(ir.FloatType(), 2)
        with _observer_rows(builder, observer_a, n) as i:
            k = builder.load(builder.gep(index_a.data, [i]))
            value = builder.load(_row_pointer(builder, table_a, k, pair), align=4)
            builder.store(value, _row_pointer(builder, out_a, i, pair), align=4)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _mask_rows(typingctx, active, adjacent, out):
    sig = types.void(active, adjacent, out)

    def codegen(context, builder, signature, args):
        active_a, adjacent_a, out_a = _arrays(context, builder, signature, args)
        n = builder.extract_value(out_a.shape, 0)
        ones = ir.Constant(_I64, 0x0101010101010101)
        with cgutils.for_range(builder, n) as loop:
            i = loop.index
            flag = builder.load(builder.gep(active_a.data, [i]))
            row = builder.load(_row_pointer(builder, adjacent_a, i, _I64), align=1)
            free = builder.and_(builder.not_(row), ones)
            live = builder.icmp_unsigned("!=", flag, ir.Constant(flag.type, 0))
            first = _row_pointer(builder, out_a, i, _I8)
            builder.store(ir.Constant(_I8, 1), first)
            moves = builder.bitcast(builder.gep(first, [ir.Constant(_I64, 1)]), _I64.as_pointer())
            builder.store(builder.select(live, free, ir.Constant(_I64, 0)), moves, align=1)
        return context.get_dummy_value()

    return sig, codegen


ROWS_PER_CHUNK = 1 << 15
"""Rows per unit of work of the row copies."""
THREADED_MIN_AGENTS = 100_000
"""The row copies and ``zero_fill`` run on threads from this N (``KernelPair.min_agents``).
``Swarm.step`` with them threaded from 2,000 agents, against serial, alternating in one
process (``imperfect`` as it comes, 2 threads, a 2-core AMD EPYC, Zen 3, AVX2, no
AVX-512): 1.043 x at 2,000, 1.011 x at 10,000, 0.993 x at 100,000, 0.953 x at 1,000,000."""


def _bool_rows_as_float32_chunks(out, source, observer):
    """out[i] = source[i] (0.0 / 1.0) for the observers i, one vector store a row; other
    rows untouched. out (N, 8) float32 with contiguous rows (any row stride), source (N, 8)
    bool C-contiguous, observer (N,) bool."""
    n = out.shape[0]
    for chunk in prange((n + ROWS_PER_CHUNK - 1) // ROWS_PER_CHUNK):
        lo = chunk * ROWS_PER_CHUNK
        hi = min(n, lo + ROWS_PER_CHUNK)
        _bool_rows_as_float32(out[lo:hi], source[lo:hi], observer[lo:hi])


def _table_pairs_chunks(out, table, index, observer):
    """out[i] = table[index[i]] for the observers i; other rows untouched. out (N, 2) float32
    with contiguous rows, table (K, 2) float32 C-contiguous, index (N,) int64 in 0..K-1."""
    n = out.shape[0]
    for chunk in prange((n + ROWS_PER_CHUNK - 1) // ROWS_PER_CHUNK):
        lo = chunk * ROWS_PER_CHUNK
        hi = min(n, lo + ROWS_PER_CHUNK)
        _table_pairs(out[lo:hi], table, index[lo:hi], observer[lo:hi])


def _mask_rows_chunks(active, adjacent, out):
    """``kernels.action_mask`` a row at a time: out[i] = [True, active[i] and not
    adjacent[i, k] for k in 0..7]. out (N, 9), adjacent (N, 8) bool C-contiguous."""
    n = out.shape[0]
    for chunk in prange((n + ROWS_PER_CHUNK - 1) // ROWS_PER_CHUNK):
        lo = chunk * ROWS_PER_CHUNK
        hi = min(n, lo + ROWS_PER_CHUNK)
        _mask_rows(active[lo:hi], adjacent[lo:hi], out[lo:hi])


def _zero_chunks(flat):
    """flat[:] = 0 (a 1-D array of any dtype)."""
    n = flat.shape[0]
    step = ROWS_PER_CHUNK * 32
    for chunk in prange((n + step - 1) // step):
        flat[chunk * step:min(n, (chunk + 1) * step)] = 0


bool_rows_as_float32 = serial_and_threaded(_bool_rows_as_float32_chunks,
                                           min_agents=THREADED_MIN_AGENTS)
table_pairs = serial_and_threaded(_table_pairs_chunks, min_agents=THREADED_MIN_AGENTS)
mask_rows = serial_and_threaded(_mask_rows_chunks, min_agents=THREADED_MIN_AGENTS)
zero_fill = serial_and_threaded(_zero_chunks, min_agents=THREADED_MIN_AGENTS)
"""``zero_fill.for_agents(n)(array.reshape(-1))``: zeros, on threads at large N (a
million agents' observations are 120 MB)."""
