"""DAgger from a privileged teacher (``training.imitation``, ``swarm imitate``): the teacher,
the aggregate, the parameters' checks, and short runs that must learn what they are taught."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from test_training_cli import swarm

from baselines.controller import paper_controller
from swarm_env import Swarm, SwarmConfig
from swarm_env.directions import MOVES
from swarm_env.privileged import PerfectView
from training.hparams import HyperParams
from training.imitation import (
    NO_WEST,
    ImitationParams,
    LabelledSamples,
    Teacher,
    WeightAverage,
    episode_seeds,
    imitate,
    settled,
)
from training.model_policy import ModelPolicy

SMALL_WORLD = SwarmConfig.preset("imperfect", n_agents=40, side=60, max_steps=25,
                                 track_coverage=False)
TINY_NET = HyperParams(n_stack=2, net_arch="16", threads=1)


def test_no_west_drops_only_the_westward_part():
    for action, (dx, dy) in enumerate(MOVES):
        ndx, ndy = MOVES[NO_WEST[action]]
        assert (ndx, ndy) == ((dx, dy) if dx >= 0 else (0, dy))


def test_teacher_is_the_controller_on_error_free_observations():
    swarm = Swarm(SMALL_WORLD)
    swarm.reset(seed=3)
    for _ in range(5):
        swarm.step(np.ones(40, dtype=np.int64))
    clean = PerfectView(SMALL_WORLD).observe(swarm)
    expected = paper_controller(SMALL_WORLD.replace(imperfect=False))(clean)
    np.testing.assert_array_equal(Teacher("paper", SMALL_WORLD, west_moves=True)(swarm), expected)
    np.testing.assert_array_equal(Teacher("paper", SMALL_WORLD, west_moves=False)(swarm),
                                  NO_WEST[expected])
    assert np.all(MOVES[Teacher("paper", SMALL_WORLD, west_moves=False)(swarm), 0] >= 0)


def test_aggregate_keeps_the_newest_and_passes_over_every_row_once():
    samples = LabelledSamples(capacity=7, dim=2)
    for start in (0, 4, 8):  # 12 rows through a ring of 7: rows 5..11 stay
        rows = np.arange(start, start + 4)
        samples.add(np.stack([rows, -rows], axis=1).astype(np.float32), rows)
    assert len(samples) == 7
    seen_x, seen_y = zip(*samples.minibatches(3, np.random.default_rng(0)))
    x, y = np.concatenate(seen_x), np.concatenate(seen_y)
    assert sorted(y.tolist()) == list(range(5, 12))
    np.testing.assert_array_equal(x[:, 0], y)
    np.testing.assert_array_equal(x[:, 1], -y)
    assert x.dtype == np.float32
    big = LabelledSamples(capacity=3, dim=1)
    big.add(np.arange(5, dtype=np.float32)[:, None], np.arange(5))
    assert sorted(np.concatenate([b for _, b in big.minibatches(8, np.random.default_rng(1))])
                  .tolist()) == [2, 3, 4]


@pytest.mark.parametrize(("field", "value"), [
    ("iterations", 0), ("episodes", 1.5), ("beta_iterations", True), ("epochs", -1),
    ("batch_size", 0), ("max_samples", 0), ("eval_seeds", 0), ("learning_rate", 0.0),
    ("learning_rate", float("nan")), ("lr_schedule", "cosine"), ("west_moves", 1),
    ("teacher", ""), ("ema_decay", 1.0), ("ema_decay", -0.1),
])
def test_bad_parameters_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=f"{field}="):
        ImitationParams(**{field: value})


def test_weight_average_follows_the_weights_and_swaps_back():
    import torch

    weight = torch.nn.Parameter(torch.zeros(3))
    average = WeightAverage([weight], decay=0.5)
    with torch.no_grad():
        weight.fill_(1.0)
    average.update()  # decay min(0.5, 1/10) = 0.1: 0 * 0.1 + 1 * 0.9
    np.testing.assert_allclose(average.average[0].numpy(), 0.9, rtol=1e-6)
    with torch.no_grad():
        weight.fill_(3.0)
    for _ in range(40):  # decay 0.5 from update 8 on: the average converges to 3
        average.update()
    assert abs(float(average.average[0][0]) - 3.0) < 1e-6
    with torch.no_grad():
        weight.fill_(-2.0)
    average.swap()
    assert float(weight.detach()[0]) == pytest.approx(3.0) and float(average.average[0][0]) == -2.0
    average.swap()
    assert float(weight.detach()[0]) == -2.0
    off = WeightAverage([weight], decay=0.0)  # decay 0: the average is the last weights
    with torch.no_grad():
        weight.fill_(5.0)
    off.update()
    assert float(off.average[0][0]) == 5.0


def test_schedules():
    params = ImitationParams(iterations=4, beta_iterations=2, lr_schedule="linear",
                             learning_rate=1.0)
    assert [params.beta(i) for i in range(4)] == [1.0, 0.5, 0.0, 0.0]
    assert [params.lr(i) for i in range(4)] == [1.0, 0.75, 0.5, 0.25]
    assert ImitationParams(learning_rate=2e-3, lr_schedule="constant").lr(7) == 2e-3


def test_episode_seeds_avoid_test_and_validation_seeds():
    seeds = episode_seeds(0, 500) + episode_seeds(98, 500)
    assert all(10_000 <= s < 900_000 for s in seeds)
    assert episode_seeds(3, 4) == episode_seeds(3, 4)


def test_settled():
    rows = [{"eval/spacing_in_tolerance": v} for v in (0.1, 0.80, 0.84, 0.82, 0.79, 0.83)]
    assert settled(rows)
    assert not settled(rows[:5])  # the 0.1 is among the last five
    assert not settled(rows[2:])  # fewer than five


def test_student_learns_a_constant_teacher(tmp_path):
    # Taught "always east", the student must take E everywhere: every validation episode
    # moves the whole swarm east at full speed (minus blocked moves), efficiency 1.
    params = ImitationParams(teacher="east", west_moves=True, iterations=3, episodes=1,
                             beta_iterations=1, epochs=4, batch_size=256, eval_seeds=2)
    result = imitate(SMALL_WORLD, params, TINY_NET, seed=1, out_dir=tmp_path, plot=False,
                     log=None)
    last = result.rows[-1]
    assert last["imitate/accuracy"] > 0.99
    assert last["eval/efficiency"] == 1.0
    assert last["eval/easterly"] > 0.9 * SMALL_WORLD.max_steps
    assert result.samples == 3 * 40 * 25
    policy = ModelPolicy(result.model_path)
    policy.reset(0)
    obs = Swarm(SMALL_WORLD).reset(seed=0)
    assert np.all(policy(obs) == 1)
    meta = json.loads((tmp_path / "model.json").read_text())
    assert meta["imitation"]["teacher"] == "east" and meta["timesteps"] == result.samples
    assert len(list((tmp_path / "checkpoints").glob("iteration_*.zip"))) == 3
    rows = list(csv.DictReader((tmp_path / "progress.csv").open()))
    assert [float(r["imitate/beta"]) for r in rows] == [1.0, 0.0, 0.0]


def test_same_seed_same_weights(tmp_path):
    params = ImitationParams(iterations=2, episodes=1, epochs=1, batch_size=128, eval_seeds=1)
    weights = []
    for run in ("a", "b"):
        result = imitate(SMALL_WORLD, params, TINY_NET, seed=4, out_dir=tmp_path / run,
                         plot=False, log=None)
        weights.append([p.detach().numpy().copy() for p in
                        ModelPolicy(result.model_path).model.policy.parameters()])
        assert result.rows[-1]["eval/efficiency"] >= 0.0
    for a, b in zip(*weights):
        np.testing.assert_array_equal(a, b)


def test_cli_runs_and_refuses_bad_input(tmp_path):
    world = ["--n-agents", "30", "--max-steps", "10", "--set", "side=50"]
    small = ["--iterations", "2", "--episodes", "1", "--eval-seeds", "1", "--epochs", "1",
             "--net-arch", "8", "--n-stack", "2", "--threads", "1"]
    done = swarm("imitate", *world, *small, "--out", "run", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "settled" in done.stdout and "model:" in done.stdout
    assert (tmp_path / "run" / "learning_curve.png").stat().st_size > 0
    meta = json.loads((tmp_path / "run" / "model.json").read_text())
    assert meta["hparams"]["n_stack"] == 2 and meta["imitation"]["west_moves"] is False
    for bad, name in ((["--teacher", "nosuch"], "nosuch"), (["--iterations", "0"], "iterations="),
                      (["--set", "nosuch=1"], "nosuch"), (["--seed", "-1"], "--seed")):
        refused = swarm("imitate", *world, *small, *bad, "--out", "bad", cwd=tmp_path)
        assert refused.returncode == 2 and name in refused.stdout, refused.stdout
