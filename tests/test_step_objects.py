"""The ParallelEnv's per-agent objects are reused only when nothing outside holds them."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from swarm_env import refcounts
from swarm_env.pettingzoo_env import parallel_env
from swarm_env.step_objects import KeyedTemplates, StepObjectPool, StepObjects

N = 40


@pytest.fixture(params=["versions", "no versions"])
def versions(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Both ways a fill finds the info dicts a caller changed: their versions read from
    memory (where this interpreter allows), and none (every dict made whole every fill)."""
    if request.param == "versions" and not refcounts.RAW_VERSIONS:
        pytest.skip("this interpreter's dict versions are not read from memory")
    monkeypatch.setattr(refcounts, "RAW_VERSIONS", request.param == "versions")
    return request.param


def _env(preset: str = "imperfect") -> Any:
    return parallel_env(preset, n_agents=N, max_cycles=60)


def _actions(env: Any, k: int) -> dict[str, int]:
    rng = np.random.default_rng(k)
    return {a: int(rng.integers(0, 9)) for a in env.agents}


def _frozen(held: Any) -> Any:
    """What ``held`` holds, as bytes and Python values (equal exactly when the data is)."""
    if isinstance(held, dict) and "action_mask" in held:  # one info dict
        return held["action_mask"].tobytes(), held["moved"], held["blocked"]
    if isinstance(held, dict):
        return {k: _frozen(v) for k, v in held.items()}
    if isinstance(held, (list, tuple)):
        return [_frozen(v) for v in held]
    if isinstance(held, (bool, float)):
        return held
    return bytes(held) if isinstance(held, memoryview) else held.tobytes()


HOLDS: dict[str, Callable[[tuple[dict, ...]], Any]] = {
    "the observation dict": lambda step: step[0],
    "one observation row": lambda step: step[0]["robot_3"],
    "a view of a row": lambda step: step[0]["robot_3"][2:9],
    "a reshaped row": lambda step: step[0]["robot_3"].reshape(1, -1),
    "a memoryview of a row": lambda step: memoryview(step[0]["robot_3"]),
    "the infos dict": lambda step: step[4],
    "one info dict": lambda step: step[4]["robot_3"],
    "one action mask": lambda step: step[4]["robot_3"]["action_mask"],
    "the rows in a list": lambda step: list(step[0].values()),
    "the rewards dict": lambda step: step[1],
    "the terminations dict": lambda step: step[2],
    "the truncations dict": lambda step: step[3],
    "the step's tuple": lambda step: step,
    "a mask taken out of its info dict": lambda step: step[4]["robot_3"].pop("action_mask"),
    "a mask swapped out of its info dict": lambda step: _swap_mask(step[4]["robot_3"]),
}


def _swap_mask(info: dict) -> np.ndarray:
    """The info dict's mask row, its entry replaced by another array."""
    mask = info["action_mask"]
    info["action_mask"] = np.zeros(9, dtype=np.int8)
    return mask


@pytest.mark.parametrize("hold", sorted(HOLDS))
@pytest.mark.parametrize("preset", ["imperfect", "death+imperfect"])
def test_what_a_caller_holds_is_never_written_again(hold: str, preset: str,
                                                    versions: str) -> None:
    """Nor is a buffer under it handed out again (its values may not change anyway: an
    action mask is often the same from step to step)."""
    env = _env(preset)
    env.reset(seed=3)
    latest = env.step(_actions(env, 1))
    for k in range(12):
        held = HOLDS[hold](latest)  # the caller keeps this, and drops the rest
        then = _frozen(held)
        under = _buffers(held)
        for j in range(3):  # steps that reuse whatever is free
            latest = env.step(_actions(env, 100 * k + j))
            assert not under & _buffers(latest)
        assert _frozen(held) == then
        del held
        if "robot_3" not in latest[0]:  # died: nothing of it left to hold
            break


def _buffers(held: Any) -> set[int]:
    """The ids of the buffers under every array (or memoryview) in ``held``."""
    if isinstance(held, memoryview):
        held = held.obj
    if isinstance(held, np.ndarray):
        while isinstance(held.base, np.ndarray):
            held = held.base
        return {id(held)}
    if isinstance(held, dict):
        held = list(held.values())
    if isinstance(held, (list, tuple)):
        return set().union(*map(_buffers, held))
    return set()


def test_a_held_info_dict_keeps_its_values() -> None:
    env = _env()
    obs, infos = env.reset(seed=5)
    obs, _, _, _, infos = env.step(_actions(env, 0))
    info = infos["robot_7"]
    then = (info["action_mask"].copy(), info["moved"], info["blocked"])
    del obs, infos
    for k in range(1, 8):
        infos = env.step(_actions(env, k))[4]
    np.testing.assert_array_equal(info["action_mask"], then[0])
    assert (info["moved"], info["blocked"]) == then[1:]
    assert infos["robot_7"] is not info


