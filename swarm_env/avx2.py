"""AVX2 steps of the dense sensing kernel: int16 and int32 lanes, table-driven compaction.

The scalar loops of :mod:`swarm_env.cell_grid` spend most of their time in three places
LLVM's loop vectoriser leaves poor or scalar: the scan of the candidates (int64 lanes,
whose multiplies and minima AVX2 lacks and emulates), the compaction of those in range and
detected (a loop with a dependent store index never vectorises) and the pseudo-angles and
per-sector minima over the few candidates kept (short loops). These intrinsics
write those steps as LLVM vector IR that maps onto AVX2:

* ``scan_run_narrow``: the scan over 32-bit copies of the grid (``narrow_grid``: each
  member's coordinates as an int16 pair, taken modulo 2**16, and its int32 id; 8 members a
  register), the range test, the drop of those behind every sector's reach (the cross
  products with the rays of ``cell_grid.behind_cones``; kept within the nearest-neighbour
  radius) and the compaction of the others' ids and packed offsets in the same pass. One
  ``vpsubw`` gives 8 offsets (exact: a run's members lie within 2**15 inches of the
  observer), and the squared distance and each cross product are one ``vpmaddwd``
  (``_pmaddwd``) where int32 lanes took two multiplies and an add or subtract; the later
  passes take the squared distance from the packed offset (``_offset_d2``), so the scan
  stores two arrays, not three. That took the kernel to 0.962 x its time at 2,000 agents and
  0.932 x at 1,000,000 (alternating calls on captured arguments of ``imperfect`` as it
  comes, one thread, a Zen 3 without AVX-512). The compress is ``vpermd`` with a
  permutation from a table (``COMPRESS_8``: for each 8-bit mask, the lanes kept, in
  order), then a full-width store: unselected lanes land after the kept ones and are
  overwritten by the next block.
* ``detect_narrow`` (imperfect sensing; ``nearest_narrow`` under perfect): over those in
  range, 8 a step, the squared distance from the packed offset, the nearest neighbour (a
  lexicographic (d2, id) minimum in int32 lanes), the counter-based detection draw
  (``kernels.splitmix64`` over two 4 x int64 halves: the same bits) against the threshold
  table and the compaction of those detected, in place. The draw's top 32 bits meet the
  threshold's (``thresholds_high``: one ``vpgatherdd`` of 8 lanes from a table half the
  size, one compare, one ``movmsk``);
  only where they tie (odds 2**-32 a lane) does the block take the exact 53-bit test
  (``vpgatherdq``: LLVM would split a gather into scalar loads on AMD CPUs). That first
  test took the kernel to 0.968 x its time at 2,000 agents and 0.955 x at 1,000,000
  (paired, captured arguments, a Zen 3).
  The draws come after the range test (half the candidates scanned are out of range);
  fusing them into the scan measured slower on a Zen 3.
* ``angles_in_span_narrow``: over those kept, 4 a step, the packed key (d2 << 32 | id, d2
  from the offset) and the pseudo-angle (the IEEE operations of ``cell_grid.pseudo_angle``:
  the same bits), keeping those within some sector's reach (``COMPRESS_4``: ``vpermd`` over
  int32 pairs), with their narrow packed offsets.
* ``sector_minima_narrow``: sector by sector, the least key surely inside and maybe inside
  (``cell_grid._nearest_in_sector``'s two min-reductions), 4 candidates a step, as
  doubles (key | the bits of 1.0 is 1 + key / 2**52, normal, ordered like the key):
  AVX2 has a double minimum but no int64 one. (The sectors as lanes measured slower with
  4-lane registers.) The surely-inside minimum carries its candidate's packed offset (a
  compare and two selects for its minimum), so the kernel takes the reading's bearing
  without reading the winner's coordinates: in a world of 1,000,000 agents those reads
  miss the caches (the kernel took 0.875 x its time without them there, paired, on a
  Zen 3; 1.006 x at 2,000, within the machine's noise).

The lanes past a run's end (the blocks are whole) are masked (their int32 arithmetic
may wrap: they are members of other cells or the grid's far sentinels; indices into the
threshold table are clamped unsigned). Only the compress (``llvm.x86.avx2.permd``) and
the gather need x86 instructions; ``AVX2_STEPS`` says whether the CPU numba compiles for
has them (elsewhere these intrinsics compile to a portable lane-by-lane form, which the
kernel does not take: the scalar loops run, with the same results; under
NUMBA_DISABLE_JIT too). CPUs with AVX-512 run these steps too (numba compiles them for
the host, so LLVM may widen what it likes): an 8-lane int64 build for AVX-512 (the scan,
detection draws and compress fused in one pass, the sectors as lanes of the minima) measured
1.03 x these steps on a Zen 5 (242 against 250 ns per observer at N = 2,000, 247 against
254 at 100,000, alternating calls on a captured step; 0.99 and 1.01 x on a whole
``Swarm.step``, alternating chunks), and was removed.

Where the time goes (N = 2,000, ``imperfect``, one thread, AMD EPYC Zen 3 without
AVX-512, about 445 ns per observer): a ``perf record -e cpu-clock`` profile of the kernel's
machine code, by address range, gives the scan 39 % (most of it the compress: the mask, the
permutation row's load, ``vpermd``, the stores and the running count), the detection pass
17 %, the sector minima 13 %, writing the outputs 12 %, the pseudo-angles 8 % and the
per-observer set-up 5 %. The cell shape hardly matters now: 8 x 64 to 32 x 64 inch cells
time within 1 % of 16 x 128, 16 x 32 7 % slower (the scan's per-run cost against its
overscan). The drop of candidates behind the sectors (the scan's cones) took 4 % off a
step at N = 2,000 and 5 % at 100,000 (``imperfect`` as it comes, coverage on; in-process
A/B against the same kernel with no cone).
On a Zen 5 (AVX-512; numba compiles these steps for it), N = 2,000, about 200-250 ns per
observer, the same kind of profile (14,000 samples of the kernel on a captured step) gives
the scan 24 %, the detection pass 18 %, the pseudo-angles 14 %, the sector minima 17 %,
writing the outputs 9 % and the rest (per-observer set-up, the rows of cells, the object
detector) 19 %: no step is more than a quarter of the kernel. (Profile with ``perf record``
and a plain build: kernels compiled under ``NUMBA_ENABLE_PROFILING=1`` are slower, see
``numba_cache``.)
The scan's and the pseudo-angle pass's tests as sign bits read by one ``vmovmskps`` /
``vmovmskpd`` (``_sign_bits``; as vectors of i1, each compare was packed to 16-bit lanes:
3 instructions more a compare) took the kernel from 468-517 to 432-448 ns per observer
(alternating processes, the least of 200 calls each); in the detection pass they measured
no faster, and it keeps its i1 masks.
"""

