"""The PettingZoo form of the swarm: a thin ParallelEnv (and AEC env) over :class:`Swarm`.

API
---
``parallel_env(config=None, render_mode=None, max_cycles=None, **overrides)`` builds a
:class:`SwarmParallelEnv`. ``config`` is a :class:`SwarmConfig`, a preset name
(``"perfect"``, ``"death"``, ``"imperfect"``, ``"death+imperfect"``) or None (the
paper's perfect run); ``overrides`` go through ``SwarmConfig.replace`` (top-level
or part field names: ``parallel_env(n_agents=50, imperfect=True)``).
``max_cycles`` (default ``config.max_steps``, 500 unless overridden) truncates every
agent; it becomes the world's ``max_steps`` (setting ``env.max_cycles`` applies from
the next reset). Two more keywords: ``sensors`` (the core's sensor components) and
``render_size`` ((height, width) pixels of a frame). ``env(...)`` takes the same arguments
and returns the AEC form (:class:`SwarmAECEnv`, PettingZoo's ``parallel_to_aec`` wrapper
checking each action when it is given, under PettingZoo's order-enforcing wrapper). Both are registered in PettingZoo 1.27's registry as
``"swarm_v0"`` when this module is imported (``import swarm_env`` does it), so
``pettingzoo.make("parallel", "swarm_v0", n_agents=50)`` and
``pettingzoo.make("aec", "swarm_v0")`` work; on a PettingZoo without a registry
nothing is registered.

Agents are ``robot_0 ... robot_{N-1}`` (``possible_agents``; ``robot_i`` is row i
of the core's arrays). All agents share one cached object per space (seeding it
seeds it for all):
``Box(obs_low, obs_high, (obs_dim,), float32)`` (the observation layout, column by
column, is the table in :mod:`swarm_env.sensors`) and ``Discrete(9)`` (0 = stay,
then E, NE, N, NW, W, SW, S, SE; :mod:`swarm_env.directions`).
``state()`` is ``Swarm.state()`` flattened: (N * 6,) float32, columns
``STATE_COLUMNS`` per agent, dead rows zero; ``state_space`` is its Box.
``observe(agent)`` is the agent's latest observation; ``metrics()`` the core's
episode metrics; ``swarm`` (also ``unwrapped.swarm``) the core itself, for the
array path; ``last_step_info`` the core's array-form info of the latest step.

Each step returns the five dicts for the agents live at the start of the step,
plus any dormant agent that woke in it. ``infos[a]`` holds ``action_mask`` ((9,)
int8, 1 = allowed next step: stay always, a move only into a free cell; for
masked policies, sb3-contrib style; each agent's own writable copy), ``moved`` and
``blocked`` (what the agent's action did this step; both False at reset and for an agent
that just woke).

The rows and info dicts handed out are reused: a step writes into a set of them that
nothing outside the env refers to any more (:mod:`swarm_env.step_objects`, by reference
count), so whatever a caller keeps (a dict, a row, a view of a row, a tensor sharing its
memory) keeps its values; keeping only the latest step's dicts, the env alternates two sets.
The five dicts themselves are new each step (copies of templates the env keeps), the
caller's to change.

Dead and dormant agents
-----------------------
An agent that dies in a step gets ``terminations[a] = True`` and its last
observation in that step's dicts, then leaves ``env.agents`` and never returns.
At ``max_cycles`` every live agent gets ``truncations[a] = True`` and
``env.agents`` becomes empty. A dormant agent (``reset(options={"activation_step":
...})`` > 0) is not in ``env.agents`` until its activation step; in the step it
wakes it appears in the returned dicts (reward 0, its first observation) and joins
``env.agents``; one never woken by the time limit never joins. Note that
``env.agents`` can be empty while dormant agents are still to wake (everyone
else died): stepping goes on (with ``{}``) until they wake or time runs out
(the AEC form cannot do this: its agent loop ends when ``env.agents`` empties).

Bad input (everything is checked before the world changes)
----------------------------------------------------------
- ``step``: an unknown agent name -> ``ValueError`` naming it; for a live agent,
  an action that is not an integer (float, str, bool, None, an array that is not
  0-d integer) or is outside 0..8 -> ``ValueError`` naming the agent and the value.
  Accepted: Python ints, numpy integer scalars, 0-d integer arrays. An action for
  an agent that is not live (dead, or still dormant) is ignored, whatever it is.
  A live agent with no action stays put (action 0).
- AEC ``step(action)``: the same check for the selected agent, at once; a done agent's
  action must be None. A bad one raises ``ValueError`` naming the agent and changes
  nothing (``agent_selection`` stays; the next ``step`` goes on).
- ``step`` after the episode ended (no agents left and nothing to wake) warns
  and returns five empty dicts, as PettingZoo envs do; ``step`` before ``reset``
  raises ``RuntimeError``.
- ``reset(options=...)``: keys of ``RESET_OPTIONS`` (``positions``,
  ``activation_step``, ``types``) go to ``Swarm.reset``, which raises
  ``ValueError`` for bad values; any other key is ignored with a ``UserWarning``
  (PettingZoo's API tests pass ``{"options": 1}``).
- ``observation_space``, ``action_space``, ``observe`` of an unknown agent ->
  ``ValueError`` naming it. A bad ``render_mode``, ``max_cycles``, config or
  override -> ``ValueError`` naming it; a ``config`` of the wrong type, or
  ``actions`` that are not a dict -> ``TypeError``.

Rendering
---------
``render_mode="rgb_array"``: ``render()`` returns an (H, W, 3) uint8 frame
(:mod:`swarm_env.render`: grid every 100 inches, the view following the swarm,
alive agents as dots, dormant as rings, the dead not drawn). ``"human"``: every
``reset`` and ``step`` shows the frame in a matplotlib window at
``metadata["render_fps"]`` (10: ten world seconds per second shown); on a machine with no display (matplotlib's ``agg``
backend) or without matplotlib it warns once and shows nothing. ``render()``
with ``render_mode=None`` warns (as Gymnasium does) and returns None.

Pickling: ``cloudpickle``/``pickle`` copies are independent and carry the RNG, so a
copy taken mid-episode continues exactly as the original (a human window is not
copied; the copy opens its own).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.env import AECEnv
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from .config import PRESETS, SwarmConfig
from .core import RESET_OPTIONS, STATE_COLUMNS, Swarm
from .directions import N_ACTIONS
from .metrics import SwarmMetrics
from .render import HumanViewer, SwarmRenderer
from .sensors import Sensor
from .step_objects import StepDicts, StepObjectPool

ENV_ID: str = "swarm_v0"
"""Name in ``metadata`` and in PettingZoo's registry (normalised there to ``swarm-v0``)."""

