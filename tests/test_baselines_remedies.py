"""The remedies for imperfect sensing (SPEC.md): residual forces, angle-dependent forces,
force constants per (own type, neighbour type) pair; their options and ``swarm remedies``."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pytest

from baselines import GroupFormation, PairForceField, paper_controller, run_episode
from baselines.cli_common import CONTROLLER_OPTIONS, parse_sets, split_sets
from baselines.forces import ForceField, ForceFunction, net_force
from baselines.layout import ObsLayout
from baselines.remedies import REMEDIES
from baselines.table1 import COLUMNS, run_table1
from swarm_env import ACTION_NAMES, Swarm, SwarmConfig
from swarm_env.cli import main

CONFIG = SwarmConfig()
LAYOUT = ObsLayout.from_config(CONFIG)
COLUMN_NAMES = list(Swarm(SwarmConfig(n_agents=2)).obs_columns)
A = {name: i for i, name in enumerate(ACTION_NAMES)}
SMALL = ["--quiet", "--threads", "1"]


@pytest.fixture(autouse=True)
def _restore_numba_threads() -> Iterator[None]:
    """--threads 1 changes numba's global setting: put it back."""
    threads = numba.get_num_threads()
    yield
    numba.set_num_threads(threads)


def random_rows(rng: np.random.Generator, n: int, layout: ObsLayout = LAYOUT) -> np.ndarray:
    """(n, obs_dim) float32 rows: each sector detects with probability 0.7 at 5..80 inches,
    bearing within its sector +/- 30 degrees; random heading; nothing occupied."""
    obs = np.zeros((n, layout.obs_dim), dtype=np.float32)
    for s in range(layout.n_sectors):
        seen = rng.random(n) < 0.7
        obs[:, layout.detected[s]] = seen
        obs[:, layout.range[s]] = np.where(seen, rng.uniform(5, 80, n), 0)
        centre = math.radians((s - 2) * 45)
        obs[:, layout.bearing[s]] = np.where(seen, centre + rng.uniform(-0.5, 0.5, n), 0)
    heading = rng.uniform(-math.pi, math.pi, n)
    obs[:, layout.heading_cos] = np.cos(heading)
    obs[:, layout.heading_sin] = np.sin(heading)
    return obs


PAPER_FORCE = ForceFunction()


def hand_force(row: np.ndarray, k: float = 0.0, fn: ForceFunction = PAPER_FORCE,
               layout: ObsLayout = LAYOUT) -> tuple[float, float]:
    """One agent's F = sum of f(d) (1 + k cos theta) towards each neighbour, written out."""
    heading = math.atan2(float(row[layout.heading_sin]), float(row[layout.heading_cos]))
    fx = fy = 0.0
    for s in range(layout.n_sectors):
        if row[layout.detected[s]] > 0.5:
            d = float(row[layout.range[s]])
            theta = float(row[layout.bearing[s]])
            f = (-fn.c1 / d ** fn.a1 + fn.c2 / d ** fn.a2) * (1 + k * math.cos(theta))
            fx += f * math.cos(heading + theta)
            fy += f * math.sin(heading + theta)
    return fx, fy


def hand_action(fx: float, fy: float, proposed: int, critical: float = 5.0) -> int:
    if math.hypot(fx, fy) > critical:
        return round(math.atan2(fy, fx) / (math.pi / 4)) % 8 + 1
    return proposed


# -- residual forces ------------------------------------------------------------------------
def test_residual_force_is_the_moving_average_of_the_forces() -> None:
    rng = np.random.default_rng(1)
    lam = 0.7
    layer = GroupFormation(residual_decay=lam)
    layer.reset(0)
    used = [(0.0, 0.0)] * 6                       # F_used = 0 before the first step
    for _ in range(4):
        obs = random_rows(rng, 6)
        proposed = np.full(6, A["N"], dtype=np.int64)
        got = layer(obs, LAYOUT, proposed)
        used = [((1 - lam) * fx + lam * ux, (1 - lam) * fy + lam * uy)
                for (fx, fy), (ux, uy) in zip((hand_force(r) for r in obs), used)]
        np.testing.assert_allclose(layer.used_force, np.array(used), rtol=1e-9, atol=1e-9)
        assert list(got) == [hand_action(fx, fy, A["N"]) for fx, fy in used]