from __future__ import annotations

import llvmlite.binding as llvm
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils, config
from numba.extending import intrinsic


def _target_has_avx2() -> bool:
    """Whether the CPU numba compiles for has AVX2 (numba's own configuration first)."""
    if config.CPU_FEATURES:
        return "+avx2" in config.CPU_FEATURES.split(",")
    if config.CPU_NAME and config.CPU_NAME != "host":
        return config.CPU_NAME in _AVX2_CPU_NAMES
    return bool(llvm.get_host_cpu_features().get("avx2", False))


_AVX2_CPU_NAMES = {"haswell", "broadwell", "skylake", "skylake-avx512", "cascadelake",
                   "cooperlake", "cannonlake", "icelake-client", "icelake-server", "tigerlake",
                   "rocketlake", "alderlake", "raptorlake", "meteorlake", "sapphirerapids",
                   "emeraldrapids", "graniterapids", "znver1", "znver2", "znver3", "znver4",
                   "znver5", "x86-64-v3", "x86-64-v4"}

AVX2_STEPS = _target_has_avx2() and not config.DISABLE_JIT
"""Whether these intrinsics can run here (AVX2 target, JIT on)."""

LANES = 8
"""Lanes of the scan's and the detection pass's running outputs (``adjacency``,
``nearest``)."""
_NONE = 0x7FFFFFFFFFFFFFFF
"""``cell_grid.NONE`` (this module cannot import cell_grid; a test checks)."""
_ADJACENT_DIRECTION = 0x1_2300_4765
"""``cell_grid.ADJACENT_DIRECTION``."""

OFFSET_BIAS32 = 1024
"""Added to each half of a narrow packed offset (dx + b) | (dy + b) << 16 (|dx|, |dy| <= the
range < 1024 for the candidates kept)."""
NARROW_LIMIT = 1 << 29
"""The narrow steps take ids below this (int32 lanes, packed keys); ``narrow_grid`` checks.
Coordinates have no limit: the scan's differences are taken modulo 2**16, exact within a run."""

_I1 = ir.IntType(1)
_I4 = ir.IntType(4)
_I8 = ir.IntType(8)
_I32 = ir.IntType(32)
_I64 = ir.IntType(64)
_F64 = ir.DoubleType()
_V8_I32 = ir.VectorType(_I32, 8)
_V16_I16 = ir.VectorType(ir.IntType(16), 16)
_V8_I64 = ir.VectorType(_I64, 8)
_V4_I32 = ir.VectorType(_I32, 4)
_V4_I64 = ir.VectorType(_I64, 4)
_V4_F64 = ir.VectorType(_F64, 4)
_V4_I1 = ir.VectorType(_I1, 4)
_ONE_BITS = 0x3FF0000000000000
"""Bits of 1.0: key | this, as a double, is 1 + key / 2**52 (keys < 2**52), so the double
minimum (one instruction on AVX2, where the int64 one takes two) orders keys, in normal
numbers (denormals would be flushed where a library set the FTZ/DAZ flags)."""
_NONE_F = 2.0
"""The double of "no candidate" (above every key's)."""


def compress_table(lanes: int) -> np.ndarray:
    """(2**lanes, 8) int32: row m lists, in order, the int32 lanes of the elements selected
    by mask m (8 int32 lanes: 8 elements, or 4 int64 ones as lane pairs), then zeros."""
    width = 8 // lanes
    table = np.zeros((2**lanes, 8), np.int32)
    for m in range(2**lanes):
        k = 0
        for lane in range(lanes):
            if m >> lane & 1:
                for part in range(width):
                    table[m, k] = lane * width + part
                    k += 1
    return table


COMPRESS_8 = compress_table(8)
"""``vpermd`` indices compressing 8 int32 lanes by an 8-bit mask."""
COMPRESS_4 = compress_table(4)
"""``vpermd`` indices compressing 4 int64 lanes (as int32 pairs) by a 4-bit mask."""


def _declare(builder: ir.IRBuilder, name: str, ret: ir.Type, args: list[ir.Type]):
    return cgutils.get_or_insert_function(builder.module, ir.FunctionType(ret, args), name)


def _data(context, builder, array_type, array_value) -> ir.Value:
    return context.make_array(array_type)(context, builder, array_value).data


def pseudo_angle_ir(builder: ir.IRBuilder, fdx: ir.Value, fdy: ir.Value, hc: ir.Value,
                    hs: ir.Value) -> ir.Value:
    """IR of ``cell_grid.pseudo_angle`` of offsets (fdx, fdy) turned by a heading (cos hc,
    sin hs), over vectors of doubles of any width, with the same IEEE operations (the same
    bits)."""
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


def _const(vector_type: ir.VectorType, value) -> ir.Constant:
    return ir.Constant(vector_type, [value] * vector_type.count)


def _splat(builder: ir.IRBuilder, value: ir.Value, vector_type: ir.VectorType) -> ir.Value:
    one = builder.insert_element(ir.Constant(vector_type, ir.Undefined), value,
                                 ir.Constant(_I32, 0))
    return builder.shuffle_vector(one, ir.Constant(vector_type, ir.Undefined),
                                  ir.Constant(ir.VectorType(_I32, vector_type.count),
                                              [0] * vector_type.count))