AGENT_PREFIX: str = "robot_"

_INT_TYPES: frozenset[type] = frozenset(
    {int} | {t for t in set(np.sctypeDict.values())
             if issubclass(t, np.integer) and not issubclass(t, np.timedelta64)})
"""Types of action accepted as they are: Python int and numpy integer scalars (not bool)."""

_ALLOWED = (f"an int in 0..{N_ACTIONS - 1} (Python int, numpy integer scalar or 0-d "
            "integer array)")
_COORD_LIMIT = float(2**30)
"""The core's coordinates stay below this in magnitude (kernels.py)."""


def _build_config(config: SwarmConfig | str | None, overrides: Mapping[str, Any]) -> SwarmConfig:
    if config is None:
        return SwarmConfig().replace(**overrides) if overrides else SwarmConfig()
    if isinstance(config, str):
        return SwarmConfig.preset(config, **overrides)
    if not isinstance(config, SwarmConfig):
        raise TypeError(f"config={config!r:.80} is invalid: allowed a SwarmConfig, a preset "
                         f"name in {PRESETS} or None")
    return config.replace(**overrides) if overrides else config


def _check_max_cycles(value: Any) -> int:
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
        raise ValueError(f"max_cycles={value!r} is invalid: allowed an int >= 1 (steps)")
    return int(value)


