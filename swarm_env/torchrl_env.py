"""TorchRL natively: a batched ``torchrl.envs.EnvBase`` over the array core.

``SwarmTorchRLEnv(config, n_swarms=B, features=None, device="cpu", **overrides)`` runs B
independent :class:`swarm_env.Swarm` worlds of N = ``config.n_agents`` robots each and
speaks TorchRL's multi-agent layout: ``batch_size = (B,)``, one agent group ``"robots"``.
The only Python loop on the step path is over the B swarms; every robot of a swarm is
stepped at once by the core (no per-agent dicts, no wrappers). This module imports torch and
torchrl; ``import swarm_env`` does not import it (the core needs neither).

Keys (B = n_swarms, N = robots per swarm, D = observation width)
-----------------------------------------------------------------
=================================  ===========  ========  =====================================
key                                shape        dtype     what
=================================  ===========  ========  =====================================
``("robots", "observation")``      (B, N, D)    float32   the core's observation (``Swarm``'s
                                                          bounds), or the FeaturePipeline's
                                                          stacked features when ``features``
                                                          is given; zeros for dead and
                                                          dormant robots
``("robots", "action")``           (B, N)       int64     0 = stay, 1..8 = E, NE, N, NW, W, SW,
                                                          S, SE (``Categorical(9)``)
``("robots", "action_mask")``      (B, N, 9)    bool      legal moves for the next step (the
                                                          core's ``action_mask``: stay always)
``("robots", "mask")``             (B, N)       bool      robots that act in the next step
                                                          (alive and awake); TorchRL's
                                                          ``PettingZooWrapper(use_mask=True)``
                                                          name and meaning
``("robots", "reward")``           (B, N, 1)    float32   the core's reward; 0 for robots that
                                                          did not act
``("robots", "done"|"terminated"   (B, N, 1)    bool      per robot (below)
|"truncated")``
``"done"|"terminated"|"truncated"``  (B, 1)     bool      per swarm (below)
=================================  ===========  ========  =====================================

Episodes: a robot's death is a *termination* of that robot: from the step it dies on its
``terminated`` and ``done`` stay True until its swarm resets; that step carries its last
observation and reward, later steps zeros. At ``config.max_steps`` every robot not dead
(alive or still dormant) is *truncated*. A swarm's episode ends (``done``) when every robot
is done: all dead (``terminated``) or the time limit (``truncated``); this is
``Swarm.done``. Dead and dormant robots' actions are ignored (but must still be in 0..8).

Reset, partial steps and seeds: ``_reset`` honours TorchRL's partial-reset mask ``"_reset"``
(B, 1) and resets only those swarms (``_step`` likewise honours ``"_step"`` (B,): the
swarms not named repeat their latest data, reward 0); ``env.reset(options={...})`` passes
the core's reset options (``swarm_env.RESET_OPTIONS``) to every swarm reset by that call. ``env.set_seed(s)`` makes
swarm k use seed ``s + k`` at its next reset; later resets continue each swarm's own
generator, so the same seed and the same actions give the same rollout, to the bit, and the
same as driving ``Swarm`` directly.

Rollouts: ``env.rollout(T, policy)`` stops when a swarm's episode ends (the root ``done``;
a robot's death does not stop it); ``break_when_any_done=False`` resets ended swarms and goes
on, as TorchRL's collectors do. (``break_when_all_done=True`` fails inside TorchRL 0.11's
``rollout`` with a KeyError ``'_neg_step'``: it writes that entry for the per-agent done keys
too, pops only the root one, and the ``where`` that follows finds it on one side only.)

Bad input: an action outside 0..8, of a non-integer dtype or of the wrong shape ->
``ValueError`` naming ``("robots", "action")`` and the allowed values; stepping a swarm
whose episode is over (without a reset) -> ``RuntimeError`` naming it; nothing is changed
in either case.

Benchmark: ``python -m swarm_env.torchrl_env --bench`` (agent-steps/s of this env and of
TorchRL's ``PettingZooWrapper`` over ``swarm_env.parallel_env``, random actions).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from .config import SwarmConfig
from .core import Swarm
from .directions import ACTION_NAMES, N_ACTIONS
from .features import FeaturePipeline, FeatureSpec
from .pettingzoo_env import _build_config
from .slots import check_features, check_n_swarms

GROUP: str = "robots"
"""The one agent group."""

ACTION_KEY: tuple[str, str] = (GROUP, "action")

_ALLOWED_ACTIONS = (f"integers in 0..{N_ACTIONS - 1} "
                    f"({', '.join(f'{i} = {n}' for i, n in enumerate(ACTION_NAMES))})")


_new_tensordict = getattr(TensorDict, "_new_unsafe", TensorDict)
"""TensorDict without its per-entry checks (shapes, dtypes and devices are right by
construction: ~3 x faster); the checked constructor where tensordict lacks it."""


class SwarmTorchRLEnv(EnvBase):
    """``n_swarms`` independent swarms as one batched TorchRL env (module docstring).

    Parameters
    ----------
    config:
        A :class:`SwarmConfig`, a preset name (``swarm_env.PRESETS``) or None (the paper's
        perfect run); ``overrides`` go through ``SwarmConfig.preset`` / ``replace``.
    n_swarms:
        B, the batch size (>= 1).
    features:
        None: the core's raw observations; a :class:`FeatureSpec`: its frame transform and
        frame stacking (one history per robot, cleared at death and reset).
    device:
        Where the tensors live (the core steps on the CPU).
    """

    def __init__(self, config: SwarmConfig | str | None = None, n_swarms: int = 1,
                 features: FeatureSpec | None = None, device: Any = "cpu",
                 **overrides: Any) -> None:
        cfg = _build_config(config, overrides)
        n_swarms = check_n_swarms(n_swarms)
        check_features(features)
        super().__init__(device=device, batch_size=torch.Size([n_swarms]))
        self.config = cfg
        self.n_swarms = n_swarms
        self.n_agents = cfg.n_agents
        self.features = features
        self.swarms: list[Swarm] = [Swarm(cfg) for _ in range(n_swarms)]
        probe = self.swarms[0]
        self._pipelines: list[FeaturePipeline] | None = (
            [FeaturePipeline.for_config(features, cfg, probe.obs_columns, self.n_agents)
             for _ in range(n_swarms)] if features is not None else None)
        if self._pipelines is not None:
            low, high = self._pipelines[0].bounds()
        else:
            low, high = probe.obs_low, probe.obs_high
        self.obs_dim = int(low.shape[0])
        self._seeds: list[int | None] = [None] * n_swarms
        self._make_specs(np.asarray(low, np.float32), np.asarray(high, np.float32))
        b, n, d = n_swarms, self.n_agents, self.obs_dim
        # The latest output of every swarm (what a partial reset returns for the others).
        self._obs = np.zeros((b, n, d), np.float32)
        self._mask = np.zeros((b, n), bool)
        self._action_mask = np.ones((b, n, N_ACTIONS), bool)
        self._terminated = np.zeros((b, n), bool)
        self._truncated = np.zeros((b, n), bool)
        self._ready = np.zeros(b, bool)

    # -- specs --------------------------------------------------------------------------------
    def _make_specs(self, low: np.ndarray, high: np.ndarray) -> None:
        b, n, d = self.n_swarms, self.n_agents, self.obs_dim
        dev = self.device
        if np.isfinite(low).all() and np.isfinite(high).all():
            observation = Bounded(
                low=torch.as_tensor(np.broadcast_to(low, (b, n, d)).copy()),
                high=torch.as_tensor(np.broadcast_to(high, (b, n, d)).copy()),
                shape=(b, n, d), dtype=torch.float32, device=dev)
        else:
            observation = Unbounded(shape=(b, n, d), dtype=torch.float32, device=dev)
        self.full_observation_spec = Composite(
            {GROUP: Composite(
                observation=observation,
                action_mask=Categorical(2, (b, n, N_ACTIONS), dtype=torch.bool, device=dev),
                mask=Categorical(2, (b, n), dtype=torch.bool, device=dev),
                shape=(b, n), device=dev)},
            shape=(b,), device=dev)
        self.full_action_spec = Composite(
            {GROUP: Composite(action=Categorical(N_ACTIONS, (b, n), dtype=torch.int64,
                                                 device=dev), shape=(b, n), device=dev)},
            shape=(b,), device=dev)
        self.full_reward_spec = Composite(
            {GROUP: Composite(reward=Unbounded((b, n, 1), dtype=torch.float32, device=dev),
                              shape=(b, n), device=dev)},
            shape=(b,), device=dev)
        flags = {key: Categorical(2, (b, 1), dtype=torch.bool, device=dev)
                 for key in ("done", "terminated", "truncated")}
        agent_flags = {key: Categorical(2, (b, n, 1), dtype=torch.bool, device=dev)
                       for key in ("done", "terminated", "truncated")}
        self.full_done_spec = Composite(
            {**flags, GROUP: Composite(agent_flags, shape=(b, n), device=dev)},
            shape=(b,), device=dev)

    @property
    def group_map(self) -> dict[str, list[str]]:
        """{"robots": ["robot_0", ..., "robot_{N-1}"]} (BenchMARL and TorchRL's MARL helpers)."""
        return {GROUP: [f"robot_{i}" for i in range(self.n_agents)]}

    # -- seeding ------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        """Swarm k uses ``seed + k`` at its next reset (None: a fresh random base seed)."""
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"seed={seed!r} is invalid: allowed None or an int >= 0")
        self._seeds = [int(seed) + k for k in range(self.n_swarms)]

    # -- reset --------------------------------------------------------------------------------
    def _reset_rows(self, tensordict: TensorDictBase | None) -> np.ndarray:
        """(B,) bool: the swarms the ``"_reset"`` entry asks for (all when absent)."""
        if tensordict is None:
            return np.ones(self.n_swarms, bool)
        flag = tensordict.get("_reset", None)
        if flag is None:
            return np.ones(self.n_swarms, bool)
        rows = flag.detach().cpu().numpy().reshape(self.n_swarms, -1).any(axis=1)
        return rows

    def _reset(self, tensordict: TensorDictBase | None = None,
               options: Mapping[str, Any] | None = None, **kwargs: Any) -> TensorDictBase:
        """Reset the swarms ``"_reset"`` names (all without it); the others keep their
        latest data. ``options``: the core's reset options, for every swarm reset now."""
        if kwargs:
            raise TypeError(f"reset() got unexpected keyword(s) {sorted(kwargs)}: allowed "
                            "tensordict and options")
        rows = self._reset_rows(tensordict)
        # Fresh arrays: the stored ones are shared with tensors already handed out.
        obs, mask, action_mask = self._obs.copy(), self._mask.copy(), self._action_mask.copy()
        terminated, truncated = self._terminated.copy(), self._truncated.copy()
        for k in np.flatnonzero(rows).tolist():
            swarm = self.swarms[k]
            raw = swarm.reset(seed=self._seeds[k], options=options)
            self._seeds[k] = None
            if self._pipelines is not None:
                self._pipelines[k].clear()
                raw = self._pipelines[k].push(raw)
            obs[k] = raw
            mask[k] = swarm.alive
            action_mask[k] = swarm.action_mask
            terminated[k] = False
            truncated[k] = False
            self._ready[k] = True
        self._obs, self._mask, self._action_mask = obs, mask, action_mask
        self._terminated, self._truncated = terminated, truncated
        return self._output(obs.copy(), None, terminated.copy(), truncated.copy(), mask.copy(),
                            action_mask.copy())

    # -- step ---------------------------------------------------------------------------------
    def _check_actions(self, action: Any) -> np.ndarray:
        """The ("robots", "action") entry as (B, N) int64, checked (ValueError, nothing
        changed, for a bad shape, dtype or value)."""
        if action is None:
            raise ValueError(f"{ACTION_KEY} is missing: allowed a ({self.n_swarms}, "
                             f"{self.n_agents}) tensor of {_ALLOWED_ACTIONS}")
        tensor = torch.as_tensor(action)
        if tensor.dtype.is_floating_point or tensor.dtype.is_complex or tensor.dtype == torch.bool:
            raise ValueError(f"{ACTION_KEY} has dtype {tensor.dtype}: allowed {_ALLOWED_ACTIONS}")
        shape = (self.n_swarms, self.n_agents)
        if tuple(tensor.shape) != shape:
            if tuple(tensor.shape) == (*shape, 1):
                tensor = tensor[..., 0]
            else:
                raise ValueError(f"{ACTION_KEY} has shape {tuple(tensor.shape)}: allowed "
                                 f"{shape} {_ALLOWED_ACTIONS}")
        acts = tensor.detach().cpu().numpy().astype(np.int64, copy=False)
        bad = (acts < 0) | (acts >= N_ACTIONS)
        if bad.any():
            k, i = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(f"{ACTION_KEY}[{k}, {i}]={int(acts[k, i])} is invalid: allowed "
                             f"{_ALLOWED_ACTIONS}")
        return acts

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Step every swarm (or those TorchRL's partial-step entry ``"_step"`` (B,) names;
        the others repeat their latest data with reward 0)."""
        acts = self._check_actions(tensordict.get(ACTION_KEY, None))
        flag = tensordict.get("_step", None)
        stepping = (np.ones(self.n_swarms, bool) if flag is None
                    else flag.detach().cpu().numpy().reshape(self.n_swarms, -1).any(axis=1))
        for k in np.flatnonzero(stepping).tolist():
            if not self._ready[k] or self.swarms[k].done:
                raise RuntimeError(f"swarm {k} is not running (its episode is over or it was "
                                   "never reset): reset it first (the '_reset' entry)")
        b, n = self.n_swarms, self.n_agents
        if stepping.all():
            obs = np.empty((b, n, self.obs_dim), np.float32)
            terminated = np.empty((b, n), bool)
            truncated = np.zeros((b, n), bool)
            mask = np.empty((b, n), bool)
            action_mask = np.empty((b, n, N_ACTIONS), bool)
        else:
            obs, mask, action_mask = self._obs.copy(), self._mask.copy(), self._action_mask.copy()
            terminated, truncated = self._terminated.copy(), self._truncated.copy()
        reward = np.zeros((b, n), np.float32)
        max_steps = self.config.max_steps
        for k in np.flatnonzero(stepping).tolist():
            swarm = self.swarms[k]
            raw, rew, died, _, info = swarm.step(acts[k])
            alive, dormant = info["alive"], info["dormant"]
            dead = ~(alive | dormant)
            if self._pipelines is not None:
                pipe = self._pipelines[k]
                obs[k] = pipe.push(raw)  # the dying robot's last features, then zeros
                if died.any():
                    pipe.clear(died)
            else:
                obs[k] = raw
            reward[k] = rew
            terminated[k] = dead
            truncated[k] = ~dead if info["t"] >= max_steps else False
            mask[k] = alive
            action_mask[k] = info["action_mask"]
        self._obs, self._mask, self._action_mask = obs, mask, action_mask
        self._terminated, self._truncated = terminated, truncated
        return self._output(obs, reward, terminated, truncated, mask, action_mask)

    # -- output -------------------------------------------------------------------------------
    def _output(self, obs: np.ndarray, reward: np.ndarray | None, terminated: np.ndarray,
                truncated: np.ndarray, mask: np.ndarray, action_mask: np.ndarray
                ) -> TensorDictBase:
        """The TensorDict of one reset or step from (B, N, ...) arrays (taken, not copied)."""
        b, n = self.n_swarms, self.n_agents
        done = terminated | truncated
        swarm_done = done.all(axis=1, keepdims=True)
        swarm_terminated = terminated.all(axis=1, keepdims=True)
        group: dict[str, torch.Tensor] = {
            "observation": torch.from_numpy(obs),
            "action_mask": torch.from_numpy(action_mask),
            "mask": torch.from_numpy(mask),
            "done": torch.from_numpy(done[..., None]),
            "terminated": torch.from_numpy(terminated[..., None]),
            "truncated": torch.from_numpy(truncated[..., None]),
        }
        if reward is not None:
            group["reward"] = torch.from_numpy(reward[..., None])
        device = self.device
        if device is not None and device.type != "cpu":
            group = {key: value.to(device) for key, value in group.items()}
        root = {"done": torch.from_numpy(swarm_done),
                "terminated": torch.from_numpy(swarm_terminated),
                "truncated": torch.from_numpy(swarm_done & ~swarm_terminated)}
        if device is not None and device.type != "cpu":
            root = {key: value.to(device) for key, value in root.items()}
        robots = _new_tensordict(group, batch_size=torch.Size((b, n)), device=device)
        return _new_tensordict({**root, GROUP: robots}, batch_size=torch.Size((b,)),
                               device=device)

    # -- helpers ------------------------------------------------------------------------------
    def metrics(self) -> list[Any]:
        """``Swarm.metrics()`` of every swarm (its episode so far)."""
        return [swarm.metrics() for swarm in self.swarms]


# -- benchmark ----------------------------------------------------------------------------------
def _random_policy(env: EnvBase, generator: torch.Generator):
    """A policy writing uniform random actions (0..8) for every robot of every swarm."""
    shapes = {key: env.full_action_spec[key].shape for key in env.action_keys}

    def policy(td: TensorDictBase) -> TensorDictBase:
        for key, shape in shapes.items():
            td.set(key, torch.randint(0, N_ACTIONS, shape, generator=generator))
        return td

    return policy


def _time_rollout(env: EnvBase, steps: int, repeats: int) -> float:
    """Best of ``repeats`` timed rollouts of ``steps`` steps (after one warm-up step):
    agent-steps per second (robots x swarms x steps / seconds)."""
    generator = torch.Generator().manual_seed(0)
    policy = _random_policy(env, generator)
    n_robots = sum(int(np.prod(env.full_action_spec[key].shape)) for key in env.action_keys)
    env.set_seed(0)
    env.rollout(1, policy=policy, break_when_any_done=False)
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        env.rollout(steps, policy=policy, break_when_any_done=False)
        best = max(best, n_robots * steps / (time.perf_counter() - start))
    return best


def benchmark(n_agents: Sequence[int] = (350, 2000), steps: int = 100, wrapper_steps: int = 10,
              repeats: int = 3, preset: str = "imperfect") -> list[dict[str, Any]]:
    """Agent-steps/s with random actions, one process: this env (one swarm) against
    TorchRL's ``PettingZooWrapper(swarm_env.parallel_env(...), use_mask=True,
    done_on_any=False)`` on the same world (``SwarmConfig.preset(preset, n_agents=N)``,
    which keeps the paper's density). Both are driven by ``env.rollout`` and the same
    random policy; ``wrapper_steps`` is smaller (the wrapper is slow)."""
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    from .pettingzoo_env import parallel_env

    rows = []
    for n in n_agents:
        config = SwarmConfig.preset(preset, n_agents=n)
        native = _time_rollout(SwarmTorchRLEnv(config), steps, repeats)
        wrapped_env = PettingZooWrapper(parallel_env(config), use_mask=True, done_on_any=False,
                                        categorical_actions=True)
        wrapped = _time_rollout(wrapped_env, wrapper_steps, repeats)
        rows.append({"n_agents": n, "native": native, "pettingzoo_wrapper": wrapped,
                     "ratio": native / wrapped})
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m swarm_env.torchrl_env",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--bench", action="store_true",
                        help="agent-steps/s of this env against TorchRL's PettingZooWrapper")
    parser.add_argument("--n-agents", type=int, nargs="+", default=[350, 2000])
    parser.add_argument("--steps", type=int, default=100, help="steps per timed native rollout")
    parser.add_argument("--wrapper-steps", type=int, default=10,
                        help="steps per timed PettingZooWrapper rollout")
    parser.add_argument("--repeats", type=int, default=3, help="timed rollouts (best kept)")
    parser.add_argument("--preset", default="imperfect")
    args = parser.parse_args(argv)
    if not args.bench:
        parser.print_help()
        return 0
    from .machine import describe, summary

    print(f"machine: {summary(describe())}; torch threads: {torch.get_num_threads()}")
    print(f"preset {args.preset!r}, random actions, env.rollout, one process, best of "
          f"{args.repeats}")
    print(f"{'N':>6} {'native agent-steps/s':>22} {'PettingZooWrapper':>18} {'ratio':>8}")
    for row in benchmark(args.n_agents, args.steps, args.wrapper_steps, args.repeats,
                         args.preset):
        print(f"{row['n_agents']:>6} {row['native']:>22,.0f} {row['pettingzoo_wrapper']:>18,.0f} "
              f"{row['ratio']:>7.0f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