def _vload(builder: ir.IRBuilder, base: ir.Value, index: ir.Value, vector_type: ir.Type,
           align: int) -> ir.Value:
    pointer = builder.bitcast(builder.gep(base, [index]), vector_type.as_pointer())
    return builder.load(pointer, align=align)


def _vstore(builder: ir.IRBuilder, value: ir.Value, base: ir.Value, index: ir.Value,
            align: int) -> None:
    pointer = builder.bitcast(builder.gep(base, [index]), value.type.as_pointer())
    builder.store(value, pointer, align=align)


def _permd(builder: ir.IRBuilder, value: ir.Value, indices: ir.Value) -> ir.Value:
    """``vpermd``: lane k of the result is lane indices[k] of value (8 x int32); elsewhere
    (no AVX2: the kernels compile but do not take these steps) lane by lane."""
    if AVX2_STEPS:
        permd = _declare(builder, "llvm.x86.avx2.permd", _V8_I32, [_V8_I32, _V8_I32])
        return builder.call(permd, [value, indices])
    result = ir.Constant(_V8_I32, ir.Undefined)
    for k in range(8):
        lane = builder.extract_element(indices, ir.Constant(_I32, k))
        result = builder.insert_element(result, builder.extract_element(value, lane),
                                        ir.Constant(_I32, k))
    return result


def _gather(builder: ir.IRBuilder, table: ir.Value, index: ir.Value) -> ir.Value:
    """table[index[k]] for 4 int32 indices into an int64 table (``vpgatherdq``: LLVM
    would split it into scalar loads on AMD CPUs; elsewhere, LLVM's generic gather)."""
    return _gather_lanes(builder, table, index, _V4_I64, "llvm.x86.avx2.gather.d.q.256")


def _gather32(builder: ir.IRBuilder, table: ir.Value, index: ir.Value) -> ir.Value:
    """table[index[k]] for 8 int32 indices into an int32 table (``vpgatherdd``; elsewhere,
    LLVM's generic gather)."""
    return _gather_lanes(builder, table, index, _V8_I32, "llvm.x86.avx2.gather.d.d.256")


def _gather_lanes(builder: ir.IRBuilder, table: ir.Value, index: ir.Value,
                  result: ir.VectorType, avx2_name: str) -> ir.Value:
    """table[index[k]] for a vector of int32 indices, as ``result`` (one lane an index):
    the AVX2 gather ``avx2_name`` where the CPU has it, else LLVM's generic gather."""
    lanes = result.count
    width = result.element.width // 8  # bytes an element
    if AVX2_STEPS:
        gather = _declare(builder, avx2_name, result,
                          [result, ir.PointerType(_I8), index.type, result, _I8])
        return builder.call(gather, [_const(result, 0), builder.bitcast(table, ir.PointerType(
            _I8)), index, _const(result, -1), ir.Constant(_I8, width)])
    wide = ir.VectorType(_I64, lanes)
    base = _splat(builder, builder.ptrtoint(table, _I64), wide)
    offsets = builder.shl(builder.zext(index, wide), _const(wide, width.bit_length() - 1))
    pointers = builder.inttoptr(builder.add(base, offsets), ir.VectorType(table.type, lanes))
    name = (f"llvm.masked.gather.v{lanes}i{result.element.width}"
            f".v{lanes}{table.type.intrinsic_name}")
    mask = ir.VectorType(_I1, lanes)
    gather = _declare(builder, name, result, [pointers.type, _I32, mask, result])
    return builder.call(gather, [pointers, ir.Constant(_I32, width), _const(mask, 1),
                                 _const(result, 0)])


_V8_F32 = ir.VectorType(ir.FloatType(), 8)


def _sign_bits(builder: ir.IRBuilder, lanes: ir.Value) -> ir.Value:
    """The sign bits of 8 x int32 (or 4 x int64) lanes as an int64 bit mask (``vmovmskps``,
    ``vmovmskpd``; elsewhere a compare and a bitcast). The kernels build their tests as sign
    bits (x < y: the sign of x - y where that cannot wrap) and combine them bitwise: as
    vectors of i1, AVX2's lowering packs each compare to 16-bit lanes first."""
    count = lanes.type.count
    if AVX2_STEPS:
        floats = _V8_F32 if count == 8 else _V4_F64
        name = "llvm.x86.avx.movmsk.ps.256" if count == 8 else "llvm.x86.avx.movmsk.pd.256"
        movmsk = _declare(builder, name, _I32, [floats])
        return builder.zext(builder.call(movmsk, [builder.bitcast(lanes, floats)]), _I64)
    negative = builder.icmp_signed("<", lanes, ir.Constant(lanes.type, [0] * count))
    return builder.zext(builder.bitcast(negative, ir.IntType(count)), _I64)


def _mask_bits(builder: ir.IRBuilder, mask: ir.Value, bits: ir.IntType) -> ir.Value:
    """A vector of i1 as an int64 bit mask (the detection pass's: there the sign bits of
    ``_sign_bits`` measured no faster)."""
    return builder.zext(builder.bitcast(mask, bits), _I64)


def _popcount(builder: ir.IRBuilder, value: ir.Value) -> ir.Value:
    popcount = _declare(builder, "llvm.ctpop.i64", _I64, [_I64])
    return builder.call(popcount, [value])


def _splitmix64(builder: ir.IRBuilder, z: ir.Value) -> ir.Value:
    """``kernels.splitmix64`` over 4 int64 lanes (wrapping 64-bit arithmetic)."""
    z = builder.add(z, _const(_V4_I64, 0x9E3779B97F4A7C15 - 2**64))
    z = builder.mul(builder.xor(z, builder.lshr(z, _const(_V4_I64, 30))),
                    _const(_V4_I64, 0xBF58476D1CE4E5B9 - 2**64))
    z = builder.mul(builder.xor(z, builder.lshr(z, _const(_V4_I64, 27))),
                    _const(_V4_I64, 0x94D049BB133111EB - 2**64))
    return builder.xor(z, builder.lshr(z, _const(_V4_I64, 31)))