class SwarmParallelEnv(ParallelEnv):
    """N micro-robots on a grid (SPEC.md), every live agent acting at once.

    Build it with :func:`parallel_env`; the module docstring gives the whole
    contract (agents, spaces, dead and dormant agents, bad input, rendering).

    Version History
    ---------------
    * v0: initial version: the world of SPEC.md over ``Swarm``; observations
      from the sensor components (``swarm_env.sensors``), ``Discrete(9)`` moves,
      rewards from ``RewardConfig``, ``action_mask`` in infos, ``state()``.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": ENV_ID,
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(self, config: SwarmConfig | str | None = None, render_mode: str | None = None,
                 max_cycles: int | None = None, sensors: Sequence[Sensor] | None = None,
                 render_size: tuple[int, int] = (480, 480), **overrides: Any) -> None:
        base = _build_config(config, overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is invalid: allowed None or one of "
                             f"{self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._sensors = tuple(sensors) if sensors is not None else None
        self._max_cycles = _check_max_cycles(base.max_steps if max_cycles is None else max_cycles)
        self._swarm = Swarm(base.replace(max_steps=self._max_cycles), sensors=self._sensors)
        n = self._swarm.n_agents
        self.possible_agents: list[str] = [f"{AGENT_PREFIX}{i}" for i in range(n)]
        self._index: dict[str, int] = {a: i for i, a in enumerate(self.possible_agents)}
        self._names = np.array(self.possible_agents, dtype=object)
        self._obs_space = spaces.Box(self._swarm.obs_low, self._swarm.obs_high,
                                     (self._swarm.obs_dim,), np.float32)
        self._act_space = spaces.Discrete(N_ACTIONS)
        self.observation_spaces = dict.fromkeys(self.possible_agents, self._obs_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, self._act_space)
        self.state_space = self._build_state_space()
        self.agents: list[str] = []
        self._live = np.zeros(n, dtype=bool)
        self._live_idx = np.zeros(0, dtype=np.int64)
        self._obs: np.ndarray | None = None
        self.last_step_info: dict[str, Any] = {}
        """The core's info dict of the latest step (arrays over all N agents)."""
        self._renderer = SwarmRenderer(size=render_size)
        self._viewer: HumanViewer | None = None
        self._objects = StepObjectPool(n, self._swarm.obs_dim)
        """The per-agent rows and info dicts handed out, reused once no caller holds them."""

    # -- spaces and properties --------------------------------------------------------------
    def _build_state_space(self) -> spaces.Box:
        arena = self._swarm.config.arena
        hi_x, hi_y = ((arena[0] - 1.0, arena[1] - 1.0) if arena else (_COORD_LIMIT, _COORD_LIMIT))
        lo_xy = 0.0 if arena else -_COORD_LIMIT
        per_agent_lo = {"x": lo_xy, "y": lo_xy, "heading": 0.0, "alive": 0.0, "dormant": 0.0,
                        "life_left": -1.0}
        per_agent_hi = {"x": hi_x, "y": hi_y, "heading": 7.0, "alive": 1.0, "dormant": 1.0,
                        "life_left": float(np.finfo(np.float32).max)}  # finite: a float32
        lo = np.array([per_agent_lo[c] for c in STATE_COLUMNS], dtype=np.float32)
        hi = np.array([per_agent_hi[c] for c in STATE_COLUMNS], dtype=np.float32)
        n = self._swarm.n_agents
        return spaces.Box(np.tile(lo, n), np.tile(hi, n), (n * len(STATE_COLUMNS),), np.float32)

    def _agent_index(self, agent: Any) -> int:
        try:
            return self._index[agent]
        except (KeyError, TypeError):
            raise ValueError(f"unknown agent {agent!r}: allowed {AGENT_PREFIX}0.."
                             f"{AGENT_PREFIX}{len(self.possible_agents) - 1}") from None

    def observation_space(self, agent: str) -> spaces.Box:
        """The (shared, cached) observation Box of ``agent``."""
        self._agent_index(agent)
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Discrete:
        """The (shared, cached) ``Discrete(9)`` of ``agent``."""
        self._agent_index(agent)
        return self._act_space

    @property
    def swarm(self) -> Swarm:
        """The array core (one slot per agent, ``robot_i`` = row i)."""
        return self._swarm

    @property
    def config(self) -> SwarmConfig:
        """The world's configuration (``max_steps`` = ``max_cycles``)."""
        return self._swarm.config

    @property
    def renderer(self) -> SwarmRenderer:
        """The frame renderer; ``renderer.view`` is the window of the latest frame."""
        return self._renderer

    @property
    def max_cycles(self) -> int:
        """Steps after which every agent is truncated; a new value applies from the next reset."""
        return self._max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        self._max_cycles = _check_max_cycles(value)

    # -- reset and step ---------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start an episode -> (observations, infos) of the agents active at step 0."""
        forwarded: dict[str, Any] = {}
        if options is not None and not isinstance(options, Mapping):
            raise TypeError(f"options={options!r:.80} is invalid: allowed None or a dict")
        if options:
            unknown = sorted(map(str, set(options) - set(RESET_OPTIONS)))
            if unknown:
                warnings.warn(f"reset options {unknown} are not used by {ENV_ID} and are "
                              f"ignored: allowed {list(RESET_OPTIONS)}", UserWarning, stacklevel=2)
            forwarded = {k: v for k, v in options.items() if k in RESET_OPTIONS}
        swarm = self._swarm
        if swarm.config.max_steps != self._max_cycles:  # max_cycles was set since
            swarm = Swarm(swarm.config.replace(max_steps=self._max_cycles), sensors=self._sensors)
            if seed is None and self._swarm.t >= 0:  # carry the stream on, deterministically
                seed = int(self._swarm.np_random.integers(0, 2**63))
        self._objects.clear()  # what no caller holds is freed before the reset allocates
        obs = swarm.reset(seed=seed, options=forwarded)  # raises before changing anything
        self._swarm = swarm
        self._obs = obs
        self._live = self._swarm.alive
        self.last_step_info = {}
        idx = np.flatnonzero(self._live)
        self._live_idx = idx
        self.agents = self._names[idx].tolist()
        no = np.zeros(len(idx), dtype=bool)
        observations, _, _, _, infos = self._step_dicts(
            self.agents, idx, obs, self._swarm.action_mask, no, no, [0.0] * len(idx), no, no)
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def _step_dicts(self, keys: list[str], idx: np.ndarray, obs: np.ndarray, mask: np.ndarray,
                    moved: np.ndarray, blocked: np.ndarray, rewards: list[float],
                    terminated: np.ndarray, truncated: np.ndarray) -> StepDicts:
        """(observations, rewards, terminations, truncations, infos) of ``keys`` (the agents
        of rows ``idx``, ascending) from the core's obs (N, obs_dim) and action mask (N, 9)
        bool and the per-key values, in a set of objects no caller holds
        (``step_objects``): every row, dict and value handed out is this step's."""
        rows = None if len(idx) == len(self.possible_agents) else idx
        return self._objects.take().fill(keys, rows, obs, mask, moved, blocked, rewards,
                                         terminated, truncated)

    def _collect_actions(self, actions: Mapping[str, Any]) -> np.ndarray:
        """(N,) int64 actions from the dict (0 for agents without one); raises ValueError."""
        n_given = len(actions)
        acts = np.zeros(len(self.possible_agents), dtype=np.int64)
        if n_given == 0:
            return acts
        if n_given == len(self.agents) and list(actions) == self.agents:  # the usual case
            idx = self._live_idx
        else:
            try:
                idx = np.fromiter(map(self._index.__getitem__, actions.keys()), np.int64,
                                  count=n_given)
            except (KeyError, TypeError):
                bad = next(k for k in actions if not _hashable_in(k, self._index))
                self._agent_index(bad)  # raises, naming it
                raise  # pragma: no cover  (the line above always raises)
        live = self._live[idx]
        values = None
        if _INT_TYPES.issuperset(map(type, actions.values())):
            try:
                values = np.fromiter(actions.values(), np.int64, count=n_given)
            except OverflowError:
                values = None
        if values is None:  # 0-d arrays, bad types or huge ints: check one by one
            values = self._values_one_by_one(actions, live)
        bad = live & ((values < 0) | (values >= N_ACTIONS))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            agent = self.possible_agents[idx[i]]
            raise ValueError(f"action for agent {agent!r} is invalid: {actions[agent]!r}; "
                             f"allowed {_ALLOWED}")
        if live.all():
            acts[idx] = values
        else:
            acts[idx[live]] = values[live]
        return acts

    def _values_one_by_one(self, actions: Mapping[str, Any], live: np.ndarray) -> np.ndarray:
        """The slow path of ``_collect_actions``: (len(actions),) int64, 0 where not live."""
        out = np.zeros(len(actions), dtype=np.int64)
        for j, ((agent, value), is_live) in enumerate(zip(actions.items(), live.tolist())):
            if not is_live:
                continue
            if type(value) in _INT_TYPES or (isinstance(value, np.ndarray) and value.shape == ()
                                             and value.dtype.kind in "iu"):
                number = int(value)
            else:
                raise ValueError(f"action for agent {agent!r} is invalid: {value!r:.80} of type "
                                 f"{type(value).__name__}; allowed {_ALLOWED}")
            if not 0 <= number < N_ACTIONS:
                raise ValueError(f"action for agent {agent!r} is invalid: {value!r}; "
                                 f"allowed {_ALLOWED}")
            out[j] = number
        return out

    def check_action(self, agent: str, action: Any) -> int:
        """The move ``step`` would take for ``agent`` given ``action`` (an int in 0..8);
        ValueError naming the agent (unknown) or the agent and the value (not an action).
        Only checks: the env does not change."""
        self._agent_index(agent)
        return int(self._values_one_by_one({agent: action}, np.ones(1, dtype=bool))[0])

    def step(self, actions: Mapping[str, Any]) -> tuple[
            dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool],
            dict[str, dict[str, Any]]]:
        """One step of every live agent -> (observations, rewards, terminations,
        truncations, infos), keyed by the agents live at the start plus any that woke."""
        if self._obs is None:
            raise RuntimeError("step() called before reset()")
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions={actions!r:.80} is invalid: allowed a dict agent -> action")
        acts = self._collect_actions(actions)
        if self._swarm.done:
            gymnasium.logger.warn(
                "step() called after the episode ended (no agents left): returning empty "
                "dicts; call reset()")
            return {}, {}, {}, {}, {}
        before = self._live
        obs, rewards, terminated, truncated, info = self._swarm.step(acts)
        self._obs = obs
        self.last_step_info = info
        alive = info["alive"]
        out = before | alive  # live at the start, plus any that woke
        woke = not np.array_equal(out, before)
        idx = np.flatnonzero(out) if woke else self._live_idx
        keys = self._names[idx].tolist() if woke else self.agents
        sel = slice(None) if len(keys) == len(out) else out
        result = self._step_dicts(keys, idx, obs, info["action_mask"],
                                  info["moved"][sel], info["blocked"][sel],
                                  rewards[sel].tolist(), terminated[sel], truncated[sel])
        if woke or terminated.any() or truncated.any():
            self._live = alive & ~truncated
            self._live_idx = np.flatnonzero(self._live)
            self.agents = self._names[self._live_idx].tolist()
        if self.render_mode == "human":
            self.render()
        return result

    # -- state, observations, metrics -------------------------------------------------------
    def state(self) -> np.ndarray:
        """(N * 6,) float32: ``Swarm.state()`` flattened (``STATE_COLUMNS`` per agent)."""
        return self._swarm.state().ravel()

    def observe(self, agent: str) -> np.ndarray:
        """(obs_dim,) float32: ``agent``'s latest observation (zeros if it has none)."""
        i = self._agent_index(agent)
        if self._obs is None:
            raise RuntimeError("observe() called before reset()")
        return self._obs[i].copy()

    def metrics(self) -> SwarmMetrics:
        """The core's episode metrics (Table 1 columns, spacing, coverage, losses)."""
        return self._swarm.metrics()

    # -- rendering --------------------------------------------------------------------------
    def render(self, mode: str | None = None) -> np.ndarray | None:
        """rgb_array: (H, W, 3) uint8 frame; human: show it, None; None mode: warn, None.

        ``mode``: None, or the env's own ``render_mode`` (RLlib's PettingZoo wrappers pass
        it); any other value is refused (the mode is set when the env is built)."""
        if mode is not None and mode != self.render_mode:
            raise ValueError(f"render(mode={mode!r}) is invalid: this env renders "
                             f"render_mode={self.render_mode!r}, set when it is built; allowed "
                             f"None or {self.render_mode!r}")
        if self.render_mode is None:
            gymnasium.logger.warn(
                "You are calling render() without specifying any render mode: build the env "
                f"with render_mode in {self.metadata['render_modes']}")
            return None
        if self._obs is None:
            raise RuntimeError("render() called before reset()")
        s = self._swarm
        pos = s.positions
        frame = self._renderer.render(pos[:, 0], pos[:, 1], s.alive, s.dormant, world=s.world)
        if self.render_mode == "rgb_array":
            return frame
        if self._viewer is None:
            self._viewer = HumanViewer(fps=self.metadata["render_fps"], title=ENV_ID)
        self._viewer.show(frame)
        return None

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_viewer"] = None  # a window does not travel
        state["_objects"] = StepObjectPool(len(self.possible_agents), self._swarm.obs_dim)
        return state


