"""Agent-samples/s of RLlib PPO on the swarm: this recipe's vector route against RLlib's
``ParallelPettingZooEnv`` route (one shared policy, the standard multi-agent path).

Routes (:data:`ROUTES`): ``vector``, the recipe as given (by default
:class:`~training.rllib.env_runner.ArrayEnvRunner` and
:class:`~training.rllib.connectors.PPOTrainBatch`); ``vector-rllib``, the same recipe
through RLlib's own ``SingleAgentEnvRunner`` and default learner pipeline
(``array_runner=False, batched_learner=False``: the same episodes and train batch, the
slower way); ``pettingzoo``, RLlib's ``ParallelPettingZooEnv`` route, the reference.

Each figure runs in a fresh Python process (``python -m training.rllib.bench FIGURE_JSON``:
its own Ray, its own numba compile), on the same world:

- ``train``: agent-samples per second of whole PPO iterations (``Algorithm.train()``:
  sampling, the learner's connectors, the epochs of minibatch updates, weight sync), over
  ``iterations`` timed iterations after one untimed one (numba compiles, Ray warms up);
- ``sample``: agent-samples per second of sampling alone, every env runner sampling one
  rollout fragment at once (``EnvRunner.sample()``; with 0 env runners the driver's), over
  ``iterations`` timed rounds.

The PettingZoo route samples the core's raw observations (30 columns) with RLlib's default
connectors and a rollout fragment of ``pz_fragment`` env steps (each ``N`` agent-steps;
``count_steps_by="agent_steps"``, so that the train batch is ``N * pz_fragment`` robot
samples per env runner, not that many env steps), a shorter one than the vector route's
so that a figure takes seconds, not minutes; agent-samples are counted from RLlib's own
``num_agent_steps_sampled``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from typing import Any

from swarm_env.config import SwarmConfig, config_from_dict, config_to_dict

from .recipe import RllibRecipe

ROUTES: tuple[str, ...] = ("vector", "vector-rllib", "pettingzoo")
"""The routes :func:`measure` knows (module docstring)."""


def parse_routes(text: str) -> list[str]:
    """``"vector,pettingzoo"`` -> ["vector", "pettingzoo"] (ValueError naming
    --bench-routes)."""
    values = [part.strip() for part in text.split(",") if part.strip()]
    if not values or any(v not in ROUTES for v in values):
        raise ValueError(f"--bench-routes={text!r} is invalid: allowed comma-separated "
                         f"names of {ROUTES}")
    return values


def parse_runners(text: str) -> list[int]:
    """``"0,1,2"`` -> [0, 1, 2] (ValueError naming --bench-runners)."""
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        values = []
    if not values or any(v < 0 for v in values):
        raise ValueError(f"--bench-runners={text!r} is invalid: allowed comma-separated "
                         "ints >= 0, e.g. '0,1,2'")
    return values


def _pettingzoo_config(config: SwarmConfig, recipe: RllibRecipe, fragment: int,
                       seed: int | None) -> Any:
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    from ray.tune.registry import register_env

    import swarm_env

    register_env("swarm_env_pettingzoo",
                 lambda ctx: ParallelPettingZooEnv(swarm_env.parallel_env(ctx["config"])))
    batch = max(1, recipe.num_env_runners) * fragment * config.n_agents
    return (
        PPOConfig()
        .environment("swarm_env_pettingzoo", env_config={"config": config})
        .multi_agent(policies={"shared"},
                     policy_mapping_fn=lambda agent_id, episode, **kwargs: "shared",
                     count_steps_by="agent_steps")
        .env_runners(num_env_runners=recipe.num_env_runners,
                     rollout_fragment_length=fragment * config.n_agents,
                     num_cpus_per_env_runner=1)
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=batch,
                  minibatch_size=max(1, batch // recipe.minibatches),
                  num_epochs=recipe.num_epochs, lr=recipe.learning_rate, gamma=recipe.gamma)
        .rl_module(model_config=DefaultModelConfig(
            fcnet_hiddens=recipe.hidden_layers, fcnet_activation=recipe.activation,
            vf_share_layers=False))
        .debugging(seed=seed)
    )


def _sample_round(algo: Any, runners: int, route: str) -> None:
    if runners == 0:
        algo.env_runner.sample()
    else:
        algo.env_runner_group.foreach_env_runner(lambda r: len(r.sample()),
                                                 local_env_runner=False)


def _agent_steps(result: dict[str, Any]) -> int:
    runners = result.get("env_runners", {})
    steps = runners.get("num_agent_steps_sampled")
    if isinstance(steps, dict):  # multi-agent: per agent id
        return int(sum(steps.values()))
    return int(steps if steps is not None else runners.get("num_env_steps_sampled", 0))


def measure(config: SwarmConfig, recipe: RllibRecipe, route: str, iterations: int,
            pz_fragment: int = 4, seed: int | None = 0) -> dict[str, Any]:
    """One figure, in this process (module docstring): {"train", "sample"} agent-samples/s."""
    import numba
    import torch

    from .loop import init_ray
    from .recipe import build_config

    torch.set_num_threads(recipe.threads)
    numba.set_num_threads(min(recipe.threads, numba.config.NUMBA_NUM_THREADS))
    init_ray(None, recipe.num_env_runners)
    if route in ("vector", "vector-rllib"):
        if route == "vector-rllib":
            recipe = recipe.replace(array_runner=False, batched_learner=False)
        ppo = build_config(config, recipe, seed)
        per_round = recipe.train_batch(config)
    elif route == "pettingzoo":
        ppo = _pettingzoo_config(config, recipe, pz_fragment, seed)
        per_round = max(1, recipe.num_env_runners) * pz_fragment * config.n_agents
    else:
        raise ValueError(f"route={route!r} is invalid: allowed one of {ROUTES}")
    algo = ppo.build_algo()
    try:
        algo.train()  # untimed: compiles, warms up
        steps, seconds = 0, 0.0
        for _ in range(iterations):
            t0 = time.perf_counter()
            result = algo.train()
            seconds += time.perf_counter() - t0
            steps += _agent_steps(result)
        t0 = time.perf_counter()
        for _ in range(iterations):
            _sample_round(algo, recipe.num_env_runners, route)
        sample_seconds = time.perf_counter() - t0
    finally:
        algo.stop()
    return {"route": route, "n_agents": config.n_agents, "runners": recipe.num_env_runners,
            "n_swarms": recipe.n_swarms if route != "pettingzoo" else 1,
            "train": steps / seconds, "train_samples": steps,
            "sample": iterations * per_round / sample_seconds,
            "sample_samples": iterations * per_round}


def bench(config: SwarmConfig, recipe: RllibRecipe, runners: list[int], iterations: int = 3,
          pettingzoo: bool = True, seed: int | None = 0,
          routes: list[str] | None = None) -> dict[str, Any]:
    """Every figure (routes x runners), each in its own process; with the machine.
    ``routes``: default ``vector`` and ``pettingzoo`` (``pettingzoo=False`` drops it)."""
    from swarm_env.machine import describe

    rows = []
    routes = list(routes) if routes is not None else ["vector", "pettingzoo"]
    if not pettingzoo:
        routes = [r for r in routes if r != "pettingzoo"]
    for route in routes:
        for k in runners:
            job = {"config": config_to_dict(config),
                   "recipe": recipe.replace(num_env_runners=k).as_dict(),
                   "route": route, "iterations": iterations, "seed": seed}
            done = subprocess.run([sys.executable, "-m", "training.rllib.bench",
                                   json.dumps(job)], check=False, capture_output=True,
                                  text=True)
            lines = [ln for ln in done.stdout.splitlines() if ln.startswith("{")]
            if done.returncode != 0 or not lines:
                rows.append({"route": route, "runners": k, "n_agents": config.n_agents,
                             "error": (done.stderr.strip().splitlines() or ["no output"])[-1]})
            else:
                rows.append(json.loads(lines[-1]))
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)  # progress, one per figure
    return {"machine": describe(recipe.threads), "rows": rows}


def format_bench(report: dict[str, Any]) -> str:
    """The figures as a table, with the ratio of each vector figure to the PettingZoo one
    with as many env runners."""
    from swarm_env.machine import summary

    rows = report["rows"]
    pz = {(r["n_agents"], r["runners"]): r for r in rows
          if r["route"] == "pettingzoo" and "error" not in r}
    lines = [f"RLlib PPO, one shared policy; {summary(report['machine'])}",
             (f"{'route':<12} {'N':>6} {'runners':>7} {'train samples/s':>16} "
              f"{'sample samples/s':>17} {'x pz (train)':>12} {'x pz (sample)':>13}")]
    for r in rows:
        if "error" in r:
            lines.append(f"{r['route']:<12} {r['n_agents']:>6} {r['runners']:>7}  "
                         f"failed: {r['error']}")
            continue
        ref = pz.get((r["n_agents"], r["runners"]))
        ratio_t = f"{r['train'] / ref['train']:.1f}" if ref and r is not ref else ""
        ratio_s = f"{r['sample'] / ref['sample']:.1f}" if ref and r is not ref else ""
        lines.append(f"{r['route']:<12} {r['n_agents']:>6} {r['runners']:>7} "
                     f"{r['train']:>16,.0f} {r['sample']:>17,.0f} {ratio_t:>12} {ratio_s:>13}")
    return "\n".join(lines)


def _main(argv: list[str]) -> int:
    job = json.loads(argv[0])
    out = measure(config_from_dict(job["config"]), RllibRecipe.from_dict(job["recipe"]),
                  job["route"], int(job["iterations"]), seed=job.get("seed"))
    print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