def _fmin(builder: ir.IRBuilder, a: ir.Value, b: ir.Value) -> ir.Value:
    """a < b ? a : b over doubles (``vminpd``)."""
    return builder.select(builder.fcmp_ordered("<", a, b), a, b)


def _pmaddwd(builder: ir.IRBuilder, a: ir.Value, b: ir.Value) -> ir.Value:
    """``vpmaddwd``: lane k of the result (8 x int32) is a[2k] b[2k] + a[2k+1] b[2k+1] over
    16 x int16 lanes (exact, but for all four -32768); elsewhere (no AVX2) the same sum
    lane by lane."""
    if AVX2_STEPS:
        pmadd = _declare(builder, "llvm.x86.avx2.pmadd.wd", _V8_I32, [_V16_I16, _V16_I16])
        return builder.call(pmadd, [a, b])
    wide = ir.VectorType(_I32, 16)
    products = builder.mul(builder.sext(a, wide), builder.sext(b, wide))
    even = builder.shuffle_vector(products, products, ir.Constant(_V8_I32, list(range(0, 16, 2))))
    odd = builder.shuffle_vector(products, products, ir.Constant(_V8_I32, list(range(1, 16, 2))))
    return builder.add(even, odd)


def _pair(builder: ir.IRBuilder, low: ir.Value, high: ir.Value) -> ir.Value:
    """8 x (low, high) int16 pairs (int64 scalars, taken modulo 2**16) as 16 x int16."""
    packed = builder.or_(builder.and_(low, ir.Constant(_I64, 0xFFFF)),
                         builder.shl(builder.and_(high, ir.Constant(_I64, 0xFFFF)),
                                     ir.Constant(_I64, 16)))
    return builder.bitcast(_splat(builder, builder.trunc(packed, _I32), _V8_I32), _V16_I16)


def _offset_d2(builder: ir.IRBuilder, packed: ir.Value) -> ir.Value:
    """dx**2 + dy**2 (8 x int32) of 8 narrow packed offsets (dx + b) | (dy + b) << 16
    (``OFFSET_BIAS32``): the pairs less the bias, one ``vpmaddwd``."""
    pairs = builder.sub(builder.bitcast(packed, _V16_I16), _const(_V16_I16, OFFSET_BIAS32))
    return _pmaddwd(builder, pairs, pairs)


