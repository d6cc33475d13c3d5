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


def test_dict_sizes(source: str) -> None:
    dicts = [{"a": 1, "b": 2, "c": 3} for _ in range(50)]
    watched = WatchedObjects(dicts)
    assert watched.dict_sizes_equal(3) and not watched.dict_sizes_equal(2)
    dicts[37]["d"] = 4
    assert not watched.dict_sizes_equal(3)
    del dicts[37]["d"], dicts[37]["a"]
    assert not watched.dict_sizes_equal(3)
    dicts[37]["a"] = 0
    assert watched.dict_sizes_equal(3)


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
