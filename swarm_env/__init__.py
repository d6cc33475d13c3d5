"""swarm_env: large micro-robot swarms on a grid, as a fast array core and a PettingZoo env.

The world of "A formation behavior for large-scale micro-robot force deployment"
(see ``SPEC.md``): ``Swarm`` is the vectorised array core; ``parallel_env`` and
``env`` are the PettingZoo ParallelEnv and AEC forms over it.
"""

from .config import (
    PRESETS,
    ConfigError,
    DeathConfig,
    DispersionConfig,
    RewardConfig,
    SensingConfig,
    SwarmConfig,
)
from .core import RESET_OPTIONS, STATE_COLUMNS, Swarm
from .directions import ACTION_NAMES, MOVES, N_ACTIONS
from .dispersions import PositionsError
from .metrics import TABLE1_COLUMNS, SwarmMetrics
from .pettingzoo_env import ENV_ID, SwarmParallelEnv, env, parallel_env
from .policies import ConstantPolicy, Policy, RandomPolicy
from .render import SwarmRenderer
from .sensors import HeadingSensor, NeighbourDetector, ObjectDetector, SensingContext, Sensor

__version__ = "0.1.0"

__all__ = [
    "ACTION_NAMES",
    "ENV_ID",
    "MOVES",
    "N_ACTIONS",
    "PRESETS",
    "RESET_OPTIONS",
    "STATE_COLUMNS",
    "TABLE1_COLUMNS",
    "ConfigError",
    "ConstantPolicy",
    "DeathConfig",
    "DispersionConfig",
    "HeadingSensor",
    "NeighbourDetector",
    "ObjectDetector",
    "Policy",
    "PositionsError",
    "RandomPolicy",
    "RewardConfig",
    "SensingConfig",
    "SensingContext",
    "Sensor",
    "Swarm",
    "SwarmConfig",
    "SwarmMetrics",
    "SwarmParallelEnv",
    "SwarmRenderer",
    "env",
    "parallel_env",
]
