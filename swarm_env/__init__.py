"""swarm_env: large micro-robot swarms on a grid, as a fast array core and a PettingZoo env.

The world of "A formation behavior for large-scale micro-robot force deployment"
(see ``SPEC.md``): ``Swarm`` is the vectorised array core; ``parallel_env`` and
``env`` are the PettingZoo ParallelEnv and AEC forms over it.
"""

from .config import (
    MISSION_NAMES,
    PAPER_RUNS,
    PRESETS,
    ConfigError,
    DeathConfig,
    DispersionConfig,
    RewardConfig,
    SensingConfig,
    SwarmConfig,
    TaskConfig,
)
from .core import RESET_OPTIONS, STATE_COLUMNS, Swarm
from .directions import ACTION_NAMES, MOVES, N_ACTIONS
from .dispersions import PositionsError
from .layers import GridLayer, LayersConfig, ObstacleField, Plume, PlumeField, TerrainField, World
from .metrics import TABLE1_COLUMNS, SwarmMetrics
from .missions import MISSIONS, Mission, mission
from .numba_cache import drop_stale_caches, package_modules
from .pettingzoo_env import ENV_ID, SwarmParallelEnv, env, parallel_env
from .policies import ConstantPolicy, Policy, RandomPolicy
from .render import SwarmRenderer
from .sensors import (
    ChemicalSensor,
    CommandSensor,
    HeadingSensor,
    NeighbourDetector,
    ObjectDetector,
    OwnTypeSensor,
    SensingContext,
    Sensor,
)
from .state import SwarmState
from .vector_env import VECTOR_ENV_ID, SwarmVectorEnv, vector_env

drop_stale_caches(package_modules("swarm_env"))  # before any kernel compiles: numba_cache

__version__ = "0.1.0"

__all__ = [
    "ACTION_NAMES",
    "ENV_ID",
    "MISSIONS",
    "MISSION_NAMES",
    "MOVES",
    "N_ACTIONS",
    "PAPER_RUNS",
    "PRESETS",
    "RESET_OPTIONS",
    "STATE_COLUMNS",
    "TABLE1_COLUMNS",
    "VECTOR_ENV_ID",
    "ChemicalSensor",
    "CommandSensor",
    "ConfigError",
    "ConstantPolicy",
    "DeathConfig",
    "DispersionConfig",
    "GridLayer",
    "HeadingSensor",
    "LayersConfig",
    "Mission",
    "NeighbourDetector",
    "ObjectDetector",
    "ObstacleField",
    "OwnTypeSensor",
    "Plume",
    "PlumeField",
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
    "SwarmState",
    "SwarmVectorEnv",
    "TaskConfig",
    "TerrainField",
    "World",
    "env",
    "mission",
    "parallel_env",
    "vector_env",
]
