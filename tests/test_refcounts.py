"""Reference counts and dict sizes read from memory equal CPython's own, and move with it."""

from __future__ import annotations

import sys
import sysconfig

import numpy as np
import pytest

from swarm_env import refcounts
from swarm_env.refcounts import HIGHER, LOWER, SAME, WatchedObjects


def _objects() -> list[object]:
    return [{}, {"a": 1, "b": 2}, np.zeros(4), [1, 2, 3], object(), np.zeros((3, 2))[1]]


@pytest.fixture(params=["memory", "getrefcount"])
def source(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Both sources of counts: read from memory (where this interpreter allows) and
    ``sys.getrefcount``/``len``."""
    if request.param == "memory" and not refcounts.RAW_READS:
        pytest.skip("this interpreter's counts are not read from memory")
    monkeypatch.setattr(refcounts, "RAW_READS", request.param == "memory")
    return request.param


def test_raw_reads_are_used_on_a_default_64_bit_cpython() -> None:
    default_build = (sys.implementation.name == "cpython" and sys.maxsize == 2**63 - 1
                     and not sysconfig.get_config_var("Py_GIL_DISABLED"))
    assert refcounts.RAW_READS == default_build


def test_counts_differ_from_getrefcount_by_one_constant(source: str) -> None:
    objects = _objects()
    counts = WatchedObjects(objects).counts()
    offsets = counts - np.array([sys.getrefcount(o) for o in objects])
    assert counts.dtype == np.int64 and counts.shape == (len(objects),)
    assert len(set(offsets.tolist())) == 1


def test_compare_sees_a_referrer_added_and_one_taken_away(source: str) -> None:
    objects = _objects()
    holder = [objects[1], objects[3]]  # the dict and the list have one referrer more
    watched = WatchedObjects(objects)
    made = watched.counts()
    assert watched.compare(made) == SAME
    extra = objects[2]
    assert watched.compare(made) == HIGHER
    del extra
    assert watched.compare(made) == SAME
    holder.pop()
    assert watched.compare(made) == LOWER
    extra = objects[4]
    assert watched.compare(made) == HIGHER  # higher anywhere wins over lower elsewhere
    del extra
    assert watched.compare(made) == LOWER


def test_compare_sees_a_view_of_an_array_through_its_base(source: str) -> None:
    buffer = np.zeros((5, 3))
    rows = list(buffer)
    watched = WatchedObjects([buffer, *rows])
    made = watched.counts()
    view = rows[2][1:]
    assert watched.compare(made) == HIGHER
    del view
    assert watched.compare(made) == SAME


def test_dict_versions_are_read_on_a_default_64_bit_cpython_up_to_3_13() -> None:
    default_build = (sys.implementation.name == "cpython" and sys.maxsize == 2**63 - 1
                     and not sysconfig.get_config_var("Py_GIL_DISABLED"))
    if default_build and sys.version_info < (3, 14):
        assert refcounts.RAW_VERSIONS
    if not refcounts.RAW_READS:
        assert not refcounts.RAW_VERSIONS


DICT_CHANGES = {
    "set a value": lambda d: d.__setitem__("b", "x"),
    "set the same value again": lambda d: d.__setitem__("b", d["b"]),
    "add a key": lambda d: d.__setitem__("z", 0),
    "delete a key": lambda d: d.__delitem__("a"),
    "rename a key": lambda d: d.__setitem__("A", d.pop("a")),
    "move a key to the end": lambda d: d.__setitem__("a", d.pop("a")),
    "clear": lambda d: d.clear(),
    "update": lambda d: d.update(c=None),
}
"""Changes to one dict {"a": .., "b": .., "c": ..}; the same value again may or may not count."""


@pytest.mark.parametrize("change", sorted(DICT_CHANGES))
def test_a_dict_that_changed_has_a_new_version_and_the_others_do_not(change: str) -> None:
    if not refcounts.RAW_VERSIONS:
        pytest.skip("this interpreter's dict versions are not read from memory")
    dicts = [{"a": np.zeros(2), "b": True, "c": False} for _ in range(300)]
    watched = WatchedObjects(dicts)
    before = watched.dict_versions()
    assert before is not None and before.dtype == np.int64 and before.shape == (300,)
    _ = [(d["a"], "b" in d, len(d), list(d), d.copy()) for d in dicts]  # reads only
    np.testing.assert_array_equal(watched.dict_versions(), before)
    DICT_CHANGES[change](dicts[123])
    after = watched.dict_versions()
    moved = np.flatnonzero(after != before).tolist()
    if change == "set the same value again":
        assert moved in ([], [123])
    else:
        assert moved == [123]


def test_without_raw_versions_there_are_none(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(refcounts, "RAW_VERSIONS", False)
    assert WatchedObjects([{}, {"a": 1}]).dict_versions() is None


def test_the_two_sources_agree_on_many_objects(monkeypatch: pytest.MonkeyPatch) -> None:
    if not refcounts.RAW_READS:
        pytest.skip("this interpreter's counts are not read from memory")
    objects = [{"k": i} for i in range(3000)] + [np.zeros(2) for _ in range(3000)]
    held = objects[::7]
    watched = WatchedObjects(objects)
    from_memory = watched.counts()
    monkeypatch.setattr(refcounts, "RAW_READS", False)
    from_python = watched.counts()
    offsets = from_memory - from_python
    assert (offsets == offsets[0]).all() and len(held) == 858
    assert from_python[0] - from_python[1] == 1  # objects[0] is in ``held``, [1] is not
