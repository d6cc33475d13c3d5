"""Explicit 8-lane vector steps of the dense sensing kernel (numba intrinsics).

LLVM's loop vectoriser leaves two steps of :mod:`swarm_env.cell_grid` scalar: the
compaction of the candidates in range and detected (the detection draw, a gather from
the threshold table and a compress, which it will not emit on AMD Zen CPUs) and the
per-sector minima over the few candidates kept (too short a loop). These intrinsics
write those steps as LLVM vector IR over 8 lanes; the first is fused with the scan of
a run of candidates that feeds it (so the candidates out of range or not detected are
never written to memory). The module also has the row copies that fill the object
detector's and the heading sensor's columns and the action mask (one vector store a row,
on any CPU; ``ROW_COPIES``). The IR is target independent except for the
compress, which takes the AVX-512 register form where the CPU numba compiles for
has AVX-512 (the memory form is microcoded and slow on Zen 4) and LLVM's generic
``masked.compressstore`` elsewhere; ``VECTOR_STEPS`` says whether the kernel
should use them at all (elsewhere the scalar loops run, with the same results).
"""

from __future__ import annotations

from contextlib import contextmanager

import llvmlite.binding as llvm
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils, config
from numba.extending import intrinsic

LANES = 8
"""Candidates per vector block (and the most sectors the minima step handles)."""


def _target_has_avx512() -> bool:
    """Whether the CPU numba compiles for has AVX-512F (numba's own configuration first)."""
    if config.CPU_FEATURES:
        return "+avx512f" in config.CPU_FEATURES.split(",")
    if config.CPU_NAME and config.CPU_NAME != "host":
        return False  # a named generic target: do not assume it
    return bool(llvm.get_host_cpu_features().get("avx512f", False))


VECTOR_STEPS = _target_has_avx512() and not config.DISABLE_JIT
"""Use these intrinsics in the kernel (they pay off where the compress is native; they
cannot run as plain Python, under NUMBA_DISABLE_JIT=1)."""
ROW_COPIES = not config.DISABLE_JIT
"""Whether the row copies below can run (any CPU; not as plain Python)."""

_I1 = ir.IntType(1)
_I8 = ir.IntType(8)
_I32 = ir.IntType(32)
_I64 = ir.IntType(64)
_F64 = ir.DoubleType()
_V_I64 = ir.VectorType(_I64, LANES)
_V_F64 = ir.VectorType(_F64, LANES)
_V_I1 = ir.VectorType(_I1, LANES)
_NONE = 0x7FFFFFFFFFFFFFFF
_ADJACENT_DIRECTION = 0x1_2300_4765
"""``cell_grid.ADJACENT_DIRECTION`` (this module cannot import cell_grid; a test checks)."""
_OFFSET_BIAS = 1 << 20
"""``cell_grid.OFFSET_BIAS``."""


def _declare(builder: ir.IRBuilder, name: str, ret: ir.Type, args: list[ir.Type]):
    return cgutils.get_or_insert_function(builder.module, ir.FunctionType(ret, args), name)


def _splat(builder: ir.IRBuilder, value: ir.Value, vector_type: ir.VectorType) -> ir.Value:
    one = builder.insert_element(ir.Constant(vector_type, ir.Undefined), value,
                                 ir.Constant(_I32, 0))
    return builder.shuffle_vector(one, ir.Constant(vector_type, ir.Undefined),
                                  ir.Constant(ir.VectorType(_I32, LANES), [0] * LANES))


def _load(builder: ir.IRBuilder, base: ir.Value, index: ir.Value,
          vector_type: ir.VectorType) -> ir.Value:
    pointer = builder.bitcast(builder.gep(base, [index]), vector_type.as_pointer())
    return builder.load(pointer, align=8)


def _data(context, builder, array_type, array_value) -> ir.Value:
    return context.make_array(array_type)(context, builder, array_value).data


def _compress_store(builder: ir.IRBuilder, value: ir.Value, base: ir.Value, index: ir.Value,
                    keep: ir.Value) -> None:
    """Write the int64 lanes of ``value`` selected by ``keep`` to base[index], base[index +
    1], ... (AVX-512: all 8 lanes are written, the unselected ones after the selected)."""
    pointer = builder.gep(base, [index])
    if VECTOR_STEPS:
        compress = _declare(builder, "llvm.x86.avx512.mask.compress.v8i64", _V_I64,
                            [_V_I64, _V_I64, _V_I1])
        packed = builder.call(compress, [value, ir.Constant(_V_I64, ir.Undefined), keep])
        builder.store(packed, builder.bitcast(pointer, _V_I64.as_pointer()), align=8)
    else:
        store = _declare(builder, "llvm.masked.compressstore.v8i64", ir.VoidType(),
                         [_V_I64, pointer.type, _V_I1])
        builder.call(store, [value, pointer, keep])