def test_sets_are_reused_when_the_caller_keeps_only_the_latest_step() -> None:
    env = _env()
    obs = env.reset(seed=1)[0]
    seen: list[int] = [id(obs["robot_0"])]
    for k in range(20):
        obs = env.step(_actions(env, k))[0]
        seen.append(id(obs["robot_0"]))
    assert env._objects.made == 2  # the one being written and the one the caller holds
    assert len(set(seen[0::2])) == 1 and len(set(seen[1::2])) == 1  # two sets, in turn
    assert seen[0] != seen[1]


def test_reset_lets_go_of_the_sets_no_caller_holds() -> None:
    import weakref

    env = _env()
    env.reset(seed=1)
    row = weakref.ref(env.step(_actions(env, 0))[0]["robot_0"])
    assert row() is not None  # the pool keeps the set for the next step
    kept = env.step(_actions(env, 1))[0]["robot_1"]  # held across the reset
    env.reset(seed=2)  # frees the free set before the world's reset allocates
    assert row() is None
    then = kept.copy()
    env.step(_actions(env, 2))
    np.testing.assert_array_equal(kept, then)


def test_a_caller_that_keeps_every_step_gets_new_objects_each_step() -> None:
    env = _env()
    kept = [env.reset(seed=1)]
    for k in range(10):
        kept.append(env.step(_actions(env, k)))
    rows = {id(step[0]["robot_0"]) for step in kept}
    assert len(rows) == len(kept)
    assert env._objects.made == len(kept)


def test_rollouts_are_the_same_to_the_bit_whether_or_not_objects_are_reused(versions: str
                                                                          ) -> None:
    def rollout(keep_all: bool) -> list[Any]:
        env = _env("death+imperfect")
        kept: list[Any] = []
        out = [env.reset(seed=9)]
        records: list[Any] = []
        for k in range(60):
            step = env.step(_actions(env, k))
            if keep_all:
                kept.append(step)
            obs, rewards, term, trunc, infos = step
            records.append((
                {a: o.tobytes() for a, o in obs.items()}, dict(rewards), dict(term),
                dict(trunc),
                {a: (i["action_mask"].tobytes(), i["moved"], i["blocked"])
                 for a, i in infos.items()}))
            if not env.agents:
                break
        del out
        return records

    assert rollout(keep_all=False) == rollout(keep_all=True)


INFO_CHANGES: dict[str, Callable[[dict], None]] = {
    "add a key": lambda i: i.__setitem__("terminal_observation", np.zeros(3)),
    "replace the mask": lambda i: i.__setitem__("action_mask", "not a mask"),
    "delete a key": lambda i: i.__delitem__("moved"),
    "rename the mask's key": lambda i: i.__setitem__("mask", i.pop("action_mask")),
    "write into the mask": lambda i: i["action_mask"].__setitem__(slice(None), 5),
    "set moved to a string": lambda i: i.__setitem__("moved", "yes"),
    "flip blocked": lambda i: i.__setitem__("blocked", not i["blocked"]),
    "move a key to the end": lambda i: i.__setitem__("action_mask", i.pop("action_mask")),
    "clear it": lambda i: i.clear(),
}


@pytest.mark.parametrize("change", sorted(INFO_CHANGES))
def test_an_info_dict_changed_and_let_go_is_whole_again(change: str, versions: str) -> None:
    env = _env()
    infos = env.reset(seed=2)[1]
    for k in range(6):
        INFO_CHANGES[change](infos["robot_5"])
        infos = env.step(_actions(env, k))[4]
        i = env.agents.index("robot_5")
        got = infos["robot_5"]
        assert list(got) == ["action_mask", "moved", "blocked"]
        np.testing.assert_array_equal(
            got["action_mask"], env.last_step_info["action_mask"][i].astype(np.int8))
        assert got["moved"] is bool(env.last_step_info["moved"][i])
        assert got["blocked"] is bool(env.last_step_info["blocked"][i])


def test_a_row_written_by_the_caller_is_rewritten_next_time() -> None:
    env = _env()
    obs = env.reset(seed=4)[0]
    for k in range(6):
        obs["robot_1"][:] = -123.0  # the caller's own rows: writable
        obs = env.step(_actions(env, k))[0]
        np.testing.assert_array_equal(obs["robot_1"], env.observe("robot_1"))


