"""Shared helpers of the core's tests: hypothesis strategies and a recording sensor.

Test modules import these with ``from conftest import ...`` (pytest puts this
folder on ``sys.path``).
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any

import numba
import numpy as np
import pytest
import reference as ref
from hypothesis import settings
from hypothesis import strategies as st

from swarm_env import SensingContext, Swarm, SwarmConfig

FAST = settings(max_examples=40, deadline=None)
"""Hypothesis settings for the cheap property tests."""
SLOW = settings(max_examples=12, deadline=None)
"""Hypothesis settings for the rollout tests."""

MAX_U64 = 2**64 - 1


@pytest.fixture(scope="module")
def one_numba_thread() -> Iterator[None]:
    """Run the numba kernels on one thread (results are the same on any number, see
    test_core's thread test; on a loaded machine one thread avoids parallel barriers
    waiting on descheduled workers)."""
    saved = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(saved)


@st.composite
def cells(draw: st.DrawFn, min_agents: int = 1, max_agents: int = 60,
          max_side: int = 40) -> tuple[np.ndarray, np.ndarray, int]:
    """Distinct cells in a small square: (x, y) int64 arrays and the side of the square.

    The square sits at a random, possibly negative, origin.
    """
    side = draw(st.integers(2, max_side))
    n_max = min(max_agents, side * side)
    n = draw(st.integers(min(min_agents, n_max), n_max))
    flat = draw(st.lists(st.integers(0, side * side - 1), min_size=n, max_size=n, unique=True))
    ox = draw(st.integers(-1000, 1000))
    oy = draw(st.integers(-1000, 1000))
    flat_a = np.array(flat, dtype=np.int64)
    return flat_a % side + ox, flat_a // side + oy, side


@dataclass
class Recorded:
    """What a sensor was given in one observe call (arrays copied)."""

    ctx: SensingContext
    state: Any


class RecordingSensor:
    """Wraps a sensor component and records the context and state of each call.

    It implements the Sensor protocol by delegation, so a Swarm built with it
    produces the same observations as with the wrapped sensor.
    """

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.width = inner.width
        self.calls: list[Recorded] = []

    def columns(self) -> tuple[str, ...]:
        return self.inner.columns()

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.inner.bounds()

    def init_state(self, rng: np.random.Generator, n_agents: int) -> Any:
        self.calls.clear()
        return self.inner.init_state(rng, n_agents)

    def observe(self, ctx: SensingContext, state: Any, out: np.ndarray) -> None:
        frozen = replace(ctx, x=ctx.x.copy(), y=ctx.y.copy(), heading=ctx.heading.copy(),
                         types=ctx.types.copy(), observer=ctx.observer.copy(),
                         visible=ctx.visible.copy(),
                         adjacent_occupied=None if ctx.adjacent_occupied is None
                         else ctx.adjacent_occupied.copy())
        self.calls.append(Recorded(frozen, copy.deepcopy(state)))
        self.inner.observe(ctx, state, out)

    @property
    def last(self) -> Recorded:
        return self.calls[-1]


def recording_swarm(config: SwarmConfig) -> tuple[Swarm, tuple[RecordingSensor, ...]]:
    """A Swarm whose default sensors are wrapped in RecordingSensors."""
    from swarm_env.sensors import default_sensors

    sensors = tuple(RecordingSensor(s) for s in default_sensors(config.sensing, config.n_types))
    return Swarm(config, sensors=sensors), sensors


def small_config(n_agents: int, **overrides: Any) -> SwarmConfig:
    """A SwarmConfig for n agents with flat overrides."""
    return SwarmConfig(n_agents=n_agents).replace(**overrides)


def check_swarm_obs(swarm: Swarm, sensors: tuple, obs: np.ndarray,
                    observer: np.ndarray) -> None:
    """obs of a recording swarm equal the reference built from the swarm's public state."""
    cfg = swarm.config
    rec = sensors[0].last
    pos = swarm.positions
    x, y = pos[:, 0], pos[:, 1]
    visible = swarm.alive
    present = swarm.alive | swarm.dormant
    s = cfg.sensing
    neigh = ref.neighbour_detector(x, y, swarm.headings, swarm.types, observer, visible,
                                   s.n_sectors, s.sector_width_deg, rec.state, s.max_range,
                                   s.imperfect, s.mean_detection_range, int(rec.ctx.key))
    adj = ref.adjacent_occupied(x, y, observer, present, cfg.arena)
    head = ref.heading_sensor(swarm.headings, observer)
    expected = np.concatenate([neigh, adj.astype(np.float32), head], axis=1)
    np.testing.assert_array_equal(obs, expected)
    mask = np.concatenate([np.ones((len(x), 1), bool), ~adj & swarm.alive[:, None]], axis=1)
    np.testing.assert_array_equal(swarm.action_mask, mask)


def assert_script_prints_ok(script: str, timeout: float, **environ: str) -> None:
    """Run ``script`` in a fresh interpreter at the project's root with these extra
    environment variables (numba settings are read at import, so they need a new process);
    it must exit 0 and print "ok" last. The tests folder is on its path, so a test module it
    imports finds its siblings (``conftest``, ``reference``) as pytest would."""
    tests = os.path.dirname(os.path.abspath(__file__))
    path = os.pathsep.join(p for p in (tests, os.environ.get("PYTHONPATH", "")) if p)
    done = subprocess.run([sys.executable, "-c", script],
                          env=dict(os.environ, PYTHONPATH=path, **environ),
                          cwd=os.path.dirname(tests), capture_output=True, text=True,
                          timeout=timeout, check=False)
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), done.stderr[-2000:]
