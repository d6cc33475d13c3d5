"""The missions' reward terms (``command``, ``contour``, ``contour_approach``): each checked
step by step against positions and commands computed here, and refused where the world has
nothing for them to read."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_env import ConfigError, Swarm, SwarmConfig
from swarm_env.config import COMPASS
from swarm_env.rewards import REWARD_TERMS

pytestmark = pytest.mark.usefixtures("one_numba_thread")

CENTRE = (800.0, 100.0)
R_STAR = 300.0 * math.sqrt(2.0 * math.log(1.0 / 0.28))


def run(config: SwarmConfig, seed: int, steps: int):
    """Yield (acted, positions before, positions after, t before, rewards, terms) per step of
    random actions."""
    swarm = Swarm(config)
    swarm.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        acted, before, t = swarm.alive, swarm.positions, swarm.t
        _, rewards, _, _, info = swarm.step(rng.integers(0, 9, config.n_agents))
        yield acted, before, swarm.positions, t, rewards, info["reward_terms"]


def command_at(t: int, commands) -> float:
    angle = [d for start, d in commands if start <= t][-1]
    return math.radians(COMPASS[angle] if isinstance(angle, str) else angle)


@pytest.mark.parametrize("seed", [0, 7])
def test_command_term_is_the_motion_along_the_command_in_force(seed: int) -> None:
    commands = ((0, "E"), (4, "N"), (8, "SW"))
    cfg = SwarmConfig.preset("retask", n_agents=40, max_steps=12).replace(
        commands=commands, command=2.0, progress=0.0, spacing=0.0, blocked=0.0, coverage=0.0)
    phases = set()
    for acted, before, after, t, rewards, terms in run(cfg, seed, 12):
        a = command_at(t, commands)
        phases.add(a)
        d = after - before
        want = np.where(acted, d[:, 0] * math.cos(a) + d[:, 1] * math.sin(a), 0.0)
        np.testing.assert_allclose(terms["command"], want, atol=1e-6)
        np.testing.assert_allclose(rewards, 2.0 * want, atol=1e-5)
        assert np.any(terms["command"] > 1.0) and np.any(terms["command"] < -1.0) or t < 8
    assert len(phases) == 3


@pytest.mark.parametrize("seed", [0, 3])
def test_contour_terms_are_the_distance_to_the_contour(seed: int) -> None:
    # 40 agents dropped across the contour, so that some are on it.
    cfg = SwarmConfig.preset("perimeter", n_agents=40, max_steps=10).replace(
        origin=(round(CENTRE[0] - R_STAR), round(CENTRE[1])), contour=1.0,
        contour_approach=0.5, progress=0.0, spacing=0.0, blocked=0.0, coverage=0.0)
    on_seen = 0
    for acted, before, after, _, rewards, terms in run(cfg, seed, 10):
        gap_before = np.abs(np.hypot(before[:, 0] - CENTRE[0], before[:, 1] - CENTRE[1]) - R_STAR)
        gap_after = np.abs(np.hypot(after[:, 0] - CENTRE[0], after[:, 1] - CENTRE[1]) - R_STAR)
        on = acted & (gap_after <= 15.0)
        on_seen += int(on.sum())
        assert terms["contour"].tolist() == on.astype(np.float32).tolist()
        np.testing.assert_allclose(terms["contour_approach"],
                                   np.where(acted, gap_before - gap_after, 0.0), atol=1e-4)
        np.testing.assert_allclose(rewards, terms["contour"] + 0.5 * terms["contour_approach"],
                                   atol=1e-5)
    assert on_seen > 0


def test_mission_terms_are_zero_where_their_weight_is() -> None:
    """Unweighted, they are not computed: no motion along a command, no agent on a contour
    (even one standing on it)."""
    cfg = SwarmConfig.preset("perimeter", n_agents=20, max_steps=3).replace(
        origin=(round(CENTRE[0] - R_STAR), round(CENTRE[1])))
    for *_, terms in run(cfg, 0, 3):
        for name in ("command", "contour", "contour_approach"):
            assert not terms[name].any(), name


@pytest.mark.parametrize(("name", "preset", "allowed"), [
    ("command", "imperfect", "no task.commands"),
    ("contour", "retask", "not exactly one plume"),
    ("contour_approach", "mapping", "not exactly one plume"),
])
def test_a_mission_term_needs_its_world(name: str, preset: str, allowed: str) -> None:
    with pytest.raises(ConfigError, match=rf"rewards\.{name}=0\.5 is invalid.*{allowed}"):
        SwarmConfig.preset(preset).replace(**{name: 0.5})


def test_every_term_names_what_it_needs() -> None:
    assert {t.name: t.needs for t in REWARD_TERMS if t.needs} == {
        "coverage": "coverage", "command": "command", "contour": "contour",
        "contour_approach": "contour"}
