"""The paper's findings, reproduced by its controller on the four full-size runs (seed 0).

350 agents, batch drop in 400 x 400, 500 steps (SPEC.md, Table 1). The thresholds
are the issue's; they are checked, not tuned for.
"""

from __future__ import annotations

from collections.abc import Iterator

import numba
import pytest

from baselines import paper_controller, run_episode
from swarm_env import SwarmConfig, SwarmMetrics
from swarm_env.config import PAPER_RUNS

SEED = 0


@pytest.fixture(scope="module")
def runs() -> Iterator[dict[str, SwarmMetrics]]:
    # One numba thread: the same results (the core does not depend on the thread count),
    # several times faster on a machine whose cores are busy with other work.
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        out = {}
        for name in PAPER_RUNS:
            config = SwarmConfig.preset(name)
            assert (config.n_agents, config.max_steps, config.dispersion.side) == (350, 500, 400)
            out[name] = run_episode(config, paper_controller(config), SEED).final
    finally:
        numba.set_num_threads(threads)
    yield out


def test_perfect_sensing_sweeps_east_efficiently(runs: dict[str, SwarmMetrics]) -> None:
    perfect = runs["perfect"]
    assert perfect.alive == 350
    assert perfect.efficiency >= 0.7
    assert perfect.easterly >= 300
    assert perfect.spacing_in_tolerance >= 0.8   # "the swarm keeps its spacing"


def test_death_costs_little(runs: dict[str, SwarmMetrics]) -> None:
    death, perfect = runs["death"], runs["perfect"]
    assert 0 < death.alive < 350                 # agents did die
    assert perfect.easterly - death.easterly < 0.2 * perfect.easterly


def test_imperfect_sensing_collapses_efficiency(runs: dict[str, SwarmMetrics]) -> None:
    imperfect, perfect = runs["imperfect"], runs["perfect"]
    assert imperfect.efficiency < 0.3
    assert imperfect.y_motion > 2 * perfect.y_motion
    assert runs["death+imperfect"].efficiency < 0.3
