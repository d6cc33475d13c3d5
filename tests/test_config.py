"""Configuration: validation errors name the field and its allowed range; presets; replace."""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any

import numpy as np
import pytest
from conftest import FAST
from hypothesis import given
from hypothesis import strategies as st

from swarm_env import (
    PAPER_RUNS,
    ConfigError,
    DeathConfig,
    DispersionConfig,
    RewardConfig,
    SensingConfig,
    Swarm,
    SwarmConfig,
)
from swarm_env.config import TaskConfig, flat_field_names
from swarm_env.layers import GridLayer, LayersConfig, Plume, TerrainField

NAN, INF = math.nan, math.inf

# (class, field, bad value, a fragment of the allowed range the message must state)
BAD: list[tuple[type, str, Any, str]] = [
    (SensingConfig, "max_range", 0.0, "(0, 2**30]"),
    (SensingConfig, "max_range", -3, "(0, 2**30]"),
    (SensingConfig, "max_range", INF, "(0, 2**30]"),
    (SensingConfig, "max_range", NAN, "(0, 2**30]"),
    (SensingConfig, "max_range", "far", "(0, 2**30]"),
    (SensingConfig, "max_range", True, "(0, 2**30]"),
    (SensingConfig, "max_range", 1e19, "(0, 2**30]"),
    (SensingConfig, "n_sectors", 0, "1..8"),
    (SensingConfig, "n_sectors", 9, "1..8"),
    (SensingConfig, "n_sectors", 5.0, "1..8"),
    (SensingConfig, "sector_width_deg", 0.0, "> 0"),
    (SensingConfig, "sector_width_deg", 73.0, "n_sectors * sector_width_deg <= 360"),
    (SensingConfig, "imperfect", 1, "True or False"),
    (SensingConfig, "max_offset_deg", -0.5, "0..45"),
    (SensingConfig, "max_offset_deg", 46.0, "0..45"),
    (SensingConfig, "mean_detection_range", 0.0, "> 0"),
    (SensingConfig, "mean_detection_range", INF, "finite"),
    (DeathConfig, "enabled", "yes", "True or False"),
    (DeathConfig, "mean_lifetime", 0, "> 0"),
    (DeathConfig, "mean_lifetime", NAN, "> 0"),
    (DispersionConfig, "kind", "canister", "('batch', 'uniform', 'line')"),
    (DispersionConfig, "side", 0, "1..2**30"),
    (DispersionConfig, "side", 10.5, "1..2**30"),
    (DispersionConfig, "side", 10**20, "1..2**30"),
    (DispersionConfig, "spread_side", 0, "None or an int in 1..2**30"),
    (DispersionConfig, "spread_side", 2**30 + 1, "None or an int in 1..2**30"),
    (DispersionConfig, "uniform_spacing", -1.0, "(0, 2**30]"),
    (DispersionConfig, "uniform_spacing", 1e300, "(0, 2**30]"),
    (DispersionConfig, "line_spacing", 0, "1..2**30"),
    (DispersionConfig, "line_spacing", 10**20, "1..2**30"),
    (DispersionConfig, "origin", (2**30, 0), "|x|, |y| < 2**30"),
    (DispersionConfig, "origin", [0, 0], "a tuple of two ints"),
    (DispersionConfig, "origin", (0, 0.5), "a tuple of two ints"),
    (DispersionConfig, "origin", (0,), "a tuple of two ints"),
    (RewardConfig, "progress", NAN, "a number in [-1e6, 1e6]"),
    (RewardConfig, "spacing", INF, "a number in [-1e6, 1e6]"),
    (RewardConfig, "spacing", -1e300, "a number in [-1e6, 1e6]"),
    (RewardConfig, "blocked", "x", "a number in [-1e6, 1e6]"),
    (RewardConfig, "coverage", None, "a number in [-1e6, 1e6]"),
    (RewardConfig, "command", NAN, "a number in [-1e6, 1e6]"),
    (RewardConfig, "contour", 2e6, "a number in [-1e6, 1e6]"),
    (RewardConfig, "contour_approach", True, "a number in [-1e6, 1e6]"),
    (RewardConfig, "spacing_target", 0.0, "(0, 2**30]"),
    (RewardConfig, "spacing_target", 1e10, "(0, 2**30]"),
    (RewardConfig, "spacing_tolerance", -1.0, "[0, spacing_target=30.0)"),
    (RewardConfig, "spacing_tolerance", 30.0, "[0, spacing_target=30.0)"),
    (RewardConfig, "coverage_radius", 0.0, "(0, 1000]"),
    (RewardConfig, "coverage_radius", 1000.5, "(0, 1000]"),
    (SwarmConfig, "n_agents", 0, "1..50,000,000"),
    (SwarmConfig, "n_agents", 50_000_001, "1..50,000,000"),
    (SwarmConfig, "n_agents", 10.0, "1..50,000,000"),
    (SwarmConfig, "max_steps", 0, ">= 1"),
    (SwarmConfig, "n_types", 0, "1..1024"),
    (SwarmConfig, "n_types", 1025, "1..1024"),
    (SwarmConfig, "arena", (0, 10), "ints in 1..2**30"),
    (SwarmConfig, "arena", (10,), "(width, height)"),
    (SwarmConfig, "arena", [10, 10], "None or a tuple"),
    (SwarmConfig, "arena", (2**30 + 1, 5), "ints in 1..2**30"),
    (SwarmConfig, "arena", (10, 10), "at most the arena's 100 cells"),  # 350 agents
    (SwarmConfig, "track_coverage", "no", "True or False"),
    (SwarmConfig, "sensing", DeathConfig(), "a SensingConfig"),
    (SwarmConfig, "death", True, "a DeathConfig"),
    (SwarmConfig, "dispersion", "batch", "a DispersionConfig"),
    (SwarmConfig, "rewards", None, "a RewardConfig"),
    (SwarmConfig, "layers", {}, "a LayersConfig"),
    (SwarmConfig, "task", (), "a TaskConfig"),
    (SwarmConfig, "sensors", ("neighbours", "sonar"), "distinct names from"),
    (SwarmConfig, "sensors", ("heading", "heading"), "distinct names from"),
    (SwarmConfig, "sensors", ("neighbours", "command"), "'command' only with task.commands"),
    (SwarmConfig, "sensors", ("neighbours", "chemical"), "'chemical' only with plumes"),
    (SensingConfig, "chemical_imperfect", "yes", "True or False"),
    (SensingConfig, "chemical_noise", -0.1, "0..100"),
    (LayersConfig, "obstacles", GridLayer(np.zeros((2, 2), dtype=np.int64)),
     "a GridLayer of bool values"),
    (LayersConfig, "obstacles", np.zeros((2, 2), dtype=bool), "a GridLayer of bool values"),
    (LayersConfig, "terrain", GridLayer(np.full((2, 2), NAN)), "finite numbers in 1..1e6"),
    (LayersConfig, "terrain", GridLayer(np.full((2, 2), 0.5)), "finite numbers in 1..1e6"),
    (LayersConfig, "terrain", GridLayer(np.ones((2, 2), dtype=bool)), "numeric costs"),
    (LayersConfig, "plumes", (Plume(0, 0, 1.0), (0, 0, 1.0)), "a tuple of at most 1000 Plume"),
    (LayersConfig, "obstacle_field", (450, 1450), "None or a ObstacleField"),
    (LayersConfig, "terrain_field", TerrainField(), "None unless obstacle_field is set"),
    (LayersConfig, "plume_field", 3, "None or a PlumeField"),
    (LayersConfig, "occlusion", 1, "True or False"),
    (LayersConfig, "contamination_threshold", -1.0, "0..1e6"),
    (TaskConfig, "commands", ((0, "up"),), "directions that are one of"),
    (TaskConfig, "commands", ((5, "E"),), "beginning at 0"),
    (TaskConfig, "commands", ((0, "E"), (0, "N")), "strictly increasing"),
    (TaskConfig, "commands", [(0, "E")], "a tuple of (start_step, direction) pairs"),
    (TaskConfig, "commands", ((0, "E"), (10**20, "N")), "start_step an int in 0..2**62"),
    (TaskConfig, "metrics", ("speed",), "distinct names from"),
    (TaskConfig, "metrics", ("command_efficiency",), "only with commands"),
    (TaskConfig, "contour_level", 0.0, "> 0"),
    (TaskConfig, "contour_band", 0.0, "(0, 1e6]"),
    (TaskConfig, "cohesion_link", -5.0, "(0, 1e4]"),
    (TaskConfig, "mapping_box", (0, 0, -1, 5), "x0 <= x1"),
]


