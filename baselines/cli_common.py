"""Command-line pieces shared by ``swarm table1`` and ``swarm figures``.

The paper's four runs are ``SwarmConfig.preset(name)``; ``--n-agents``,
``--steps`` and any number of ``--set FIELD=VALUE`` change them. A VALUE is
read as a Python literal (``60``, ``2.5``, ``true``, ``none``, ``(800, 800)``)
and otherwise kept as text. The names in ``CONTROLLER_OPTIONS``
(``--set residual_decay=0.9``, ``--set angle_gain=0.5``) are not world fields:
they are split off and passed to the controller factory as keyword options.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import os
import sys
import tempfile
from collections.abc import Sequence
from typing import Any

from swarm_env.config import PAPER_RUNS, PRESETS, SwarmConfig, flat_field_names
from swarm_env.parallel import set_num_threads

_WORDS = {"true": True, "false": False, "none": None, "null": None}
_RESERVED = {"n_agents": "--n-agents", "max_steps": "--steps"}
CONTROLLER_OPTIONS: tuple[str, ...] = ("residual_decay", "angle_gain")
"""``--set`` names passed to the controller factory (``paper_controller(config, **options)``)
rather than to ``SwarmConfig``."""


def allowed_set_names() -> list[str]:
    """Every name ``--set`` accepts: the world's fields and the controller options, sorted."""
    world = set(flat_field_names()) | {f.name for f in dataclasses.fields(SwarmConfig)}
    return sorted((world - set(_RESERVED)) | set(CONTROLLER_OPTIONS))


def parse_value(text: str) -> Any:
    """A --set value: a Python literal (lists become tuples), true/false/none, else the text."""
    if text.strip().lower() in _WORDS:
        return _WORDS[text.strip().lower()]
    try:
        value = ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text
    return tuple(value) if isinstance(value, list) else value


def parse_sets(items: Sequence[str] | None,
               reserved: dict[str, str] | None = None) -> dict[str, Any]:
    """``["FIELD=VALUE", ...]`` -> {field: value}; ValueError on a malformed, reserved or
    unknown item (the message lists the allowed names, controller options included).
    ``reserved``: field -> the flag to use instead (default: ``--n-agents``, ``--steps``)."""
    reserved = _RESERVED if reserved is None else reserved
    allowed = allowed_set_names()
    out: dict[str, Any] = {}
    for item in items or ():
        name, sep, text = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not name:
            raise ValueError(f"--set {item!r} is invalid: allowed FIELD=VALUE with FIELD one of "
                             f"{allowed}")
        if name in reserved:
            raise ValueError(f"--set {name}=... is invalid: use {reserved[name]} instead")
        if name not in allowed:
            raise ValueError(f"unknown configuration field {name!r}: allowed {allowed}")
        out[name] = parse_value(text)
    return out


