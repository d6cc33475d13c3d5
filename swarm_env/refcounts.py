"""CPython reference counts and dict versions of a fixed list of objects, read in one pass.

:mod:`swarm_env.step_objects` asks each ParallelEnv step whether any of its 3 N + 2
objects gained a referrer from outside. ``sys.getrefcount`` costs about 55 ns an object
(0.33 ms a step at N = 2,000 on a 2-core AMD EPYC, LLVM znver1, CPython 3.11). In
CPython's default build on a 64-bit machine every object begins with its reference count
(a ``Py_ssize_t`` at offset 0). :class:`WatchedObjects` reads that word for all its
objects in one numba loop, from the addresses ``id()`` gives (the list it keeps holds the
objects alive, and CPython never moves an object).

``RAW_READS`` says whether this interpreter passed a layout check at import: probe
objects' words at offset 0 must move by one when a reference is added and dropped and
differ from ``sys.getrefcount`` by the same constant for all; a dict's word at offset 16
(``ma_used``, after the count and the type pointer) must be its length, which places the
version word below. Elsewhere (another implementation, a free-threaded build, a 32-bit
build, numba's JIT off) the counts come from ``sys.getrefcount``; counts from the two
sources are compared only with counts from the same source.

A dict's version (``ma_version_tag``, PEP 509, the word after ``ma_used``) takes a new
value at every change to the dict: an entry set, added or deleted, ``clear``, ``update``,
``pop``. ``RAW_VERSIONS`` says whether an import-time check saw it do so for each of those
changes, and stay put when the dict was only read (it did on CPython 3.11 here); elsewhere
:meth:`WatchedObjects.dict_versions` returns None and the caller must assume every dict
changed.
"""

from __future__ import annotations

import sys
import sysconfig
from collections.abc import Sequence
from sys import getrefcount

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import config
from numba.extending import intrinsic

DICT_SIZE_OFFSET = 16
"""Bytes from a dict's start to ``ma_used`` (after the count and the type pointer)."""

DICT_VERSION_OFFSET = 24
"""Bytes from a dict's start to ``ma_version_tag`` (after ``ma_used``)."""

HIGHER, SAME, LOWER = 1, 0, -1
"""What :meth:`WatchedObjects.compare` returns: some count is above what it was (and
maybe others below), every count is as it was, or some are below and none above."""