@intrinsic
def scan_run_narrow(typingctx, xys, ids, first, length, xi, yi, r2, nn_r2, cone, table,
                    id_out, offset_out, kept, adjacency):
    """Scan the run of grid members ``first .. first + length - 1`` (``narrow_grid``'s
    int16 coordinate pairs and int32 ids, read in whole blocks of 8): append at ``kept``
    the id and narrow packed offset (``OFFSET_BIAS32``; the later passes take the squared
    distance from it, ``_offset_d2``) of each member in range (0 < d2 <= r2, int32) that
    is not behind the observer (``cone``) or is within the nearest-neighbour radius
    (d2 <= nn_r2); returns the new count.

    The offsets are int16 differences of coordinates taken modulo 2**16, exact for every
    member of a run (its cells lie within the range plus a cell of the observer: under
    2**15 inches); d2 and the cones' cross products are one ``vpmaddwd`` each. ``xi``,
    ``yi``: the observer's coordinates relative to the grid's origin (int64); ``cone``:
    (5,) int64 ``behind_cones`` row of the observer's heading (a member at offset d is
    behind when cross(a, d) > 0 and (or, ``union``) cross(b, d) < 0; a = b = 0: none is);
    ``table``: ``COMPRESS_8``; ``adjacency``: (8,) int64 running lanes of the adjacency
    bits (``cell_grid._scan_run``), of every member in range. The outputs need room for
    kept + 8.
    """
    i64 = types.int64
    sig = i64(xys, ids, i64, i64, i64, i64, i64, i64, cone, table, id_out, offset_out, i64,
              adjacency)

    def codegen(context, builder, signature, args):
        xys_p, ids_p = (_data(context, builder, signature.args[k], args[k]) for k in range(2))
        first, length, xi, yi, r2, nn_r2 = args[2:8]
        cone_p = _data(context, builder, signature.args[8], args[8])
        table_p, id_p, off_p = (_data(context, builder, signature.args[k], args[k])
                                for k in range(9, 12))
        kept_in = args[12]
        adj_p = _data(context, builder, signature.args[13], args[13])
        own = _pair(builder, xi, yi)
        # d2 <= r2 as the sign of d2 - (r2 + 1) (r2 < MAX_RANGE**2: no wrap)
        r2_v = _splat(builder, builder.trunc(builder.add(r2, ir.Constant(_I64, 1)), _I32),
                      _V8_I32)
        nn_r2_v = _splat(builder, builder.trunc(builder.add(nn_r2, ir.Constant(_I64, 1)), _I32),
                         _V8_I32)
        ax, ay, bx, by = (builder.load(builder.gep(cone_p, [ir.Constant(_I64, k)]))
                          for k in range(4))
        # cross(a, d) = ax dy - ay dx: the pairs (dx, dy) times (-ay, ax), summed
        zero64 = ir.Constant(_I64, 0)
        ray_a = _pair(builder, builder.sub(zero64, ay), ax)
        ray_b = _pair(builder, builder.sub(zero64, by), bx)
        union = builder.icmp_signed("!=", builder.load(builder.gep(
            cone_p, [ir.Constant(_I64, 4)])), ir.Constant(_I64, 0))
        length_v = _splat(builder, builder.trunc(length, _I32), _V8_I32)
        iota = ir.Constant(_V8_I32, list(range(8)))
        zero = _const(_V8_I32, 0)
        bias = _const(_V16_I16, OFFSET_BIAS32)
        adj_slot = cgutils.alloca_once_value(builder, _vload(builder, adj_p, ir.Constant(
            _I64, 0), _V8_I64, 8))
        kept_slot = cgutils.alloca_once_value(builder, kept_in)
        blocks = builder.ashr(builder.add(length, ir.Constant(_I64, 7)), ir.Constant(_I64, 3))
        with cgutils.for_range(builder, blocks) as loop:
            skip = builder.shl(loop.index, ir.Constant(_I64, 3))
            start = builder.add(first, skip)
            dxy = builder.sub(builder.bitcast(_vload(builder, xys_p, start, _V8_I32, 4),
                                              _V16_I16), own)
            agent = _vload(builder, ids_p, start, _V8_I32, 4)
            d2 = _pmaddwd(builder, dxy, dxy)
            # The tests as sign bits of int32 lanes (x < y: the sign of x - y, exact for the
            # lanes in range), combined bitwise and read by one movmsk: as i1 vectors, AVX2
            # lowering packs every compare to 16-bit lanes first.
            in_run = builder.sub(builder.add(_splat(builder, builder.trunc(skip, _I32),
                                                    _V8_I32), iota), length_v)
            real = builder.and_(in_run, builder.sub(zero, d2))  # in the run, d2 > 0
            # Behind the observer, beyond every sector's reach: in no sector.
            past_a = builder.sub(zero, _pmaddwd(builder, dxy, ray_a))
            short_of_b = _pmaddwd(builder, dxy, ray_b)
            behind = builder.select(union, builder.or_(past_a, short_of_b),
                                    builder.and_(past_a, short_of_b))
            seen = builder.or_(builder.not_(behind), builder.sub(d2, nn_r2_v))
            valid = builder.and_(builder.and_(real, builder.sub(d2, r2_v)), seen)
            adjacent_sign = builder.and_(real, builder.sub(d2, _const(_V8_I32, 3)))
            any_adjacent = builder.icmp_unsigned("!=", _sign_bits(builder, adjacent_sign),
                                                 ir.Constant(_I64, 0))
            with builder.if_then(any_adjacent, likely=False):  # rare: neighbours 1 cell away
                adjacent = builder.icmp_signed("<", adjacent_sign, zero)
                pairs = builder.bitcast(dxy, _V8_I32)
                dx64 = builder.sext(builder.ashr(builder.shl(pairs, _const(_V8_I32, 16)),
                                                 _const(_V8_I32, 16)), _V8_I64)
                dy64 = builder.sext(builder.ashr(pairs, _const(_V8_I32, 16)), _V8_I64)
                code = builder.and_(builder.shl(builder.add(builder.add(dx64, builder.mul(
                    dy64, _const(_V8_I64, 3))), _const(_V8_I64, 4)), _const(_V8_I64, 2)),
                    _const(_V8_I64, 63))
                direction = builder.and_(builder.lshr(_const(_V8_I64, _ADJACENT_DIRECTION),
                                                      code), _const(_V8_I64, 15))
                bit = builder.select(adjacent, builder.shl(_const(_V8_I64, 1), direction),
                                     _const(_V8_I64, 0))
                builder.store(builder.or_(builder.load(adj_slot), bit), adj_slot)
            # (dx + bias) | (dy + bias) << 16: the pairs plus the bias (in [0, 2 bias) for
            # the members kept)
            offset = builder.bitcast(builder.add(dxy, bias), _V8_I32)
            mask = _sign_bits(builder, valid)
            order = _vload(builder, table_p, builder.shl(mask, ir.Constant(_I64, 3)), _V8_I32,
                           4)
            kept = builder.load(kept_slot)
            _vstore(builder, _permd(builder, agent, order), id_p, kept, 4)
            _vstore(builder, _permd(builder, offset, order), off_p, kept, 4)
            builder.store(builder.add(kept, _popcount(builder, mask)), kept_slot)
        _vstore(builder, builder.load(adj_slot), adj_p, ir.Constant(_I64, 0), 8)
        return builder.load(kept_slot)

    return sig, codegen


def _half(builder: ir.IRBuilder, value: ir.Value, high: bool) -> ir.Value:
    """Lanes 0-3 (or 4-7) of 8 x int32, as 4 x int32."""
    lanes = [4, 5, 6, 7] if high else [0, 1, 2, 3]
    return builder.shuffle_vector(value, ir.Constant(value.type, ir.Undefined),
                                  ir.Constant(_V4_I32, lanes))


def _high_halves(builder: ir.IRBuilder, low: ir.Value, high: ir.Value) -> ir.Value:
    """The upper 32 bits of 4 + 4 int64 lanes, as 8 x int32 (lanes of ``low`` first)."""
    a = builder.bitcast(low, _V8_I32)
    b = builder.bitcast(high, _V8_I32)
    return builder.shuffle_vector(a, b, ir.Constant(_V8_I32, [1, 3, 5, 7, 9, 11, 13, 15]))


def _sign_of_true(builder: ir.IRBuilder, mask: ir.Value) -> ir.Value:
    """An 8 x i1 test as an int64 bit mask, through int32 lanes of all ones (``vpcmpgtd``
    then ``vmovmskps``, not the packs that an i1 vector's bitcast takes on AVX2)."""
    return _sign_bits(builder, builder.sext(mask, _V8_I32))