def test_residual_memory_keeps_acting_after_the_neighbour_is_gone() -> None:
    # Step 1: a neighbour 10 inches ahead (heading east), f(10) = -300 + 100 = -200.
    # Step 2: nothing seen. F_used(1) = 0.1 * (-200, 0); F_used(2) = 0.9 * F_used(1).
    near = np.zeros((1, LAYOUT.obs_dim), dtype=np.float32)
    near[0, [LAYOUT.detected[2], LAYOUT.range[2]]] = (1, 10)
    near[0, LAYOUT.heading_cos] = 1
    empty = near.copy()
    empty[0, [LAYOUT.detected[2], LAYOUT.range[2]]] = 0
    east = np.array([A["E"]])
    paper, residual = GroupFormation(), GroupFormation(residual_decay=0.9)
    assert paper(near, LAYOUT, east)[0] == residual(near, LAYOUT, east)[0] == A["W"]
    np.testing.assert_allclose(residual.used_force, [[-20.0, 0.0]])
    assert paper(empty, LAYOUT, east)[0] == A["E"]       # the paper forgets at once
    assert residual(empty, LAYOUT, east)[0] == A["W"]    # |F_used| = 18 > 5: still away
    np.testing.assert_allclose(residual.used_force, [[-18.0, 0.0]])
    residual.reset(3)                                    # reset clears the memory
    assert residual.used_force is None
    assert residual(empty, LAYOUT, east)[0] == A["E"]
    np.testing.assert_array_equal(residual.used_force, [[0.0, 0.0]])


def test_residual_memory_needs_the_full_batch() -> None:
    rng = np.random.default_rng(2)
    layer = GroupFormation(residual_decay=0.5)
    layer(random_rows(rng, 5), LAYOUT, np.zeros(5, dtype=np.int64))
    with pytest.raises(ValueError, match=r"full \(N, obs_dim\) batch"):
        layer(random_rows(rng, 4), LAYOUT, np.zeros(4, dtype=np.int64))
    layer.reset(0)                                       # a new N after a reset is fine
    assert layer(random_rows(rng, 4), LAYOUT, np.zeros(4, dtype=np.int64)).shape == (4,)
    # Without memory any batch size goes.
    paper = GroupFormation()
    paper(random_rows(rng, 5), LAYOUT, np.zeros(5, dtype=np.int64))
    assert paper(random_rows(rng, 3), LAYOUT, np.zeros(3, dtype=np.int64)).shape == (3,)


# -- angle-dependent forces ----------------------------------------------------------------
@pytest.mark.parametrize("k", [-1.0, -0.5, 0.3, 1.0])
def test_angle_gain_weights_each_neighbour_by_its_bearing(k: float) -> None:
    obs = random_rows(np.random.default_rng(3), 20)
    got = net_force(LAYOUT, obs, ForceField.of(ForceFunction()), angle_gain=k)
    np.testing.assert_allclose(got, [hand_force(r, k) for r in obs], rtol=1e-9, atol=1e-9)
    layer = GroupFormation(angle_gain=k)
    np.testing.assert_array_equal(layer.force(obs, LAYOUT), got)
    proposed = np.full(20, A["S"], dtype=np.int64)
    assert list(layer(obs, LAYOUT, proposed)) == [hand_action(*hand_force(r, k), A["S"])
                                                  for r in obs]


def test_angle_gain_on_one_neighbour() -> None:
    # A neighbour 60 inches away at bearing 60 degrees, heading north:
    # f(60) = -30000/3600 + 1000/60 = 8.33; times 1 + 0.5 cos 60 = 1.25 -> 10.42.
    obs = np.zeros((1, LAYOUT.obs_dim), dtype=np.float32)
    obs[0, [LAYOUT.detected[3], LAYOUT.range[3], LAYOUT.bearing[3]]] = (1, 60, math.pi / 3)
    obs[0, LAYOUT.heading_sin] = 1
    f = (-30000 / 3600 + 1000 / 60) * 1.25
    world = math.pi / 2 + float(np.float32(math.pi / 3))
    got = net_force(LAYOUT, obs, ForceField.of(ForceFunction()), angle_gain=0.5)
    np.testing.assert_allclose(got, [[f * math.cos(world), f * math.sin(world)]], rtol=1e-6)


# -- pair-keyed force constants ------------------------------------------------------------
def test_layout_reads_an_optional_own_type_column() -> None:
    assert LAYOUT.own_type is None
    with pytest.raises(ValueError, match="own_type"):
        LAYOUT.own_types(np.zeros((1, LAYOUT.obs_dim)))
    columns = ["own_type", *COLUMN_NAMES]
    layout = ObsLayout.from_columns(columns)
    assert layout.own_type == 0 and layout.obs_dim == LAYOUT.obs_dim + 1
    obs = np.zeros((3, layout.obs_dim), dtype=np.float32)
    obs[:, 0] = (0, 2, 1)
    assert list(layout.own_types(obs)) == [0, 2, 1]


