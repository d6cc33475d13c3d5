"""The AEC env refuses a bad action when it is given, changes nothing, and goes on."""

from __future__ import annotations

import numpy as np
import pytest

import swarm_env

N = 4


def rollout(bad: dict[int, object], cycles: int = 3) -> list[np.ndarray]:
    """Step ``cycles`` cycles of action 1 for everyone; at turn k in ``bad`` first try
    ``bad[k]`` (which must be refused, leaving ``agent_selection`` as it was). Returns
    every observation seen by ``last()``."""
    env = swarm_env.env("perfect", n_agents=N)
    env.reset(seed=0)
    seen = []
    for turn in range(cycles * N):
        agent = env.agent_selection
        seen.append(env.last()[0])
        if turn in bad:
            with pytest.raises(ValueError, match=f"action for agent '{agent}' is invalid"):
                env.step(bad[turn])
            assert env.agent_selection == agent, "a refused action moves nothing on"
        env.step(1)
    seen.append(env.last()[0])
    return seen


@pytest.mark.parametrize("value", [9, -1, 1.5, "E", None, np.array([1, 2]), True])
@pytest.mark.parametrize("turn", [0, 2, N - 1, N + 1])
def test_a_bad_action_mid_cycle_is_refused_and_the_env_goes_on(value, turn) -> None:
    """Turn N - 1 is the last agent of a cycle (where PettingZoo's wrapper would first
    notice); N + 1 is in the second cycle. The rollout then equals one without it."""
    expected = rollout({})
    got = rollout({turn: value})
    assert len(got) == len(expected)
    for a, b in zip(got, expected):
        np.testing.assert_array_equal(a, b)


def test_the_issue_sequence_9_then_1s() -> None:
    """The issue's session: 9 first, then 1, 1, 1, ...: the 9 is refused at once, every
    later step works, and agent_selection walks the cycle."""
    env = swarm_env.env("perfect", n_agents=N)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="'robot_0' is invalid: 9"):
        env.step(9)
    order = []
    for _ in range(2 * N):
        order.append(env.agent_selection)
        env.step(1)
    assert order == [f"robot_{i}" for i in range(N)] * 2


def test_a_done_agent_gets_a_clear_error_for_an_action() -> None:
    """max_cycles=1: after one cycle every agent is truncated and must step None; an
    action for it names the agent and says None is allowed; None then retires it."""
    env = swarm_env.env("perfect", n_agents=N, max_cycles=1)
    env.reset(seed=0)
    for _ in range(N):
        env.step(1)
    agent = env.agent_selection
    assert env.truncations[agent]
    with pytest.raises(ValueError, match=rf"'{agent}' is invalid: 1; the agent is done .*"
                                         r"allowed None") as err:
        env.step(1)
    assert not isinstance(err.value, AssertionError)
    assert env.agent_selection == agent and agent in env.agents
    for _ in range(N):
        env.step(None)
    assert env.agents == []