def test_torch_tensors_of_rows_keep_their_values() -> None:
    torch = pytest.importorskip("torch")
    env = _env()
    obs, _ = env.reset(seed=6)
    tensor = torch.as_tensor(obs["robot_2"])  # shares the row's memory
    then = tensor.clone()
    del obs
    for k in range(6):
        obs = env.step(_actions(env, k))[0]
    assert obs["robot_2"] is not None and torch.equal(tensor, then)


def test_a_pickled_env_has_its_own_objects() -> None:
    import pickle

    env = _env()
    env.reset(seed=8)
    twin = pickle.loads(pickle.dumps(env))
    assert twin._objects.made == 0
    a = env.step(_actions(env, 0))[0]
    b = twin.step(_actions(twin, 0))[0]
    for agent in a:
        np.testing.assert_array_equal(a[agent], b[agent])
        assert a[agent].base is not b[agent].base


def test_step_objects_layout() -> None:
    objects = StepObjects(5, 7)
    assert objects.obs.shape == (5, 7) and objects.obs.dtype == np.float32
    assert objects.mask.shape == (5, 9) and objects.mask.dtype == np.int8
    assert all(row.base is objects.obs for row in objects.obs_rows)
    assert all(info["action_mask"] is row for info, row in zip(objects.infos, objects.mask_rows))
    assert objects.unreferenced()
    held = objects.obs_rows[2][1:]
    assert not objects.unreferenced()
    del held
    assert objects.unreferenced()
    keys = ["b", "d"]
    no = np.zeros(2, dtype=bool)
    step = objects.fill(keys, np.array([1, 3]), np.ones((5, 7)), np.ones((5, 9), dtype=bool),
                        np.array([True, False]), np.array([False, True]), [0.5, -1.0], no,
                        np.array([False, True]))
    obs, rewards, terminations, truncations, infos = step
    assert obs["d"] is objects.obs_rows[3] and infos["b"] is objects.infos[1]
    assert [(i["moved"], i["blocked"]) for i in infos.values()] == [(True, False), (False, True)]
    assert rewards == {"b": 0.5, "d": -1.0}
    assert terminations == {"b": False, "d": False} and truncations == {"b": False, "d": True}
    assert not objects.unreferenced()  # the caller holds the five dicts
    del step, obs, rewards, terminations, truncations, infos
    assert objects.unreferenced()
    assert objects.state() == refcounts.SAME


def test_the_sets_of_a_pool_share_the_templates_that_depend_on_the_keys_alone() -> None:
    pool = StepObjectPool(4, 3)
    first, second = pool.take(), StepObjects(4, 3, pool._templates)
    assert first._templates is second._templates is pool._templates
    templates = KeyedTemplates()
    keys = ["a", "b"]
    shared = templates.key(keys)
    assert shared == keys and shared is not keys and templates.key(list(keys)) is shared
    assert templates.zero_rewards == {"a": 0.0, "b": 0.0}
    assert templates.no_flags == {"a": False, "b": False}
    assert templates.key(["a"]) is not shared and templates.zero_rewards == {"a": 0.0}
    pool.clear()
    assert pool._templates is not first._templates


def test_pool_keep_must_be_positive() -> None:
    with pytest.raises(ValueError, match="keep=0 is invalid: allowed an int >= 1"):
        StepObjectPool(3, 4, keep=0)


DICT_CHANGES: dict[str, Callable[[dict], None]] = {
    "delete an entry": lambda d: d.pop("robot_4"),
    "add an entry": lambda d: d.__setitem__("intruder", 1),
    "replace a value": lambda d: d.__setitem__("robot_4", np.ones(3)),
    "move an entry to the end": lambda d: d.__setitem__("robot_4", d.pop("robot_4")),
    "clear it": lambda d: d.clear(),
    "set a value to True": lambda d: d.__setitem__("robot_4", True),
}
STEP_DICTS = ("observations", "rewards", "terminations", "truncations", "infos")


@pytest.mark.parametrize("change", sorted(DICT_CHANGES))
@pytest.mark.parametrize("which", range(len(STEP_DICTS)), ids=STEP_DICTS)
def test_a_dict_changed_and_let_go_comes_back_as_a_fresh_one_would(which: int, change: str,
                                                                   versions: str) -> None:
    """Two envs in step; the first's caller changes one of the five dicts of each step and
    lets it go: every step's dicts are still the second's, keys in the same order."""
    changed, untouched = _env(), _env()
    changed.reset(seed=7)
    untouched.reset(seed=7)
    for k in range(8):
        actions = _actions(untouched, k)
        got, want = changed.step(dict(actions)), untouched.step(actions)
        assert [list(d) for d in got] == [list(d) for d in want]
        assert _frozen(list(got)) == _frozen(list(want))
        DICT_CHANGES[change](got[which])
        del got

