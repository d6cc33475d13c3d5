"""``swarm bench-versions``: ``Swarm.step`` of one commit against another's, in one process.

On a machine whose speed drifts (this project's shared VM read the same kernel call 1.8 x
apart within minutes), two runs of ``swarm bench`` cannot tell a 5 % change; two versions
stepping in turn in one process can: their chunks alternate (``bench.alternate``), so the
drift moves both alike and the ratio of each round's times is free of it.

``--base REV`` (and ``--head REV``; default: the ``swarm_env`` imported, the working tree in
an editable install) name commits of this checkout. Each is taken out of git once
(``git archive``) into a cache folder (``SWARM_VERSIONS_CACHE``, default
``~/.cache/swarm_env/versions``) as a package of its own name, ``swarm_env_<12 hex
digits>``, with its absolute imports of ``swarm_env`` rewritten to that name, so the two
versions share no module and each keeps its numba cache beside its sources. Both build
``SwarmConfig.preset(preset, n_agents=N, max_steps=10**9)`` as it comes (coverage on),
reset to seed 0 and step the random actions ``swarm bench`` steps; their first steps'
observations and rewards are compared bit for bit (``same_bits``; a change meant only for
speed keeps them). Figures: each version's seconds a step (the median chunk) and head's
time over base's, the median of the rounds' ratios with its quartiles.
"""

from __future__ import annotations

import argparse
import importlib
import io
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

HELP = "Time Swarm.step of two commits (or a commit and the working tree) in one process."

PACKAGE = "swarm_env"
CACHE_ENV = "SWARM_VERSIONS_CACHE"
"""Environment variable naming the folder the taken-out versions are kept in."""
BITS_STEPS = 3
"""Steps after ``reset(seed=0)`` whose outputs the two versions must share for same_bits."""
_IMPORT = re.compile(rf"\b{PACKAGE}\b")
"""``swarm_env`` as a package name (``swarm_env.x``, ``import swarm_env``, ``"swarm_env"``),
not as the start of another name (``swarm_env_base``)."""


def project_root() -> Path:
    """The git checkout that holds the imported ``swarm_env`` (ValueError when it is not one:
    an installed copy has no history to take versions from)."""
    folder = Path(__file__).resolve().parent.parent
    try:
        top = subprocess.run(["git", "-C", str(folder), "rev-parse", "--show-toplevel"],
                             capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError) as err:
        raise ValueError(f"swarm_env at {folder} is not in a git checkout (git: {err}); "
                         "bench-versions takes its versions from the project's history") from err
    if Path(top).resolve() != folder:  # an installed copy inside some other checkout
        raise ValueError(f"swarm_env at {folder} is not at the top of the git checkout {top}; "
                         "bench-versions takes its versions from the project's history")
    return Path(top)


def resolve_commit(rev: str, root: Path, option: str = "--base") -> str:
    """The 40-hex-digit commit ``rev`` names in the checkout at ``root`` (ValueError naming
    ``option`` when it names none)."""
    result = subprocess.run(["git", "-C", str(root), "rev-parse", "--verify", "--quiet",
                             f"{rev}^{{commit}}"], check=False, capture_output=True,
                            text=True)
    if result.returncode != 0 or not rev or rev.startswith("-"):
        raise ValueError(f"{option} {rev!r} is invalid: allowed a commit of the checkout at "
                         f"{root} (a hash, a branch, a tag or HEAD~k)")
    return result.stdout.strip()


def version_name(commit: str) -> str:
    """The package name a taken-out commit is imported under."""
    return f"{PACKAGE}_{commit[:12]}"


def rewrite_imports(text: str, name: str) -> str:
    """``text`` (a module's source) with the package ``swarm_env`` renamed ``name``."""
    return _IMPORT.sub(name, text)


def cache_folder() -> Path:
    """Where taken-out versions are kept (``SWARM_VERSIONS_CACHE`` or the user's cache)."""
    configured = os.environ.get(CACHE_ENV)
    if configured:
        return Path(configured)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / PACKAGE / "versions"