def test_pair_forces_use_the_own_type_and_the_neighbours() -> None:
    layout = ObsLayout.from_columns([*COLUMN_NAMES, "own_type"])
    assert layout.own_type == len(COLUMN_NAMES)
    paper = ForceFunction()
    weak = ForceFunction(c1=4000, a1=2, c2=400, a2=1)      # equilibrium 10
    strong = ForceFunction(c1=90000, a1=2, c2=1000, a2=1)  # equilibrium 90
    pairs = {(0, 0): paper, (0, 1): weak, (1, 0): strong}
    field = PairForceField(pairs, default=None)
    rng = np.random.default_rng(4)
    obs = random_rows(rng, 30, layout)
    types = rng.integers(0, 2, size=(30, layout.n_sectors))
    own = rng.integers(0, 3, size=30)                      # type 2: nothing listed
    obs[:, layout.type] = types
    obs[:, layout.own_type] = own
    want = []
    for i, r in enumerate(obs):
        fx = fy = 0.0
        for s in range(layout.n_sectors):
            fn = pairs.get((int(own[i]), int(types[i, s])))
            if fn is not None and r[layout.detected[s]] > 0.5:
                one = r.copy()
                one[[layout.detected[t] for t in range(layout.n_sectors) if t != s]] = 0
                gx, gy = hand_force(one, fn=fn, layout=layout)
                fx, fy = fx + gx, fy + gy
        want.append((fx, fy))
    got = net_force(layout, obs, field)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    assert np.all(got[own == 2] == 0)                      # own type 2: no listed pair
    # With a default, unlisted pairs use it.
    defaulted = net_force(layout, obs, PairForceField(pairs, default=paper))
    plain = net_force(layout, obs, ForceField.of(paper))
    np.testing.assert_allclose(defaulted[own == 2], plain[own == 2])
    # The controller takes the pair field through ``force``, given an own_type column.
    controller = paper_controller(CONFIG, force=pairs, columns=[*COLUMN_NAMES, "own_type"])
    formation = controller.behaviours[controller.names.index("group_formation")]
    assert controller(obs).shape == (30,)
    np.testing.assert_array_equal(formation.used_force, got)


def test_pair_forces_without_an_own_type_column_are_refused() -> None:
    field = PairForceField({(0, 0): ForceFunction()})
    assert isinstance(ForceField.of({(0, 0): ForceFunction()}), PairForceField)
    with pytest.raises(ValueError, match="own_type"):
        net_force(LAYOUT, np.zeros((2, LAYOUT.obs_dim)), field)
    with pytest.raises(ValueError, match="own_type"):
        paper_controller(CONFIG, force=field)


