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
    """NUMBA_CPU_NAME (numba tunes for that CPU, not the host): the line names both; the
    extensions are the host's (numba keeps them unless NUMBA_CPU_FEATURES is set), or those
    of NUMBA_CPU_FEATURES."""
    script = (
        "import llvmlite.binding as llvm\n"
        "from swarm_env import machine\n"
        "d = machine.describe(2)\n"
        "assert d['target_cpu'] == 'haswell' and d['llvm_cpu'] == llvm.get_host_cpu_name()\n"
        "line = machine.summary(d)\n"
        "assert f\"({d['llvm_cpu']}, compiled for haswell; \" in line, line\n"
        "host = {n for n, on in llvm.get_host_cpu_features().items() if on}\n"
        "assert d['vector_extensions'] {check}, d\n"
        "print('ok')\n")
    host = "== [n for n in machine.VECTOR_EXTENSIONS if n in host]"
    assert_script_prints_ok(script.replace("{check}", host), 300,
                            NUMBA_CPU_NAME="haswell", NUMBA_CACHE_DIR=str(tmp_path))
    assert_script_prints_ok(script.replace("{check}", "== ['avx', 'avx2', 'fma']"), 300,
                            NUMBA_CPU_NAME="haswell", NUMBA_CPU_FEATURES="+avx,+avx2,+fma,-avx512f",
                            NUMBA_CACHE_DIR=str(tmp_path))