def take_out(commit: str, root: Path, cache: Path | None = None) -> Path:
    """The folder (to put on ``sys.path``) holding ``commit``'s ``swarm_env`` as the package
    ``version_name(commit)``: taken out of git the first time (into a temporary folder, then
    renamed, so a half-written copy is never used), reused after."""
    cache = cache_folder() if cache is None else cache
    name = version_name(commit)
    folder = cache / commit
    if (folder / name / "__init__.py").is_file():
        return folder
    archive = subprocess.run(["git", "-C", str(root), "archive", "--format=tar", commit,
                              PACKAGE], capture_output=True, check=False)
    if archive.returncode != 0:
        raise ValueError(f"commit {commit[:12]} has no {PACKAGE} package to time "
                         f"(git archive: {archive.stderr.decode(errors='replace').strip()})")
    cache.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{commit[:12]}-", dir=cache))
    try:
        with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
            if hasattr(tarfile, "data_filter"):  # Python 3.10.12+, 3.11.4+
                tar.extractall(staging, filter="data")
            else:  # an archive of this checkout's own history
                tar.extractall(staging)
        (staging / PACKAGE).rename(staging / name)
        for path in (staging / name).rglob("*.py"):
            path.write_text(rewrite_imports(path.read_text(), name))
        try:
            staging.rename(folder)
        except OSError:  # another process took it out first
            if not (folder / name / "__init__.py").is_file():
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return folder


def import_version(folder: Path, name: str) -> ModuleType:
    """Import the package ``name`` from ``folder`` (put first on ``sys.path``)."""
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
    return importlib.import_module(name)


def stepper(package: ModuleType, preset: str, n: int
            ) -> tuple[Callable[[], int], Callable[[], Any], Any]:
    """(step, reset, swarm) of ``package``'s ``Swarm`` on ``preset`` as it comes at ``n``
    agents, stepping ``swarm bench``'s random actions (``bench.world_stepper``): ``step()``
    returns n."""
    from .bench import world_stepper

    config = package.SwarmConfig.preset(preset, n_agents=n, max_steps=10**9)
    return world_stepper(config, n, package.Swarm)


def same_bits(swarms: tuple[Any, Any], n: int, steps: int = BITS_STEPS) -> bool:
    """Whether the two swarms, reset to seed 0 and given the same random actions, return the
    same observations, rewards and flags, bit for bit, for ``steps`` steps."""
    actions = np.random.default_rng(0).integers(0, 9, size=(8, n)).astype(np.int64)
    first, second = swarms
    same = np.array_equal(first.reset(seed=0)[0].view(np.uint32),
                          second.reset(seed=0)[0].view(np.uint32))
    for t in range(steps):
        a = first.step(actions[t % 8])
        b = second.step(actions[t % 8])
        same &= all(np.array_equal(np.asarray(x).view(np.uint8), np.asarray(y).view(np.uint8))
                    for x, y in zip(a[:4], b[:4]))
    return bool(same)


def compare(base: ModuleType, head: ModuleType, preset: str, n: int, rounds: int,
            chunk: int) -> dict[str, Any]:
    """Head's ``Swarm.step`` against base's at ``n`` agents: ``rounds`` rounds of ``chunk``
    steps each, in turn (``bench.alternate``), after a warm-up step of each."""
    from .bench import alternate

    steps, resets, swarms = [], [], []
    for package in (base, head):
        step, reset, swarm = stepper(package, preset, n)
        steps.append(step)
        resets.append(reset)
        swarms.append(swarm)
    bits = same_bits((swarms[0], swarms[1]), n)
    for step, reset in zip(steps, resets):
        reset()
        step()  # warm-up (compilation)
    base_s, head_s = (times * n for times in alternate(steps, resets, chunk, rounds))
    ratios = head_s / base_s
    return {"preset": preset, "n_agents": n, "rounds": rounds, "chunk_steps": chunk,
            "same_bits": bits, "base_s_per_step": float(np.median(base_s)),
            "head_s_per_step": float(np.median(head_s)),
            "head_over_base": float(np.median(ratios)),
            "quartiles": [float(np.quantile(ratios, 0.25)), float(np.quantile(ratios, 0.75))]}


