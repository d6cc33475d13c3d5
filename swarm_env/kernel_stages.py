"""``swarm bench-stages``: where the dense sensing kernel's time goes, stage by stage.

A machine without hardware performance counters (most cloud VMs) cannot say which of the
kernel's steps costs what; this measures it by truncation instead. The kernel's arguments
are captured from a real step (``SwarmConfig.preset(preset, n_agents=N)`` as it comes, after
a few random steps), and copies of ``cell_grid._sense_dense`` are compiled that stop each
observer after a given stage (a ``continue`` inserted at the stage's end, ``STAGES``); the
copies and the whole kernel (compiled the same way) are called in alternating rounds, so
the machine's drift falls on every copy alike. A stage's cost is the difference between
its cut and the one before, taken within each round (the median over rounds): ns per
observer, one thread.

The stages are those of the narrow (int32, AVX2) build; the tool refuses where the kernel
takes its scalar loops. The truncated copies are timing instruments only: their outputs
are partial. The full copy's outputs are checked bit for bit against the kernel's.
"""

from __future__ import annotations

import argparse
import functools
import inspect
import math
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

HELP = "Time the dense sensing kernel's stages (ns per observer, by truncated copies)."

_I12 = " " * 12
_I16 = " " * 16


def _cut_before(marker: str, indent: str) -> tuple[str, str]:
    """An edit that ends each observer's iteration just before ``marker`` (``n >= 0`` always
    holds: the compiler cannot drop the stages before the cut as dead code)."""
    return marker, f"{indent}if n >= 0:\n{indent}    continue\n{marker}"


STAGES: tuple[tuple[str, str, tuple[str, str] | None], ...] = (
    ("scan", ("per-observer set-up and the scan of the rows of cells (range test, cones, "
              "compaction)"), _cut_before(_I12 + "if want_adjacent:\n", _I12)),
    ("adjacency", "the object detector's 8 cells",
     _cut_before(_I12 + "if narrowed:  # the nearest and the draws", _I12)),
    ("sector bounds", "each sector's pseudo-angle bounds",
     _cut_before(_I16 + "if imperfect:\n" + _I16 + "    n = detect_narrow(", _I16)),
    ("detection", "the nearest neighbour and the detection draws (imperfect sensing)",
     _cut_before(_I16 + "n = angles_in_span_narrow(", _I16)),
    ("pseudo-angles", "pseudo-angles of those detected, within the sectors' span",
     _cut_before(_I16 + "sector_minima_narrow(q, keys", _I16)),
    ("sector minima", "each sector's nearest (two min-reductions)",
     _cut_before(_I12 + "nn_out[i] = nn_best", _I12)),
    ("outputs", ("the nearest-neighbour distance, each sector's reading (its bearing from "
                 "the table, its type)"), None),
)
"""(name, what it adds, the edit that cuts the kernel after it; None: the whole kernel)."""
STAGE_NAMES = tuple(name for name, _, _ in STAGES)
ADDS = {name: adds for name, adds, _ in STAGES}


def kernel_source() -> str:
    """The source of ``cell_grid._sense_dense`` (what the copies are made from)."""
    from . import cell_grid

    return inspect.getsource(cell_grid._sense_dense)


@functools.cache
def truncated_kernel(stage: str) -> Callable[..., None]:
    """A serial copy of the dense kernel that stops each observer after ``stage`` (one of
    ``STAGE_NAMES``; "outputs": the whole kernel), compiled like ``sense_dense.serial``
    (not cached on disk: each copy compiles once a process, ~10 s)."""
    from numba import njit

    from . import cell_grid

    if stage not in STAGE_NAMES:
        raise ValueError(f"stage={stage!r} is invalid: allowed one of {list(STAGE_NAMES)}")
    source = kernel_source()
    edit = {name: e for name, _, e in STAGES}[stage]
    if edit is not None:
        marker, replacement = edit
        if source.count(marker) != 1:
            raise RuntimeError(f"stage {stage!r}: its cut marker is not in _sense_dense once "
                               f"(found {source.count(marker)} times); update STAGES")
        source = source.replace(marker, replacement)
    namespace = dict(vars(cell_grid))
    # our own kernel's source, edited at fixed markers: no outside input reaches exec
    exec(compile(source, f"<_sense_dense cut after {stage}>", "exec"), namespace)  # noqa: S102
    return njit(error_model="numpy")(namespace["_sense_dense"])


