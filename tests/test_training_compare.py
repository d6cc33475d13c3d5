"""The comparison: interchangeable policies, same seeds, mean +/- std, JSON and figure."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_env import SwarmConfig
from swarm_env.policies import ConstantPolicy
from training.compare import compare, format_table, to_json
from training.compare_figure import draw_comparison
from training.evaluation import POLICIES, TABLE_METRICS, policy_factory, register_policy

CONFIG = SwarmConfig.preset("imperfect", n_agents=40, max_steps=30, side=160)


def make_north(config: SwarmConfig) -> ConstantPolicy:
    """A user's own policy factory, reachable as 'tests.test_training_compare:make_north'."""
    return ConstantPolicy(3, name="north")


@pytest.fixture(scope="module")
def runs():
    return compare(CONFIG, ["paper", "east", "random"], seeds=[1, 2, 3], record_every=5)


def test_same_seeds_mean_and_std(runs):
    east = next(r for r in runs if r.policy == "east")
    assert east.seeds == [1, 2, 3]
    summary = east.summary()
    values = np.array(summary["easterly"]["values"])
    assert summary["easterly"]["mean"] == pytest.approx(values.mean())
    assert summary["easterly"]["std"] == pytest.approx(values.std())
    assert 0 < values.mean() <= 30
    assert summary["efficiency"]["mean"] == pytest.approx(1.0)
    assert set(summary) == set(TABLE_METRICS)
    random = next(r for r in runs if r.policy == "random")
    assert abs(random.summary()["easterly"]["mean"]) < 10
    assert random.curves["spacing_in_tolerance"].shape == (3, len(random.steps))


def test_table_json_and_figure(runs, tmp_path):
    table = format_table("imperfect", runs)
    assert table.count("\n| ") == 4  # header + three policies
    assert "| paper |" in table and "+/-" in table
    data = to_json({"imperfect": runs}, [1, 2, 3])
    assert data["seeds"] == [1, 2, 3]
    assert set(data["presets"]["imperfect"]) == {"paper", "east", "random"}
    path = draw_comparison("imperfect", runs, tmp_path / "fig.png")
    assert path.stat().st_size > 10_000


def test_users_add_their_own_policy():
    name, factory = policy_factory("tests.test_training_compare:make_north")
    assert name == "make_north" and factory(CONFIG).name == "north"
    register_policy("north", make_north)
    try:
        (north,) = compare(CONFIG, ["north"], seeds=[0])
        assert north.finals[0].y_dist > 0 and north.finals[0].easterly == 0
    finally:
        POLICIES.pop("north")


def test_bad_policy_specs():
    with pytest.raises(ValueError, match="allowed one of"):
        policy_factory("nosuch")
    with pytest.raises(ValueError, match="nosuch_module"):
        policy_factory("nosuch_module:f")
    with pytest.raises(ValueError, match="policy name"):
        register_policy("a:b", make_north)
    with pytest.raises(ValueError, match="seeds"):
        compare(CONFIG, ["east"], seeds=[])


def make_east(config: SwarmConfig) -> ConstantPolicy:
    return ConstantPolicy(1, name="east")


def test_clashing_policy_names_are_told_apart(tmp_path, monkeypatch):
    """Two specs with the same display name (here two modules' make_north; two runs in
    folders of the same name likewise) are shown by their whole specs, so neither the
    table nor the JSON merges them; the same spec twice is refused."""
    (tmp_path / "other_policies.py").write_text(
        "from tests.test_training_compare import make_east as make_north\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    specs = ["tests.test_training_compare:make_north", "other_policies:make_north"]
    runs = compare(CONFIG, specs, seeds=[0])
    assert [r.policy for r in runs] == specs
    assert runs[0].finals[0].easterly == 0 < runs[1].finals[0].easterly
    assert set(to_json({"imperfect": runs}, [0])["presets"]["imperfect"]) == set(specs)
    with pytest.raises(ValueError, match="'east' is given twice"):
        compare(CONFIG, ["east", "paper", "east"], seeds=[0])


def test_paper_with_remedies_is_the_controller_with_those_options():
    """``paper:residual_decay=0.9,angle_gain=-0.5`` acts as paper_controller with those
    options over a whole episode; bad specs are refused naming the allowed options."""
    from baselines import paper_controller
    from swarm_env import Swarm, SwarmConfig
    from training.evaluation import policy_factory

    config = SwarmConfig.preset("imperfect", n_agents=40, max_steps=30, side=150)
    name, factory = policy_factory("paper:residual_decay=0.9,angle_gain=-0.5")
    assert name == "paper:residual_decay=0.9,angle_gain=-0.5"
    ours, theirs = factory(config), paper_controller(config, residual_decay=0.9,
                                                     angle_gain=-0.5)
    plain = paper_controller(config)
    swarm = Swarm(config)
    obs = swarm.reset(seed=3)
    differs = False
    while not swarm.done:
        a = np.asarray(ours(obs))
        assert np.array_equal(a, np.asarray(theirs(obs)))
        differs |= not np.array_equal(a, np.asarray(plain(obs)))
        obs, *_ = swarm.step(a)
    assert differs, "the remedies change the actions"
    for bad in ("paper:", "paper:foo=1", "paper:residual_decay", "paper:angle_gain=0,angle_gain=1"):
        with pytest.raises(ValueError, match="residual_decay"):
            policy_factory(bad)
    with pytest.raises(ValueError, match=r"residual_decay=2 is invalid.*\[0, 1\)"):
        policy_factory("paper:residual_decay=2")


def test_the_tradeoff_figure_draws_every_policy(tmp_path):
    from training.tradeoff_figure import draw_tradeoff

    config = SwarmConfig.preset("imperfect", n_agents=30, max_steps=10, side=120)
    runs = compare(config, ["paper", "east"], [0, 1])
    path = draw_tradeoff("t", runs, tmp_path / "bars.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000
    with pytest.raises(ValueError, match="metric 'cohesion' is missing"):
        draw_tradeoff("t", runs, tmp_path / "no.png", metrics=("efficiency", "cohesion"))
    assert not (tmp_path / "no.png").exists()


def test_scaled_episodes_stretch_with_the_drops_side():
    """``--max-steps scaled``: 500 sqrt(N / 350) for the paper's runs, any int as it is,
    bad values refused naming what is allowed."""
    import argparse

    from swarm_env.missions import scaled_steps
    from training.compare import _max_steps, _preset_configs

    base = SwarmConfig.preset("imperfect")
    assert [scaled_steps(base, n) for n in (350, 2000, 10000)] == [500, 1195, 2673]
    configs = _preset_configs(["imperfect", "perfect"], 2000, "scaled")
    assert {c.max_steps for c in configs.values()} == {1195}
    assert configs["imperfect"].dispersion.side == 956  # the density kept as well
    assert _preset_configs(["imperfect"], None, "scaled")["imperfect"].max_steps == 500
    assert _preset_configs(["imperfect"], 2000, 70)["imperfect"].max_steps == 70
    assert _preset_configs(["imperfect"], 2000, None)["imperfect"].max_steps == 500
    assert _max_steps("scaled") == "scaled" and _max_steps("12") == 12
    for bad in ("0", "-3", "long", "1.5"):
        with pytest.raises(argparse.ArgumentTypeError, match="allowed an int >= 1 or 'scaled'"):
            _max_steps(bad)
