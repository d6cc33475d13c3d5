"""Explicit 8-lane vector steps of the dense sensing kernel (numba intrinsics).

LLVM's loop vectoriser leaves two steps of :mod:`swarm_env.cell_grid` scalar: the
compaction of the candidates in range and detected (the detection draw, a gather from
the threshold table and a compress, which it will not emit on AMD Zen CPUs) and the
per-sector minima over the few candidates kept (too short a loop). These intrinsics
write those steps as LLVM vector IR over 8 lanes. The IR is target independent except for the
compress, which takes the AVX-512 register form where the CPU numba compiles for
has AVX-512 (the memory form is microcoded and slow on Zen 4) and LLVM's generic
``masked.compressstore`` elsewhere; ``VECTOR_STEPS`` says whether the kernel
should use them at all (elsewhere the scalar loops run, with the same results).
"""

from __future__ import annotations

import llvmlite.binding as llvm
from llvmlite import ir
from numba import types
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

_I1 = ir.IntType(1)
_I8 = ir.IntType(8)
_I32 = ir.IntType(32)
_I64 = ir.IntType(64)
_F64 = ir.DoubleType()
_V_I64 = ir.VectorType(_I64, LANES)
_V_F64 = ir.VectorType(_F64, LANES)
_V_I1 = ir.VectorType(_I1, LANES)
_NONE = 0x7FFFFFFFFFFFFFFF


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


def _in_range_lanes(builder: ir.IRBuilder, keys_p: ir.Value, start: ir.Value, n: ir.Value
                    ) -> tuple[ir.Value, ir.Value]:
    """(keys[start:start + 8], mask of the lanes < n whose key is not NONE)."""
    key = _load(builder, keys_p, start, _V_I64)
    lane = builder.add(_splat(builder, start, _V_I64), ir.Constant(_V_I64, list(range(LANES))))
    live = builder.and_(builder.icmp_signed("<", lane, _splat(builder, n, _V_I64)),
                        builder.icmp_signed("!=", key, ir.Constant(_V_I64, [_NONE] * LANES)))
    return key, live


def _append(builder: ir.IRBuilder, keys_p: ir.Value, extra_p: ir.Value, start: ir.Value,
            key: ir.Value, keep: ir.Value, kept: ir.Value) -> ir.Value:
    """Append the kept lanes' key and extra[start:start + 8] at ``kept``; the new count."""
    extra = _load(builder, extra_p, start, _V_I64)
    _compress_store(builder, key, keys_p, kept, keep)
    _compress_store(builder, extra, extra_p, kept, keep)
    popcount = _declare(builder, "llvm.ctpop.i8", _I8, [_I8])
    count = builder.call(popcount, [builder.bitcast(keep, _I8)])
    return builder.add(kept, builder.zext(count, _I64))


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
def keep_detected_block(typingctx, keys, extra, ikey, thresholds, start, n, kept, t_max):
    """Compact candidates start .. start + 7 (those < n): keep the ones in range (key not
    NONE) and detected, appending their key and ``extra`` at index ``kept``; returns the
    new ``kept``. Detected: (splitmix64(ikey ^ j) >> 11) < thresholds[min(d2, t_max)] for
    key = d2 << 32 | j, ``pair_uniform``'s draw.

    Reads and writes 8 slots from start and from kept: the arrays need 8 slots past n.
    kept <= start, so no unread candidate is overwritten.
    """
    sig = types.int64(keys, extra, types.uint64, thresholds, types.int64, types.int64,
                      types.int64, types.int64)

    def codegen(context, builder, signature, args):
        ikey_v, _, start_v, n_v, kept_v, t_max_v = args[2:]
        keys_p = _data(context, builder, signature.args[0], args[0])
        extra_p = _data(context, builder, signature.args[1], args[1])
        thresholds_p = _data(context, builder, signature.args[3], args[3])
        key, live = _in_range_lanes(builder, keys_p, start_v, n_v)
        agent = builder.and_(key, _vector_constant(0xFFFFFFFF))
        draw = builder.lshr(_splitmix64(builder, builder.xor(_splat(builder, ikey_v, _V_I64),
                                                             agent)), _vector_constant(11))
        d2 = builder.ashr(key, _vector_constant(32))
        cap = _splat(builder, t_max_v, _V_I64)
        row = builder.select(builder.icmp_signed("<", d2, cap), d2, cap)
        base = _splat(builder, builder.ptrtoint(thresholds_p, _I64), _V_I64)
        pointers = builder.inttoptr(builder.add(base, builder.shl(row, _vector_constant(3))),
                                    ir.VectorType(thresholds_p.type, LANES))
        name = f"llvm.masked.gather.v8i64.v8{thresholds_p.type.intrinsic_name}"
        gather = _declare(builder, name, _V_I64, [pointers.type, _I32, _V_I1, _V_I64])
        threshold = builder.call(gather, [pointers, ir.Constant(_I32, 8), live,
                                          _vector_constant(0)])
        keep = builder.and_(live, builder.icmp_signed("<", draw, threshold))
        return _append(builder, keys_p, extra_p, start_v, key, keep, kept_v)

    return sig, codegen


@intrinsic
def keep_in_range_block(typingctx, keys, extra, start, n, kept):
    """``keep_detected_block`` under perfect sensing: keep every candidate in range."""
    sig = types.int64(keys, extra, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        start_v, n_v, kept_v = args[2:]
        keys_p = _data(context, builder, signature.args[0], args[0])
        extra_p = _data(context, builder, signature.args[1], args[1])
        key, live = _in_range_lanes(builder, keys_p, start_v, n_v)
        return _append(builder, keys_p, extra_p, start_v, key, live, kept_v)

    return sig, codegen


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