def _vector_constant(value: int) -> ir.Constant:
    return ir.Constant(_V_I64, [value] * LANES)


def _splitmix64(builder: ir.IRBuilder, z: ir.Value) -> ir.Value:
    """``kernels.splitmix64`` over 8 lanes (wrapping 64-bit arithmetic)."""
    z = builder.add(z, _vector_constant(0x9E3779B97F4A7C15 - 2**64))
    z = builder.mul(builder.xor(z, builder.lshr(z, _vector_constant(30))),
                    _vector_constant(0xBF58476D1CE4E5B9 - 2**64))
    z = builder.mul(builder.xor(z, builder.lshr(z, _vector_constant(27))),
                    _vector_constant(0x94D049BB133111EB - 2**64))
    return builder.xor(z, builder.lshr(z, _vector_constant(31)))


@intrinsic
def sector_minima(typingctx, q, keys, n, bounds, seam_q, best, wide):
    """For each of 8 sectors (lanes), the least key among candidates 0 .. n - 1 surely
    inside it (``best``) and among those that may be inside (``wide``), NONE if none.

    ``bounds``: (5, 8) float64, rows lo_in, hi_in, lo_out, hi_out, touch: surely inside
    when lo_in < q < hi_in and q is not behind (|q| < seam_q); maybe inside when
    lo_out <= q < hi_out, or when q is behind and touch > 0 (the sector reaches there).
    Unused sectors: lo = +inf, hi = -inf. NaN q (the observer itself) is in none.
    The same tests as ``cell_grid._nearest_in_sector``.
    """
    sig = types.void(q, keys, types.int64, bounds, types.float64, best, wide)

    def codegen(context, builder, signature, args):
        q_v, keys_v, n_v, bounds_v, seam_v, best_v, wide_v = args
        q_p = _data(context, builder, signature.args[0], q_v)
        keys_p = _data(context, builder, signature.args[1], keys_v)
        bounds_p = _data(context, builder, signature.args[3], bounds_v)
        best_p = _data(context, builder, signature.args[5], best_v)
        wide_p = _data(context, builder, signature.args[6], wide_v)
        lo_in, hi_in, lo_out, hi_out = (
            _load(builder, bounds_p, ir.Constant(_I64, LANES * r), _V_F64) for r in range(4))
        touch = builder.fcmp_ordered(">", _load(builder, bounds_p, ir.Constant(
            _I64, LANES * 4), _V_F64), ir.Constant(_V_F64, [0.0] * LANES))
        none = ir.Constant(_V_I64, [_NONE] * LANES)
        best_slot = cgutils.alloca_once_value(builder, none)
        wide_slot = cgutils.alloca_once_value(builder, none)
        smin = _declare(builder, "llvm.smin.v8i64", _V_I64, [_V_I64, _V_I64])
        with cgutils.for_range(builder, n_v) as loop:
            qm = builder.load(builder.gep(q_p, [loop.index]))
            km = _splat(builder, builder.load(builder.gep(keys_p, [loop.index])), _V_I64)
            behind = builder.or_(builder.fcmp_ordered("<=", qm, builder.fneg(seam_v)),
                                 builder.fcmp_ordered(">=", qm, seam_v))
            behind_v = _splat(builder, behind, _V_I1)
            qv = _splat(builder, qm, _V_F64)
            sure = builder.and_(builder.fcmp_ordered(">", qv, lo_in),
                                builder.fcmp_ordered("<", qv, hi_in))
            sure = builder.and_(sure, builder.not_(behind_v))
            maybe = builder.and_(builder.fcmp_ordered(">=", qv, lo_out),
                                 builder.fcmp_ordered("<", qv, hi_out))
            maybe = builder.or_(maybe, builder.and_(behind_v, touch))
            builder.store(builder.call(smin, [builder.load(best_slot),
                                              builder.select(sure, km, none)]), best_slot)
            builder.store(builder.call(smin, [builder.load(wide_slot),
                                              builder.select(maybe, km, none)]), wide_slot)
        builder.store(builder.load(best_slot), builder.bitcast(best_p, _V_I64.as_pointer()),
                      align=8)
        builder.store(builder.load(wide_slot), builder.bitcast(wide_p, _V_I64.as_pointer()),
                      align=8)
        return context.get_dummy_value()

    return sig, codegen