@pytest.mark.parametrize("cls,name,value,allowed", BAD)
def test_validation_error_names_field_and_range(cls: type, name: str, value: Any,
                                                allowed: str) -> None:
    field = "n_agents" if (cls, name, value) == (SwarmConfig, "arena", (10, 10)) else name
    with pytest.raises(ConfigError) as err:
        cls(**{name: value})
    message = str(err.value)
    assert message.startswith(f"{field}=")
    assert "allowed" in message and allowed in message, message
    assert isinstance(err.value, ValueError)


def test_every_field_has_a_validation_case() -> None:
    covered = {(cls, name) for cls, name, _, _ in BAD}
    for cls in (SensingConfig, DeathConfig, DispersionConfig, RewardConfig, LayersConfig,
                TaskConfig, SwarmConfig):
        for f in dataclasses.fields(cls):
            assert (cls, f.name) in covered, (cls.__name__, f.name)


@FAST
@given(st.integers(1, 8), st.floats(1.0, 360.0), st.floats(1e-3, 1e6), st.booleans())
def test_sensing_width_rule(n_sectors: int, width: float, max_range: float,
                            imperfect: bool) -> None:
    kwargs = {"n_sectors": n_sectors, "sector_width_deg": width, "max_range": max_range,
              "imperfect": imperfect}
    if n_sectors * width <= 360.0:
        cfg = SensingConfig(**kwargs)
        assert (cfg.n_sectors, cfg.sector_width_deg, cfg.max_range) == (n_sectors, width,
                                                                        max_range)
    else:
        with pytest.raises(ConfigError, match=rf"sector_width_deg=.*n_sectors={n_sectors}"):
            SensingConfig(**kwargs)