def capture_arguments(preset: str, n: int, warm_steps: int = 3) -> tuple[Any, ...]:
    """The arguments of the dense kernel's last call in ``warm_steps`` random steps of
    ``preset`` at ``n`` agents (``bench.bench_config``), with copies of its arrays; the
    steps run on one thread (the serial kernel). Raises where the step does not call the
    dense kernel or calls its scalar loops."""
    import numba

    from . import avx2, cell_grid
    from .bench import bench_config, world_stepper
    from .parallel import KernelPair

    if not avx2.AVX2_STEPS:
        raise RuntimeError("the stages are those of the AVX2 build; this CPU (or "
                           "NUMBA_DISABLE_JIT) takes the scalar loops")
    calls: list[tuple[Any, ...]] = []
    real = cell_grid.sense_dense

    def spy(*args: Any) -> None:
        calls.append(tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args))
        real.serial(*args)

    threads = numba.get_num_threads()
    step, reset, _ = world_stepper(bench_config(preset, n), n)
    numba.set_num_threads(1)
    reset()
    cell_grid.sense_dense = KernelPair(serial=spy, threaded=spy)  # one thread: serial
    try:
        for _ in range(warm_steps):
            step()
    finally:
        cell_grid.sense_dense = real
        numba.set_num_threads(threads)
    if not calls:
        raise RuntimeError(f"preset {preset!r} at {n} agents never called the dense kernel")
    args = calls[-1]
    if args[-1] is not True:
        raise RuntimeError("the captured call takes the kernel's scalar loops (narrow=None)")
    return args


def _position(name: str) -> int:
    from . import cell_grid

    return list(inspect.signature(cell_grid._sense_dense).parameters).index(name)


OUTPUTS = {name: _position(name) for name in ("out", "nn_out", "adjacent")}
"""Positions of the kernel's output arrays in its arguments."""


def outputs_of(kernel: Callable[..., None], args: tuple[Any, ...]) -> dict[str, np.ndarray]:
    """The kernel's outputs on fresh copies of the captured outputs (the inputs untouched)."""
    call = list(args)
    fresh = {name: args[k].copy() for name, k in OUTPUTS.items()}
    for name, k in OUTPUTS.items():
        call[k] = fresh[name]
    kernel(*call)
    return fresh