def _scan_run_codegen(context, builder, signature, args, detect: bool) -> ir.Value:
    """Codegen of ``scan_run_detected`` (detect) and ``scan_run_in_range``."""
    xs_p, ys_p, ids_p = (_data(context, builder, signature.args[k], args[k]) for k in range(3))
    first, length, xi, yi, r2, nn_r2, ikey = args[3:10]
    thresholds_p = _data(context, builder, signature.args[10], args[10])
    keys_p = _data(context, builder, signature.args[11], args[11])
    offsets_p = _data(context, builder, signature.args[12], args[12])
    kept_in = args[13]
    acc_p = _data(context, builder, signature.args[14], args[14])
    xi_v, yi_v, r2_v, nn_r2_v, length_v, ikey_v = (
        _splat(builder, v, _V_I64) for v in (xi, yi, r2, nn_r2, length, ikey))
    iota = ir.Constant(_V_I64, list(range(LANES)))
    none = _vector_constant(_NONE)
    zero = _vector_constant(0)
    nn_slot = cgutils.alloca_once_value(builder, _load(builder, acc_p, ir.Constant(_I64, 0),
                                                       _V_I64))
    adj_slot = cgutils.alloca_once_value(builder, _load(builder, acc_p,
                                                        ir.Constant(_I64, LANES), _V_I64))
    kept_slot = cgutils.alloca_once_value(builder, kept_in)
    smin = _declare(builder, "llvm.smin.v8i64", _V_I64, [_V_I64, _V_I64])
    popcount = _declare(builder, "llvm.ctpop.i8", _I8, [_I8])
    blocks = builder.ashr(builder.add(length, ir.Constant(_I64, LANES - 1)),
                          ir.Constant(_I64, 3))
    with cgutils.for_range(builder, blocks) as loop:
        skip = builder.shl(loop.index, ir.Constant(_I64, 3))
        start = builder.add(first, skip)
        x = _load(builder, xs_p, start, _V_I64)
        y = _load(builder, ys_p, start, _V_I64)
        agent = _load(builder, ids_p, start, _V_I64)
        dx = builder.sub(x, xi_v)
        dy = builder.sub(y, yi_v)
        d2 = builder.add(builder.mul(dx, dx), builder.mul(dy, dy))
        packed = builder.or_(builder.shl(d2, _vector_constant(32)), agent)
        below = builder.sub(d2, _vector_constant(1))  # 0 < d2 <= r: d2 - 1 < r unsigned
        valid = builder.icmp_unsigned("<", below, r2_v)
        near = builder.and_(valid, builder.icmp_signed("<=", d2, nn_r2_v))
        builder.store(builder.call(smin, [builder.load(nn_slot),
                                          builder.select(near, packed, none)]), nn_slot)
        adjacent = builder.icmp_unsigned("<", below, _vector_constant(2))
        any_adjacent = builder.icmp_unsigned("!=", builder.bitcast(adjacent, _I8),
                                             ir.Constant(_I8, 0))
        with builder.if_then(any_adjacent, likely=False):  # rare: neighbours 1 cell away
            code = builder.and_(builder.shl(builder.add(builder.add(dx, builder.mul(
                dy, _vector_constant(3))), _vector_constant(4)), _vector_constant(2)),
                _vector_constant(63))
            direction = builder.and_(builder.lshr(_vector_constant(_ADJACENT_DIRECTION), code),
                                     _vector_constant(15))
            bit = builder.select(adjacent, builder.shl(_vector_constant(1), direction), zero)
            builder.store(builder.or_(builder.load(adj_slot), bit), adj_slot)
        in_run = builder.icmp_signed("<", builder.add(_splat(builder, skip, _V_I64), iota),
                                     length_v)
        keep = builder.and_(valid, in_run)
        if detect:
            draw = builder.lshr(_splitmix64(builder, builder.xor(ikey_v, agent)),
                                _vector_constant(11))
            base = _splat(builder, builder.ptrtoint(thresholds_p, _I64), _V_I64)
            pointers = builder.inttoptr(builder.add(base, builder.shl(d2, _vector_constant(3))),
                                        ir.VectorType(thresholds_p.type, LANES))
            name = f"llvm.masked.gather.v8i64.v8{thresholds_p.type.intrinsic_name}"
            gather = _declare(builder, name, _V_I64, [pointers.type, _I32, _V_I1, _V_I64])
            threshold = builder.call(gather, [pointers, ir.Constant(_I32, 8), keep, zero])
            keep = builder.and_(keep, builder.icmp_signed("<", draw, threshold))
        offset = builder.or_(builder.add(dx, _vector_constant(_OFFSET_BIAS)),
                             builder.shl(builder.add(dy, _vector_constant(_OFFSET_BIAS)),
                                         _vector_constant(32)))
        kept = builder.load(kept_slot)
        _compress_store(builder, packed, keys_p, kept, keep)
        _compress_store(builder, offset, offsets_p, kept, keep)
        count = builder.call(popcount, [builder.bitcast(keep, _I8)])
        builder.store(builder.add(kept, builder.zext(count, _I64)), kept_slot)
    builder.store(builder.load(nn_slot), builder.bitcast(acc_p, _V_I64.as_pointer()), align=8)
    builder.store(builder.load(adj_slot), builder.bitcast(
        builder.gep(acc_p, [ir.Constant(_I64, LANES)]), _V_I64.as_pointer()), align=8)
    return builder.load(kept_slot)


