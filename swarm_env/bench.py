"""``swarm bench``: throughput of the world step, the scripted decision and the env round trip.

Scenario (issue 4): the paper's density of about one agent per 900 square
inches (a uniform spread, ``uniform_spacing`` 30), R = 100, imperfect sensing
and death on, random actions. Each N runs in a fresh subprocess so that its
peak resident memory is its own; compilation is warmed up before timing.
Prints agent-steps per second; ``--json PATH`` (or ``-``) writes the same figures.
``--repeats K`` times every figure K times and keeps the fastest (the least disturbed
by whatever else the machine runs, as ``timeit`` does).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from typing import Any

HELP = "Benchmark agent-steps/s of Swarm.step, the scripted decision and the ParallelEnv."

DEFAULT_SIZES = (350, 2_000, 10_000, 100_000, 1_000_000)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sizes", type=int, nargs="+", default=list(DEFAULT_SIZES),
                        help="agent counts N to measure (default: %(default)s)")
    parser.add_argument("--agent-steps", type=float, default=4e6,
                        help="agent-steps to time per measurement (steps = this / N, "
                             "at least --min-steps; default: %(default)s)")
    parser.add_argument("--min-steps", type=int, default=3, help="fewest steps timed per N")
    parser.add_argument("--repeats", type=int, default=1,
                        help="time each figure this many times and keep the fastest "
                             "(default: %(default)s)")
    parser.add_argument("--threads", type=int, default=None,
                        help="numba threads (default: numba's default, all cores)")
    parser.add_argument("--skip", nargs="*", default=[], choices=["scripted", "parallel_env"],
                        help="measurements to leave out")
    parser.add_argument("--json", metavar="PATH", help="write the figures as JSON ('-': stdout)")
    parser.add_argument("--_child", type=int, help=argparse.SUPPRESS)


def _config(n: int) -> Any:
    from .config import SwarmConfig

    return SwarmConfig.preset("death+imperfect", n_agents=n, kind="uniform",
                              uniform_spacing=30.0, max_steps=10**9, track_coverage=False)


EPISODE_STEPS = 100
"""Timed steps between two (untimed) resets, so death thins the swarm by at most ~10 %."""


def _best_time(step, n_steps: int, repeats: int, reset=None) -> float:
    """The least wall time, over ``repeats`` tries, of ``n_steps`` calls of ``step``;
    each try after the first starts from a fresh episode (``reset``, untimed)."""
    times = []
    for k in range(repeats):
        if reset is not None and k:
            reset()
        times.append(_time_steps(step, n_steps, reset))
    return min(times)


def _time_steps(step, n_steps: int, reset=None) -> float:
    elapsed = 0.0
    done = 0
    while done < n_steps:
        if reset is not None and done:
            reset()
        chunk = min(EPISODE_STEPS, n_steps - done)
        start = time.perf_counter()
        for _ in range(chunk):
            step()
        elapsed += time.perf_counter() - start
        done += chunk
    return elapsed


def measure(n: int, agent_steps: float, min_steps: int, skip: list[str],
            repeats: int = 1) -> dict[str, Any]:
    """Run the measurements for one N in this process; returns the figures."""
    import numpy as np

    from .core import Swarm

    n_steps = max(min_steps, int(agent_steps // n))
    config = _config(n)
    rng = np.random.default_rng(0)
    swarm = Swarm(config)
    t0 = time.perf_counter()
    swarm.reset(seed=0)
    reset_s = time.perf_counter() - t0
    actions = rng.integers(0, 9, size=(8, n)).astype(np.int64)
    counter = iter(range(10**12))

    def world_step() -> None:
        swarm.step(actions[next(counter) % 8])

    world_step()  # warm-up (compilation)
    result: dict[str, Any] = {"n_agents": n, "steps": n_steps, "repeats": repeats,
                              "reset_s": reset_s}
    elapsed = _best_time(world_step, n_steps, repeats, reset=lambda: swarm.reset(seed=0))
    result["step_s"] = elapsed / n_steps
    result["swarm_step_agent_steps_per_s"] = n * n_steps / elapsed
    if "scripted" not in skip:
        result.update(_measure_scripted(swarm, n, n_steps, repeats))
    if "parallel_env" not in skip:
        result.update(_measure_parallel_env(config, n, n_steps, repeats))
    result["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return result


def _measure_scripted(swarm: Any, n: int, n_steps: int, repeats: int) -> dict[str, Any]:
    try:
        from baselines import paper_controller
    except ImportError:
        return {}
    policy = paper_controller(swarm.config)
    policy.reset(seed=0)
    obs = swarm.reset(seed=1)
    policy(obs)  # warm-up
    elapsed = _best_time(lambda: policy(obs), n_steps, repeats)
    return {"scripted_agent_steps_per_s": n * n_steps / elapsed}


def _measure_parallel_env(config: Any, n: int, n_steps: int, repeats: int) -> dict[str, Any]:
    try:
        from .pettingzoo_env import parallel_env
    except ImportError:
        return {}
    import numpy as np

    env = parallel_env(config)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    table = rng.integers(0, 9, size=(8, n))
    counter = iter(range(10**12))

    def round_trip() -> None:
        row = table[next(counter) % 8]
        env.step(dict(zip(env.agents, row[: len(env.agents)].tolist())))

    round_trip()
    elapsed = _best_time(round_trip, n_steps, repeats, reset=lambda: env.reset(seed=0))
    return {"parallel_env_agent_steps_per_s": n * n_steps / elapsed}


def _child_command(args: argparse.Namespace, n: int) -> list[str]:
    cmd = [sys.executable, "-m", "swarm_env.cli", "bench", "--_child", str(n),
           "--agent-steps", str(args.agent_steps), "--min-steps", str(args.min_steps),
           "--repeats", str(args.repeats)]
    if args.skip:
        cmd += ["--skip", *args.skip]
    return cmd


def _check_args(args: argparse.Namespace) -> str | None:
    """The first bad argument, as a message, or None."""
    import numba

    top = numba.config.NUMBA_NUM_THREADS
    if args.threads is not None and not 1 <= args.threads <= top:
        return f"--threads={args.threads} is invalid: allowed 1..{top}"
    bad = [n for n in args.sizes if n < 1]
    if bad:
        return f"--sizes {bad[0]} is invalid: allowed agent counts >= 1"
    if not args.agent_steps > 0:
        return f"--agent-steps={args.agent_steps} is invalid: allowed a number > 0"
    if args.min_steps < 1:
        return f"--min-steps={args.min_steps} is invalid: allowed an int >= 1"
    if args.repeats < 1:
        return f"--repeats={args.repeats} is invalid: allowed an int >= 1"
    return None


def run(args: argparse.Namespace) -> int:
    problem = _check_args(args)
    if problem:
        print(f"swarm bench: {problem}", file=sys.stderr)
        return 2
    if args._child is not None:
        print(json.dumps(measure(args._child, args.agent_steps, args.min_steps, args.skip,
                                 args.repeats)))
        return 0
    rows = []
    header = (f"{'N':>9} {'steps':>6} {'Swarm.step':>14} {'scripted':>14} {'ParallelEnv':>14}"
              f" {'s/step':>8} {'peak MiB':>9}")
    print("agent-steps per second (death + imperfect sensing, R = 100, ~1 agent / 900 sq in)")
    print(header)
    child_env = os.environ.copy()  # this process's own numba settings stay as they are
    if args.threads is not None:
        child_env["NUMBA_NUM_THREADS"] = str(args.threads)
    for n in args.sizes:
        proc = subprocess.run(_child_command(args, n), capture_output=True, text=True,
                              env=child_env, check=False)
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            return proc.returncode
        row = json.loads(proc.stdout.strip().splitlines()[-1])
        rows.append(row)

        def fmt(key: str, row: dict = row) -> str:
            return f"{row[key]:14,.0f}" if key in row else f"{'-':>14}"

        print(f"{n:>9,} {row['steps']:>6} {fmt('swarm_step_agent_steps_per_s')} "
              f"{fmt('scripted_agent_steps_per_s')} {fmt('parallel_env_agent_steps_per_s')} "
              f"{row['step_s']:8.4f} {row['peak_rss_mib']:9.0f}", flush=True)
    if args.json:
        text = json.dumps({"threads": args.threads, "repeats": args.repeats, "rows": rows},
                          indent=2)
        if args.json == "-":
            print(text)
        else:
            with open(args.json, "w") as handle:
                handle.write(text + "\n")
    return 0