@pytest.mark.parametrize("kwargs, message", [
    ({"by_pair": {(0, -1): ForceFunction()}}, "by_pair key"),
    ({"by_pair": {0: ForceFunction()}}, "by_pair key"),
    ({"by_pair": {(0, 0, 0): ForceFunction()}}, "by_pair key"),
    ({"by_pair": {(0, 0): "paper"}}, r"by_pair\[\(0, 0\)\]"),
    ({"default": 3}, "default"),
])
def test_pair_field_validation(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises((ValueError, TypeError), match=message):
        PairForceField(**kwargs)


# -- options ---------------------------------------------------------------------------------
@pytest.mark.parametrize("option, value, allowed", [
    ("residual_decay", 1.0, r"\[0, 1\)"), ("residual_decay", -0.1, r"\[0, 1\)"),
    ("residual_decay", float("nan"), r"\[0, 1\)"), ("residual_decay", "0.9", r"\[0, 1\)"),
    ("residual_decay", True, r"\[0, 1\)"), ("angle_gain", 1.5, r"\[-1, 1\]"),
    ("angle_gain", -2, r"\[-1, 1\]"), ("angle_gain", float("inf"), r"\[-1, 1\]"),
    ("angle_gain", None, r"\[-1, 1\]"),
])
def test_bad_option_values_are_refused(option: str, value: Any, allowed: str) -> None:
    with pytest.raises(ValueError, match=f"{option}=.*allowed.*{allowed}"):
        paper_controller(CONFIG, **{option: value})


def test_zero_remedies_are_the_papers_controller_bit_for_bit() -> None:
    config = SwarmConfig.preset("imperfect", n_agents=40, max_steps=30, side=120)
    swarms = [Swarm(config) for _ in range(3)]
    controllers = [paper_controller(config), paper_controller(config, residual_decay=0.0,
                                                              angle_gain=0.0),
                   paper_controller(config, residual_decay=0.9, angle_gain=0.5)]
    obs = [s.reset(seed=5) for s in swarms]
    for c in controllers:
        c.reset(5)
    differs = False
    while not swarms[0].done:
        actions = [c(o) for c, o in zip(controllers, obs)]
        np.testing.assert_array_equal(actions[1], actions[0])
        np.testing.assert_array_equal(obs[1], obs[0])
        differs |= not np.array_equal(actions[2], actions[0])
        obs = [s.step(a)[0] for s, a in zip(swarms, actions)]
    np.testing.assert_array_equal(swarms[1].positions, swarms[0].positions)
    assert differs                                       # the remedies do change decisions


def test_remedied_controller_on_a_rollout_equals_the_hand_reference() -> None:
    """lambda = 0.8, k = 0.5 over a Swarm rollout: F_used by hand, agent by agent."""
    lam, k = 0.8, 0.5
    config = SwarmConfig.preset("imperfect", n_agents=30, max_steps=20, side=100)
    swarm = Swarm(config)
    obs = swarm.reset(seed=2)
    controller = paper_controller(config, residual_decay=lam, angle_gain=k)
    controller.reset(2)
    formation = controller.behaviours[controller.names.index("group_formation")]
    used = np.zeros((config.n_agents, 2))
    while not swarm.done:
        actions = controller(obs)
        used = (1 - lam) * np.array([hand_force(r, k) for r in obs]) + lam * used
        np.testing.assert_allclose(formation.used_force, used, rtol=1e-9, atol=1e-9)
        obs = swarm.step(actions)[0]


# -- command line -----------------------------------------------------------------------------
def test_set_splits_controller_options_from_the_world() -> None:
    assert CONTROLLER_OPTIONS == ("residual_decay", "angle_gain")
    sets = parse_sets(["residual_decay=0.9", "side=100", "angle-gain=0.5"])
    assert split_sets(sets) == ({"side": 100}, {"residual_decay": 0.9, "angle_gain": 0.5})
    with pytest.raises(ValueError, match=r"unknown configuration field 'bogus'.*residual_decay"):
        parse_sets(["bogus=1"])


def test_run_table1_passes_the_options_to_the_factory() -> None:
    calls: list[tuple[SwarmConfig, dict[str, Any]]] = []

    def factory(config: SwarmConfig, **options: Any) -> Any:
        calls.append((config, options))
        return paper_controller(config, **options)

    config = SwarmConfig.preset("imperfect", n_agents=20, max_steps=5)
    run_table1({"imperfect": config}, [0, 1], controller=factory,
               controller_options={"angle_gain": 0.5})
    assert calls == [(config, {"angle_gain": 0.5})] * 2


def test_table1_with_a_controller_option(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "t.json"
    assert main(["table1", "--configs", "imperfect", "--seeds", "0", "--n-agents", "30",
                 "--steps", "20", "--set", "residual_decay=0.9", "--json", str(path),
                 *SMALL]) == 0
    assert "residual_decay=0.9" in capsys.readouterr().out
    document = json.loads(path.read_text())
    assert document["controller_options"] == {"residual_decay": 0.9}
    config = SwarmConfig.preset("imperfect", n_agents=30, max_steps=20)
    final = run_episode(config, paper_controller(config, residual_decay=0.9), 0).final
    row = document["rows"][0]
    for c in COLUMNS:
        assert row[c] == pytest.approx(float(getattr(final, c)))


@pytest.mark.parametrize("command, args, message", [
    ("table1", ["--set", "residual_decay=1.5"], "residual_decay=1.5 is invalid"),
    ("table1", ["--set", "angle_gain=x"], "angle_gain='x' is invalid"),
    ("table1", ["--set", "bogus=1"], "'angle_gain'"),
    ("table1", ["--json", "/no/such/folder/t.json"], "does not exist"),
    ("remedies", ["--json", "/no/such/folder/t.json"], "does not exist"),
    ("remedies", ["--residual-decay", "1"], "residual_decay=1.0 is invalid"),
    ("remedies", ["--angle-gain", "3"], "angle_gain=3.0 is invalid"),
    ("remedies", ["--set", "residual_decay=0.5"], "--residual-decay"),
    ("remedies", ["--n-seeds", "0"], "seeds=[]"),
])
def test_bad_remedy_input_fails_before_any_run(command: str, args: list[str], message: str,
                                               capsys: pytest.CaptureFixture) -> None:
    assert main([command, *SMALL, *args]) == 2          # 350 agents x 500 steps: not run
    assert message in capsys.readouterr().err


def test_remedies_table(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "r.json"
    assert main(["remedies", "--n-agents", "40", "--steps", "30", "--n-seeds", "2",
                 "--json", str(path), *SMALL]) == 0
    table = capsys.readouterr().out
    document = json.loads(path.read_text())
    assert document["seeds"] == [0, 1]
    assert document["remedies"] == {
        "paper": {}, "residual": {"residual_decay": 0.9}, "angle": {"angle_gain": -0.5},
        "both": {"residual_decay": 0.9, "angle_gain": -0.5}}
    rows = document["rows"]
    configs = ["perfect", "death", "imperfect", "death+imperfect"]
    assert [(r["config"], r["remedy"]) for r in rows] == [(c, m) for c in configs
                                                          for m in REMEDIES]
    # Each row is run_table1's, under that remedy's options.
    config = SwarmConfig.preset("imperfect", n_agents=40, max_steps=30)
    for r in rows:
        if r["config"] == "imperfect":
            want = run_table1({"imperfect": config}, [0, 1],
                              controller_options=r["controller_options"])[0]
            assert r["per_seed"] == want["per_seed"]
    assert len({json.dumps(r["per_seed"]) for r in rows if r["config"] == "imperfect"}) > 1
    # The Markdown table: one line per row, mean +/- std.
    lines = [line for line in table.splitlines() if line.startswith("| ")]
    assert lines[0].startswith("| configuration | remedy |") and len(lines) == 1 + 16
    both = rows[-1]
    assert f"| death+imperfect | both | residual_decay=0.9, angle_gain=-0.5 | 2 | " \
           f"{both['easterly']:.1f} ± {both['std']['easterly']:.1f} |" in table


def test_residual_forces_through_pettingzoo_with_possible_agents() -> None:
    """DictPolicy(controller, env.possible_agents) hands a stateful controller the full batch
    (zero rows for the dead), so it acts exactly as on the Swarm's arrays, deaths included."""
    import swarm_env
    from baselines import DictPolicy
    from baselines.rollout import run_episode

    config = SwarmConfig.preset("death+imperfect", n_agents=40, max_steps=60, side=150,
                                mean_lifetime=30.0)
    env = swarm_env.parallel_env(config)
    policy = DictPolicy(paper_controller(config, residual_decay=0.9), env.possible_agents)
    observations, _ = env.reset(seed=4)
    policy.reset(4)
    while env.agents:
        observations, *_ = env.step(policy(observations))
    final = env.metrics()
    direct = run_episode(config, paper_controller(config, residual_decay=0.9), 4).final
    assert final.deaths > 0
    assert final == direct


def test_pair_forces_end_to_end_with_the_own_type_sensor() -> None:
    """Two types on a Swarm whose sensors include own_type: with force constants per pair,
    agents of type 1 that only repel each other (c2 = 0 between them) end farther apart from
    their own kind than under the paper's single force; the controller runs from the
    observation alone."""
    from baselines.forces import ForceFunction, PairForceField

    config = SwarmConfig.preset("perfect", n_agents=60, max_steps=120, side=150, n_types=2,
                                sensors=("neighbours", "objects", "heading", "own_type"))
    types = np.arange(60) % 2
    repel = ForceFunction(c1=30000.0, a1=2.0, c2=0.0, a2=1.0)
    field = PairForceField(by_pair={(1, 1): repel})
    swarm = Swarm(config)
    assert swarm.obs_columns[-1] == "own_type"

    def spread_of_type_1(controller) -> float:
        s = Swarm(config)
        obs = s.reset(seed=2, options={"types": types})
        controller.reset(2)
        assert np.array_equal(obs[:, -1], types)
        while not s.done:
            obs, *_ = s.step(controller(obs))
        p = s.positions[types == 1].astype(float)
        d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
        return float(np.sort(d, axis=1)[:, 1].mean())  # mean nearest same-type distance

    paired = spread_of_type_1(paper_controller(config, force=field))
    plain = spread_of_type_1(paper_controller(config))
    assert paired > plain + 5.0, (paired, plain)
    # Without the own_type column a pair field is refused up front.
    with pytest.raises(ValueError, match="own_type"):
        paper_controller(SwarmConfig.preset("perfect", n_types=2), force=field)
