"""Numba's on-disk caches of this project's kernels, dropped when any of their sources change.

Numba keys a cached kernel on its own source file's modification time and size only. A
kernel inlines functions and LLVM intrinsics from other modules (``cell_grid``'s sensing
kernel takes ``avx2``'s steps and ``kernels.splitmix64``; ``baselines``'
controller takes ``swarm_env.directions``), so after an edit or a ``git pull`` that changes
only those (an editable install, as the README's set-up makes), the cached kernel would go
on running the old code: other bits, silently. ``drop_stale_caches`` (called when
``swarm_env`` and ``baselines`` are imported, before any kernel compiles) keeps, in each
cache directory, a stamp of the sources of both packages, and when the stamp differs
deletes that directory's cache files (``*.nbi``, ``*.nbc``), so the kernels compile anew
once. Set ``SWARM_KEEP_NUMBA_CACHE=1`` to skip it.

Nor does numba's index key on all the settings that change the code it emits (its own
``NUMBA_*`` variables, ``NUMBA_SETTINGS``): a kernel compiled once under
``NUMBA_ENABLE_PROFILING=1`` (for ``perf``: with debug info, and in its machine code
out-of-line calls for ``min`` and ``max`` of two numbers) was loaded by every later process
and ran 13 % slower (0.454 against 0.400 ms a call of the sensing kernel at N = 2,000, AMD
EPYC znver5, three alternating processes each). The stamp holds those settings too.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import sys
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType

PACKAGES = ("swarm_env", "baselines")
"""The packages whose sources make one stamp (their kernels inline each other's code)."""
STAMP_NAME = "swarm_sources.stamp"
"""The stamp's file name, in each cache directory."""
CACHE_SUFFIXES = (".nbi", ".nbc")
"""Numba's index and data files."""
NUMBA_SETTINGS = ("OPT", "LOOP_VECTORIZE", "SLP_VECTORIZE", "ENABLE_AVX", "DEBUGINFO_DEFAULT",
                  "ENABLE_PROFILING", "BOUNDSCHECK", "EXTEND_VARIABLE_LIFETIMES",
                  "DISABLE_INTEL_SVML")
"""``numba.core.config`` settings that change the code numba emits, which its cache index
may not key on (it keys on the target CPU and its features; ``ENABLE_AVX`` may reach those,
and is kept here to be sure)."""


def sources_stamp(roots: Iterable[Path]) -> str:
    """A hex digest of every ``*.py`` file's path (relative to its root) and bytes, in order."""
    digest = hashlib.blake2b(digest_size=16)
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            digest.update(str(path.relative_to(root.parent)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def package_roots() -> list[Path]:
    """The directories of ``PACKAGES`` that are on the path (one without the other is fine;
    ``find_spec`` answers an imported one from ``sys.modules``, and imports nothing else)."""
    specs = (importlib.util.find_spec(name) for name in PACKAGES)
    return [Path(spec.origin).parent for spec in specs
            if spec is not None and spec.origin is not None]


def module_members(module: ModuleType) -> list[tuple[str, object]]:
    """(name, value) of a module's globals, each ``parallel.KernelPair`` as its two
    dispatchers (``name.serial``, ``name.threaded``)."""
    from .parallel import KernelPair

    members: list[tuple[str, object]] = []
    for name, value in vars(module).items():
        if isinstance(value, KernelPair):
            members += [(f"{name}.serial", value.serial), (f"{name}.threaded", value.threaded)]
        else:
            members.append((name, value))
    return members


def cache_dirs(modules: Iterable[ModuleType]) -> set[Path]:
    """The directories numba caches these modules' kernels in (``cache=True`` dispatchers;
    wherever numba's locator put them: ``__pycache__``, ``NUMBA_CACHE_DIR`` or the user's)."""
    dirs = set()
    for module in modules:
        for _, value in module_members(module):
            cache = getattr(value, "_cache", None)
            path = getattr(cache, "_cache_path", None)
            if path is not None and getattr(value, "py_func", None) is not None \
                    and value.py_func.__module__ == module.__name__:
                dirs.add(Path(path))
    return dirs


def settings_stamp() -> str:
    """The values of ``NUMBA_SETTINGS`` in this process, as one string."""
    from numba.core import config

    return repr([(name, getattr(config, name, None)) for name in NUMBA_SETTINGS])


@functools.cache
def current_stamp() -> str:
    """``sources_stamp`` of ``package_roots()`` and ``settings_stamp()``, computed once a
    process."""
    return f"{sources_stamp(package_roots())} {settings_stamp()}"


def package_modules(package: str) -> list[ModuleType]:
    """The imported modules of ``package`` (its submodules)."""
    return [m for name, m in list(sys.modules.items())
            if name.startswith(f"{package}.") and m is not None]


def drop_stale_caches(modules: Iterable[ModuleType], stamp: str | None = None) -> list[Path]:
    """Delete the cache files in the modules' cache directories whose stamp is not
    ``stamp`` (default: ``current_stamp()``), then write it there. Returns the files
    deleted. Errors (a read-only directory) leave that directory as it is."""
    if os.environ.get("SWARM_KEEP_NUMBA_CACHE") == "1":
        return []
    dirs = cache_dirs(modules)
    if not dirs:
        return []
    stamp = current_stamp() if stamp is None else stamp
    deleted = []
    for directory in sorted(dirs):
        stamp_file = directory / STAMP_NAME
        try:
            if stamp_file.read_text() == stamp:
                continue
        except OSError:
            pass  # none yet (or unreadable): drop and write
        try:
            directory.mkdir(parents=True, exist_ok=True)
            for path in directory.iterdir():
                if path.suffix in CACHE_SUFFIXES:
                    path.unlink(missing_ok=True)
                    deleted.append(path)
            temporary = stamp_file.with_name(f"{STAMP_NAME}.{os.getpid()}")
            temporary.write_text(stamp)
            temporary.replace(stamp_file)
        except OSError:
            continue
    return deleted
