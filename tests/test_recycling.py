"""Recycled output arrays: one comes back only when nobody else holds it (nor a view of it,
nor its memory), a held one is never written again, and a swarm's rollout keeps its bits."""

from __future__ import annotations

import copy
import pickle
import weakref

import numpy as np
import pytest

from swarm_env import Swarm, SwarmConfig, recycling
from swarm_env.recycling import Recycler

needs_counts = pytest.mark.skipif(not recycling.RECYCLES,
                                  reason="reference counts of this interpreter are not exact")


@needs_counts
def test_an_array_nobody_holds_comes_back_zeroed() -> None:
    pool = Recycler(True)
    first = pool.take((4, 3), np.float32, zero=True)
    first[:] = 7.0
    address = first.ctypes.data
    del first
    again = pool.take((4, 3), np.float32, zero=True)
    assert again.ctypes.data == address
    assert not again.any()


@needs_counts
@pytest.mark.parametrize("hold", [
    lambda a: a, lambda a: a[1:], lambda a: memoryview(a), lambda a: np.asarray(a).T,
    lambda a: [a],
])
def test_an_array_held_in_any_way_is_never_written_again(hold) -> None:
    pool = Recycler(True)
    array = pool.take((4, 3), np.float32, zero=True)
    array[:] = 5.0
    holder = hold(array)
    address = array.ctypes.data
    del array
    for _ in range(5):
        other = pool.take((4, 3), np.float32, zero=True)
        assert other.ctypes.data != address
        other[:] = -1.0
        del other
    kept = np.asarray(holder[0] if isinstance(holder, list) else holder)
    assert (kept == 5.0).all()


@needs_counts
def test_a_loop_that_holds_the_latest_array_gets_the_one_before_it_back() -> None:
    pool = Recycler(True)
    latest = pool.take((8,), np.int64, zero=False)
    addresses = {latest.ctypes.data}
    for t in range(10):
        latest = pool.take((8,), np.int64, zero=False)  # the previous one is still held here
        latest[:] = t
        addresses.add(latest.ctypes.data)
    assert len(addresses) == 2


def test_another_shape_or_dtype_or_a_disabled_recycler_gives_a_new_array() -> None:
    pool = Recycler(True)
    address = pool.take((4,), np.float32, zero=False).ctypes.data
    assert pool.take((5,), np.float32, zero=True).shape == (5,)
    assert pool.take((4,), np.float64, zero=True).dtype == np.float64
    off = Recycler(False)
    first = off.take((4,), np.float32, zero=True)
    first_address = first.ctypes.data
    first[:] = 3.0
    assert not off.take((4,), np.float32, zero=True).any()  # zeros, whatever memory it got
    assert address > 0 and first_address > 0


@needs_counts
def test_a_copy_or_a_pickle_of_a_recycler_holds_no_arrays() -> None:
    pool = Recycler(True)
    spare = pool.take((1000,), np.float64, zero=True)
    del spare
    for other in (copy.deepcopy(pool), pickle.loads(pickle.dumps(pool))):
        assert other.free() == [] and other.enabled
        assert other.take((1000,), np.float64, zero=True).shape == (1000,)
    assert pool.free() == [0]  # the original keeps its spare


def test_only_big_arrays_are_recycled() -> None:
    assert recycling.recycles((1_000_000, 30), np.float32) == recycling.RECYCLES
    assert not recycling.recycles((2_000, 30), np.float32)


def _rollout(monkeypatch: pytest.MonkeyPatch, min_bytes: int, steps: int
             ) -> tuple[list[np.ndarray], int]:
    """Copies of every step's outputs of a swarm built with ``recycling.MIN_BYTES`` =
    min_bytes, the caller holding the latest step's, and how many steps handed out again an
    observation array an earlier step had (seen through weak references, which hold
    nothing)."""
    monkeypatch.setattr(recycling, "MIN_BYTES", min_bytes)
    swarm = Swarm(SwarmConfig.preset("imperfect", n_agents=64))
    obs = swarm.reset(seed=3)
    actions = np.random.default_rng(1).integers(0, 9, size=(steps, 64))
    outputs, seen, again = [obs.copy()], [weakref.ref(obs)], 0
    for t in range(steps):
        obs, rewards, died, truncated, info = swarm.step(actions[t])
        outputs.append(truncated.copy())
        again += any(ref() is obs for ref in seen)
        seen.append(weakref.ref(obs))
        outputs += [obs.copy(), rewards.copy(), died.copy(),
                    *(term.copy() for term in info["reward_terms"].values())]
    return outputs, again


@needs_counts
def test_a_recycling_swarm_steps_the_same_bits(monkeypatch: pytest.MonkeyPatch) -> None:
    fresh, fresh_again = _rollout(monkeypatch, 1 << 62, 12)
    recycled, again = _rollout(monkeypatch, 0, 12)
    assert fresh_again == 0
    assert again == 11  # every step but the first (the reset's array is still held then)
    assert len(fresh) == len(recycled)
    for a, b in zip(fresh, recycled):
        assert np.array_equal(a.view(np.uint8), b.view(np.uint8))


@needs_counts
def test_observations_a_caller_keeps_stay_as_they_were(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(recycling, "MIN_BYTES", 0)
    swarm = Swarm(SwarmConfig.preset("imperfect", n_agents=64))
    swarm.reset(seed=0)
    kept, copies = [], []
    for t in range(8):
        obs, _, _, _, info = swarm.step(np.full(64, t % 9))
        if t % 3 == 0:
            kept.append((obs, info["reward_terms"]))
            copies.append((obs.copy(), {k: v.copy() for k, v in info["reward_terms"].items()}))
    for (obs, terms), (obs_copy, terms_copy) in zip(kept, copies):
        assert np.array_equal(obs, obs_copy)
        assert all(np.array_equal(terms[k], terms_copy[k]) for k in terms)
