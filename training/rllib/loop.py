"""The RLlib training loop: Ray up, PPO built from the recipe, a CSV row per iteration,
RLlib checkpoints in the run directory.

Run directory ``out``:

- ``progress.csv``: one row per iteration (:data:`CSV_COLUMNS`);
- ``checkpoint/``: the final RLlib checkpoint (``Algorithm.save_to_path``; the shared
  policy's RLModule is under ``learner_group/learner/rl_module/default_policy``), and
  ``checkpoints/iter_<n>/`` every ``checkpoint_every`` iterations; each holds
  :data:`RUN_FILE` (the world, the recipe, the agent-samples trained on), so a checkpoint
  is enough for ``swarm compare --policies rllib:PATH``;
- :data:`RUN_FILE` at the top as well.

Ray: ``address=None`` starts a local Ray (``ray.init()``, with at least one CPU per env
runner); ``"auto"`` joins the cluster this machine belongs to (``ray.init(address="auto")``,
after ``ray start --head`` / ``ray start --address=HEAD:6379``); any other string is passed
to ``ray.init(address=...)`` (e.g. ``ray://head:10001``). An already running Ray (a test's,
a notebook's) is used as it is.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarm_env.config import SwarmConfig, config_from_dict, config_to_dict

from .recipe import RllibRecipe, build_config

RUN_FILE = "swarm_run.json"
"""The metadata file of a run and of each of its checkpoints."""

FORMAT_VERSION = 1

CSV_COLUMNS: tuple[str, ...] = (
    "iteration", "env_steps", "env_steps_total", "agent_samples_per_s", "iteration_s",
    "episode_return_mean", "episode_len_mean", "episodes", "wall_s",
)
"""``progress.csv``: iteration (1..), agent-samples sampled this iteration and in all
(one env step = one robot's step), agent-samples per second of the whole iteration
(sampling and learning), its wall seconds, RLlib's mean return and length of the robots'
episodes that ended (a robot's episode: its life, or the swarm's episode), the number that
ended this iteration, seconds since training started."""


@dataclass(frozen=True)
class RllibResult:
    """What :func:`train` produced."""

    checkpoint: Path
    iterations: int
    env_steps: int
    """Agent-samples sampled in all."""
    seconds: float
    """Wall time of the training iterations."""
    rows: list[dict[str, float]]
    """The CSV rows."""

    @property
    def samples_per_second(self) -> float:
        return self.env_steps / self.seconds if self.seconds > 0 else float("nan")


def init_ray(address: str | None, num_env_runners: int = 0) -> None:
    """Connect to Ray (module docstring); no-op when Ray is already up."""
    import ray

    if ray.is_initialized():
        return
    if address is None:
        ray.init(num_cpus=max(os.cpu_count() or 1, num_env_runners),
                 include_dashboard=False)
    else:
        ray.init(address=address)


def run_metadata(config: SwarmConfig, recipe: RllibRecipe, seed: int | None,
                 env_steps: int, iterations: int) -> dict[str, Any]:
    """The :data:`RUN_FILE` content."""
    return {"format": FORMAT_VERSION, "engine": "rllib", "config": config_to_dict(config),
            "recipe": recipe.as_dict(), "seed": seed, "env_steps": int(env_steps),
            "iterations": int(iterations)}


def read_run(folder: str | Path) -> tuple[SwarmConfig, RllibRecipe, dict[str, Any]]:
    """(world, recipe, all metadata) of a checkpoint or run folder's :data:`RUN_FILE`
    (FileNotFoundError / ValueError naming the file)."""
    path = Path(folder) / RUN_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: allowed a run or checkpoint folder "
                                "written by 'swarm train-rllib'")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("format") != FORMAT_VERSION or data.get("engine") != "rllib":
            raise ValueError(f"format={data.get('format')!r}, engine={data.get('engine')!r}: "
                             f"allowed {FORMAT_VERSION}, 'rllib'")
        return config_from_dict(data["config"]), RllibRecipe.from_dict(data["recipe"]), data
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError,
            AttributeError) as err:
        raise ValueError(f"{path} is invalid: {type(err).__name__}: {err}") from err


def save_checkpoint(algo: Any, folder: str | Path, meta: dict[str, Any]) -> Path:
    """``algo``'s RLlib checkpoint in ``folder``, with ``meta`` as its :data:`RUN_FILE`."""
    folder = Path(folder)
    from training.atomic_files import write_text

    folder.mkdir(parents=True, exist_ok=True)
    algo.save_to_path(str(folder.resolve()))
    write_text(folder / RUN_FILE, json.dumps(meta, indent=2) + "\n")
    return folder


def _row(iteration: int, result: dict[str, Any], seconds: float, wall: float) -> dict[str, float]:
    runners = result.get("env_runners", {})
    steps = int(runners.get("num_env_steps_sampled", 0))

    def number(key: str) -> float:
        value = runners.get(key)  # a Python or numpy number; absent before any episode ended
        try:
            return float(value)
        except (TypeError, ValueError):
            return float("nan")

    return {"iteration": iteration, "env_steps": steps,
            "env_steps_total": int(result.get("num_env_steps_sampled_lifetime", 0)),
            "agent_samples_per_s": steps / seconds if seconds > 0 else float("nan"),
            "iteration_s": seconds, "episode_return_mean": number("episode_return_mean"),
            "episode_len_mean": number("episode_len_mean"),
            "episodes": int(runners.get("num_episodes", 0) or 0), "wall_s": wall}


def train(config: SwarmConfig, recipe: RllibRecipe, iterations: int, out_dir: str | Path,
          seed: int | None = 0, address: str | None = None, checkpoint_every: int = 0,
          verbose: bool = True) -> RllibResult:
    """Train ``iterations`` PPO iterations into ``out_dir`` (module docstring)."""
    import numba
    import torch

    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise ValueError(f"--iterations={iterations!r} is invalid: allowed an int >= 1")
    if (isinstance(checkpoint_every, bool) or not isinstance(checkpoint_every, int)
            or checkpoint_every < 0):
        raise ValueError(f"--checkpoint-every={checkpoint_every!r} is invalid: allowed an "
                         "int >= 0 (0: final checkpoint only)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(recipe.threads)
    numba.set_num_threads(min(recipe.threads, numba.config.NUMBA_NUM_THREADS))
    init_ray(address, recipe.num_env_runners)
    algo = build_config(config, recipe, seed).build_algo()
    rows: list[dict[str, float]] = []
    total = 0
    start = time.perf_counter()
    try:
        from training.atomic_files import write_text

        write_text(out / RUN_FILE, json.dumps(run_metadata(config, recipe, seed, 0, 0),
                                              indent=2) + "\n")
        with open(out / "progress.csv", "w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=CSV_COLUMNS)
            writer.writeheader()
            for i in range(1, iterations + 1):
                t0 = time.perf_counter()
                result = algo.train()
                now = time.perf_counter()
                row = _row(i, result, now - t0, now - start)
                total = int(row["env_steps_total"]) or total + int(row["env_steps"])
                rows.append(row)
                writer.writerow(row)
                handle.flush()
                if verbose:
                    print(f"iter {i:4d}  samples {total:>10,d}  "
                          f"{row['agent_samples_per_s']:>9,.0f} samples/s  return "
                          f"{row['episode_return_mean']:8.3f}", flush=True)
                if checkpoint_every and i % checkpoint_every == 0 and i < iterations:
                    save_checkpoint(algo, out / "checkpoints" / f"iter_{i:05d}",
                          run_metadata(config, recipe, seed, total, i))
        seconds = time.perf_counter() - start
        meta = run_metadata(config, recipe, seed, total, iterations)
        checkpoint = save_checkpoint(algo, out / "checkpoint", meta)
        write_text(out / RUN_FILE, json.dumps(meta, indent=2) + "\n")
    finally:
        algo.stop()
    return RllibResult(checkpoint, iterations, total, seconds, rows)


def iterations_for(timesteps: int, config: SwarmConfig, recipe: RllibRecipe) -> int:
    """Iterations that sample at least ``timesteps`` agent-samples."""
    if isinstance(timesteps, bool) or not isinstance(timesteps, int) or timesteps < 1:
        raise ValueError(f"--timesteps={timesteps!r} is invalid: allowed an int >= 1")
    return max(1, math.ceil(timesteps / recipe.train_batch(config)))
