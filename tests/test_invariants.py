"""Invariants over random rollouts of random worlds (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_env import MOVES, Swarm, SwarmConfig
from swarm_env.layers import GridLayer

pytestmark = pytest.mark.usefixtures("one_numba_thread")


@st.composite
def worlds(draw: st.DrawFn) -> tuple[SwarmConfig, dict, int]:
    """A random small world, reset options and a seed."""
    n = draw(st.integers(1, 60))
    kind = draw(st.sampled_from(("batch", "uniform", "line")))
    arena = None
    side = draw(st.integers(max(1, int(np.ceil(np.sqrt(n)))), 30))
    if kind != "line" and draw(st.booleans()):
        arena = (side + draw(st.integers(0, 3)), side + draw(st.integers(0, 3)))
    n_sectors = draw(st.integers(1, 8))
    width = draw(st.sampled_from((min(45.0, 360.0 / n_sectors), 360.0 / n_sectors)))
    cfg = SwarmConfig(n_agents=n, max_steps=draw(st.integers(1, 25)), arena=arena,
                      n_types=draw(st.integers(1, 3))).replace(
        kind=kind, side=side, spread_side=side, line_spacing=draw(st.integers(1, 3)),
        imperfect=draw(st.booleans()), max_offset_deg=draw(st.sampled_from((2.0, 10.0))),
        n_sectors=n_sectors, sector_width_deg=width,
        max_range=draw(st.sampled_from((3.0, 10.0, 100.0))),
        enabled=draw(st.booleans()), mean_lifetime=draw(st.sampled_from((3.0, 20.0, 1000.0))),
        coverage_radius=draw(st.sampled_from((1.0, 5.0, 15.0))),
        track_coverage=draw(st.booleans()))
    options: dict = {}
    if draw(st.booleans()):
        options["activation_step"] = np.array(
            draw(st.lists(st.integers(0, 6), min_size=n, max_size=n)), np.int64)
    if cfg.n_types > 1:
        options["types"] = np.array(
            draw(st.lists(st.integers(0, cfg.n_types - 1), min_size=n, max_size=n)), np.int64)
    return cfg, options, draw(st.integers(0, 2**32 - 1))


def check_obs(swarm: Swarm, obs: np.ndarray) -> None:
    assert obs.shape == (swarm.n_agents, swarm.obs_dim) and obs.dtype == np.float32
    assert np.isfinite(obs).all()
    bad = (obs < swarm.obs_low) | (obs > swarm.obs_high)
    assert not bad.any(), [swarm.obs_columns[c] for c in np.flatnonzero(bad.any(axis=0))]


def check_mask(swarm: Swarm, obs: np.ndarray, mask: np.ndarray) -> None:
    cols = swarm.obs_slices["ObjectDetector"]
    assert mask.shape == (swarm.n_agents, 9) and mask[:, 0].all()
    free = obs[:, cols] == 0
    alive = swarm.alive
    np.testing.assert_array_equal(mask[alive, 1:], free[alive])
    assert not mask[~alive, 1:].any()


@settings(max_examples=30, deadline=None)
@given(worlds(), st.booleans())
def test_random_rollout_invariants(world, masked: bool) -> None:
    cfg, options, seed = world
    n = cfg.n_agents
    swarm = Swarm(cfg)
    obs = swarm.reset(seed=seed, options=options)
    rng = np.random.default_rng(seed)
    check_obs(swarm, obs)
    check_mask(swarm, obs, swarm.action_mask)
    gone = np.zeros(n, bool)  # dead
    while not swarm.done:
        before = swarm.positions
        alive_before, dormant_before = swarm.alive, swarm.dormant
        mask = swarm.action_mask
        if masked:  # a random allowed action per agent
            actions = np.array([rng.choice(np.flatnonzero(row)) for row in mask])
        else:
            actions = rng.integers(0, 9, n)
        obs, rewards, terminated, truncated, info = swarm.step(actions)
        alive, dormant = info["alive"], info["dormant"]
        present = alive | dormant
        pos = swarm.positions
        # No two present agents share a cell.
        assert len({tuple(p) for p in pos[present].tolist()}) == int(present.sum())
        # No agent moves more than one cell; only agents that acted move.
        step = np.abs(pos - before).max(axis=1)
        assert (step <= 1).all()
        assert not (step[~alive_before] > 0).any()
        if masked:  # an allowed move is blocked only by losing its cell to another agent
            for i in np.flatnonzero(info["blocked"]):
                target = before[i] + MOVES[actions[i]]
                assert any((pos[j] == target).all() for j in np.flatnonzero(info["moved"]))
        if cfg.arena is not None:
            w, h = cfg.arena
            assert ((pos[present] >= 0) & (pos[present] < (w, h))).all()
        # Dead stay dead; the dormant only wake; agents die only while acting.
        assert not (alive & gone).any() and not (dormant & gone).any()
        assert (dormant <= dormant_before).all()
        assert (terminated <= alive_before).all()
        assert (present | terminated | gone).all()
        gone |= terminated
        assert ((alive | dormant | gone) == np.ones(n, bool)).all()
        # Observations inside the space; rows of the dead (before) and the dormant are zero.
        check_obs(swarm, obs)
        assert (obs[(gone & ~terminated) | dormant] == 0).all()
        check_mask(swarm, obs, info["action_mask"])
        assert rewards.dtype == np.float32 and np.isfinite(rewards).all()
        assert (rewards[~alive_before] == 0).all()
        assert truncated.any() == (swarm.t >= cfg.max_steps and alive.any())
        assert (truncated == (alive & (swarm.t >= cfg.max_steps))).all()
        m = swarm.metrics()
        assert m.alive == int(alive.sum()) and m.deaths == int(gone.sum())
        assert 0.0 <= m.spacing_in_tolerance <= 1.0
        assert m.swept_area >= m.covered_area or not cfg.track_coverage


@st.composite
def layered_worlds(draw: st.DrawFn) -> tuple[SwarmConfig, dict, int]:
    """A random small world with a random obstacle grid and terrain over the drop square
    (agents placed by the batch drop, between the obstacles), reset options and a seed."""
    n = draw(st.integers(1, 50))
    side = draw(st.integers(int(np.ceil(np.sqrt(2 * n))) + 1, 24))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    density = draw(st.sampled_from((0.05, 0.2, 0.4)))
    obstacles = rng.random((side + 4, side + 4)) < density
    free = int((~obstacles[2:-2, 2:-2]).sum())
    if free < n:
        obstacles[2:-2, 2:-2] = False
    terrain = rng.choice([1.0, 1.5, 2.0, 8.0, 1e6], size=(side + 2, side + 2))
    arena = (side, side) if draw(st.booleans()) else None
    cfg = SwarmConfig(n_agents=n, max_steps=draw(st.integers(1, 25)), arena=arena).replace(
        side=side, obstacles=GridLayer(obstacles, (-2, -2)),
        terrain=GridLayer(terrain, (-1, -1)), occlusion=draw(st.booleans()),
        imperfect=draw(st.booleans()), max_range=draw(st.sampled_from((3.0, 10.0, 100.0))),
        enabled=draw(st.booleans()), mean_lifetime=draw(st.sampled_from((5.0, 1000.0))),
        track_coverage=draw(st.booleans()))
    options: dict = {}
    if draw(st.booleans()):
        options["activation_step"] = np.array(
            draw(st.lists(st.integers(0, 6), min_size=n, max_size=n)), np.int64)
    return cfg, options, draw(st.integers(0, 2**32 - 1))


@settings(max_examples=30, deadline=None)
@given(layered_worlds(), st.booleans())
def test_random_rollout_invariants_with_obstacles_and_terrain(world, masked: bool) -> None:
    """No agent ever stands on an obstacle, no two share a cell, none moves more than one
    cell; the action mask never offers a move into an obstacle."""
    cfg, options, seed = world
    n = cfg.n_agents
    swarm = Swarm(cfg)
    obs = swarm.reset(seed=seed, options=options)
    rng = np.random.default_rng(seed)
    check_obs(swarm, obs)

    def check_positions() -> None:
        present = swarm.alive | swarm.dormant
        pos = swarm.positions[present]
        assert not swarm.blocked(pos).any()
        assert len({tuple(p) for p in pos.tolist()}) == len(pos)
        mask = swarm.action_mask
        for i in np.flatnonzero(swarm.alive):
            targets = swarm.positions[i] + MOVES[1:]
            assert not (mask[i, 1:] & swarm.blocked(targets)).any()

    check_positions()
    while not swarm.done:
        before = swarm.positions
        mask = swarm.action_mask
        if masked:
            actions = np.array([rng.choice(np.flatnonzero(row)) for row in mask])
        else:
            actions = rng.integers(0, 9, n)
        obs, _, _, _, info = swarm.step(actions)
        assert (np.abs(swarm.positions - before).max(axis=1) <= 1).all()
        assert not (info["moved"] & info["blocked"]).any()
        check_positions()
        check_obs(swarm, obs)
        check_mask(swarm, obs, info["action_mask"])