def _detect_codegen(context, builder, signature, args, detect: bool) -> ir.Value:
    id_p, off_p = (_data(context, builder, signature.args[k], args[k]) for k in range(2))
    n, ikey, nn_r2, t_max = args[2:6]
    thresholds_p, high_p, table_p, nn_p = (_data(context, builder, signature.args[k], args[k])
                                           for k in (6, 7, 8, 9))
    n_v = _splat(builder, builder.trunc(n, _I32), _V8_I32)
    ikey_v = _splat(builder, ikey, _V4_I64)
    nn_r2_v = _splat(builder, builder.trunc(nn_r2, _I32), _V8_I32)
    t_max_v = _splat(builder, builder.trunc(t_max, _I32), _V4_I32)
    t_max_8 = _splat(builder, builder.trunc(t_max, _I32), _V8_I32)
    flip = _const(_V8_I32, -(2**31))  # int32 xor this: unsigned order as signed
    iota = ir.Constant(_V8_I32, list(range(8)))
    # The nearest so far, lexicographic (d2, id) over 8 int32 lanes (none: d2 0x7FFFFFFF,
    # id -1, which pack into NONE).
    nn_d2_slot = cgutils.alloca_once_value(builder, _const(_V8_I32, 0x7FFFFFFF))
    nn_id_slot = cgutils.alloca_once_value(builder, _const(_V8_I32, -1))
    kept_slot = cgutils.alloca_once_value(builder, ir.Constant(_I64, 0))
    blocks = builder.ashr(builder.add(n, ir.Constant(_I64, 7)), ir.Constant(_I64, 3))
    with cgutils.for_range(builder, blocks) as loop:
        start = builder.shl(loop.index, ir.Constant(_I64, 3))
        offset = _vload(builder, off_p, start, _V8_I32, 4)
        d2 = _offset_d2(builder, offset)  # lanes past n: anything
        agent = _vload(builder, id_p, start, _V8_I32, 4)
        valid = builder.icmp_signed("<", builder.add(_splat(builder, builder.trunc(
            start, _I32), _V8_I32), iota), n_v)
        near = builder.and_(valid, builder.icmp_signed("<=", d2, nn_r2_v))
        nn_d2 = builder.load(nn_d2_slot)
        nn_id = builder.load(nn_id_slot)
        better = builder.and_(near, builder.or_(
            builder.icmp_signed("<", d2, nn_d2),
            builder.and_(builder.icmp_signed("==", d2, nn_d2),
                         builder.icmp_unsigned("<", agent, nn_id))))
        builder.store(builder.select(better, d2, nn_d2), nn_d2_slot)
        builder.store(builder.select(better, agent, nn_id), nn_id_slot)
        if detect:
            # The draw's top 32 bits against the threshold's (thresholds_high, 8 lanes, one
            # gather from a table half the size): they decide unless equal (odds 2**-32 a
            # lane), and then the exact 53-bit test below does.
            hashes = [_splitmix64(builder, builder.xor(ikey_v, builder.zext(
                _half(builder, agent, high), _V4_I64))) for high in (False, True)]
            draw_high = _high_halves(builder, hashes[0], hashes[1])
            # lanes past n hold anything: an unsigned min keeps every index in the table
            index8 = builder.select(builder.icmp_unsigned("<", d2, t_max_8), d2, t_max_8)
            threshold_high = _gather32(builder, high_p, index8)
            valid_bits = _mask_bits(builder, valid, _I8)
            below = _sign_of_true(builder, builder.icmp_signed(
                "<", builder.xor(draw_high, flip), builder.xor(threshold_high, flip)))
            tied = builder.and_(_sign_of_true(builder, builder.icmp_signed(
                "==", draw_high, threshold_high)), valid_bits)
            mask_slot = cgutils.alloca_once_value(builder, below)
            builder.store(below, mask_slot)
            with builder.if_then(builder.icmp_unsigned("!=", tied, ir.Constant(_I64, 0)),
                                 likely=False):
                bits = []
                for high in (False, True):
                    d2_h = _half(builder, d2, high)
                    draw = builder.lshr(hashes[int(high)], _const(_V4_I64, 11))
                    index = builder.select(builder.icmp_unsigned("<", d2_h, t_max_v), d2_h,
                                           t_max_v)
                    threshold = _gather(builder, thresholds_p, index)
                    bits.append(_mask_bits(builder, builder.icmp_signed("<", draw, threshold),
                                           _I4))
                builder.store(builder.or_(bits[0], builder.shl(bits[1], ir.Constant(_I64, 4))),
                              mask_slot)
            mask = builder.and_(builder.load(mask_slot), valid_bits)
            order = _vload(builder, table_p, builder.shl(mask, ir.Constant(_I64, 3)), _V8_I32, 4)
            kept = builder.load(kept_slot)
            for base_p, value in ((id_p, agent), (off_p, offset)):
                _vstore(builder, _permd(builder, value, order), base_p, kept, 4)
            builder.store(builder.add(kept, _popcount(builder, mask)), kept_slot)
    nn_key = builder.or_(builder.shl(builder.zext(builder.load(nn_d2_slot), _V8_I64),
                                     _const(_V8_I64, 32)),
                         builder.zext(builder.load(nn_id_slot), _V8_I64))
    _vstore(builder, nn_key, nn_p, ir.Constant(_I64, 0), 8)
    return builder.load(kept_slot) if detect else n


def _detect_signature(ids, offsets, thresholds, thresholds_high, table, nearest):
    i64 = types.int64
    return i64(ids, offsets, i64, types.uint64, i64, i64, thresholds, thresholds_high, table,
               nearest)


def thresholds_high(thresholds: np.ndarray) -> np.ndarray:
    """(size,) int32: the top 32 of each threshold's 53 bits (``thresholds >> 21``, as
    unsigned bits; 2**53, a certain detection, saturates and is settled by the exact test),
    for ``detect_narrow``."""
    high = np.minimum(np.asarray(thresholds, np.int64) >> 21, 2**32 - 1)
    return high.astype(np.uint32).view(np.int32)


@intrinsic
def detect_narrow(typingctx, ids, offsets, n, ikey, nn_r2, t_max, thresholds,
                  thresholds_high, table, nearest):
    """Over the n candidates in range of ``scan_run_narrow`` (8 a step): keep, compacted in
    place and in order, those detected ((splitmix64(ikey ^ id) >> 11) < thresholds[min(d2,
    t_max)], the draw of ``cell_grid._keep_detected``); returns how many.

    ``thresholds_high``: ``thresholds_high(thresholds)`` (the test's top 32 bits, which
    decide it but where equal); ``table``: ``COMPRESS_8``; ``nearest``: (8,) int64, set to
    the lanes' least packed key (d2 << 32 | id) with d2 <= nn_r2 among all n (detected or
    not). Room for n + 8.
    """
    sig = _detect_signature(ids, offsets, thresholds, thresholds_high, table, nearest)

    def codegen(context, builder, signature, args):
        return _detect_codegen(context, builder, signature, args, detect=True)

    return sig, codegen


