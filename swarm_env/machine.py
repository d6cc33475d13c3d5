"""What a speed figure was measured on: the CPU, the vector extensions numba compiles for,
and the threads (``swarm bench`` prints it beside every table)."""

from __future__ import annotations

import platform
from pathlib import Path

VECTOR_EXTENSIONS: tuple[str, ...] = (
    "sse4.2", "avx", "avx2", "fma", "avx512f", "avx512bw", "avx512dq", "avx512vl",
    "avx512vbmi2", "neon", "sve")
"""The extensions worth naming (LLVM's feature names), in this order."""


def cpu_model() -> str:
    """The CPU's model name (Linux: /proc/cpuinfo), else what ``platform`` says."""
    info = Path("/proc/cpuinfo")
    if info.exists():
        for line in info.read_text(errors="replace").splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "Model", "Hardware") and value.strip():
                return value.strip()
    return platform.processor() or platform.machine() or "unknown CPU"


def target_cpu() -> str:
    """The CPU numba compiles the kernels for, as LLVM names it: NUMBA_CPU_NAME where set
    (and not "host"), else the host's."""
    import llvmlite.binding as llvm
    from numba.core import config

    if config.CPU_NAME and config.CPU_NAME != "host":
        return str(config.CPU_NAME)
    return llvm.get_host_cpu_name()


def vector_extensions() -> list[str]:
    """The vector extensions of ``VECTOR_EXTENSIONS`` that numba's target has (what the
    kernels are compiled with): NUMBA_CPU_FEATURES' where set, else the host's (numba takes
    the host's features even where NUMBA_CPU_NAME names another CPU: the name only tunes)."""
    import llvmlite.binding as llvm
    from numba.core import config

    if config.CPU_FEATURES:
        features = {f[1:] for f in config.CPU_FEATURES.split(",") if f.startswith("+")}
    else:
        features = {name for name, on in llvm.get_host_cpu_features().items() if on}
    return [name for name in VECTOR_EXTENSIONS if name in features]


def describe(threads: int | None = None) -> dict[str, object]:
    """{cpu, llvm_cpu, target_cpu, vector_extensions, threads, cores} of this machine
    (``llvm_cpu``: the host's LLVM name; ``target_cpu`` and ``vector_extensions``: what
    numba compiles for; ``threads``: the numba threads the figures used, default numba's)."""
    import os

    import llvmlite.binding as llvm
    import numba

    return {"cpu": cpu_model(), "llvm_cpu": llvm.get_host_cpu_name(),
            "target_cpu": target_cpu(), "vector_extensions": vector_extensions(),
            "threads": threads if threads is not None else numba.config.NUMBA_NUM_THREADS,
            "cores": os.cpu_count()}


def summary(description: dict[str, object]) -> str:
    """One line: 'AMD EPYC (znver3; avx2 fma ...), 1 thread of 2 cores', or 'AMD EPYC
    (znver5, compiled for znver3; ...)' where numba compiles for another CPU."""
    named = " ".join(description["vector_extensions"]) or "no vector extensions named"
    cpu = description["llvm_cpu"]
    target = description.get("target_cpu", cpu)
    if target != cpu:
        cpu = f"{cpu}, compiled for {target}"
    threads = description["threads"]
    return (f"{description['cpu']} ({cpu}; {named}), "
            f"{threads} thread{'s' if threads != 1 else ''} of {description['cores']} cores")