def split_sets(sets: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """{name: value} -> (world fields for SwarmConfig, controller options)."""
    world = {k: v for k, v in sets.items() if k not in CONTROLLER_OPTIONS}
    options = {k: v for k, v in sets.items() if k in CONTROLLER_OPTIONS}
    return world, options


def add_world_arguments(parser: argparse.ArgumentParser) -> None:
    """--configs, --n-agents, --steps, --set."""
    parser.add_argument("--configs", nargs="+", choices=PRESETS, default=list(PAPER_RUNS),
                        metavar="NAME", help=f"which runs or missions, any of {', '.join(PRESETS)}"
                                             f" (default the paper's four)")
    parser.add_argument("--n-agents", type=int, default=None,
                        help="agents per run (default: each preset's own, 350 for the paper's)")
    parser.add_argument("--steps", type=int, default=None,
                        help="steps per run (default: each preset's own, 500 for the paper's)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        dest="overrides",
                        help="change any other field of the presets, e.g. --set side=600 "
                             "--set mean_detection_range=60 (repeatable; names as in "
                             "SwarmConfig.replace), or a controller option: "
                             + ", ".join(f"{n}=..." for n in CONTROLLER_OPTIONS)
                             + " (residual_decay in [0, 1), angle_gain in [-1, 1])")
    parser.add_argument("--threads", type=int, default=None, metavar="N",
                        help="numba threads for the world's kernels (default: numba's own); "
                             "results do not depend on it, speed does (1 is fastest on a "
                             "busy machine)")


def set_threads(n: int | None) -> None:
    """Use ``n`` numba threads (None: leave as is); ValueError outside 1..the maximum."""
    if n is not None:
        set_num_threads(n)


def build_configs(args: argparse.Namespace) -> dict[str, SwarmConfig]:
    """Preset name -> its SwarmConfig with the command line's world changes (ValueError if
    bad); the controller options of ``--set`` are left out
    (see :func:`build_controller_options`).

    Also applies ``--threads``.
    """
    set_threads(args.threads)
    overrides, _ = split_sets(parse_sets(args.overrides))
    sizes = {k: v for k, v in (("n_agents", args.n_agents), ("max_steps", args.steps))
             if v is not None}
    return {name: SwarmConfig.preset(name, **sizes, **overrides) for name in args.configs}


def build_controller_options(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--set`` items named in ``CONTROLLER_OPTIONS``: {option: value} (ValueError if
    an item is malformed; the values are checked by the controller factory)."""
    return split_sets(parse_sets(args.overrides))[1]


def _probe_folder(folder: str) -> str | None:
    """Why no file can be created in the existing ``folder`` (None: one can): a file is
    created there and removed again."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as err:
        return err.strerror or str(err)
    return None


def check_output_path(path: str | None, flag: str = "--json", make_folder: bool = False
                      ) -> None:
    """ValueError unless ``path`` (a file to write; None or '-' pass) could be written: its
    folder exists and takes new files (``make_folder``: or can be made, its nearest
    existing ancestor taking new folders; nothing is made now), and it is not itself a
    folder nor a file that cannot be written. Call before running any episode."""
    if path is None or path == "-":
        return
    folder = os.path.dirname(os.path.abspath(path))
    if make_folder and not os.path.isdir(folder):
        ancestor = folder
        while not os.path.exists(ancestor):
            ancestor = os.path.dirname(ancestor)
        why = (_probe_folder(ancestor) if os.path.isdir(ancestor)
               else f"{ancestor!r} is a file")
        if why is not None:
            raise ValueError(f"{flag} {path!r} is invalid: its folder {folder!r} cannot be made "
                             f"({why}); allowed a path this user can write")
        return
    if not os.path.isdir(folder):
        raise ValueError(f"{flag} {path!r} is invalid: its folder {folder!r} does not exist "
                         f"(allowed a file in an existing folder, or '-' for stdout)")
    if os.path.isdir(path):
        raise ValueError(f"{flag} {path!r} is invalid: it is a folder (allowed a file path, "
                         f"or '-' for stdout)")
    why = _probe_folder(folder)
    if why is None and os.path.exists(path) and not os.access(path, os.W_OK):
        why = "the file exists and cannot be written"
    if why is not None:
        raise ValueError(f"{flag} {path!r} is invalid: it cannot be written ({why}); allowed "
                         "a file in a folder this user can write")


def check_output_folder(path: str | os.PathLike[str], flag: str = "--out") -> None:
    """Create the folder ``path`` (and its parents) if needed, and check that files can be
    created in it; ValueError naming ``flag`` otherwise. Call before running any episode."""
    path = os.fspath(path)
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"{flag} {path!r} is invalid: it is a file (allowed a folder)")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as err:
        raise ValueError(f"{flag} {path!r} is invalid: the folder cannot be made "
                         f"({err.strerror or err}); allowed a folder this user can write"
                         ) from err
    why = _probe_folder(path)
    if why is not None:
        raise ValueError(f"{flag} {path!r} is invalid: files cannot be written in it ({why}); "
                         "allowed a folder this user can write")


def add_seed_arguments(parser: argparse.ArgumentParser) -> None:
    """--seeds S ... | --n-seeds K (default 5)."""
    seeds = parser.add_mutually_exclusive_group()
    seeds.add_argument("--seeds", type=int, nargs="+", metavar="SEED",
                       help="the seeds to run, e.g. --seeds 0 1 2")
    seeds.add_argument("--n-seeds", type=int, default=5, metavar="K",
                       help="run seeds 0..K-1 (default 5; ignored when --seeds is given)")


def seeds_of(args: argparse.Namespace) -> list[int]:
    """The seeds ``--seeds`` / ``--n-seeds`` ask for; ValueError unless one or more ints >= 0."""
    seeds = list(args.seeds) if args.seeds is not None else list(range(args.n_seeds))
    if not seeds or any(s < 0 for s in seeds):
        raise ValueError(f"seeds={seeds} is invalid: allowed one or more ints >= 0 "
                         f"(--seeds 0 1 2, or --n-seeds K >= 1)")
    return seeds


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """--json PATH (the rows, for ``write_outputs``) and --quiet (no ``Progress``)."""
    parser.add_argument("--json", metavar="PATH",
                        help="also write the rows as JSON to PATH ('-': stdout, the table "
                             "then goes to stderr)")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def write_outputs(table: str, document: Any, json_path: str | None, indent: int = 2) -> None:
    """Print the table; write the JSON document to ``json_path`` ('-': stdout, the table then
    goes to stderr; None: nowhere)."""
    if json_path == "-":
        print(table, file=sys.stderr)
        json.dump(document, sys.stdout, indent=indent)
        print()
        return
    print(table)
    if json_path:
        with open(json_path, "w", encoding="utf-8") as handle:
            json.dump(document, handle, indent=indent)


def fail(command: str, err: Exception) -> int:
    """Report a bad argument on stderr; the exit status 2."""
    print(f"swarm {command}: error: {err}", file=sys.stderr)
    return 2


class Progress:
    """Progress of a sequence of runs on stderr: one line per finished run,
    updated in place while a run goes on when stderr is a terminal."""

    def __init__(self, total_runs: int, enabled: bool = True) -> None:
        self.total = total_runs
        self.enabled = enabled
        self.done = 0
        self.label = ""
        self.tty = sys.stderr.isatty()

    def start(self, label: str) -> None:
        self.label = label

    def step(self, t: int, max_steps: int) -> None:
        if self.enabled and self.tty and (t % 25 == 0 or t == max_steps):
            print(f"\r[{self.done + 1}/{self.total}] {self.label}: step {t}/{max_steps}",
                  end="", file=sys.stderr, flush=True)

    def finish(self, summary: str) -> None:
        self.done += 1
        if self.enabled:
            line = f"[{self.done}/{self.total}] {self.label}: {summary}"
            print(f"\r{line:<70}" if self.tty else line, file=sys.stderr, flush=True)
