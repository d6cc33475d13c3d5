"""``swarm bench``: throughput of the world step, the scripted decision and the env round trip.

Scenario: each preset as it comes (``--presets``, default ``imperfect``) at N agents, so
at the preset's own density (the paper's runs: 350 agents per 400 x 400 inches, the drop
square scaled as 400 sqrt(N / 350)) with coverage tracking on, random actions; a second
column times the same world with ``track_coverage=False``, paired with a coverage-on one in
a process of their own (``measure_coverage_pair``: alternating chunks, so that the
machine's drift does not make coverage's share). Each (preset, N) runs in a fresh
subprocess so that its peak resident memory is its own; compilation is warmed up before
timing. The table's header names the CPU, the vector extensions numba compiles for
and the threads. ``--against magent2`` times MAgent2 in the same child, beside ours
(:mod:`swarm_env.bench_magent2`), and pairs each of our two figures with its MAgent2
counterpart, the two alternating chunks in a process of their own
(``measure_magent2_pair``): the ratio the speed targets name, free of the machine's drift.
Prints agent-steps per second; ``--json PATH`` (or ``-``) writes the same figures.
``--repeats K`` times every figure K times and keeps the fastest (the least disturbed by
whatever else the machine runs, as ``timeit`` does).
``--relative-to BASE`` adds each preset's step time over BASE's at the same N, the two
worlds alternating chunks in a process of their own (``measure_relative``), as the
coverage pair does.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

from . import bench_magent2
from .sensors import SENSING_PATHS, resolve_sensing_path, sensing_path

HELP = "Benchmark agent-steps/s of Swarm.step, the scripted decision and the ParallelEnv."

DEFAULT_SIZES = (350, 2_000, 10_000, 100_000, 1_000_000)
DEFAULT_PRESETS = ("imperfect",)
MEASUREMENTS = ("coverage_off", "scripted", "parallel_env")
"""What ``--skip`` can leave out (the step as the preset comes is always timed)."""
AGAINST = ("magent2",)

EPISODE_STEPS = 100
"""Timed steps between two (untimed) resets, so the swarm stays near its drop density."""
MIN_PAIR_ROUNDS = 24
"""Fewest chunks each stepper of a pair (``alternate``) runs. With 8 (before 2026-12-25)
the 100,000-agent pairs (8 chunks of 40 steps) read coverage's share as 19.9 and 17.0 % in
two bench runs on a 2-core Zen 3 (no AVX-512) with 2 threads, ``imperfect`` as it comes,
and 10.8, 9.3 % in pairs of 30 chunks of 10 steps there, minutes apart (the next bench run,
24 chunks of 10, read 18.8 %: a steadier median, not a steady machine)."""
CHUNKS_PER_MEASURE = 4
"""A pair's chunks are at most a quarter of ``measure``'s steps (at large N, where those are
few, more and shorter chunks make a steadier median)."""
PAIRED_KEYS = {"raw": "paired_x_magent2_raw", "parallel_env": "paired_x_battle_v4_env"}
"""The keys of ``measure_magent2_pair``'s figure, by what it pairs."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from .config import PRESETS

    parser.add_argument("--presets", nargs="+", default=list(DEFAULT_PRESETS), choices=PRESETS,
                        metavar="PRESET",
                        help=f"worlds to measure, as they come (default: %(default)s; any of "
                             f"{', '.join(PRESETS)})")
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
    parser.add_argument("--skip", nargs="*", default=[], choices=MEASUREMENTS,
                        help="measurements to leave out")
    parser.add_argument("--against", nargs="*", default=[], choices=AGAINST,
                        help="also time these engines beside ours, in the same process, "
                             "and pair each of our figures with theirs, alternating chunks "
                             "(magent2: install it with 'pip install --no-deps "
                             "magent2==0.3.4')")
    parser.add_argument("--sensing-path", nargs="+", default=["auto"], choices=SENSING_PATHS,
                        metavar="PATH",
                        help="the dense sensing kernel's steps to time, each in its own rows "
                             f"(any of {', '.join(SENSING_PATHS)}; default: auto, the "
                             "fastest this CPU runs; all give the same bits)")
    parser.add_argument("--relative-to", metavar="PRESET", choices=PRESETS, default=None,
                        help="also time each preset's step against this preset's at the same "
                             "N, the two worlds alternating chunks in a process of their own "
                             "(the median of the chunks' time ratios; e.g. perfect, the open "
                             "plane, for the missions)")
    parser.add_argument("--relative-size", metavar="N0", type=int, default=None,
                        help="also time each N's Swarm.step against N0's (the same preset), "
                             "the two swarms alternating chunks in a process of their own: "
                             "the speed at N over the speed at N0, the median of the chunks' "
                             "ratios (e.g. 2000, for N = 100,000 against 2,000)")
    parser.add_argument("--json", metavar="PATH", help="write the figures as JSON ('-': stdout)")
    parser.add_argument("--_child", nargs=2, metavar=("PRESET", "N"), help=argparse.SUPPRESS)
    parser.add_argument("--_child-relative", nargs=3, metavar=("PRESET", "N", "BASE"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--_child-coverage", nargs=2, metavar=("PRESET", "N"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--_child-pair", nargs=3, metavar=("PRESET", "N", "WHAT"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--_child-size", nargs=3, metavar=("PRESET", "N", "N0"),
                        help=argparse.SUPPRESS)


def bench_config(preset: str, n: int, track_coverage: bool | None = None) -> Any:
    """The world measured: ``preset`` as it comes at ``n`` agents (its density), with an
    episode long enough never to end while timed."""
    from .config import SwarmConfig

    overrides: dict[str, Any] = {"n_agents": n, "max_steps": 10**9}
    if track_coverage is not None:
        overrides["track_coverage"] = track_coverage
    return SwarmConfig.preset(preset, **overrides)


def _best_time(step: Callable[[], Any], n_steps: int, repeats: int,
               reset: Callable[[], Any] | None = None) -> float:
    """The least wall time, over ``repeats`` tries, of ``n_steps`` calls of ``step``;
    each try after the first starts from a fresh episode (``reset``, untimed)."""
    times = []
    for k in range(repeats):
        if reset is not None and k:
            reset()
        times.append(_time_steps(step, n_steps, reset))
    return min(times)


def _time_steps(step: Callable[[], Any], n_steps: int,
                reset: Callable[[], Any] | None = None) -> float:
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


def world_stepper(config: Any, n: int, swarm_class: type | None = None
                  ) -> tuple[Callable[[], int], Callable[[], Any], Any]:
    """(step, reset, swarm) of ``Swarm.step`` with random actions, reset to seed 0: ``step()``
    returns the agents stepped (n). ``swarm_class``: another version's ``Swarm``
    (``bench_versions``), default this one's."""
    import numpy as np

    from .core import Swarm

    swarm = (swarm_class or Swarm)(config)
    actions = np.random.default_rng(0).integers(0, 9, size=(8, n)).astype(np.int64)
    counter = iter(range(10**12))

    def step() -> int:
        swarm.step(actions[next(counter) % 8])
        return n

    return step, lambda: swarm.reset(seed=0), swarm


def env_round_trip(config: Any, n: int) -> tuple[Callable[[], int], Callable[[], Any]]:
    """(step, reset) of the ParallelEnv's dict round trip with random actions (the caller's
    action dict included), reset to seed 0: ``step()`` returns the agents stepped. Like an
    RL loop's ``obs, rewards, ... = env.step(actions)``, it holds the latest step's (or
    reset's) dicts until the next has returned, so the env's per-agent objects alternate
    two sets (``step_objects``), as they do for such a caller."""
    import numpy as np

    from .pettingzoo_env import parallel_env

    env = parallel_env(config)
    latest: list[Any] = [env.reset(seed=0)]
    table = np.random.default_rng(0).integers(0, 9, size=(8, n))
    counter = iter(range(10**12))

    def step() -> int:
        row = table[next(counter) % 8]
        agents = env.agents
        latest[0] = env.step(dict(zip(agents, row[: len(agents)].tolist())))
        return len(agents)

    def reset() -> None:
        latest[0] = env.reset(seed=0)

    return step, reset


def _time_world(config: Any, n: int, n_steps: int, repeats: int) -> tuple[float, float, Any]:
    """(seconds a step, reset seconds, the swarm) of ``Swarm.step`` with random actions."""
    step, reset, swarm = world_stepper(config, n)
    t0 = time.perf_counter()
    reset()
    reset_s = time.perf_counter() - t0
    step()  # warm-up (compilation)
    elapsed = _best_time(step, n_steps, repeats, reset=reset)
    return elapsed / n_steps, reset_s, swarm


def measure(preset: str, n: int, agent_steps: float, min_steps: int, skip: list[str],
            repeats: int = 1, against: list[str] | None = None) -> dict[str, Any]:
    """Run the measurements for one (preset, N) in this process; returns the figures."""
    n_steps = max(min_steps, int(agent_steps // n))
    config = bench_config(preset, n)
    step_s, reset_s, swarm = _time_world(config, n, n_steps, repeats)
    result: dict[str, Any] = {
        "preset": preset, "sensing_path": sensing_path(), "n_agents": n, "steps": n_steps,
        "repeats": repeats, "track_coverage": config.track_coverage, "side": config.dispersion.side,
        "reset_s": reset_s, "step_s": step_s, "swarm_step_agent_steps_per_s": n / step_s}
    if "scripted" not in skip:
        result.update(_measure_scripted(swarm, preset, n, n_steps, repeats))
    del swarm
    if "parallel_env" not in skip:
        result.update(_measure_parallel_env(config, n, n_steps, repeats))
    result["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    if "magent2" in (against or []):
        result.update(bench_magent2.measure(n, n_steps, repeats, skip))
    return result


def wants_coverage_pair(preset: str, n: int, skip: list[str]) -> bool:
    """Whether the coverage-off figures are measured for this (preset, N): asked for, and
    the world tracks coverage and can run without it."""
    config = bench_config(preset, n)
    return "coverage_off" not in skip and config.track_coverage and _can_turn_off_coverage(
        config)


def alternate(steps: Sequence[Callable[[], int]], resets: Sequence[Callable[[], Any] | None],
              chunk: int | Sequence[int], rounds: int,
              clock: Callable[[], float] = time.perf_counter) -> list[Any]:
    """Seconds per agent-step of each chunk, one (rounds,) array per stepper, of the
    steppers ``steps`` (each call one step, returning the agents it stepped) running
    ``chunk`` steps each (or ``chunk[w]`` for stepper w) in turn, ``rounds`` times (in the
    order 0, 1, 1, 0, 0, 1, ...). A stepper with a reset starts a fresh episode (untimed)
    before a chunk that would take it past ``EPISODE_STEPS`` steps since the last. The
    machine's drift then moves every stepper alike, so ratios of their chunks' times are
    free of it."""
    import numpy as np

    chunks = [chunk] * len(steps) if isinstance(chunk, int) else list(chunk)
    seconds: list[list[float]] = [[] for _ in steps]
    since_reset = [0] * len(steps)
    order = list(range(len(steps)))
    for r in range(rounds):
        for w in (order if r % 2 == 0 else order[::-1]):
            chunk = chunks[w]
            reset = resets[w]
            if reset is not None and since_reset[w] + chunk > EPISODE_STEPS:
                reset()
                since_reset[w] = 0
            step = steps[w]
            start = clock()
            stepped = sum(step() for _ in range(chunk))
            seconds[w].append((clock() - start) / max(stepped, 1))
            since_reset[w] += chunk
    return [np.array(times) for times in seconds]


def _pair_rounds(n: int, agent_steps: float, min_steps: int, repeats: int) -> tuple[int, int]:
    """(chunk steps, rounds) of a pair at n agents: ``repeats`` times the steps of
    ``measure``, in chunks of up to ``EPISODE_STEPS`` and up to 1 / ``CHUNKS_PER_MEASURE``
    of those steps (at least one), at least ``MIN_PAIR_ROUNDS`` each."""
    n_steps = max(min_steps, int(agent_steps // n))
    chunk = max(1, min(EPISODE_STEPS, n_steps // CHUNKS_PER_MEASURE))
    return chunk, max(MIN_PAIR_ROUNDS, repeats * n_steps // chunk)


def _alternating_chunks(configs: list[Any], n: int, agent_steps: float, min_steps: int,
                        repeats: int) -> tuple[list[Any], int, int]:
    """(per-step seconds of each chunk, one (rounds,) array per world; rounds; chunk steps)
    of the worlds ``configs`` (at n agents) stepping in turn (``alternate``), each from a
    fresh episode every ``EPISODE_STEPS`` steps, as in ``measure``."""
    chunk, rounds = _pair_rounds(n, agent_steps, min_steps, repeats)
    steps, resets = _ready_worlds([(config, n) for config in configs])
    seconds = alternate(steps, resets, chunk, rounds)
    return [times * n for times in seconds], rounds, chunk


def _ready_worlds(worlds: list[tuple[Any, int]]) -> tuple[list[Callable[[], int]],
                                                         list[Callable[[], Any]]]:
    """(steps, resets) of ``world_stepper`` for each (config, n), each reset and stepped
    once (compilation) before any is timed."""
    steppers = [world_stepper(config, n) for config, n in worlds]
    for step, reset, _ in steppers:
        reset()
        step()  # warm-up (compilation)
    return [w[0] for w in steppers], [w[1] for w in steppers]


def measure_magent2_pair(preset: str, n: int, what: str, agent_steps: float, min_steps: int,
                         repeats: int = 1) -> dict[str, Any]:
    """Our speed over MAgent2's, the two stepping in turn in this process (``alternate``):
    ``what`` "raw" pairs ``Swarm.step`` with its raw GridWorld, "parallel_env" our
    ParallelEnv round trip with its battle_v4 env (``bench_magent2``). The figure is the
    median over rounds of their seconds per agent-step over ours."""
    import numpy as np

    chunk, rounds = _pair_rounds(n, agent_steps, min_steps, repeats)
    config = bench_config(preset, n)
    if what == "raw":
        ours, reset, _ = world_stepper(config, n)
        theirs, _ = bench_magent2.raw_step(n)
    else:
        ours, reset = env_round_trip(config, n)
        theirs, _, _ = bench_magent2.parallel_env_step(n)
    reset()
    ours()  # warm-up (compilation)
    theirs()
    mine, other = alternate([ours, theirs], [reset, None], chunk, rounds)
    key = PAIRED_KEYS[what]
    return {key: float(np.median(other / mine)), f"{key}_chunks": int(rounds),
            f"{key}_chunk_steps": int(chunk)}


def measure_coverage_pair(preset: str, n: int, agent_steps: float, min_steps: int,
                          repeats: int = 1) -> dict[str, Any]:
    """Coverage's share of a step, in one process: a coverage-on and a coverage-off swarm
    of the same world alternate chunks (``_alternating_chunks``).

    The share is 1 - 1 / the median of the chunks' on / off time ratios (the table's
    coverage-off column is ``Swarm.step``'s figure without it: ``with_coverage_off``); the
    pair's own median rates are kept too. Two swarms are held, so this runs in a process
    of its own (the main one's peak memory holds one)."""
    import numpy as np

    (on, off), rounds, chunk = _alternating_chunks(
        [bench_config(preset, n, track_coverage=on) for on in (True, False)], n, agent_steps,
        min_steps, repeats)
    return {"coverage_share": 1.0 - 1.0 / float(np.median(on / off)),
            "coverage_pair_on_agent_steps_per_s": n / float(np.median(on)),
            "coverage_pair_off_agent_steps_per_s": n / float(np.median(off)),
            "coverage_pair_chunks": int(rounds), "coverage_pair_chunk_steps": int(chunk)}


def measure_relative(preset: str, n: int, base: str, agent_steps: float, min_steps: int,
                     repeats: int = 1) -> dict[str, Any]:
    """``preset``'s step time over ``base``'s at the same N, both as they come, alternating
    chunks in one process (``_alternating_chunks``): the median of the chunks' ratios."""
    import numpy as np

    (mine, theirs), rounds, chunk = _alternating_chunks(
        [bench_config(preset, n), bench_config(base, n)], n, agent_steps, min_steps, repeats)
    return {"relative_to": base, "step_ratio": float(np.median(mine / theirs)),
            "relative_chunks": int(rounds), "relative_chunk_steps": int(chunk)}


def measure_size_pair(preset: str, n: int, n0: int, agent_steps: float, min_steps: int,
                      repeats: int = 1) -> dict[str, Any]:
    """``Swarm.step``'s speed at n agents over its speed at n0 (the same preset, each as it
    comes), the two swarms alternating chunks in this process (``alternate``; each its own
    chunk of ``_pair_rounds`` steps): the median over rounds of their agent-step time at
    n0 over at n."""
    import numpy as np

    (chunk, rounds), (chunk0, rounds0) = (_pair_rounds(size, agent_steps, min_steps, repeats)
                                          for size in (n, n0))
    rounds = max(rounds, rounds0)
    steps, resets = _ready_worlds([(bench_config(preset, size), size) for size in (n, n0)])
    at_n, at_n0 = alternate(steps, resets, [chunk, chunk0], rounds)
    return {"relative_size": n0, "size_ratio": float(np.median(at_n0 / at_n)),
            "size_chunks": int(rounds), "size_chunk_steps": [int(chunk), int(chunk0)]}


def with_coverage_off(row: dict[str, Any]) -> dict[str, Any]:
    """The row with its coverage-off column: ``Swarm.step``'s figure without coverage's
    share (the pair's own rates ran at another moment, and the machine drifts)."""
    if "coverage_share" in row and "swarm_step_agent_steps_per_s" in row:
        row["coverage_off_agent_steps_per_s"] = (row["swarm_step_agent_steps_per_s"]
                                                 / (1.0 - row["coverage_share"]))
    return row


def _can_turn_off_coverage(config: Any) -> bool:
    """Whether the world runs without coverage (``mapping``'s metric needs the swept area)."""
    try:
        config.replace(track_coverage=False)
    except ValueError:
        return False
    return True


def _measure_scripted(swarm: Any, preset: str, n: int, n_steps: int, repeats: int) -> dict[str, Any]:
    try:
        from baselines.mission_baselines import baseline_for
    except ImportError:
        return {}
    policy = baseline_for(swarm.config, preset)
    policy.reset(seed=0)
    obs = swarm.reset(seed=1)
    policy(obs)  # warm-up
    elapsed = _best_time(lambda: policy(obs), n_steps, repeats)
    return {"scripted_agent_steps_per_s": n * n_steps / elapsed}


def _measure_parallel_env(config: Any, n: int, n_steps: int, repeats: int) -> dict[str, Any]:
    try:
        step, reset = env_round_trip(config, n)
    except ImportError:
        return {}
    step()  # warm-up
    elapsed = _best_time(step, n_steps, repeats, reset=reset)
    return {"parallel_env_agent_steps_per_s": n * n_steps / elapsed}


def _child_command(args: argparse.Namespace, preset: str, n: int,
                   kind: str = "main") -> list[str]:
    """The command of the child that measures (preset, n): ``measure`` (kind "main"),
    ``measure_coverage_pair`` ("coverage"), ``measure_relative`` ("relative"),
    ``measure_size_pair`` ("size") or ``measure_magent2_pair`` ("pair raw", "pair
    parallel_env")."""
    what = {"main": ["--_child", preset, str(n)],
            "coverage": ["--_child-coverage", preset, str(n)],
            "relative": ["--_child-relative", preset, str(n), str(args.relative_to)],
            "size": ["--_child-size", preset, str(n), str(args.relative_size)],
            "pair raw": ["--_child-pair", preset, str(n), "raw"],
            "pair parallel_env": ["--_child-pair", preset, str(n), "parallel_env"]}[kind]
    cmd = [sys.executable, "-m", "swarm_env.cli", "bench", *what,
           "--agent-steps", str(args.agent_steps), "--min-steps", str(args.min_steps),
           "--repeats", str(args.repeats)]
    if args.skip:
        cmd += ["--skip", *args.skip]
    if args.against:
        cmd += ["--against", *args.against]
    return cmd


def _check_args(args: argparse.Namespace) -> str | None:
    """The first bad argument, as a message, or None."""
    import numba

    top = numba.config.NUMBA_NUM_THREADS
    if args.threads is not None and not 1 <= args.threads <= top:
        return f"--threads={args.threads} is invalid: allowed 1..{top}"
    for n in [*args.sizes, *([args.relative_size] if args.relative_size is not None else [])]:
        # each world measured must be one the config takes
        for preset in [*args.presets, *([args.relative_to] if args.relative_to else [])]:
            try:
                bench_config(preset, n)
            except ValueError as err:
                option = "--sizes" if n in args.sizes else "--relative-size"
                return f"{option} {n} is invalid: {err}"
    for path in args.sensing_path:
        try:
            resolve_sensing_path(path)
        except ValueError as err:
            return f"--sensing-path {path}: {err}"
    if not args.agent_steps > 0:
        return f"--agent-steps={args.agent_steps} is invalid: allowed a number > 0"
    if args.min_steps < 1:
        return f"--min-steps={args.min_steps} is invalid: allowed an int >= 1"
    if args.repeats < 1:
        return f"--repeats={args.repeats} is invalid: allowed an int >= 1"
    if "magent2" in args.against and not bench_magent2.available():
        return ("--against magent2: MAgent2 is not installed (install it beside the "
                f"project with '{bench_magent2.INSTALL}')")
    return json_path_error(args.json)


def json_path_error(path: str | None) -> str | None:
    """Why ``--json PATH`` could not be written (checked before anything is measured), or
    None (None and '-' pass)."""
    if path not in (None, "-"):
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder) or not os.access(folder, os.W_OK) or os.path.isdir(path):
            return (f"--json {path!r} is invalid: allowed a file in an existing folder "
                    "this user can write, or '-' for stdout")
    return None


def write_json(document: Any, path: str) -> None:
    """``document`` as indented JSON to ``path`` ('-': stdout), a newline after it."""
    text = json.dumps(document, indent=2)
    if path == "-":
        print(text)
    else:
        with open(path, "w") as handle:
            handle.write(text + "\n")


COLUMNS: tuple[tuple[str, str], ...] = (
    ("swarm_step_agent_steps_per_s", "Swarm.step"),
    ("coverage_off_agent_steps_per_s", "coverage off"),
    ("scripted_agent_steps_per_s", "scripted"),
    ("parallel_env_agent_steps_per_s", "ParallelEnv"),
    ("magent2_raw_agent_steps_per_s", "MAgent2 raw"),
    ("magent2_parallel_env_agent_steps_per_s", "battle_v4 env"),
)
"""The table's agent-steps/s columns (key, heading); MAgent2's only with --against."""
PAIRED_TITLES = {"raw": "x raw, paired", "parallel_env": "x env, paired"}
"""The headings of the paired ratios to MAgent2 (``measure_magent2_pair``), by what."""


def _columns(args: argparse.Namespace) -> list[tuple[str, str]]:
    return [(key, title) for key, title in COLUMNS
            if not key.startswith("magent2") or "magent2" in args.against]


def _paired(args: argparse.Namespace) -> list[str]:
    """What is paired with MAgent2 (``measure_magent2_pair``'s ``what``): each of our
    figures that is timed, with --against magent2."""
    if "magent2" not in args.against:
        return []
    return ["raw"] + ([] if "parallel_env" in args.skip else ["parallel_env"])


def _ratio_columns(args: argparse.Namespace) -> list[tuple[str, str]]:
    """(key, heading) of the ratio columns: MAgent2's pairs, then ``--relative-to``, then
    ``--relative-size``."""
    columns = [(PAIRED_KEYS[what], PAIRED_TITLES[what]) for what in _paired(args)]
    if args.relative_to is not None:
        columns.append(("step_ratio", f"x {args.relative_to}"))
    if args.relative_size is not None:
        columns.append(("size_ratio", f"x {args.relative_size:,} speed"))
    return columns


def _row_text(row: dict[str, Any], columns: list[tuple[str, str]],
              ratios: list[tuple[str, str]]) -> str:
    cells = [f"{row[key]:14,.0f}" if key in row else f"{'-':>14}" for key, _ in columns]
    cells += [f"{row[key]:>13.3f}" if key in row else f"{'-':>13}" for key, _ in ratios]
    return (f"{row['preset']:>16} {row['sensing_path']:>7} {row['n_agents']:>9,} "
            f"{row['steps']:>6} {' '.join(cells)} "
            f"{row['step_s']:8.4f} {row['peak_rss_mib']:9.0f}")


def run(args: argparse.Namespace) -> int:
    problem = _check_args(args)
    if problem:
        print(f"swarm bench: {problem}", file=sys.stderr)
        return 2
    if args._child is not None:
        preset, n = args._child[0], int(args._child[1])
        print(json.dumps(measure(preset, n, args.agent_steps, args.min_steps, args.skip,
                                 args.repeats, args.against)))
        return 0
    if args._child_coverage is not None:
        preset, n = args._child_coverage[0], int(args._child_coverage[1])
        print(json.dumps(measure_coverage_pair(preset, n, args.agent_steps, args.min_steps,
                                               args.repeats)))
        return 0
    if args._child_pair is not None:
        preset, n, what = args._child_pair[0], int(args._child_pair[1]), args._child_pair[2]
        print(json.dumps(measure_magent2_pair(preset, n, what, args.agent_steps,
                                              args.min_steps, args.repeats)))
        return 0
    if args._child_size is not None:
        preset, n, n0 = args._child_size[0], int(args._child_size[1]), int(args._child_size[2])
        print(json.dumps(measure_size_pair(preset, n, n0, args.agent_steps, args.min_steps,
                                           args.repeats)))
        return 0
    if args._child_relative is not None:
        preset, n, base = args._child_relative[0], int(args._child_relative[1]), \
            args._child_relative[2]
        print(json.dumps(measure_relative(preset, n, base, args.agent_steps, args.min_steps,
                                          args.repeats)))
        return 0
    from . import machine

    description = machine.describe(args.threads)
    columns = _columns(args)
    ratios = _ratio_columns(args)
    print(f"agent-steps per second, random actions, each preset as it comes at its own "
          f"density (coverage on), on {machine.summary(description)}")
    titles = [f"{title:>14}" for _, title in columns] + [f"{title:>13}" for _, title in ratios]
    print(f"{'preset':>16} {'sensing':>7} {'N':>9} {'steps':>6} " + " ".join(titles)
          + f" {'s/step':>8} {'peak MiB':>9}")
    child_env = os.environ.copy()  # this process's own numba settings stay as they are
    if args.threads is not None:
        child_env["NUMBA_NUM_THREADS"] = str(args.threads)
        child_env["OMP_NUM_THREADS"] = str(args.threads)  # MAgent2's threads, the same
    rows = []
    for path, preset, n in ((p, s, n) for p in args.sensing_path for s in args.presets
                            for n in args.sizes):
        row: dict[str, Any] = {}
        kinds = ["main"]
        if wants_coverage_pair(preset, n, args.skip):
            kinds.append("coverage")
        if args.relative_to not in (None, preset):
            kinds.append("relative")
        if args.relative_size not in (None, n):
            kinds.append("size")
        # each pair with MAgent2 in a child of its own, which may fail alone (MAgent2 can crash)
        for kind in kinds + [f"pair {what}" for what in _paired(args)]:
            proc = subprocess.run(_child_command(args, preset, n, kind), capture_output=True,
                                  text=True, env={**child_env, "SWARM_SENSING_PATH": path},
                                  check=False)
            if proc.returncode != 0 and kind.startswith("pair"):  # MAgent2 crashed: noted
                row.setdefault("magent2_errors", []).append(bench_magent2.failure(
                    f"the {kind} with MAgent2 at {n} agents", proc))
                continue
            if proc.returncode != 0:
                print(proc.stderr, file=sys.stderr)
                return proc.returncode
            row.update(json.loads(proc.stdout.strip().splitlines()[-1]))
        rows.append(with_coverage_off(row))
        print(_row_text(row, columns, ratios), flush=True)
        for error in row.get("magent2_errors", []):
            print(f"  ({error})", flush=True)
    if args.json:
        write_json({"machine": description, "threads": args.threads,
                    "repeats": args.repeats, "rows": rows}, args.json)
    return 0
