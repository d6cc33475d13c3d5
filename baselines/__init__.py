"""The paper's scripted controller and the reproduction of its Table 1 and figures.

``paper_controller(config)`` is the subsumption stack of Kobes et al.
(collision avoidance > group formation > wandering east) as a
:class:`swarm_env.policies.Policy`; its parts are importable on their own.
``run_episode`` (``baselines.rollout``) runs any policy on a Swarm.
The ``swarm table1``, ``swarm figures`` and ``swarm spread`` sub-commands live in
``baselines.table1``, ``baselines.figures`` and ``baselines.spread``.
"""

from swarm_env.numba_cache import drop_stale_caches, package_modules

from .behaviours import NO_ACTION, Behaviour, CollisionAvoidance, GroupFormation, Wandering
from .controller import (
    PAPER_OPTIONS,
    DictPolicy,
    SubsumptionController,
    act_on_dict,
    paper_controller,
)
from .forces import ForceField, ForceFunction, PairForceField, net_force
from .layout import ObsLayout
from .rollout import EpisodeResult, run_episode

drop_stale_caches(package_modules("baselines"))  # before any kernel compiles

__all__ = [
    "NO_ACTION", "PAPER_OPTIONS", "Behaviour", "CollisionAvoidance", "DictPolicy",
    "EpisodeResult", "ForceField", "ForceFunction", "GroupFormation", "ObsLayout",
    "PairForceField",
    "SubsumptionController", "Wandering", "act_on_dict", "net_force", "paper_controller",
    "run_episode",
]