def _scan_run_signature(xs, ys, ids, thresholds, keys, offsets, acc):
    i64 = types.int64
    return i64(xs, ys, ids, i64, i64, i64, i64, i64, i64, types.uint64, thresholds, keys,
               offsets, i64, acc)


@intrinsic
def scan_run_detected(typingctx, xs, ys, ids, first, length, xi, yi, r2, nn_r2, ikey,
                      thresholds, keys, offsets, kept, acc):
    """Phase 1 and the compaction in one pass over the run of grid members
    ``first .. first + length - 1`` (read in whole blocks of 8): append at ``kept`` the packed
    key (d2 << 32 | id) and packed offset of each member in range (0 < d2 <= r2) and
    detected ((splitmix64(ikey ^ id) >> 11) < thresholds[d2]); returns the new count.

    ``acc``: (16,) int64 running lanes: [0:8] least packed key with 0 < d2 <= min(r2,
    nn_r2), [8:16] adjacency bits (``cell_grid._scan_run``), over every lane read (the
    lanes past the run's end are members out of range or in another run: a min and an or
    do not mind them). ``keys``, ``offsets``: room for kept + 8 after the last append.
    """
    sig = _scan_run_signature(xs, ys, ids, thresholds, keys, offsets, acc)

    def codegen(context, builder, signature, args):
        return _scan_run_codegen(context, builder, signature, args, detect=True)

    return sig, codegen


@intrinsic
def scan_run_in_range(typingctx, xs, ys, ids, first, length, xi, yi, r2, nn_r2, ikey,
                      thresholds, keys, offsets, kept, acc):
    """``scan_run_detected`` under perfect sensing: every member in range is kept
    (``ikey`` and ``thresholds`` unused)."""
    sig = _scan_run_signature(xs, ys, ids, thresholds, keys, offsets, acc)

    def codegen(context, builder, signature, args):
        return _scan_run_codegen(context, builder, signature, args, detect=False)

    return sig, codegen


def pseudo_angle_ir(builder: ir.IRBuilder, fdx: ir.Value, fdy: ir.Value, hc: ir.Value,
                    hs: ir.Value) -> ir.Value:
    """IR of ``cell_grid.pseudo_angle`` of offsets (fdx, fdy) turned by a heading (cos hc,
    sin hs), over vectors of doubles of any width, with the same IEEE operations (the same
    bits); used by this module's and ``avx2``'s steps."""
    vector = fdx.type
    width = vector.count
    zero, two, four = (ir.Constant(vector, [v] * width) for v in (0.0, 2.0, 4.0))
    fabs = _declare(builder, f"llvm.fabs.v{width}f64", vector, [vector])
    copysign = _declare(builder, f"llvm.copysign.v{width}f64", vector, [vector, vector])
    x = builder.fadd(builder.fmul(fdx, hc), builder.fmul(fdy, hs))
    y = builder.fsub(builder.fmul(fdy, hc), builder.fmul(fdx, hs))
    p = builder.fdiv(y, builder.fadd(builder.call(fabs, [x]), builder.call(fabs, [y])))
    left = builder.fsub(builder.call(copysign, [two, y]), p)
    q = builder.select(builder.fcmp_ordered(">=", x, zero), p, left)
    return builder.select(builder.fcmp_ordered(">=", q, two), builder.fsub(q, four), q)