@intrinsic
def nearest_narrow(typingctx, ids, offsets, n, ikey, nn_r2, t_max, thresholds,
                   thresholds_high, table, nearest):
    """``detect_narrow``'s ``nearest`` alone (perfect sensing: every candidate kept; returns
    n; ``ikey``, ``t_max``, the thresholds and ``table`` unused)."""
    sig = _detect_signature(ids, offsets, thresholds, thresholds_high, table, nearest)

    def codegen(context, builder, signature, args):
        return _detect_codegen(context, builder, signature, args, detect=False)

    return sig, codegen


@intrinsic
def angles_in_span_narrow(typingctx, ids, offsets, n, hc, hs, span_lo, span_hi, table,
                          keys, q, kept_offsets):
    """Packed keys (d2 << 32 | id) and pseudo-angles (narrow offsets turned by the heading,
    cos hc, sin hs, with the IEEE operations of ``cell_grid.pseudo_angle``) of the n
    candidates, keeping, compacted in order, those with span_lo <= q < span_hi (4 a
    step), with their narrow packed offsets (int64, in ``kept_offsets``); returns how many,
    with 4 NaN in q after them (in no sector).

    ``table``: ``COMPRESS_4``; ``keys``, ``q``, ``kept_offsets``: room for n + 4.
    """
    f64 = types.float64
    sig = types.int64(ids, offsets, types.int64, f64, f64, f64, f64, table, keys, q,
                      kept_offsets)

    def codegen(context, builder, signature, args):
        id_p, off_p = (_data(context, builder, signature.args[k], args[k]) for k in range(2))
        n = args[2]
        hc, hs, span_lo, span_hi = args[3:7]
        table_p, keys_p, q_p, kept_off_p = (_data(context, builder, signature.args[k], args[k])
                                            for k in range(7, 11))
        q_bits_p = builder.bitcast(q_p, _I64.as_pointer())
        n_v = _splat(builder, builder.trunc(n, _I32), _V4_I32)
        hc_v, hs_v, lo_v, hi_v = (_splat(builder, v, _V4_F64)
                                  for v in (hc, hs, span_lo, span_hi))
        iota = ir.Constant(_V4_I32, list(range(4)))
        bias = _const(_V4_I32, OFFSET_BIAS32)
        kept_slot = cgutils.alloca_once_value(builder, ir.Constant(_I64, 0))
        blocks = builder.ashr(builder.add(n, ir.Constant(_I64, 3)), ir.Constant(_I64, 2))
        with cgutils.for_range(builder, blocks) as loop:
            start = builder.shl(loop.index, ir.Constant(_I64, 2))
            agent = _vload(builder, id_p, start, _V4_I32, 4)
            packed = _vload(builder, off_p, start, _V4_I32, 4)
            dx = builder.sub(builder.and_(packed, _const(_V4_I32, 0xFFFF)), bias)
            dy = builder.sub(builder.lshr(packed, _const(_V4_I32, 16)), bias)
            d2 = builder.add(builder.mul(dx, dx), builder.mul(dy, dy))
            key = builder.or_(builder.shl(builder.zext(d2, _V4_I64), _const(_V4_I64, 32)),
                              builder.zext(agent, _V4_I64))
            qv = pseudo_angle_ir(builder, builder.sitofp(dx, _V4_F64),
                                 builder.sitofp(dy, _V4_F64), hc_v, hs_v)
            # span_lo <= q < span_hi as sign bits: q - lo >= +0 exactly when q >= lo (a
            # flushed underflow keeps its sign), q - hi < 0 when q < hi (infinite edges too);
            # the lanes past n (any q, NaN too) are masked by the sign of lane - n.
            above_lo = builder.not_(builder.bitcast(builder.fsub(qv, lo_v), _V4_I64))
            below_hi = builder.bitcast(builder.fsub(qv, hi_v), _V4_I64)
            in_n = builder.sext(builder.sub(builder.add(_splat(builder, builder.trunc(
                start, _I32), _V4_I32), iota), n_v), _V4_I64)
            mask = _sign_bits(builder, builder.and_(in_n, builder.and_(above_lo, below_hi)))
            order = _vload(builder, table_p, builder.shl(mask, ir.Constant(_I64, 3)), _V8_I32,
                           4)
            kept = builder.load(kept_slot)
            for value, base in ((key, keys_p), (builder.bitcast(qv, _V4_I64), q_bits_p),
                                (builder.zext(packed, _V4_I64), kept_off_p)):
                moved = _permd(builder, builder.bitcast(value, _V8_I32), order)
                _vstore(builder, builder.bitcast(moved, _V4_I64), base, kept, 8)
            builder.store(builder.add(kept, _popcount(builder, mask)), kept_slot)
        kept = builder.load(kept_slot)
        _vstore(builder, _const(_V4_F64, float("nan")), q_p, kept, 8)  # padding: in no sector
        return kept

    return sig, codegen


