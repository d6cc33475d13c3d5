"""The trained policy that ships with the package loads by name (``pretrained:imperfect``)
and is the trained one: on a held-out seed it goes east and keeps spacing far better than
the paper's controller."""

from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3", reason="the train extra is not installed")

from swarm_env import SwarmConfig
from training import pretrained
from training.evaluation import policy_factory, run_policy
from training.model_policy import ModelPolicy


def test_the_shipped_policies_are_listed_and_unknown_names_refused():
    assert {"imperfect", "imperfect-ppo", "obstacles", "obstacles-imitation", "retask",
            "perimeter", "mapping"} <= set(pretrained.names())
    path = pretrained.resolve("pretrained:imperfect")
    assert path.is_file() and path.with_suffix(".json").is_file()
    assert pretrained.resolve("runs/x/model.zip") == "runs/x/model.zip"  # other paths pass
    with pytest.raises(ValueError, match="'pretrained:nope' is invalid: allowed "
                                         ".*pretrained:imperfect"):
        policy_factory("pretrained:nope")
    with pytest.raises(ValueError, match="pretrained:imperfect"):
        ModelPolicy("pretrained:nope")


def test_pretrained_imperfect_beats_the_paper_controller_on_a_held_out_seed():
    config = SwarmConfig.preset("imperfect", max_steps=120)
    name, factory = policy_factory("pretrained:imperfect")
    assert name == "pretrained:imperfect"
    model = run_policy(name, factory, config, [1000]).finals[0]
    paper = run_policy("paper", policy_factory("paper")[1], config, [1000]).finals[0]
    assert model.easterly > 3 * max(paper.easterly, 1.0)
    assert model.efficiency > 0.9 > paper.efficiency
    assert model.spacing_in_tolerance > 2 * paper.spacing_in_tolerance


def test_compare_takes_it_as_a_model_and_names_the_shipped_ones(capsys, tmp_path):
    from swarm_env.cli import main

    assert main(["compare", "--policies", "pretrained:nope", "--seeds", "1",
                 "--no-figure", "--json", str(tmp_path / "c.json")]) == 2
    printed = capsys.readouterr()
    assert "allowed pretrained:imperfect" in printed.out + printed.err
    assert main(["compare", "--policies", "east", "--model", "pretrained:imperfect",
                 "--seeds", "1", "--max-steps", "20", "--n-agents", "60", "--no-figure",
                 "--json", str(tmp_path / "c.json")]) == 0
    assert "| pretrained:imperfect |" in capsys.readouterr().out


MISSION_CHECKS = {
    # mission: (its own metric, shortened episode)
    "obstacles": ("easterly", 200),
    "retask": ("command_efficiency", 300),
    "perimeter": ("on_contour", 700),
}


@pytest.mark.parametrize("mission", sorted(MISSION_CHECKS))
def test_each_shipped_mission_policy_beats_its_scripted_baseline(mission):
    """Each mission's shipped policy loads by the mission's name and beats the mission's
    scripted baseline (``paper``) on the mission's own metric, on a held-out seed."""
    metric, steps = MISSION_CHECKS[mission]
    assert mission in pretrained.names()
    config = SwarmConfig.preset(mission, max_steps=steps)
    name, factory = policy_factory(f"pretrained:{mission}")
    model = run_policy(name, factory, config, [1000]).finals[0]
    paper = run_policy("paper", policy_factory("paper")[1], config, [1000]).finals[0]
    assert getattr(model, metric) > getattr(paper, metric) + 0.1 * abs(getattr(paper, metric))
    assert ModelPolicy(f"pretrained:{mission}").trained_config.task == config.task


def test_the_shipped_obstacles_student_goes_east_faster_than_the_paper_controller():
    """The imitation recipe's policy on ``obstacles`` (its world is the mission's) moves
    east faster than the mission's scripted baseline on a held-out seed, never west."""
    config = SwarmConfig.preset("obstacles", max_steps=200)
    assert ModelPolicy("pretrained:obstacles-imitation").trained_config.task == config.task
    name, factory = policy_factory("pretrained:obstacles-imitation")
    model = run_policy(name, factory, config, [1000]).finals[0]
    paper = run_policy("paper", policy_factory("paper")[1], config, [1000]).finals[0]
    assert model.easterly > 1.1 * paper.easterly
    assert model.efficiency > 0.99 > paper.efficiency


def test_the_shipped_mapping_policy_maps_more_than_the_paper_controller():
    """The mapping world cut down to run in seconds: 300 robots dropped at the plumes' edge
    for 300 steps (the mapped fraction is computed once, at the end)."""
    from baselines.mission_baselines import baseline_for
    from swarm_env import Swarm

    assert "mapping" in pretrained.names()
    config = SwarmConfig.preset("mapping", n_agents=300, max_steps=300, origin=(1300, 500),
                                side=520)
    mapped = {}
    for name, policy in [("model", ModelPolicy("pretrained:mapping", config=config)),
                         ("paper", baseline_for(config))]:
        swarm = Swarm(config)
        obs = swarm.reset(seed=1000)
        while not swarm.done:
            obs, *_ = swarm.step(policy(obs))
        mapped[name] = swarm.metrics().mapped_fraction
    assert mapped["model"] > 1.1 * mapped["paper"] > 0, mapped
