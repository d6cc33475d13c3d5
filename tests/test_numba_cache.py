"""Numba caches are dropped when any source of the packages changes (``swarm_env.numba_cache``)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import types
from pathlib import Path

from swarm_env import numba_cache


def _fake_module(name: str, cache_dir: Path) -> types.ModuleType:
    """A module holding one object shaped like a ``cache=True`` dispatcher."""
    module = types.ModuleType(name)

    def kernel() -> None:
        """A stand-in kernel."""

    kernel.__module__ = name
    dispatcher = types.SimpleNamespace(py_func=kernel,
                                       _cache=types.SimpleNamespace(_cache_path=str(cache_dir)))
    module.kernel = dispatcher
    return module


def test_cache_files_go_when_the_stamp_changes(tmp_path) -> None:
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    for name in ("m.f-1.py311.nbi", "m.f-1.py311.1.nbc", "m.cpython-311.pyc"):
        (cache / name).write_text("x")
    module = _fake_module("m", cache)
    deleted = numba_cache.drop_stale_caches([module], stamp="one")
    assert sorted(p.name for p in deleted) == ["m.f-1.py311.1.nbc", "m.f-1.py311.nbi"]
    assert sorted(p.name for p in cache.iterdir()) == ["m.cpython-311.pyc",
                                                       numba_cache.STAMP_NAME]
    (cache / "m.g-2.py311.nbi").write_text("x")  # compiled since, under the same sources
    assert numba_cache.drop_stale_caches([module], stamp="one") == []
    assert [p.name for p in numba_cache.drop_stale_caches([module], stamp="two")] == [
        "m.g-2.py311.nbi"]
    assert (cache / numba_cache.STAMP_NAME).read_text() == "two"


def test_a_missing_cache_directory_is_made_with_its_stamp(tmp_path) -> None:
    cache = tmp_path / "not_yet"
    assert numba_cache.drop_stale_caches([_fake_module("m", cache)], stamp="s") == []
    assert (cache / numba_cache.STAMP_NAME).read_text() == "s"


def test_the_stamp_follows_every_source_file(tmp_path) -> None:
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "a.py").write_text("A = 1\n")
    (package / "sub" / "b.py").write_text("B = 1\n")
    first = numba_cache.sources_stamp([package])
    assert numba_cache.sources_stamp([package]) == first
    (package / "sub" / "b.py").write_text("B = 2\n")
    assert numba_cache.sources_stamp([package]) != first


def test_the_stamp_follows_numbas_code_settings(tmp_path) -> None:
    """A process with another setting that changes the emitted code (here
    NUMBA_ENABLE_PROFILING, whose kernels numba's own index would hand to every later
    process) has another stamp; the same settings give the same stamp."""
    script = "from swarm_env import numba_cache; print(numba_cache.current_stamp())"

    def stamp(**environ: str) -> str:
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_ENABLE_PROFILING"}
        env["SWARM_KEEP_NUMBA_CACHE"] = "1"  # leave the project's caches alone, and put
        env["NUMBA_CACHE_DIR"] = str(tmp_path)  # what its import compiles elsewhere
        done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                              timeout=300, env={**env, **environ}, check=False)
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout.strip()

    plain = stamp()
    assert plain == numba_cache.current_stamp() and "('ENABLE_PROFILING', 0)" in plain
    profiled = stamp(NUMBA_ENABLE_PROFILING="1")
    assert profiled != plain and profiled.split()[0] == plain.split()[0]


def test_the_packages_caches_are_stamped_on_import() -> None:
    dirs = numba_cache.cache_dirs(numba_cache.package_modules("swarm_env"))
    assert dirs, "no cache=True kernel found in swarm_env"
    for directory in dirs:
        assert (directory / numba_cache.STAMP_NAME).read_text() == numba_cache.current_stamp()


def test_an_edit_to_an_inlined_helper_reaches_the_cached_kernel(tmp_path) -> None:
    """Numba keys a cache on the kernel's own file only: after an edit to a helper it
    inlines, the cached kernel still runs the old helper; the guard recompiles it."""
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    helper = package / "helper.py"
    helper.write_text("from numba import njit\n\n\n@njit(inline='always')\ndef value():\n"
                      "    return 1\n")
    (package / "user.py").write_text(textwrap.dedent("""\
        from numba import njit

        from .helper import value


        @njit(cache=True)
        def kernel():
            return value()
        """))
    script = textwrap.dedent(f"""\
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        import pkg.user
        from pathlib import Path
        from swarm_env import numba_cache
        if sys.argv[1] == "guard":
            stamp = numba_cache.sources_stamp([Path({str(package)!r})])
            numba_cache.drop_stale_caches([pkg.user], stamp=stamp)
        print(pkg.user.kernel())
        """)
    env = {**os.environ, "NUMBA_CACHE_DIR": ""}
    env.pop("NUMBA_CACHE_DIR")

    def run(mode: str) -> str:
        done = subprocess.run([sys.executable, "-c", script, mode], capture_output=True,
                              text=True, timeout=300, env=env, check=False)
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout.strip()

    assert run("guard") == "1"  # compiled and cached, the stamp written
    helper.write_text(helper.read_text().replace("return 1", "return 2"))
    assert run("none") == "1", "numba now sees the helper's edit: the guard may go"
    assert run("guard") == "2"
    assert run("none") == "2"  # the fresh cache, kept


def test_no_two_cached_kernels_share_a_cache_file() -> None:
    """Numba names a cache file by module, qualified name and line, and keys its entries by
    bytecode and signature, not by compile options: the serial and threaded dispatchers of
    one function would share entries (``parallel.threaded_njit`` keeps them apart)."""
    from swarm_env import numba_cache as cache

    owners: dict[tuple[str, str], str] = {}
    threaded = 0
    for module in cache.package_modules("swarm_env") + cache.package_modules("baselines"):
        for name, value in cache.module_members(module):
            files = getattr(getattr(value, "_cache", None), "_cache_file", None)
            if files is None or getattr(value, "py_func", None) is None \
                    or value.py_func.__module__ != module.__name__:
                continue
            key = (str(value._cache._cache_path), files._index_name)
            where = f"{module.__name__}.{name}"
            assert key not in owners, f"{where} and {owners[key]} share {key[1]}"
            owners[key] = where
            threaded += bool(value.targetoptions.get("parallel"))
    assert threaded >= 5, "the threaded kernels were not found"


def test_a_threaded_copy_is_not_handed_the_serial_code(tmp_path) -> None:
    """A process that compiles and caches a function's serial dispatcher, then one that
    calls only its threaded one: with ``threaded_njit`` the second runs threaded code (numba
    starts its threading layer); with ``njit(cache=True, parallel=True)`` of the same
    function it is handed the serial code from the cache."""
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "kern.py").write_text(textwrap.dedent("""\
        import numpy as np
        from numba import njit, prange

        from swarm_env.parallel import threaded_njit


        def _total(a):
            s = np.zeros(a.shape[0])
            for i in prange(a.shape[0]):
                s[i] = a[i] * 2.0
            return s.sum()


        serial = njit(cache=True)(_total)
        threaded = threaded_njit(_total)
        shared = njit(cache=True, parallel=True)(_total)
        """))
    script = textwrap.dedent(f"""\
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        import numba
        import numpy as np
        import pkg.kern
        assert getattr(pkg.kern, sys.argv[1])(np.ones(64)) == 128.0
        try:
            numba.threading_layer()
            print("threaded")
        except ValueError:  # no threaded code has run
            print("serial")
        """)
    env = {**os.environ, "NUMBA_NUM_THREADS": "2", "SWARM_KEEP_NUMBA_CACHE": "1"}
    env.pop("NUMBA_CACHE_DIR", None)

    def run(which: str) -> str:
        done = subprocess.run([sys.executable, "-c", script, which], capture_output=True,
                              text=True, timeout=300, env=env, check=False)
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout.strip()

    assert run("serial") == "serial"  # compiled and cached
    assert run("threaded") == "threaded"
    assert run("shared") == "serial", "numba now keys its cache on options: the copy may go"