def _hashable_in(key: Any, mapping: Mapping[str, int]) -> bool:
    try:
        return key in mapping
    except TypeError:
        return False


def parallel_env(config: SwarmConfig | str | None = None, render_mode: str | None = None,
                 max_cycles: int | None = None, **overrides: Any) -> SwarmParallelEnv:
    """The ParallelEnv; see the module docstring. Extra keywords: ``sensors``,
    ``render_size`` ((height, width) pixels), else ``SwarmConfig`` field overrides."""
    return SwarmParallelEnv(config, render_mode=render_mode, max_cycles=max_cycles, **overrides)


class SwarmAECEnv(parallel_to_aec_wrapper):
    """The AEC form of :class:`SwarmParallelEnv`: PettingZoo's ``parallel_to_aec`` wrapper,
    with every action checked at the moment it is given.

    ``step(action)`` for the selected agent: a live agent's action must be one
    :meth:`SwarmParallelEnv.check_action` takes, a done agent's (terminated or truncated,
    awaiting its last step) must be None. Otherwise ``ValueError`` naming the agent and the
    value, and nothing changes: ``agent_selection`` and the actions gathered so far in the
    cycle stay as they were, and the env goes on with the next ``step``. (PettingZoo's
    wrapper checks only when the last agent of the cycle acts, then stays stuck on the bad
    action; for a done agent it raises a bare ``AssertionError``.)
    """

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            if action is not None:
                raise ValueError(f"action for agent {agent!r} is invalid: {action!r:.80}; the "
                                 "agent is done (terminated or truncated) and takes its last "
                                 "step: allowed None (step(None) removes it from env.agents)")
        else:
            self.env.check_action(agent, action)
        super().step(action)


