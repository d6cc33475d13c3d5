"""SwarmTorchRLEnv: TorchRL's specs, the episode contract, seeding, partial resets, bad input,
and the rollout against the array core driven directly (bit for bit)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torchrl", reason="the torchrl extra is not installed: pip install -e '.[torchrl]'")

import torch
from torchrl.envs.utils import check_env_specs

from swarm_env import Swarm, SwarmConfig
from swarm_env.features import FeaturePipeline, FeatureSpec
from swarm_env.torchrl_env import SwarmTorchRLEnv

N = 20
MAX_STEPS = 12
WORLD = {"n_agents": N, "max_steps": MAX_STEPS, "mean_lifetime": 8.0}
"""A small death+imperfect world in which robots die within an episode."""


def make_env(n_swarms: int = 1, features: FeatureSpec | None = None, **extra) -> SwarmTorchRLEnv:
    return SwarmTorchRLEnv("death+imperfect", n_swarms=n_swarms, features=features,
                           **{**WORLD, **extra})


def random_policy(seed: int):
    generator = torch.Generator().manual_seed(seed)

    def policy(td):
        shape = td.get(("robots", "mask")).shape
        td.set(("robots", "action"), torch.randint(0, 9, shape, generator=generator))
        return td

    return policy


@pytest.mark.parametrize("n_swarms", [1, 3])
@pytest.mark.parametrize("features", [None, FeatureSpec()], ids=["raw", "features"])
def test_check_env_specs(n_swarms, features):
    env = make_env(n_swarms, features)
    check_env_specs(env, break_when_any_done="both", seed=0)
    assert env.batch_size == (n_swarms,)
    obs_spec = env.observation_spec["robots", "observation"]
    width = (FeaturePipeline.for_config(features, env.config, env.swarms[0].obs_columns, N).dim
             if features else env.swarms[0].obs_dim)
    assert obs_spec.shape == (n_swarms, N, width)
    action = env.full_action_spec["robots", "action"]
    assert action.shape == (n_swarms, N) and action.n == 9
    # Every observation of a rollout through deaths and resets lies within the spec's bounds.
    env.set_seed(1)
    td = env.rollout(2 * MAX_STEPS + 3, policy=random_policy(1), break_when_any_done=False)
    assert obs_spec.is_in(td["next", "robots", "observation"][:, 0])
    assert torch.stack([obs_spec.is_in(o) for o in td["next", "robots", "observation"].unbind(1)]
                       ).all()
    assert td["next", "done"].any(), "no swarm episode ended: the world is too long-lived"


def test_bounds_are_the_cores_without_features_and_the_pipelines_with():
    raw = make_env()
    spec = raw.observation_spec["robots", "observation"]
    probe = Swarm(raw.config)
    assert torch.equal(spec.space.low[0, 0], torch.from_numpy(probe.obs_low))
    assert torch.equal(spec.space.high[0, 0], torch.from_numpy(probe.obs_high))
    feat = make_env(features=FeatureSpec(n_stack=2))
    low, high = FeaturePipeline.for_config(FeatureSpec(n_stack=2), feat.config,
                                           probe.obs_columns, N).bounds()
    spec = feat.observation_spec["robots", "observation"]
    assert torch.equal(spec.space.low[0, 5], torch.from_numpy(low))
    assert torch.equal(spec.space.high[0, 5], torch.from_numpy(high))


def replay_on_cores(config: SwarmConfig, seed: int, td, n_swarms: int) -> None:
    """Drive one Swarm per batch row with td's actions (resetting where td's swarm ended,
    without a seed: its own generator goes on) and check every output to the bit."""
    steps = td.shape[1]
    for k in range(n_swarms):
        swarm = Swarm(config)
        obs = swarm.reset(seed=seed + k)
        np.testing.assert_array_equal(td["robots", "observation"][k, 0].numpy(), obs)
        for t in range(steps):
            acts = td["robots", "action"][k, t].numpy()
            obs, rew, _, _, info = swarm.step(acts)
            nxt = td["next"][k, t]
            assert np.array_equal(nxt["robots", "observation"].numpy(), obs)
            assert np.array_equal(nxt["robots", "reward"].numpy()[:, 0], rew)
            dead = ~(info["alive"] | info["dormant"])
            assert np.array_equal(nxt["robots", "terminated"].numpy()[:, 0], dead)
            assert np.array_equal(nxt["robots", "mask"].numpy(), info["alive"])
            assert np.array_equal(nxt["robots", "action_mask"].numpy(), info["action_mask"])
            assert bool(nxt["done"]) == swarm.done
            if swarm.done and t + 1 < steps:
                obs = swarm.reset()
                np.testing.assert_array_equal(td["robots", "observation"][k, t + 1].numpy(), obs)


def test_rollout_is_the_core_driven_directly_bit_for_bit():
    env = make_env(n_swarms=2)
    env.set_seed(11)
    td = env.rollout(3 * MAX_STEPS + 5, policy=random_policy(0), break_when_any_done=False)
    assert td["next", "done"].sum() >= 4, "expected several episodes per swarm"
    assert td["next", "robots", "terminated"].any(), "expected deaths in this world"
    replay_on_cores(env.config, 11, td, 2)


def test_same_seed_same_actions_same_rollout_and_another_seed_differs():
    def run(seed):
        env = make_env(n_swarms=2)
        env.set_seed(seed)
        return env.rollout(2 * MAX_STEPS + 2, policy=random_policy(3), break_when_any_done=False)

    a, b, c = run(5), run(5), run(6)
    assert (a == b).all()
    assert not torch.equal(a["next", "robots", "observation"], c["next", "robots", "observation"])
    # Swarm k is seeded with seed + k: swarm 1 of seed 5 is swarm 0 of seed 6 (same actions
    # aside, the first observation is the reset's alone).
    assert torch.equal(a["robots", "observation"][1, 0], c["robots", "observation"][0, 0])


def test_death_truncation_and_the_dead_robots_rows():
    env = make_env(n_swarms=3)
    env.set_seed(2)
    td = env.rollout(MAX_STEPS, policy=random_policy(2), break_when_any_done=False)
    nxt = td["next"]
    term = nxt["robots", "terminated"][..., 0]
    trunc = nxt["robots", "truncated"][..., 0]
    done = nxt["robots", "done"][..., 0]
    assert term.any()
    assert torch.equal(done, term | trunc)
    assert not (term & trunc).any()
    # Terminated is sticky within the episode; death shows up as a termination, never a
    # truncation; the time limit truncates every robot not dead, at the last step only.
    assert (term[:, 1:] >= term[:, :-1]).all()
    assert not trunc[:, :-1].any()
    assert torch.equal(trunc[:, -1], ~term[:, -1])
    assert nxt["truncated"][:, -1].all() and nxt["done"][:, -1].all()
    assert not nxt["done"][:, :-1].any()
    assert torch.equal(nxt["terminated"][..., 0], term.all(-1))
    # Robots dead before a step: zero observation, zero reward, not in the mask; the step
    # a robot dies carries its last (non-zero) observation.
    dead_before = torch.zeros_like(term)
    dead_before[:, 1:] = term[:, :-1]
    assert dead_before.any()
    assert (nxt["robots", "observation"][dead_before] == 0).all()
    assert (nxt["robots", "reward"][dead_before] == 0).all()
    assert not nxt["robots", "mask"][term].any()
    just_died = term & ~dead_before
    assert (nxt["robots", "observation"][just_died].abs().sum(-1) > 0).all()


def test_features_of_dead_robots_are_zero_and_of_the_dying_their_last_frame():
    env = make_env(n_swarms=2, features=FeatureSpec(n_stack=3))
    env.set_seed(4)
    td = env.rollout(MAX_STEPS, policy=random_policy(4), break_when_any_done=False)
    term = td["next", "robots", "terminated"][..., 0]
    dead_before = torch.zeros_like(term)
    dead_before[:, 1:] = term[:, :-1]
    assert dead_before.any()
    assert (td["next", "robots", "observation"][dead_before] == 0).all()
    just_died = term & ~dead_before
    assert (td["next", "robots", "observation"][just_died].abs().sum(-1) > 0).all()


def test_partial_reset_resets_only_the_swarms_asked():
    env = make_env(n_swarms=3)
    env.set_seed(0)
    td = env.reset()
    policy = random_policy(0)
    actions = []
    for _ in range(3):
        td = policy(td)
        actions.append(td["robots", "action"].clone())
        td = env.step(td)["next"]
    before = td["robots", "observation"].clone()
    td.set("_reset", torch.tensor([[True], [False], [True]]))
    out = env.reset(td)
    assert [s.t for s in env.swarms] == [0, 3, 0]
    assert torch.equal(out["robots", "observation"][1], before[1])
    assert not out["done"].any()
    # Swarms 0 and 2 started again from their own generators (seed 0 + k, then 3 steps).
    for k in (0, 2):
        swarm = Swarm(env.config)
        swarm.reset(seed=k)
        for a in actions:
            swarm.step(a[k].numpy())
        assert np.array_equal(out["robots", "observation"][k].numpy(), swarm.reset())


def test_dormant_robots_through_reset_options():
    env = make_env(mean_lifetime=1e9)
    activation = np.zeros(N, np.int64)
    activation[:5] = 3
    td = env.reset(options={"activation_step": activation})
    mask = td["robots", "mask"][0]
    assert not mask[:5].any() and mask[5:].all()
    assert (td["robots", "observation"][0, :5] == 0).all()
    policy = random_policy(0)
    masks = []
    for _ in range(4):
        td = env.step(policy(td))["next"]
        masks.append(td["robots", "mask"][0, :5].clone())
        assert not td["robots", "done"].any()
    assert not masks[1].any() and masks[2].all()


def test_bad_actions_raise_naming_the_field_and_change_nothing():
    env = make_env(n_swarms=2)
    env.set_seed(0)
    td = env.reset()
    state = [s.snapshot() for s in env.swarms]
    for bad in (9, -1):
        action = torch.zeros(2, N, dtype=torch.int64)
        action[1, 7] = bad
        td.set(("robots", "action"), action)
        with pytest.raises(ValueError, match=r"\('robots', 'action'\)\[1, 7\].*0\.\.8"):
            env.step(td)
    td.set(("robots", "action"), torch.zeros(2, N, dtype=torch.float32))
    with pytest.raises(ValueError, match=r"\('robots', 'action'\).*dtype"):
        env.step(td)
    for s, snap in zip(env.swarms, state):
        assert s.t == snap.t == 0
        assert np.array_equal(s.snapshot().x, snap.x)
    td.set(("robots", "action"), torch.zeros(2, N, dtype=torch.int64))
    env.step(td)
    assert [s.t for s in env.swarms] == [1, 1]


def test_stepping_an_ended_swarm_without_reset_raises():
    env = make_env(max_steps=2)
    td = env.reset()
    td.set(("robots", "action"), torch.zeros(1, N, dtype=torch.int64))
    env.step(td)
    env.step(td)
    with pytest.raises(RuntimeError, match="swarm 0"):
        env.step(td)


def test_constructor_rejects_bad_arguments():
    with pytest.raises(ValueError, match="n_swarms"):
        SwarmTorchRLEnv("perfect", n_swarms=0)
    with pytest.raises(ValueError, match="features"):
        SwarmTorchRLEnv("perfect", features={"frame": "world"})
    with pytest.raises(TypeError):
        SwarmTorchRLEnv(42)


def test_partial_step_steps_only_the_swarms_asked():
    env = make_env(n_swarms=3)
    env.set_seed(0)
    td = random_policy(0)(env.reset())
    first = env.step(td.clone())["next"]
    td = random_policy(1)(first.clone())
    td.set("_step", torch.tensor([True, False, True]))
    out = env.step(td)["next"]
    assert [s.t for s in env.swarms] == [2, 1, 2]
    assert torch.equal(out["robots", "observation"][1], first["robots", "observation"][1])
    assert (out["robots", "reward"][1] == 0).all()
    assert not torch.equal(out["robots", "observation"][0], first["robots", "observation"][0])


def test_benchmark_runs_both_routes_on_the_same_world():
    from swarm_env.torchrl_env import benchmark

    (row,) = benchmark(n_agents=(20,), steps=3, wrapper_steps=2, repeats=1)
    assert row["n_agents"] == 20
    assert row["native"] > 0 and row["pettingzoo_wrapper"] > 0
    assert row["ratio"] == row["native"] / row["pettingzoo_wrapper"]