def chunk_steps(n: int, agent_steps: float, rounds: int) -> int:
    """Steps a chunk: ``agent_steps`` a version over ``rounds`` chunks, 1 to
    ``bench.EPISODE_STEPS``."""
    from .bench import EPISODE_STEPS

    return int(max(1, min(EPISODE_STEPS, agent_steps // (n * rounds))))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from .config import PRESETS

    parser.add_argument("--base", required=True, metavar="REV",
                        help="the commit timed against (a hash, branch, tag, HEAD~k)")
    parser.add_argument("--head", default=None, metavar="REV",
                        help="the commit timed (default: the swarm_env imported, the working "
                             "tree in an editable install)")
    parser.add_argument("--presets", nargs="+", default=["imperfect"], choices=PRESETS,
                        metavar="PRESET", help="worlds, as they come (default: %(default)s)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[2000],
                        help="agent counts N (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=21,
                        help="alternating rounds (default: %(default)s; the median is kept)")
    parser.add_argument("--agent-steps", type=float, default=4e6,
                        help="agent-steps each version steps over the rounds (default: "
                             "%(default)s; a chunk is this / (N rounds) steps, 1 to 100)")
    parser.add_argument("--threads", type=int, default=None,
                        help="numba threads (default: numba's default, all cores)")
    parser.add_argument("--json", metavar="PATH", help="also write the figures (- for stdout)")


def _check_args(args: argparse.Namespace) -> str | None:
    """The first bad argument, as a message, or None."""
    import numba

    from .bench import json_path_error

    top = numba.config.NUMBA_NUM_THREADS
    if args.threads is not None and not 1 <= args.threads <= top:
        return f"--threads={args.threads} is invalid: allowed 1..{top}"
    if min(args.sizes) < 1:
        return f"--sizes {min(args.sizes)} is invalid: allowed ints >= 1"
    if args.rounds < 1:
        return f"--rounds={args.rounds} is invalid: allowed an int >= 1"
    if not args.agent_steps > 0:
        return f"--agent-steps={args.agent_steps} is invalid: allowed a number > 0"
    return json_path_error(args.json)


def _load(rev: str | None, root: Path, option: str) -> tuple[ModuleType, str]:
    """(package, label) of ``rev`` (None: the imported ``swarm_env``)."""
    if rev is None:
        described = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty"],
                                   check=False, capture_output=True, text=True).stdout.strip()
        return importlib.import_module(PACKAGE), f"working tree ({described or 'unknown'})"
    commit = resolve_commit(rev, root, option)
    name = version_name(commit)
    return import_version(take_out(commit, root), name), f"{commit[:12]} ({rev})"


def run(args: argparse.Namespace) -> int:
    from . import machine
    from .bench import write_json

    problem = _check_args(args)
    if problem:
        print(problem, file=sys.stderr)
        return 2
    try:
        root = project_root()
        base, base_label = _load(args.base, root, "--base")
        head, head_label = _load(args.head, root, "--head")
    except ValueError as err:
        print(err, file=sys.stderr)
        return 2
    if args.threads is not None:
        import numba

        numba.set_num_threads(args.threads)
    description = machine.describe(args.threads)
    print(f"Swarm.step, head {head_label} against base {base_label}, alternating in one "
          f"process on {machine.summary(description)}")
    print(f"{'preset':<12}{'N':>11}{'base s/step':>13}{'head s/step':>13}{'head/base':>11}"
          f"{'quartiles':>15}{'rounds':>8}  same bits")
    rows = []
    for preset in args.presets:
        for n in args.sizes:
            try:
                row = compare(base, head, preset, n, args.rounds,
                              chunk_steps(n, args.agent_steps, args.rounds))
            except (ValueError, TypeError, AttributeError) as err:  # a world one cannot build
                print(f"{preset} at N = {n}: {type(err).__name__}: {err}", file=sys.stderr)
                return 1
            rows.append(row)
            low, high = row["quartiles"]
            print(f"{preset:<12}{n:>11,}{row['base_s_per_step']:>13.5f}"
                  f"{row['head_s_per_step']:>13.5f}{row['head_over_base']:>11.3f}"
                  f"{f'{low:.3f}-{high:.3f}':>15}{row['rounds']:>8}  "
                  f"{'yes' if row['same_bits'] else 'NO'}")
    if args.json:
        write_json({"machine": description, "base": base_label, "head": head_label,
                    "rows": rows}, args.json)
    return 0