def test_defaults_are_the_spec() -> None:
    """The SPEC.md numbers are the defaults (a change here is a change of the model)."""
    cfg = SwarmConfig()
    assert (cfg.n_agents, cfg.max_steps, cfg.arena) == (350, 500, None)
    s = cfg.sensing
    assert (s.max_range, s.n_sectors, s.sector_width_deg, s.imperfect) == (100.0, 5, 45.0, False)
    assert (s.max_offset_deg, s.mean_detection_range) == (2.0, 40.0)
    assert (cfg.death.enabled, cfg.death.mean_lifetime) == (False, 1000.0)
    assert (cfg.dispersion.kind, cfg.dispersion.side) == ("batch", 400)
    r = cfg.rewards
    assert (r.spacing_target, r.spacing_tolerance, r.coverage_radius) == (30.0, 6.0, 15.0)


@pytest.mark.parametrize("name", PAPER_RUNS)
def test_presets(name: str) -> None:
    cfg = SwarmConfig.preset(name)
    assert cfg.sensing.imperfect == ("imperfect" in name)
    assert cfg.death.enabled == ("death" in name)
    assert (cfg.n_agents, cfg.max_steps, cfg.dispersion.kind, cfg.dispersion.side) == (
        350, 500, "batch", 400)
    big = SwarmConfig.preset(name, n_agents=2000, mean_detection_range=60.0)
    assert big.n_agents == 2000 and big.sensing.mean_detection_range == 60.0
    assert big.sensing.imperfect == cfg.sensing.imperfect
    assert big.death.enabled == cfg.death.enabled
    assert Swarm(big).reset(seed=0).shape == (2000, 30)


def test_unknown_preset() -> None:
    with pytest.raises(ConfigError, match=re.escape("preset='perfekt' is invalid: allowed one of")):
        SwarmConfig.preset("perfekt")