def env(config: SwarmConfig | str | None = None, render_mode: str | None = None,
        max_cycles: int | None = None, **overrides: Any) -> AECEnv:
    """The AEC form: :class:`SwarmAECEnv` over ``parallel_env(...)``, under PettingZoo's
    order-enforcing wrapper (as ``parallel_to_aec`` builds it).

    No out-of-bounds assertion wrapper: :class:`SwarmAECEnv` raises a ``ValueError``
    naming the agent for a bad action, when it is given, with nothing changed.
    """
    return OrderEnforcingWrapper(SwarmAECEnv(parallel_env(
        config, render_mode=render_mode, max_cycles=max_cycles, **overrides)))


def _register() -> None:
    """Register ``swarm_v0`` in PettingZoo's registry (1.27+), once."""
    try:
        from pettingzoo import EnvSpec, aec_registry, parallel_registry, register
    except ImportError:  # a PettingZoo without a registry: nothing to do
        return
    env_id = EnvSpec(id=ENV_ID).id  # the registry's normalised form, "swarm-v0"
    if env_id not in parallel_registry:
        register("parallel", ENV_ID, entry_point=f"{__name__}:parallel_env")
    if env_id not in aec_registry:
        register("aec", ENV_ID, entry_point=f"{__name__}:env")


_register()
