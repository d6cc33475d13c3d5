"""Run a policy on a Swarm for one episode, collecting metrics over time.

``run_episode(config, policy, seed)`` resets a :class:`swarm_env.Swarm` and the
policy with ``seed``, steps until the episode is over (``config.max_steps``)
and returns ``(final, series, snapshots)``: the final
:class:`~swarm_env.SwarmMetrics`, a time series of every metric, and the
positions of the agents still present at chosen steps.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from swarm_env.config import SwarmConfig
from swarm_env.core import Swarm
from swarm_env.metrics import SwarmMetrics
from swarm_env.policies import Policy
from swarm_env.sensors import Sensor

SERIES_FIELDS: tuple[str, ...] = tuple(SwarmMetrics.__dataclass_fields__)
"""Keys of ``series``: every SwarmMetrics field (``step`` first)."""


class EpisodeResult(NamedTuple):
    """What one episode produced."""

    final: SwarmMetrics
    """Metrics at the end of the episode."""
    series: dict[str, np.ndarray]
    """Field -> (T,) array over the recorded steps (``series["step"]``: which steps)."""
    snapshots: list[tuple[int, np.ndarray]]
    """(step, positions (M, 2) int64 of the M agents present, alive or dormant)."""


def _check_every(value: int, name: str) -> int:
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
        raise ValueError(f"{name}={value!r} is invalid: allowed an int >= 0 (0: start and end "
                         f"only)")
    return int(value)


def run_episode(config: SwarmConfig, policy: Policy, seed: int, record_every: int = 0,
                snapshot_every: int = 0, sensors: Sequence[Sensor] | None = None,
                progress: Callable[[int, int], None] | None = None,
                on_step: Callable[[Swarm], None] | None = None) -> EpisodeResult:
    """One episode of ``policy`` on ``Swarm(config, sensors)`` from ``reset(seed)``.

    ``record_every`` / ``snapshot_every``: steps between recorded metrics /
    position snapshots (0: only the first and the last step; both are always
    recorded; the mission metrics only at the first and the last step, None between, since
    some cost a pass over the whole map). ``progress(step, max_steps)`` is called after every step;
    ``on_step(swarm)`` after the reset and after every step (to record more of the
    episode: the world's layers, the centroid, the swept area; it must not change the swarm).
    The policy is reset with the same ``seed``, so the episode is reproducible.
    """
    record_every = _check_every(record_every, "record_every")
    snapshot_every = _check_every(snapshot_every, "snapshot_every")
    swarm = Swarm(config, sensors)
    obs = swarm.reset(seed=seed)
    policy.reset(seed)
    rows: list[SwarmMetrics] = [swarm.metrics()]
    snapshots = [(0, _present_positions(swarm))]
    if on_step is not None:
        on_step(swarm)
    while not swarm.done:
        obs, *_ = swarm.step(policy(obs))
        t = swarm.t
        last = swarm.done
        if last or (record_every and t % record_every == 0):
            rows.append(swarm.metrics(mission=last))
        if last or (snapshot_every and t % snapshot_every == 0):
            snapshots.append((t, _present_positions(swarm)))
        if on_step is not None:
            on_step(swarm)
        if progress is not None:
            progress(t, config.max_steps)
    series = {name: np.array([getattr(m, name) for m in rows]) for name in SERIES_FIELDS}
    return EpisodeResult(rows[-1], series, snapshots)


def _present_positions(swarm: Swarm) -> np.ndarray:
    return swarm.positions[swarm.alive | swarm.dormant]
