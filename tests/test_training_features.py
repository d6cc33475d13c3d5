"""FeaturePipeline: world/relative-frame sector features and frame stacking."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_env import Swarm, SwarmConfig
from training.features import FeaturePipeline, FeatureSpec

CONFIG = SwarmConfig.preset("imperfect", n_agents=40, side=150)
COLUMNS = Swarm(CONFIG).obs_columns


def pipeline(frame: str = "world", n_stack: int = 1, rows: int = 3,
             n_types: int = 1) -> FeaturePipeline:
    return FeaturePipeline(FeatureSpec(frame=frame, n_stack=n_stack), COLUMNS, 100.0, n_types,
                           rows)


def one_neighbour_obs(sector: int, rng: float, bearing: float, heading_deg: float) -> np.ndarray:
    obs = np.zeros((1, len(COLUMNS)), dtype=np.float32)
    obs[0, COLUMNS.index(f"sector{sector}_detected")] = 1.0
    obs[0, COLUMNS.index(f"sector{sector}_range")] = rng
    obs[0, COLUMNS.index(f"sector{sector}_bearing")] = bearing
    obs[0, COLUMNS.index("heading_cos")] = math.cos(math.radians(heading_deg))
    obs[0, COLUMNS.index("heading_sin")] = math.sin(math.radians(heading_deg))
    obs[0, COLUMNS.index("occupied_N")] = 1.0
    return obs


@pytest.mark.parametrize("heading_deg", [0, 45, 90, 135, 180, 225, 270, 315])
def test_world_frame_direction_is_heading_plus_bearing(heading_deg):
    bearing = 0.3
    obs = one_neighbour_obs(3, 50.0, bearing, heading_deg)
    world = pipeline("world", rows=1).frame(obs)[0]
    rel = pipeline("relative", rows=1).frame(obs)[0]
    angle = math.radians(heading_deg) + bearing
    np.testing.assert_allclose(world[12:16], [1.0, 0.5, math.cos(angle), math.sin(angle)],
                               atol=1e-6)
    np.testing.assert_allclose(rel[12:16], [1.0, 0.5, math.cos(bearing), math.sin(bearing)],
                               atol=1e-6)
    assert (world[:12] == 0).all() and (world[16:20] == 0).all(), "undetected sectors are zero"
    # Pass-through columns: object detector then heading.
    assert world[20 + 2] == 1.0  # occupied_N
    np.testing.assert_allclose(world[28:30], obs[0, 28:30])


def test_zero_rows_map_to_zero_and_width():
    pipe = pipeline("world")
    assert pipe.frame_dim == 5 * 4 + 8 + 2
    assert (pipe.frame(np.zeros((3, len(COLUMNS)), np.float32)) == 0).all()
    assert pipeline(n_types=3).frame_dim == 5 * 5 + 10


def test_real_observations_are_within_bounds():
    swarm = Swarm(CONFIG)
    obs = swarm.reset(seed=0)
    for frame in ("world", "relative"):
        pipe = FeaturePipeline(FeatureSpec(frame=frame, n_stack=2), COLUMNS, 100.0, 1, 40)
        out = pipe.push(obs)
        low, high = pipe.bounds()
        assert (out >= low - 1e-6).all() and (out <= high + 1e-6).all()
    raw = FeaturePipeline(FeatureSpec(frame="raw", n_stack=1), COLUMNS, 100.0, 1, 40)
    np.testing.assert_array_equal(raw.push(obs), obs)


def test_stacking_is_oldest_first_and_clear_forgets():
    pipe = pipeline("raw", n_stack=3, rows=2)
    d = len(COLUMNS)
    frames = [np.full((2, d), v, dtype=np.float32) for v in (1.0, 2.0, 3.0, 4.0)]
    out = pipe.push(frames[0])
    np.testing.assert_array_equal(out[:, :2 * d], 0.0)
    np.testing.assert_array_equal(out[:, 2 * d:], 1.0)
    pipe.push(frames[1])
    pipe.push(frames[2])
    out = pipe.push(frames[3])
    np.testing.assert_array_equal(out[0], np.repeat([2.0, 3.0, 4.0], d))
    pipe.clear(np.array([False, True]))
    np.testing.assert_array_equal(pipe.stacked()[1], 0.0)
    np.testing.assert_array_equal(pipe.stacked()[0], out[0])


def test_bad_spec_and_input():
    with pytest.raises(ValueError, match="frame"):
        FeatureSpec(frame="polar")
    with pytest.raises(ValueError, match="n_stack"):
        FeatureSpec(n_stack=0)
    with pytest.raises(ValueError, match="obs has shape"):
        pipeline().frame(np.zeros((2, 5), np.float32))
    with pytest.raises(ValueError, match="rows"):
        pipeline(rows=3).push(np.zeros((2, len(COLUMNS)), np.float32))
    with pytest.raises(ValueError, match="frame='world'"):
        FeaturePipeline(FeatureSpec(), ["a", "b"], 100.0, 1, 1)


def test_band_feature_is_the_range_relative_to_the_spacing_band():
    spec = FeatureSpec(frame="world", n_stack=1, band=True)
    pipe = FeaturePipeline.for_config(spec, CONFIG, COLUMNS, 1)
    assert pipe.frame_dim == 5 * 5 + 10
    for rng, expected in [(30.0, 0.0), (36.0, 0.25), (24.0, -0.25), (90.0, 1.0), (3.0, -1.0)]:
        out = pipe.frame(one_neighbour_obs(1, rng, 0.0, 0.0))[0]
        assert out[5 + 4] == pytest.approx(expected), rng
        assert out[4] == 0.0, "an undetected sector's band offset is zero"
    low, high = pipe.bounds()
    assert low[4] == -1 and high[4] == 1