@intrinsic
def _word_at(typingctx, address):
    """The int64 at byte address ``address`` (an int64)."""
    if not isinstance(address, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        pointer = builder.inttoptr(args[0], ir.IntType(64).as_pointer())
        return builder.load(pointer)

    return types.int64(types.int64), codegen


@njit(cache=True)
def _words(addresses: np.ndarray, offset: int, out: np.ndarray) -> None:
    """out[k] = the int64 at addresses[k] + offset."""
    for k in range(addresses.size):
        out[k] = _word_at(addresses[k] + offset)


def _read_words(addresses: np.ndarray, offset: int) -> np.ndarray:
    """(len(addresses),) int64: the words at addresses[k] + offset."""
    out = np.empty(addresses.size, np.int64)
    _words(addresses, offset, out)
    return out


@njit(cache=True)
def _compare(addresses: np.ndarray, offset: int, expected: np.ndarray) -> int:
    """HIGHER at the first word above ``expected``; else LOWER if any is below; else SAME."""
    lower = False
    for k in range(addresses.size):
        word = _word_at(addresses[k] + offset)
        if word > expected[k]:
            return 1
        if word < expected[k]:
            lower = True
    return -1 if lower else 0


def _raw_reads_hold() -> bool:
    """Whether raw words read as reference counts and dict sizes here (see the module)."""
    if (sys.implementation.name != "cpython" or sys.maxsize != 2**63 - 1
            or sysconfig.get_config_var("Py_GIL_DISABLED") or config.DISABLE_JIT):
        return False
    probes: list[object] = [{}, {"a": 1}, dict.fromkeys(range(9)), np.zeros(3), [1, 2], object()]
    addresses = np.fromiter(map(id, probes), np.int64, len(probes))
    before = _read_words(addresses, 0)
    extra = list(probes)  # one more referrer each
    added = _read_words(addresses, 0)
    del extra
    dropped = _read_words(addresses, 0)
    offsets = before - np.fromiter(map(getrefcount, probes), np.int64, len(probes))
    return (bool(np.all(added == before + 1)) and bool(np.all(dropped == before))
            and bool(np.all(offsets == offsets[0])) and bool(np.all(before >= 1))
            and _read_words(addresses, DICT_SIZE_OFFSET)[:3].tolist() == [0, 1, 9])


RAW_READS: bool = _raw_reads_hold()
"""Whether counts are read from memory (else ``sys.getrefcount``)."""

_DICT_CHANGES = (
    lambda d: d.__setitem__("a", object()),  # a value replaced
    lambda d: d.__setitem__("new", 1),       # an entry added
    lambda d: d.__delitem__("b"),            # deleted
    lambda d: d.pop("a"),
    lambda d: d.update(c=object()),
    lambda d: d.setdefault("d", 2),
    lambda d: d.popitem(),
    lambda d: d.clear(),
)
"""The changes the version check makes, each to a dict of its own."""


def _dict_versions_move() -> bool:
    """Whether each change of ``_DICT_CHANGES`` gives a dict a new version word, and reading
    one (``get``, ``in``, ``len``, iteration, ``copy``) does not (needs ``RAW_READS``)."""
    if not RAW_READS:
        return False
    dicts = [{"a": 1, "b": 2, "c": 3} for _ in _DICT_CHANGES]
    untouched = {"a": 1, "b": 2, "c": 3}
    addresses = np.fromiter(map(id, [*dicts, untouched]), np.int64, len(dicts) + 1)
    before = _read_words(addresses, DICT_VERSION_OFFSET)
    for change, d in zip(_DICT_CHANGES, dicts):
        change(d)
    _ = (untouched.get("a"), "b" in untouched, len(untouched), list(untouched),
         untouched.copy())
    after = _read_words(addresses, DICT_VERSION_OFFSET)
    return bool(np.all(after[:-1] != before[:-1])) and bool(after[-1] == before[-1])


RAW_VERSIONS: bool = _dict_versions_move()
"""Whether dict versions are read from memory (else :meth:`WatchedObjects.dict_versions`
returns None)."""


class WatchedObjects:
    """A fixed list of objects (kept alive here) whose reference counts are read together."""

    __slots__ = ("_addresses", "objects")

    def __init__(self, objects: Sequence[object]) -> None:
        self.objects = list(objects)
        self._addresses = np.fromiter(map(id, self.objects), np.int64, len(self.objects))

    def counts(self) -> np.ndarray:
        """(len(objects),) int64: each object's reference count (up to a constant)."""
        if not RAW_READS:
            return np.fromiter(map(getrefcount, self.objects), np.int64, len(self.objects))
        return _read_words(self._addresses, 0)

    def compare(self, expected: np.ndarray) -> int:
        """HIGHER, SAME or LOWER: the counts now against ``expected`` (from ``counts``)."""
        if RAW_READS:
            return int(_compare(self._addresses, 0, expected))
        return _sign(self.counts(), expected)

    def dict_versions(self) -> np.ndarray | None:
        """(len(objects),) int64: each dict's version (all objects dicts), which differs
        from an earlier reading whenever the dict changed in between; None where versions
        cannot be read (``RAW_VERSIONS``)."""
        if not RAW_VERSIONS:
            return None
        return _read_words(self._addresses, DICT_VERSION_OFFSET)


def _sign(now: np.ndarray, expected: np.ndarray) -> int:
    if bool(np.any(now > expected)):
        return HIGHER
    return LOWER if bool(np.any(now < expected)) else SAME