def test_replace_flat_overrides() -> None:
    base = SwarmConfig()
    cfg = base.replace(n_agents=12, imperfect=True, max_range=50.0, enabled=True,
                       mean_lifetime=10.0, kind="line", line_spacing=3, blocked=-1.0,
                       arena=[100, 200])
    assert cfg.n_agents == 12 and cfg.arena == (100, 200)
    assert cfg.sensing == SensingConfig(imperfect=True, max_range=50.0)
    assert cfg.death == DeathConfig(enabled=True, mean_lifetime=10.0)
    assert cfg.dispersion == DispersionConfig(kind="line", line_spacing=3)
    assert cfg.rewards == RewardConfig(blocked=-1.0)
    assert base == SwarmConfig(), "replace returns a copy"
    # A whole part and a field of it together: the field wins over the part's value.
    both = base.replace(sensing=SensingConfig(n_sectors=3, sector_width_deg=60.0), max_range=7.0)
    assert both.sensing == SensingConfig(n_sectors=3, sector_width_deg=60.0, max_range=7.0)
    assert base.replace() == base


def test_replace_validates_and_rejects_unknown() -> None:
    with pytest.raises(ConfigError, match="max_offset_deg=90 is invalid: allowed a number in 0..45"):
        SwarmConfig().replace(max_offset_deg=90)
    with pytest.raises(ConfigError, match="unknown configuration field 'colour'") as err:
        SwarmConfig().replace(colour="red")
    for name in ("n_agents", "max_range", "mean_lifetime", "kind", "coverage_radius"):
        assert repr(name) in str(err.value)
    with pytest.raises(ConfigError, match="unknown configuration field"):
        SwarmConfig.preset("death", speed=2)


def test_flat_field_names_are_unique_and_complete() -> None:
    names = flat_field_names()
    parts = {"sensing": SensingConfig, "death": DeathConfig, "dispersion": DispersionConfig,
             "rewards": RewardConfig, "layers": LayersConfig, "task": TaskConfig}
    for part, cls in parts.items():
        for f in dataclasses.fields(cls):
            assert names[f.name] == part
    assert names["n_agents"] == "" and "sensing" not in names
    total = sum(len(dataclasses.fields(c)) for c in parts.values()) + len(
        dataclasses.fields(SwarmConfig)) - len(parts)
    assert len(names) == total, "a field name is shared by two parts"


@pytest.mark.parametrize("obj,name", [
    (SwarmConfig(), "n_agents"), (SensingConfig(), "max_range"), (DeathConfig(), "enabled"),
    (DispersionConfig(), "side"), (RewardConfig(), "progress")])
def test_frozen(obj: Any, name: str) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(obj, name, getattr(obj, name))
    assert hash(obj) == hash(dataclasses.replace(obj))


def test_a_coverage_reward_needs_coverage_tracking() -> None:
    """Without the swept-area bitmap the coverage term is always 0: a weight on it would
    silently do nothing."""
    with pytest.raises(ConfigError, match=r"rewards\.coverage=0\.5 is invalid.*track_coverage"):
        SwarmConfig(track_coverage=False).replace(coverage=0.5)
    assert SwarmConfig(track_coverage=True).replace(coverage=0.5).rewards.coverage == 0.5
    assert SwarmConfig(track_coverage=False).rewards.coverage == 0.0


def test_reward_weights_are_the_registry() -> None:
    """RewardConfig's weight fields are made from swarm_env.rewards.REWARD_TERMS (a term is
    named once) with the registry's defaults; the core's info["reward_terms"] has the same
    names in the same order."""
    from swarm_env.rewards import REWARD_TERMS

    names = [f.name for f in dataclasses.fields(RewardConfig)][:len(REWARD_TERMS)]
    assert names == [t.name for t in REWARD_TERMS]
    assert [getattr(RewardConfig(), t.name) for t in REWARD_TERMS] == [
        t.default_weight for t in REWARD_TERMS]
    swarm = Swarm(SwarmConfig(n_agents=5))
    swarm.reset(seed=0)
    *_, info = swarm.step(np.zeros(5, dtype=np.int64))
    assert list(info["reward_terms"]) == names


def test_readme_lists_the_reward_registry() -> None:
    """The README's reward terms are the registry's (swarm_env.rewards.describe())."""
    from pathlib import Path

    from swarm_env.rewards import describe

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    assert describe() in readme


def test_name_lists_are_the_registries() -> None:
    """The names a config validates against are those the components implement."""
    from swarm_env import config, mission_metrics, missions, sensors

    assert set(config.SENSOR_NAMES) == set(sensors.SENSORS)
    assert set(config.METRIC_NAMES) == set(mission_metrics.METRICS)
    assert config.PRESETS == tuple(m.name for m in missions.MISSIONS)
