"""The speed anchor: MAgent2 0.3.4 measured beside us (``swarm bench --against magent2``).

Install it beside the project with ``pip install --no-deps magent2==0.3.4`` (its own pins
are stale). Two figures, each in agent-steps per second over ``n_steps`` steps with random
actions (one core: run with ``OMP_NUM_THREADS=1``, as ``swarm bench`` does for its children):

- ``raw``: its C++ ``GridWorld`` as a fast RL loop drives it: two groups of n / 2 agents
  of battle_v4's agent type with a view range of 5, placed at random on a square map with
  4 % of its cells occupied (battle_v4's density); a step is both groups' observations,
  random actions, the world step, the rewards and ``clear_dead``.
- ``parallel_env``: its ``battle_v4`` PettingZoo ParallelEnv with the map size that gives
  about n agents (two squares of agents, its own layout), a dict round trip a step.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

INSTALL = "pip install --no-deps magent2==0.3.4"


def available() -> bool:
    """Whether MAgent2 can be imported."""
    try:
        import magent2  # noqa: F401
    except ImportError:
        return False
    return True


def _raw_world(n: int, seed: int) -> tuple[Any, list[Any]]:
    import magent2

    gw = magent2.gridworld
    size = max(12, math.ceil(math.sqrt(n / 0.04)))
    cfg = gw.Config()
    cfg.set({"map_width": size, "map_height": size, "minimap_mode": False,
             "embedding_size": 10, "seed": seed})
    small = cfg.register_agent_type("small", {
        "width": 1, "length": 1, "hp": 10, "speed": 2, "view_range": gw.CircleRange(5),
        "attack_range": gw.CircleRange(1.5), "damage": 2, "step_recover": 0.1})
    cfg.add_group(small)
    cfg.add_group(small)
    world = gw.GridWorld(cfg, map_size=size)
    handles = world.get_handles()
    world.reset()
    for k, handle in enumerate(handles):
        world.add_agents(handle, method="random", n=n // 2 + (n % 2 if k == 0 else 0))
    return world, handles


def raw_step(n: int, seed: int = 0) -> tuple[Callable[[], int], int]:
    """(step, agents): ``step()`` advances MAgent2's raw GridWorld of ``n`` agents once and
    returns the agents it stepped."""
    import numpy as np

    world, handles = _raw_world(n, seed)
    rng = np.random.default_rng(seed)
    n_actions = world.get_action_space(handles[0])[0]

    def step() -> int:
        stepped = 0
        for handle in handles:
            world.get_observation(handle)
            count = world.get_num(handle)
            world.set_action(handle, rng.integers(0, n_actions, size=count).astype(np.int32))
            stepped += count
        world.step()
        for handle in handles:
            world.get_reward(handle)
        world.clear_dead()
        return stepped

    return step, sum(world.get_num(h) for h in handles)


def parallel_env_step(n: int, seed: int = 0) -> tuple[Callable[[], int], Callable[[], None], int]:
    """(step, reset, agents) of MAgent2's battle_v4 ParallelEnv sized for about ``n`` agents;
    ``step()`` returns the agents it stepped (a finished episode resets). It holds the
    latest step's (or reset's) dicts until the next has returned, as ``bench.env_round_trip``
    does for ours."""
    import numpy as np
    from magent2.environments import battle_v4

    map_size = max(12, round(math.sqrt(n / 0.08)))
    env = battle_v4.parallel_env(map_size=map_size, max_cycles=10**9)
    latest: list[Any] = [env.reset(seed=seed)]
    rng = np.random.default_rng(seed)
    n_actions = env.action_space(env.agents[0]).n

    def reset() -> None:
        latest[0] = env.reset(seed=seed)

    def step() -> int:
        if not env.agents:
            reset()
        agents = env.agents
        actions = dict(zip(agents, rng.integers(0, n_actions, size=len(agents)).tolist()))
        latest[0] = env.step(actions)
        return len(agents)

    return step, reset, len(env.agents)


def agent_steps_per_s(step: Callable[[], int], n_steps: int, repeats: int) -> float:
    """The best, over ``repeats`` tries, of agents stepped per second in ``n_steps`` steps."""
    step()  # warm-up
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        stepped = sum(step() for _ in range(n_steps))
        best = max(best, stepped / (time.perf_counter() - start))
    return best


def measure(n: int, n_steps: int, repeats: int, skip: list[str]) -> dict[str, Any]:
    """MAgent2's figures at about ``n`` agents (``skip``: "parallel_env" leaves that out),
    each timed in its own process: MAgent2 can crash (battle_v4 at 1,000,000 agents
    corrupts its heap), and then that figure is left out with ``magent2_errors`` saying
    why, the others kept."""
    out: dict[str, Any] = {}
    errors: list[str] = []
    for what in ("raw", "parallel_env"):
        if what in skip:
            continue
        figures, error = _in_subprocess(what, n, n_steps, repeats)
        out.update(figures)
        if error:
            errors.append(error)
    if errors:
        out["magent2_errors"] = errors
    return out


def _in_subprocess(what: str, n: int, n_steps: int, repeats: int) -> tuple[dict[str, Any],
                                                                          str | None]:
    code = ("import json, sys\n"
            "from swarm_env.bench_magent2 import measure_one\n"
            f"print(json.dumps(measure_one({what!r}, {n}, {n_steps}, {repeats})))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False)
    if proc.returncode != 0:
        return {}, failure(f"MAgent2 {what} at {n} agents", proc)
    return json.loads(proc.stdout.strip().splitlines()[-1]), None


def failure(subject: str, proc: subprocess.CompletedProcess) -> str:
    """'SUBJECT failed (exit CODE): the last line of its stderr', of a child that failed."""
    last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
    return f"{subject} failed (exit {proc.returncode}): {last}"


def measure_one(what: str, n: int, n_steps: int, repeats: int) -> dict[str, Any]:
    """One of MAgent2's figures ("raw" or "parallel_env") in this process."""
    if what == "raw":
        step, agents = raw_step(n)
        return {"magent2_agents": agents,
                "magent2_raw_agent_steps_per_s": agent_steps_per_s(step, n_steps, repeats)}
    pstep, _, agents = parallel_env_step(n)
    return {"magent2_parallel_env_agents": agents,
            "magent2_parallel_env_agent_steps_per_s": agent_steps_per_s(pstep, n_steps,
                                                                        repeats)}
