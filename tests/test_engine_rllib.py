"""RLlib recipe (training.rllib): a tiny PPO run through the vector face, with 0 and 1 env
runners, its CSV and checkpoint, the checkpoint behind ``rllib:PATH`` in compare's policy
factory (same actions as the module inside RLlib), and bad options refused."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

pytest.importorskip("ray.rllib", reason="the rllib extra is not installed: pip install -e '.[rllib]'")

import ray

from swarm_env import Swarm, SwarmConfig, vector_env
from swarm_env.cli import build_parser
from training.evaluation import policy_factory
from training.rllib import run as cli_run
from training.rllib.loop import (
    CSV_COLUMNS,
    RUN_FILE,
    run_metadata,
    save_checkpoint,
    train,
)
from training.rllib.policy import RllibPolicy, load_module, module_logits
from training.rllib.recipe import RllibRecipe, build_config

N = 20
CONFIG = SwarmConfig.preset("imperfect", n_agents=N, max_steps=12)
RECIPE = RllibRecipe(rollout_fragment_length=8, net_arch="16,16", minibatches=2,
                     num_epochs=1)


@pytest.fixture(scope="session")
def ray_session():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="session")
def run_dirs(ray_session, tmp_path_factory):
    """Two-iteration runs: {runners: (run dir, RllibResult)} for 0 and 1 env runners."""
    out = {}
    for runners in (0, 1):
        folder = tmp_path_factory.mktemp(f"rllib{runners}")
        result = train(CONFIG, RECIPE.replace(num_env_runners=runners, n_swarms=2), 2,
                       folder, seed=3, verbose=False)
        out[runners] = (folder, result)
    return out


@pytest.mark.parametrize("runners", [0, 1])
def test_run_writes_csv_and_checkpoint(run_dirs, runners):
    folder, result = run_dirs[runners]
    batch = max(1, runners) * 2 * N * RECIPE.rollout_fragment_length
    with open(folder / "progress.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["iteration"]) for r in rows] == [1, 2]
    assert tuple(rows[0]) == CSV_COLUMNS
    # a reset step (NEXT_STEP) samples nothing for its swarm: RLlib steps on until the
    # fragment is full, at most one vector step (2 * N robots per runner) past it
    steps = [int(r["env_steps"]) for r in rows]
    assert all(batch <= s < batch + max(1, runners) * 2 * N for s in steps), steps
    assert int(rows[-1]["env_steps_total"]) == sum(steps) == result.env_steps
    assert all(float(r["agent_samples_per_s"]) > 0 for r in rows)
    # 2 swarms x 12 steps: every robot's episode ends within the 16 steps sampled
    assert int(rows[0]["episodes"]) + int(rows[1]["episodes"]) >= 2 * N
    assert math.isfinite(float(rows[-1]["episode_return_mean"])), rows
    assert (folder / RUN_FILE).is_file() and (folder / "checkpoint" / RUN_FILE).is_file()
    assert result.checkpoint == folder / "checkpoint"


def test_checkpoint_acts_as_the_module_inside_rllib(ray_session, tmp_path):
    """rllib:PATH through compare's factory gives the argmax actions of the module that
    RLlib's env runner samples with (after a PPO update), on the features the vector env
    feeds it, over several steps (the frame stack fills)."""
    recipe = RECIPE.replace(n_swarms=2)
    algo = build_config(CONFIG, recipe, seed=3).build_algo()
    try:
        algo.train()
        save_checkpoint(algo, tmp_path / "run" / "checkpoint",
                        run_metadata(CONFIG, recipe, 3, 0, 1))
        inside = algo.env_runner.module
        env = vector_env(CONFIG, n_swarms=1, features=recipe.features)
        feats, _ = env.reset(seed=11)
        swarm = Swarm(CONFIG)
        raw = swarm.reset(seed=11)
        name, factory = policy_factory(f"rllib:{tmp_path / 'run'}")
        policy = factory(CONFIG)
        assert isinstance(policy, RllibPolicy) and name == "rllib:run"
        policy.reset(0)
        for _ in range(4):
            want = np.argmax(module_logits(inside, feats), axis=1)
            got = policy(raw)
            np.testing.assert_array_equal(got, want)
            feats, *_ = env.step(got)
            raw, *_ = swarm.step(got)
        # the weights are the trained ones, not those of a fresh module
        fresh = build_config(CONFIG, recipe, seed=4).build_algo()
        try:
            assert not np.allclose(module_logits(fresh.get_module(), feats),
                                   module_logits(policy.module, feats))
        finally:
            fresh.stop()
    finally:
        algo.stop()


def test_checkpoint_loads_without_ray_runtime_state(run_dirs):
    folder, _ = run_dirs[1]
    module = load_module(folder / "checkpoint")
    policy = RllibPolicy(folder)
    feats = np.random.default_rng(0).random((5, module.observation_space.shape[0]),
                                            dtype=np.float32)
    np.testing.assert_allclose(module_logits(module, feats), policy.logits(feats))
    stochastic = RllibPolicy(folder, deterministic=False)
    raw = Swarm(CONFIG).reset(seed=0)
    stochastic.reset(5)
    first = stochastic(raw)
    stochastic.reset(5)
    np.testing.assert_array_equal(stochastic(raw), first)


def test_checkpoint_refuses_another_feature_width(run_dirs):
    folder, _ = run_dirs[0]
    with pytest.raises(ValueError, match="features per robot"):
        RllibPolicy(folder, config=CONFIG.replace(sensors=(*CONFIG.sensors, "own_type")))


def test_missing_checkpoint_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="swarm_run.json"):
        RllibPolicy(tmp_path)


@pytest.mark.parametrize("argv, flag", [
    (["--num-env-runners", "-1"], "--num-env-runners=-1"),
    (["--n-swarms", "0"], "--n-swarms=0"),
    (["--rollout-fragment-length", "1"], "--rollout-fragment-length=1"),
    (["--learning-rate", "0"], "--learning-rate=0"),
    (["--net-arch", "64,x"], "--net-arch='64,x'"),
    (["--gamma", "1.5"], "--gamma=1.5"),
    (["--iterations", "0"], "--iterations=0"),
    (["--timesteps", "0"], "--timesteps=0"),
    (["--bench", "--bench-runners", "a"], "--bench-runners='a'"),
    (["--bench", "--bench-routes", "vector,gym"], "--bench-routes='vector,gym'"),
    (["--n-agents", "0"], "n_agents=0"),
])
def test_bad_options_refused(argv, flag, capsys, tmp_path):
    args = build_parser().parse_args(["train-rllib", "--out", str(tmp_path / "x"), *argv])
    assert cli_run(args) == 2
    err = capsys.readouterr().err
    assert flag in err and "allowed" in err


def test_bad_choice_refused_by_parser(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train-rllib", "--activation", "gelu"])
    err = capsys.readouterr().err
    assert "--activation" in err and "tanh" in err


def test_recipe_round_trip_and_unknown_field():
    recipe = RllibRecipe(num_env_runners=2, n_swarms=3)
    assert RllibRecipe.from_dict(recipe.as_dict()) == recipe
    assert recipe.train_batch(CONFIG) == 2 * 3 * N * recipe.rollout_fragment_length
    with pytest.raises(ValueError, match="unknown recipe field"):
        RllibRecipe.from_dict({"lr": 1.0})