def _median_call(kernel: Callable[..., None], args: tuple[Any, ...], calls: int) -> float:
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        kernel(*args)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(args: tuple[Any, ...], stages: Sequence[str] = STAGE_NAMES, rounds: int = 9,
            calls: int = 5) -> list[dict[str, Any]]:
    """Per stage of ``stages`` (in ``STAGES`` order): ns per observer of the kernel cut after
    it (``cumulative_ns``: the median over ``rounds`` rounds, in each of which every copy
    runs ``calls`` calls, their median) and over the previous stage measured (``stage_ns``:
    the median of the rounds' differences, each taken within one round, so that the
    machine's drift between rounds cancels). The copies run in stage order in even rounds
    and in reverse in odd ones (against a bias of position)."""
    wanted = [name for name in STAGE_NAMES if name in stages]
    unknown = sorted(set(stages) - set(STAGE_NAMES))
    if unknown:
        raise ValueError(f"stages={unknown!r} are invalid: allowed {list(STAGE_NAMES)}")
    if rounds < 1 or calls < 1:
        raise ValueError(f"rounds={rounds!r}, calls={calls!r} are invalid: allowed ints >= 1")
    kernels = {name: truncated_kernel(name) for name in wanted}
    for kernel in kernels.values():
        kernel(*args)  # compile, and warm the caches
    per_round: dict[str, list[float]] = {name: [] for name in wanted}
    for r in range(rounds):
        for name in wanted if r % 2 == 0 else wanted[::-1]:
            per_round[name].append(_median_call(kernels[name], args, calls))
    scale = 1e9 / args[_position("order")].shape[0]
    rows = []
    previous = [0.0] * rounds
    for name in wanted:
        times = per_round[name]
        rows.append({"stage": name, "adds": ADDS[name],
                     "cumulative_ns": scale * statistics.median(times),
                     "stage_ns": scale * statistics.median(
                         [t - p for t, p in zip(times, previous)])})
        previous = times
    return rows


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="imperfect",
                        help="the preset measured, as it comes (default imperfect)")
    parser.add_argument("--n-agents", type=int, nargs="+", default=[2000],
                        help="swarm sizes (default 2000)")
    parser.add_argument("--stages", nargs="+", default=list(STAGE_NAMES), metavar="STAGE",
                        help=f"cuts to time, of {', '.join(STAGE_NAMES)} (default all)")
    parser.add_argument("--rounds", type=int, default=9,
                        help="alternating rounds (default 9; the median is kept)")
    parser.add_argument("--calls", type=int, default=0,
                        help="calls of each copy a round (default: about 50 ms of kernel)")
    parser.add_argument("--json", metavar="PATH", help="also write the figures (- for stdout)")


def _calls_for(n: int) -> int:
    """Calls a round for about 50 ms of kernel at ~500 ns an observer."""
    return max(1, min(200, math.ceil(0.05 / (500e-9 * n))))


def run(args: argparse.Namespace) -> int:
    from . import machine
    from .bench import json_path_error, write_json
    from .config import PRESETS

    if args.preset not in PRESETS:
        print(f"--preset={args.preset!r} is invalid: allowed one of {list(PRESETS)}",
              file=sys.stderr)
        return 2
    for name, value, low in (("--n-agents", min(args.n_agents), 2), ("--rounds", args.rounds, 1),
                             ("--calls", args.calls, 0)):
        if value < low:
            print(f"{name}={value!r} is invalid: allowed ints >= {low}", file=sys.stderr)
            return 2
    unknown = sorted(set(args.stages) - set(STAGE_NAMES))
    if unknown:
        print(f"--stages {' '.join(unknown)} is invalid: allowed {', '.join(STAGE_NAMES)}",
              file=sys.stderr)
        return 2
    bad_path = json_path_error(args.json)
    if bad_path:
        print(bad_path, file=sys.stderr)
        return 2
    description = machine.describe(1)
    print(f"Dense sensing kernel by stage, {args.preset!r} as it comes, on "
          f"{machine.summary(description)}; ns per observer, medians of {args.rounds} "
          "alternating rounds")
    results: dict[str, Any] = {"machine": description, "preset": args.preset, "sizes": []}
    for n in args.n_agents:
        try:
            captured = capture_arguments(args.preset, n)
        except RuntimeError as err:
            print(f"N = {n}: {err}", file=sys.stderr)
            return 1
        rows = measure(captured, args.stages, args.rounds, args.calls or _calls_for(n))
        total = rows[-1]["cumulative_ns"]
        observers = captured[_position("order")].shape[0]
        print(f"\nN = {n:,} ({observers:,} observers)")
        print(f"{'stage':<15}{'cumulative':>12}{'stage':>9}{'share':>8}  adds")
        for row in rows:
            print(f"{row['stage']:<15}{row['cumulative_ns']:>12.1f}{row['stage_ns']:>9.1f}"
                  f"{100 * row['stage_ns'] / total:>7.1f}%  {row['adds']}")
        results["sizes"].append({"n_agents": n, "observers": int(observers),
                                 "rows": rows})
    if args.json:
        write_json(results, args.json)
    return 0