@intrinsic
def pseudo_angles_in_span(typingctx, offsets, keys, n, hc, hs, span_lo, span_hi, q):
    """Pseudo-angles of the n candidates (packed offsets turned by the heading, cos hc,
    sin hs: ``cell_grid._pseudo_angles``), keeping, compacted in order, only those with
    span_lo <= q < span_hi: their q and key go to the front of q and keys; returns how
    many. Blocks of 8 (the arrays need room for 8 past n)."""
    sig = types.int64(offsets, keys, types.int64, types.float64, types.float64,
                      types.float64, types.float64, q)

    def codegen(context, builder, signature, args):
        offsets_v, keys_v, n_v, hc_v, hs_v, lo_v, hi_v, q_v = args
        offsets_p = _data(context, builder, signature.args[0], offsets_v)
        keys_p = _data(context, builder, signature.args[1], keys_v)
        q_p = _data(context, builder, signature.args[7], q_v)
        hc_s, hs_s, lo_s, hi_s = (_splat(builder, v, _V_F64) for v in (hc_v, hs_v, lo_v, hi_v))
        n_s = _splat(builder, n_v, _V_I64)
        iota = ir.Constant(_V_I64, list(range(LANES)))
        popcount = _declare(builder, "llvm.ctpop.i8", _I8, [_I8])
        kept_slot = cgutils.alloca_once_value(builder, ir.Constant(_I64, 0))
        blocks = builder.ashr(builder.add(n_v, ir.Constant(_I64, LANES - 1)),
                              ir.Constant(_I64, 3))
        with cgutils.for_range(builder, blocks) as loop:
            start = builder.shl(loop.index, ir.Constant(_I64, 3))
            packed = _load(builder, offsets_p, start, _V_I64)
            dx = builder.sub(builder.and_(packed, _vector_constant(0xFFFFFFFF)),
                             _vector_constant(_OFFSET_BIAS))
            dy = builder.sub(builder.ashr(packed, _vector_constant(32)),
                             _vector_constant(_OFFSET_BIAS))
            qv = pseudo_angle_ir(builder, builder.sitofp(dx, _V_F64),
                                 builder.sitofp(dy, _V_F64), hc_s, hs_s)
            lane = builder.add(_splat(builder, start, _V_I64), iota)
            keep = builder.and_(builder.icmp_signed("<", lane, n_s),
                                builder.and_(builder.fcmp_ordered(">=", qv, lo_s),
                                             builder.fcmp_ordered("<", qv, hi_s)))
            key = _load(builder, keys_p, start, _V_I64)
            kept = builder.load(kept_slot)
            _compress_store(builder, key, keys_p, kept, keep)
            _compress_store(builder, builder.bitcast(qv, _V_I64),
                            builder.bitcast(q_p, _I64.as_pointer()), kept, keep)
            count = builder.call(popcount, [builder.bitcast(keep, _I8)])
            builder.store(builder.add(kept, builder.zext(count, _I64)), kept_slot)
        return builder.load(kept_slot)

    return sig, codegen


# -- row copies of the observation's small sensors ----------------------------------------
# Numba's loops over (N, 8) rows with a per-row condition stay scalar (the compiler cannot
# rule out that source and destination overlap); these write each row with one vector store.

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


@njit(cache=True)
def bool_rows_as_float32(out, source, observer):
    """out[i] = source[i] (0.0 / 1.0) for the observers i, one vector store a row; other
    rows untouched. out (N, 8) float32 with contiguous rows (any row stride), source (N, 8)
    bool C-contiguous, observer (N,) bool."""
    _bool_rows_as_float32(out, source, observer)


@njit(cache=True)
def table_pairs(out, table, index, observer):
    """out[i] = table[index[i]] for the observers i; other rows untouched. out (N, 2) float32
    with contiguous rows, table (K, 2) float32 C-contiguous, index (N,) int64 in 0..K-1."""
    _table_pairs(out, table, index, observer)


@njit(cache=True)
def mask_rows(active, adjacent, out):
    """``kernels.action_mask`` a row at a time: out[i] = [True, active[i] and not
    adjacent[i, k] for k in 0..7]. out (N, 9), adjacent (N, 8) bool C-contiguous."""
    _mask_rows(active, adjacent, out)
