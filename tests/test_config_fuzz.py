"""Fuzz over every config field's type and range: what the config accepts runs, what it
refuses is refused with an error naming the field.

Each example changes one to three fields (any of ``flat_field_names()`` and the parts
themselves) of a preset to values of every kind (ints from tiny to 2**70, floats
with nan/inf and 1e300, bools, None, text, tuples, the right kind of object) and
builds ``SwarmConfig.preset(...)`` (any preset, the missions too):

- refused: a ``ConfigError`` whose message names one of the fields changed;
- accepted: ``Swarm(config)`` resets and steps a few times, and its metrics are finite.

The one refusal left to ``reset`` (before the world changes) is the dispersion's extent
against ``n_agents`` and the arena, and the coverage bitmap it would need:
``reset(options={"positions": ...})`` replaces the dispersion, so the config cannot
refuse a dispersion that explicit positions would never use. Those errors must name the
dispersion's fields (or ``track_coverage``).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from swarm_env import Swarm, SwarmConfig
from swarm_env.config import (
    COMPASS,
    DISPERSIONS,
    METRIC_NAMES,
    PRESETS,
    SENSOR_NAMES,
    flat_field_names,
)
from swarm_env.errors import ConfigError
from swarm_env.layers import GridLayer, ObstacleField, Plume, PlumeField, TerrainField

FIELDS: list[str] = sorted(set(flat_field_names())
                           | {f.name for f in dataclasses.fields(SwarmConfig)})
STEPS = 3
"""Steps of each accepted episode."""

BIG_INTS = st.sampled_from([2**29, 2**30 - 1, 2**30, 2**30 + 1, 2**31, 2**62, 2**63, 10**20])
BIG_FLOATS = st.sampled_from([1e-300, 1e-9, 1e6, 1e6 + 1, 1e10, 1e19, 1e300, 2.0**30,
                              2.0**30 + 1])
SMALL_INTS = st.integers(-3, 40)
ANY: st.SearchStrategy[Any] = st.one_of(
    st.none(), st.booleans(), SMALL_INTS, st.integers(-2**70, 2**70), BIG_INTS,
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e3, 1e3), BIG_FLOATS,
    st.text(max_size=4), st.sampled_from(["batch", "line", "E", "neighbours", ""]),
    st.tuples(SMALL_INTS, SMALL_INTS), st.tuples(st.integers(-2**31, 2**31), BIG_INTS),
    st.lists(SMALL_INTS, max_size=3), st.dictionaries(st.text(max_size=2), SMALL_INTS,
                                                      max_size=1),
)
"""Values of every kind, for any field."""

_WIDE_INT = st.one_of(SMALL_INTS, BIG_INTS, st.integers(-2**33, 2**33))
_DIRECTION = st.one_of(st.sampled_from(list(COMPASS) + ["up"]), st.floats(-1e300, 1e300),
                       st.just(math.inf))
SPECIFIC: dict[str, st.SearchStrategy[Any]] = {
    "n_agents": st.one_of(st.integers(-3, 60), st.sampled_from([50_000_001, 10**30, 2.0])),
    "kind": st.sampled_from(DISPERSIONS + ("canister",)),
    "sensors": st.lists(st.sampled_from(SENSOR_NAMES + ("sonar",)), max_size=4).map(tuple),
    "metrics": st.lists(st.sampled_from(METRIC_NAMES), max_size=2).map(tuple),
    "commands": st.lists(st.tuples(_WIDE_INT, _DIRECTION), max_size=3).map(
        lambda cs: tuple(sorted(cs, key=lambda c: c[0])) if cs else ()),
    "arena": st.tuples(st.integers(-1, 3000), st.integers(-1, 3000)),
    "origin": st.tuples(_WIDE_INT, _WIDE_INT),
    "mapping_box": st.tuples(_WIDE_INT, _WIDE_INT, _WIDE_INT, _WIDE_INT),
    "obstacles": st.builds(lambda v, o: GridLayer(np.array(v, dtype=bool).reshape(2, 2), o),
                           st.lists(st.booleans(), min_size=4, max_size=4),
                           st.tuples(st.integers(-500, 500), st.integers(-500, 500))),
    "terrain": st.builds(lambda v: GridLayer(np.array(v, dtype=np.float64).reshape(2, 2)),
                         st.lists(st.floats(0.5, 10), min_size=4, max_size=4)),
    "plumes": st.lists(st.builds(Plume, st.floats(-500, 500), st.floats(-500, 500),
                                 st.floats(1, 500), st.floats(0, 2)), max_size=2).map(tuple),
    "obstacle_field": st.sampled_from([None, ObstacleField()]),
    "terrain_field": st.sampled_from([None, TerrainField()]),
    "plume_field": st.sampled_from([None, PlumeField()]),
}
"""Values of the right shape for the fields whose accepted values ANY would rarely hit."""



def _default(name: str) -> Any:
    """The default value of a field (top level or a part's, by its flat name)."""
    config = SwarmConfig()
    part = flat_field_names().get(name, "")
    return getattr(getattr(config, part) if part else config, name)


def _near_default(name: str) -> st.SearchStrategy[Any]:
    """Values of the field's own type around and far beyond its default (so many are
    accepted): a bool, an int from 0 to twice the default or huge, a float likewise."""
    value = _default(name)
    if isinstance(value, bool):
        return st.booleans()
    if isinstance(value, int):
        return st.one_of(st.integers(0, max(2 * value, 8)), BIG_INTS)
    if isinstance(value, float):
        return st.one_of(st.floats(0.0, max(2 * value, 1.0)), BIG_FLOATS,
                         st.floats(-2 * abs(value) - 1, 0.0))
    return ANY


_PART_OBJECTS = [getattr(SwarmConfig(), f.name) for f in dataclasses.fields(SwarmConfig)
                 if dataclasses.is_dataclass(getattr(SwarmConfig(), f.name))]
for _name in FIELDS:
    if dataclasses.is_dataclass(_default(_name)):  # a part: a part object, maybe another's
        SPECIFIC.setdefault(_name, st.sampled_from(_PART_OBJECTS))
    SPECIFIC.setdefault(_name, _near_default(_name))

RESET_REFUSALS: tuple[str, ...] = ("origin", "side", "spread_side", "line_spacing",
                                   "dispersion", "uniform_spacing", "track_coverage")
"""What a refusal at reset (the dispersion's extent, the coverage bitmap) must name."""


@st.composite
def changes(draw: st.DrawFn) -> dict[str, Any]:
    names = draw(st.lists(st.sampled_from(FIELDS), min_size=1, max_size=draw(st.sampled_from(
        (1, 1, 2, 3))), unique=True))
    return {n: draw(st.one_of(SPECIFIC[n], SPECIFIC[n], ANY)) for n in names}  # 2/3 plausible


def _names_one(message: str, names: list[str]) -> bool:
    return any(name in message for name in names)


@settings(max_examples=int(os.environ.get("FUZZ_EXAMPLES", "100")), deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(preset=st.sampled_from(PRESETS), change=changes(), seed=st.integers(0, 2**32 - 1))
def test_what_the_config_accepts_runs_and_what_it_refuses_names_the_field(
        preset: str, change: dict[str, Any], seed: int) -> None:
    overrides = {"n_agents": 6, **change}
    try:
        config = SwarmConfig.preset(preset, **overrides)
    except ConfigError as err:
        event("refused by the config")
        assert _names_one(str(err), list(change)), f"{err} names none of {sorted(change)}"
        return
    swarm = Swarm(config)
    try:
        obs = swarm.reset(seed=seed)
    except ValueError as err:  # the dispersion's extent (module docstring)
        assert type(err).__name__ in ("PositionsError", "CoverageError"), repr(err)
        event("refused at reset")
        assert _names_one(str(err), list(RESET_REFUSALS)), str(err)
        return
    event("accepted and run")
    assert obs.shape == (config.n_agents, swarm.obs_dim) and np.isfinite(obs).all()
    rng = np.random.default_rng(seed)
    for _ in range(min(STEPS, config.max_steps)):
        if swarm.done:  # everyone dead already (a short mean_lifetime)
            break
        obs, rewards, *_ = swarm.step(rng.integers(0, 9, config.n_agents))
        assert np.isfinite(obs).all() and np.isfinite(rewards).all()
    metrics = swarm.metrics()
    assert math.isfinite(metrics.efficiency) and math.isfinite(metrics.easterly)


@pytest.mark.parametrize("change", [
    {"max_range": 1e19}, {"spacing_target": 1e10}, {"side": 10**20},
    {"commands": ((0, "E"), (10**20, "N"))}, {"spacing": 1e300},
])
def test_the_issue_values_are_refused_by_the_config(change: dict[str, Any]) -> None:
    """The values of issue 15 that the config took and the world then crashed on."""
    with pytest.raises(ConfigError, match=f"{next(iter(change))}=.* is invalid: allowed"):
        SwarmConfig.preset("imperfect", n_agents=4, **change)
