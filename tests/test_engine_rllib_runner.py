"""The recipe's fast RLlib paths against RLlib's own, to the value:

- ArrayEnvRunner (training.rllib.env_runner) against SingleAgentEnvRunner: same seed,
  same module weights, same torch generator -> the same episode chunks over fragments
  with robot deaths and swarm resets (deterministic and exploring), the same metrics;
- PPOTrainBatch (training.rllib.connectors) against PPO's default learner pipeline: the
  same train batch (advantages and value targets included) from the same episodes;
- both together against RLlib's own paths: PPO iterations that end in the same weights."""

from __future__ import annotations

import copy

import numpy as np
import pytest

pytest.importorskip("ray.rllib", reason="the rllib extra is not installed: pip install -e '.[rllib]'")

import ray
import torch
from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
from ray.rllib.env.single_agent_episode import SingleAgentEpisode
from ray.rllib.utils.metrics.metrics_logger import MetricsLogger

import swarm_env
from swarm_env import SwarmConfig
from training.rllib.connectors import PPOTrainBatch
from training.rllib.env_runner import ArrayEnvRunner
from training.rllib.recipe import RllibRecipe, build_config

N = 12
CONFIG = SwarmConfig.preset("death+imperfect", n_agents=N, max_steps=20,
                            death=swarm_env.DeathConfig(enabled=True, mean_lifetime=30.0))
RECIPE = RllibRecipe(rollout_fragment_length=7, net_arch="16,16", n_swarms=2)
FRAGMENTS = 9  # 63+ steps per slot: 3+ swarm episodes of 20 steps, staggered, deaths


@pytest.fixture(scope="module")
def ray_up():
    """A local Ray for the algorithms (the one already up, if any)."""
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    if started:
        ray.shutdown()


class ShortArrays(ArrayEnvRunner):
    spare_steps = -5  # arrays for 2 steps: they grow in the first fragment


def _runners(horizon: int = 1, runner_cls: type = ArrayEnvRunner
             ) -> tuple[ArrayEnvRunner, SingleAgentEnvRunner]:
    config = (build_config(CONFIG, RECIPE, seed=5)
              .env_runners(episode_lookback_horizon=horizon)
              .reporting(metrics_num_episodes_for_smoothing=10))  # fewer than end here
    ours = runner_cls(config=config)
    theirs = SingleAgentEnvRunner(config=config)
    theirs.module.set_state(ours.module.get_state())
    return ours, theirs


def _columns(episode) -> dict:
    return {
        "obs": episode.observations.data, "actions": episode.actions.data,
        "rewards": episode.rewards.data,
        **{f"extra:{k}": v.data for k, v in episode.extra_model_outputs.items()},
    }


def _lookbacks(episode) -> dict:
    return {"obs": episode.observations.lookback, "actions": episode.actions.lookback,
            "rewards": episode.rewards.lookback, "infos": episode.infos.lookback,
            **{f"extra:{k}": v.lookback for k, v in episode.extra_model_outputs.items()}}


def _assert_same_episodes(ours: list, theirs: list, id_map: dict[str, str]) -> None:
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs):
        a.validate()  # the runner builds episodes without the constructor: same attributes
        slots = SingleAgentEpisode.__slots__
        assert [hasattr(a, n) for n in slots] == [hasattr(b, n) for n in slots]
        for name in ("observations", "infos", "actions", "rewards"):
            buf_a, buf_b = getattr(a, name), getattr(b, name)
            assert vars(buf_a).keys() == vars(buf_b).keys(), name
            assert (buf_a.finalized, buf_a.space, buf_a.space_struct) == (
                buf_b.finalized, buf_b.space, buf_b.space_struct), name
        assert (a.observation_space, a.action_space) == (b.observation_space, b.action_space)
        assert (len(a), a.t_started, a.t) == (len(b), b.t_started, b.t)
        assert (bool(a.is_terminated), bool(a.is_truncated)) == (bool(b.is_terminated),
                                                                 bool(b.is_truncated))
        assert _lookbacks(a) == _lookbacks(b)
        ca, cb = _columns(a), _columns(b)
        assert ca.keys() == cb.keys()
        for key in ca:
            assert ca[key].dtype == cb[key].dtype, key
            np.testing.assert_array_equal(ca[key], cb[key], err_msg=key)
        assert a.infos.data == b.infos.data
        # a continuation chunk carries its episode's id in both runners
        assert id_map.setdefault(a.id_, b.id_) == b.id_


@pytest.mark.parametrize("explore, horizon, runner_cls", [
    (False, 1, ArrayEnvRunner), (True, 1, ArrayEnvRunner), (True, 0, ShortArrays)])