@intrinsic
def sector_minima_narrow(typingctx, q, keys, n, bounds, n_sectors, seam_q, best, wide,
                         payloads, best_payload):
    """``cell_grid._nearest_in_sector``'s two min-reductions, 4 candidates a step, sector by
    sector: for each sector s < n_sectors, the least key among candidates 0 .. n - 1 surely
    inside it (``best[s]``, with that candidate's ``payloads`` entry in ``best_payload[s]``,
    anything where none is) and among those that may be inside (``wide[s]``), NONE if none.

    ``bounds``: (5, S') float64 rows lo_in, hi_in, lo_out, hi_out, touch
    (``cell_grid._sector_bounds`` of each sector, touch 1.0 or 0.0): surely inside when
    lo_in < q < hi_in and q is not behind (|q| < seam_q); maybe inside when lo_out <= q <
    hi_out, or when q is behind and touch > 0. NaN q (the observer itself) is in none.
    ``q`` NaN past n (in no sector, as ``angles_in_span_narrow`` leaves it); keys < 2**52.
    """
    sig = types.void(q, keys, types.int64, bounds, types.int64, types.float64, best, wide,
                     payloads, best_payload)

    def codegen(context, builder, signature, args):
        q_v, keys_v, n, bounds_v, n_sectors, seam, best_v, wide_v, payloads_v, pay_v = args
        q_p = _data(context, builder, signature.args[0], q_v)
        keys_p = _data(context, builder, signature.args[1], keys_v)
        bounds_a = context.make_array(signature.args[3])(context, builder, bounds_v)
        best_p = _data(context, builder, signature.args[6], best_v)
        wide_p = _data(context, builder, signature.args[7], wide_v)
        payloads_p = _data(context, builder, signature.args[8], payloads_v)
        pay_p = _data(context, builder, signature.args[9], pay_v)
        row = builder.extract_value(bounds_a.shape, 1)
        one_bits = _const(_V4_I64, _ONE_BITS)
        none_f = _const(_V4_F64, _NONE_F)
        seam_hi = _splat(builder, seam, _V4_F64)
        seam_lo = _splat(builder, builder.fneg(seam), _V4_F64)
        blocks = builder.ashr(builder.add(n, ir.Constant(_I64, 3)), ir.Constant(_I64, 2))
        with cgutils.for_range(builder, n_sectors) as sector:
            s = sector.index
            lo_in, hi_in, lo_out, hi_out, touch = (
                _splat(builder, builder.load(builder.gep(bounds_a.data, [builder.add(
                    builder.mul(row, ir.Constant(_I64, r)), s)])), _V4_F64) for r in range(5))
            touches = builder.fcmp_ordered(">", touch, _const(_V4_F64, 0.0))
            best_slot = cgutils.alloca_once_value(builder, none_f)
            wide_slot = cgutils.alloca_once_value(builder, none_f)
            pay_slot = cgutils.alloca_once_value(builder, _const(_V4_I64, 0))
            builder.store(none_f, best_slot)
            builder.store(none_f, wide_slot)
            with cgutils.for_range(builder, blocks) as loop:
                start = builder.shl(loop.index, ir.Constant(_I64, 2))
                qv = _vload(builder, q_p, start, _V4_F64, 8)
                key = builder.bitcast(builder.or_(_vload(builder, keys_p, start, _V4_I64, 8),
                                                  one_bits), _V4_F64)
                behind = builder.or_(builder.fcmp_ordered("<=", qv, seam_lo),
                                     builder.fcmp_ordered(">=", qv, seam_hi))
                sure = builder.and_(builder.fcmp_ordered(">", qv, lo_in),
                                    builder.fcmp_ordered("<", qv, hi_in))
                sure = builder.and_(sure, builder.not_(behind))
                maybe = builder.and_(builder.fcmp_ordered(">=", qv, lo_out),
                                     builder.fcmp_ordered("<", qv, hi_out))
                maybe = builder.or_(maybe, builder.and_(behind, touches))
                # best carries its candidate's payload: a compare and two selects (the
                # least of the surely-inside keys is the same as _fmin's)
                payload = _vload(builder, payloads_p, start, _V4_I64, 8)
                best_so_far = builder.load(best_slot)
                better = builder.fcmp_ordered("<", builder.select(sure, key, none_f),
                                              best_so_far)
                builder.store(builder.select(better, key, best_so_far), best_slot)
                builder.store(builder.select(better, payload, builder.load(pay_slot)), pay_slot)
                builder.store(_fmin(builder, builder.load(wide_slot),
                                    builder.select(maybe, key, none_f)), wide_slot)
            for slot, out_p in ((best_slot, best_p), (wide_slot, wide_p)):
                v = builder.load(slot)
                lanes = [builder.extract_element(v, ir.Constant(_I32, k)) for k in range(4)]
                if slot is best_slot:
                    pays = builder.load(pay_slot)
                    pay_lanes = [builder.extract_element(pays, ir.Constant(_I32, k))
                                 for k in range(4)]
                    pairs = []
                    for a, b in ((0, 1), (2, 3)):
                        first = builder.fcmp_ordered("<", lanes[a], lanes[b])
                        pairs.append((builder.select(first, lanes[a], lanes[b]),
                                      builder.select(first, pay_lanes[a], pay_lanes[b])))
                    first = builder.fcmp_ordered("<", pairs[0][0], pairs[1][0])
                    least = builder.select(first, pairs[0][0], pairs[1][0])
                    builder.store(builder.select(first, pairs[0][1], pairs[1][1]),
                                  builder.gep(pay_p, [s]))
                else:
                    least = _fmin(builder, _fmin(builder, lanes[0], lanes[1]),
                                  _fmin(builder, lanes[2], lanes[3]))
                bits = builder.bitcast(least, _I64)
                found = builder.fcmp_ordered("<", least, ir.Constant(_F64, _NONE_F))
                result = builder.select(found, builder.sub(bits, ir.Constant(_I64, _ONE_BITS)),
                                        ir.Constant(_I64, _NONE))
                builder.store(result, builder.gep(out_p, [s]))
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def narrow_grid(xs, ys, ids, origin_x, origin_y):
    """(xys, ids) int32 copies of a dense grid (with the sentinels) for ``scan_run_narrow``:
    xys holds (xs - origin_x) mod 2**16 in its low half and (ys - origin_y) mod 2**16 in its
    high half; two empty arrays when some id would not fit (``NARROW_LIMIT``)."""
    m = xs.shape[0]
    fits = True
    for t in range(m):
        fits &= ids[t] < NARROW_LIMIT
    if not fits:
        return np.empty(0, np.int32), np.empty(0, np.int32)
    xy32 = np.empty(m, np.int32)
    id32 = np.empty(m, np.int32)
    for t in range(m):
        xy32[t] = np.int32(((xs[t] - origin_x) & 0xFFFF) | (((ys[t] - origin_y) & 0xFFFF) << 16))
        id32[t] = np.int32(ids[t])
    return xy32, id32
