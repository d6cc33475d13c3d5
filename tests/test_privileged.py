"""Privileged observations (``Swarm.observe_with``, ``swarm_env.privileged.PerfectView``):
the error-free reading of the swarm's state now, with no effect on the swarm."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_env import Swarm, SwarmConfig
from swarm_env.privileged import PerfectView, perfect_config
from swarm_env.sensors import default_sensors

N = 120


def _east(n: int) -> np.ndarray:
    return np.ones(n, dtype=np.int64)


def test_view_of_an_imperfect_swarm_is_the_perfect_swarms_observation():
    # Always-east moves are the same in both worlds (no draws decide them), so after
    # 15 steps both swarms have the same state and the view must read what the perfect
    # swarm observes, bit for bit; the imperfect swarm's own reading must differ.
    config = SwarmConfig.preset("imperfect", n_agents=N, side=120)
    noisy, clean = Swarm(config), Swarm(perfect_config(config))
    noisy_obs, clean_obs = noisy.reset(seed=5), clean.reset(seed=5)
    view = PerfectView(config)
    np.testing.assert_array_equal(view.observe(noisy), clean_obs)
    for _ in range(15):
        noisy_obs, *_ = noisy.step(_east(N))
        clean_obs, *_ = clean.step(_east(N))
    np.testing.assert_array_equal(noisy.positions, clean.positions)
    np.testing.assert_array_equal(view.observe(noisy), clean_obs)
    assert not np.array_equal(noisy_obs, clean_obs)


def test_observing_changes_nothing_in_the_rollout():
    config = SwarmConfig.preset("death+imperfect", n_agents=N, side=120)
    view = PerfectView(config)
    runs = []
    for look in (False, True):
        swarm = Swarm(config)
        swarm.reset(seed=9)
        rng = np.random.default_rng(0)
        out = []
        for _ in range(12):
            if look:
                view.observe(swarm)
            obs, rewards, *_ = swarm.step(rng.integers(0, 9, size=N))
            out.append((obs, rewards, swarm.positions.copy()))
        runs.append(out)
    for (o1, r1, p1), (o2, r2, p2) in zip(*runs):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(p1, p2)


def test_view_of_the_chemical_sensor_is_noise_free():
    config = SwarmConfig.preset("perimeter")
    assert config.sensing.chemical_imperfect
    swarm = Swarm(config)
    noisy = swarm.reset(seed=2)
    clean = Swarm(perfect_config(config)).reset(seed=2)
    view = PerfectView(config)
    np.testing.assert_array_equal(view.observe(swarm), clean)
    column = swarm.obs_columns.index("chemical")
    assert not np.array_equal(noisy[:, column], clean[:, column])


def test_bad_inputs_are_refused_by_name():
    config = SwarmConfig.preset("imperfect", n_agents=N, side=120)
    swarm = Swarm(config)
    swarm.reset(seed=0)
    sensors = default_sensors(perfect_config(config))
    with pytest.raises(ValueError, match="sensor_states"):
        swarm.observe_with(sensors, [None])
    states = [s.init_state(np.random.default_rng(0), N) for s in sensors]
    for key in (-1, 2**64, 1.5, True):
        with pytest.raises(ValueError, match="key="):
            swarm.observe_with(sensors, states, key=key)
    with pytest.raises(ValueError, match="this view"):
        PerfectView(config.replace(n_agents=N + 1)).observe(swarm)
    with pytest.raises(RuntimeError, match="reset"):
        Swarm(config).observe_with(sensors, states)