def test_same_episodes_as_rllibs_runner(explore, horizon, runner_cls):
    ours, theirs = _runners(horizon, runner_cls)
    id_map: dict[str, str] = {}
    ended = terminated = chunks = 0
    try:
        for k in range(FRAGMENTS):
            torch.manual_seed(100 + k)
            got = ours.sample(explore=explore)
            torch.manual_seed(100 + k)
            want = theirs.sample(explore=explore)
            _assert_same_episodes(got, want, id_map)
            ended += sum(e.is_done for e in got)
            terminated += sum(bool(e.is_terminated) for e in got)
            chunks += sum(not e.is_done and e.t_started > 0 for e in got)
        # the fragments saw deaths, swarm ends (truncations) and cut chunks
        assert terminated > 0 and ended > terminated and chunks > 0
        m_ours = MetricsLogger.peek_results(ours.get_metrics())
        m_theirs = MetricsLogger.peek_results(theirs.get_metrics())
        for key in ("num_episodes", "num_env_steps_sampled", "episode_len_mean",
                    "episode_len_max", "episode_len_min"):
            assert m_ours[key] == m_theirs[key], key
        for key in ("episode_return_mean", "episode_return_max", "episode_return_min"):
            assert m_ours[key] == pytest.approx(m_theirs[key], rel=1e-5), key
    finally:
        ours.stop()
        theirs.stop()


def test_exploring_samples_differ_with_the_torch_seed():
    """The exploring comparison above is not vacuous: another torch seed, other actions."""
    ours, _ = _runners()
    try:
        torch.manual_seed(1)
        first = ours.sample(explore=True, force_reset=True)
        torch.manual_seed(2)
        second = ours.sample(explore=True, force_reset=True)
        a = np.concatenate([e.actions.data for e in first])
        b = np.concatenate([e.actions.data for e in second])
        assert len(a) != len(b) or not np.array_equal(a, b)
    finally:
        ours.stop()


def test_lookback_horizon_and_episode_callbacks_refused():
    config = build_config(CONFIG, RECIPE, seed=5).env_runners(episode_lookback_horizon=2)
    with pytest.raises(ValueError, match="episode_lookback_horizon=2"):
        ArrayEnvRunner(config=config)
    config = build_config(CONFIG, RECIPE, seed=5).callbacks(
        on_episode_end=lambda **kwargs: None)
    with pytest.raises(ValueError, match="on_episode_end"):
        ArrayEnvRunner(config=config)


def test_train_batch_same_as_rllibs_learner_pipeline(ray_up):
    recipe = RECIPE.replace(batched_learner=False, gamma=0.97, gae_lambda=0.9)
    algo = build_config(CONFIG, recipe, seed=5).build_algo()
    try:
        learner = algo.learner_group._learner
        ours = PPOTrainBatch(gamma=recipe.gamma, lambda_=recipe.gae_lambda)
        algo.train()  # trained weights: value predictions are not all alike
        kinds = set()
        for _ in range(4):
            episodes = algo.env_runner.sample()
            kinds |= {(bool(e.is_terminated), bool(e.is_truncated), e.t_started > 0)
                      for e in episodes}
            want = learner._learner_connector(rl_module=learner.module, batch={},
                                              episodes=copy.deepcopy(episodes),
                                              shared_data={}, metrics=learner.metrics)
            got = ours(rl_module=learner.module, batch={}, episodes=episodes, shared_data={})
            assert got.keys() == want.keys() == {"default_policy"}
            got, want = got["default_policy"], want["default_policy"]
            assert list(got) == list(want)
            for key in want:
                assert got[key].dtype == want[key].dtype, key
                assert torch.equal(got[key], want[key]), key
        # deaths, swarm ends, unfinished first and continued chunks were all in there
        assert {(True, False), (False, True), (False, False)} <= {k[:2] for k in kinds}
        assert {True, False} <= {k[2] for k in kinds}
    finally:
        algo.stop()


def test_training_ends_in_the_same_weights_as_rllibs_paths(ray_up):
    """Three PPO iterations (sampling with exploration, shuffled minibatches) through the
    array runner and PPOTrainBatch, and through RLlib's runner and learner pipeline, from
    the same seed: the same samples, episodes and returns, and bit-identical weights."""
    results = {}
    for fast in (True, False):
        recipe = RECIPE.replace(array_runner=fast, batched_learner=fast, num_epochs=2)
        algo = build_config(CONFIG, recipe, seed=5).build_algo()
        try:
            rows = [algo.train()["env_runners"] for _ in range(3)]
            weights = {k: v.detach().clone() for k, v in algo.get_module().state_dict().items()}
        finally:
            algo.stop()
        results[fast] = rows, weights
    (ours, w_ours), (theirs, w_theirs) = results[True], results[False]
    for a, b in zip(ours, theirs):
        assert a["num_env_steps_sampled"] == b["num_env_steps_sampled"]
        assert a["num_episodes"] == b["num_episodes"]
        # (RLlib's own lengths count the bootstrap step its learner appends to the shared
        # episode objects of a local runner; returns are unaffected: that reward is 0)
        assert a["episode_return_mean"] == pytest.approx(b["episode_return_mean"], rel=1e-6)
    assert w_ours.keys() == w_theirs.keys()
    for key in w_ours:
        assert torch.equal(w_ours[key], w_theirs[key]), key
