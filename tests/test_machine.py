"""What ``swarm bench`` and ``swarm fingerprint`` say a figure was measured on."""

from __future__ import annotations

import llvmlite.binding as llvm
from conftest import assert_script_prints_ok

from swarm_env import machine


def test_by_default_the_target_is_the_host() -> None:
    description = machine.describe(1)
    assert description["target_cpu"] == description["llvm_cpu"] == llvm.get_host_cpu_name()
    host = {name for name, on in llvm.get_host_cpu_features().items() if on}
    assert description["vector_extensions"] == [
        name for name in machine.VECTOR_EXTENSIONS if name in host]
    line = machine.summary(description)
    assert line.startswith(f"{description['cpu']} ({description['llvm_cpu']}; ")
    assert "compiled for" not in line and line.endswith(f"1 thread of {description['cores']} cores")


def test_a_named_numba_target_is_said(tmp_path) -> None:
    """NUMBA_CPU_NAME (numba compiles for that CPU, not the host's): the line names both;
    with NUMBA_CPU_FEATURES the extensions are those features, without them none are
    listed (llvmlite cannot list a named CPU's)."""
    script = (
        "import llvmlite.binding as llvm\n"
        "from swarm_env import machine\n"
        "d = machine.describe(2)\n"
        "assert d['target_cpu'] == 'haswell' and d['llvm_cpu'] == llvm.get_host_cpu_name()\n"
        "line = machine.summary(d)\n"
        "assert f\"({d['llvm_cpu']}, compiled for haswell; \" in line, line\n"
        "assert d['vector_extensions'] {check}, d\n"
        "print('ok')\n")
    assert_script_prints_ok(script.replace("{check}", "is None"), 300,
                            NUMBA_CPU_NAME="haswell", NUMBA_CACHE_DIR=str(tmp_path))
    assert_script_prints_ok(script.replace("{check}", "== ['avx', 'avx2', 'fma']"), 300,
                            NUMBA_CPU_NAME="haswell", NUMBA_CPU_FEATURES="+avx,+avx2,+fma,-avx512f",
                            NUMBA_CACHE_DIR=str(tmp_path))
