"""Training callbacks: swarm metrics in the logs, throughput, checkpoints.

- :class:`SwarmMetricsCallback` logs, after every rollout, the mean
  :class:`swarm_env.SwarmMetrics` of the swarm episodes that ended in it
  (``swarm/spacing_in_tolerance``, ``swarm/efficiency``, ``swarm/easterly``, ...)
  and the agent-samples per second of the whole loop so far
  (``time/agent_samples_per_s``), into every configured logger format (CSV,
  TensorBoard): the learning curve.
- :class:`HeldOutEvalCallback` runs, every ``every`` timesteps, episodes of
  the current policy (most likely actions) on validation seeds the training
  swarms never use, logs their final metrics under ``eval/`` (the learning
  curve of what ``swarm compare`` measures), and keeps the best policy so far by
  the world's own metric (spacing on the paper's runs), among those that move at
  least ``min_easterly`` inches east where east is the goal (:func:`default_selection`).
- :class:`EntropyScheduleCallback` decays PPO's entropy weight linearly to 0
  over training (``HyperParams.ent_schedule = "linear"``).
- :class:`ProgressWeightCallback` adapts the progress reward's weight so the
  training episodes' mean easterly motion stays near a target (a Lagrange
  multiplier on "move at least this far east").
- :class:`SaveCallback` writes a checkpoint every ``every`` timesteps with
  :func:`save_model` (model, metadata sidecar, VecNormalize statistics).
"""

from __future__ import annotations

import io
import math
import pickle
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from swarm_env.config import SwarmConfig

from .atomic_files import write_files
from .hparams import LR_SCHEDULES, HyperParams
from .run_files import metadata_text, read_metadata, sidecar_paths

LOGGED_METRICS: tuple[str, ...] = (
    "spacing_in_tolerance", "efficiency", "easterly", "x_motion", "y_motion",
    "blocked_moves", "covered_area", "alive", "deaths",
)
"""SwarmMetrics fields logged under ``swarm/`` (means over the swarm episodes ended)."""


def save_model(model: BaseAlgorithm, path: str | Path, config: SwarmConfig,
               hparams: HyperParams, extra: dict[str, Any] | None = None) -> Path:
    """Save ``model`` at ``path`` (.zip) with its sidecars; returns the .zip path. The
    metadata also records the training env's reward weights as they are now
    (``reward_weights``: ProgressWeightCallback adapts the progress one, and a resumed run
    restores it).

    Every file is written under a temporary name first, then renamed into place, the
    ``.json`` sidecar last (:mod:`training.atomic_files`): a process killed at any moment
    leaves the previous save or the new one, never part of a file.
    """
    zip_path, meta_path, norm_path = sidecar_paths(path)
    archive = io.BytesIO()
    model.save(archive)
    files: dict[Path, bytes] = {}
    norm = model.get_vec_normalize_env()
    if isinstance(norm, VecNormalize):  # as VecNormalize.save writes it
        files[norm_path] = pickle.dumps(norm)
    files[zip_path] = archive.getvalue()
    env = model.get_env()
    weights = getattr(env, "reward_weights", None) if env is not None else None
    if isinstance(weights, dict):
        extra = {"reward_weights": weights, **(extra or {})}
    files[meta_path] = metadata_text(config, hparams, model.num_timesteps, extra).encode()
    write_files(files)
    if not isinstance(norm, VecNormalize) and norm_path.exists():
        norm_path.unlink()  # an earlier run's statistics, which do not belong to this model
    return zip_path


class SwarmMetricsCallback(BaseCallback):
    """Logs swarm episode metrics and throughput after each rollout (module docstring)."""

    def __init__(self, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.history: list[dict[str, float]] = []
        """One row per rollout with ended episodes: timesteps, then the LOGGED_METRICS means."""
        self._start_time = 0.0
        self._start_steps = 0
        self.last_ended: list[Any] = []
        """SwarmMetrics of the swarm episodes that ended in the latest rollout."""

    def _on_training_start(self) -> None:
        self._start_time = time.perf_counter()
        self._start_steps = self.model.num_timesteps

    def _on_step(self) -> bool:
        return True

    @property
    def samples_per_second(self) -> float:
        """Agent-samples per second of the whole loop since training started."""
        elapsed = time.perf_counter() - self._start_time
        return (self.model.num_timesteps - self._start_steps) / elapsed if elapsed > 0 else 0.0

    def _on_rollout_end(self) -> None:
        self.logger.record("time/agent_samples_per_s", round(self.samples_per_second, 1))
        pop = getattr(self.training_env, "pop_episode_metrics", None)
        ended = pop() if pop is not None else []
        self.last_ended = ended
        if not ended:
            return
        row: dict[str, float] = {"timesteps": float(self.model.num_timesteps)}
        for name in LOGGED_METRICS:
            value = float(np.mean([getattr(m, name) for m in ended]))
            row[name] = value
            self.logger.record(f"swarm/{name}", value)
        self.history.append(row)


class ProgressWeightCallback(BaseCallback):
    """Keeps the training episodes' mean easterly motion near ``target`` inches.

    After each rollout in which swarm episodes ended (as seen by ``metrics``), the
    progress weight becomes ``w * exp(rate * (target - easterly) / target)``, clipped to
    ``[low, high]``: it grows while the swarms lag, shrinks while they march past the
    target, so the policy buys spacing with exactly the slack the target leaves. With
    ``schedule="linear"`` the rate decays to 0 with the fraction of training left (as the
    learning rate does), so the weight settles instead of chasing the policy's lag to the
    end. Logged as ``train/progress_weight``.
    """

    def __init__(self, metrics: SwarmMetricsCallback, target: float, rate: float = 0.5,
                 low: float = 0.02, high: float = 1.0, verbose: int = 0,
                 schedule: str = "constant") -> None:
        super().__init__(verbose)
        if not (target > 0 and rate > 0 and 0 < low <= high):
            raise ValueError(f"target={target!r}, rate={rate!r}, low={low!r}, high={high!r} "
                             "are invalid: allowed target > 0, rate > 0, 0 < low <= high")
        if schedule not in LR_SCHEDULES:
            raise ValueError(f"schedule={schedule!r} is invalid: allowed one of {LR_SCHEDULES}")
        self.metrics = metrics
        self.target = float(target)
        self.rate = float(rate)
        self.schedule = schedule
        self.low, self.high = float(low), float(high)
        self.weight = 0.0

    def _on_training_start(self) -> None:
        self.weight = float(self.training_env.reward_weights["progress"])
        self.weight = min(max(self.weight, self.low), self.high)
        self.training_env.set_reward_weight("progress", self.weight)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        ended = self.metrics.last_ended
        if ended:
            easterly = float(np.mean([m.easterly for m in ended]))
            rate = self.rate * (self.model._current_progress_remaining
                                if self.schedule == "linear" else 1.0)
            step = rate * (self.target - easterly) / self.target
            self.weight = min(max(self.weight * math.exp(step), self.low), self.high)
            self.training_env.set_reward_weight("progress", self.weight)
        self.logger.record("train/progress_weight", self.weight)


class EntropyScheduleCallback(BaseCallback):
    """Sets ``model.ent_coef = start * progress_remaining`` before every rollout."""

    def __init__(self, start: float, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.start = float(start)

    def _on_rollout_start(self) -> None:
        self.model.ent_coef = self.start * self.model._current_progress_remaining
        self.logger.record("train/ent_coef", self.model.ent_coef)

    def _on_step(self) -> bool:
        return True


MAX_EVAL_SEEDS: int = 64
"""The most validation seeds a run may ask for (``--eval-seeds``)."""


def eval_seeds(k: int) -> tuple[int, ...]:
    """The first ``k`` validation seeds, 999999 counting down (ValueError naming
    ``--eval-seeds`` unless 1 <= k <= MAX_EVAL_SEEDS)."""
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= MAX_EVAL_SEEDS:
        raise ValueError(f"--eval-seeds={k!r} is invalid: allowed an int in 1..{MAX_EVAL_SEEDS}")
    return tuple(999_999 - i for i in range(k))


EVAL_SEEDS: tuple[int, ...] = eval_seeds(2)
"""The default validation seeds of the held-out episodes: training seeds its swarms seed + k
(small) and ``swarm compare`` tests on 1000..1004, so these (and every seed of
:func:`eval_seeds`) are neither."""


def default_selection(config: SwarmConfig) -> tuple[str, float | None]:
    """(metric, min_easterly) that ``best.zip`` is chosen by in ``config``'s world: its own
    mission metric (the first of ``task.metrics``) if it has one, else the spacing within
    tolerance; among the policies moving at least 300 inches east where east is the goal
    (a world without operator commands and without contamination), else with no such bar."""
    metric = config.task.metrics[0] if config.task.metrics else "spacing_in_tolerance"
    east_is_the_goal = not config.task.commands and not config.layers.has_contamination
    return metric, (300.0 if east_is_the_goal else None)


def eval_metrics(config: SwarmConfig) -> tuple[str, ...]:
    """The metrics a validation row holds: LOGGED_METRICS, then the world's mission metrics."""
    return LOGGED_METRICS + tuple(m for m in config.task.metrics if m not in LOGGED_METRICS)


class HeldOutEvalCallback(BaseCallback):
    """Deterministic episodes on validation seeds every ``every`` timesteps (``eval/...``).

    Logs the means over ``seeds`` of the final metrics (:func:`eval_metrics`). With
    ``best_path``, it also keeps the best policy so far there (:func:`save_model`): the one
    with the highest ``select_by`` metric (ties: the most easterly) among those whose mean
    easterly motion is at least ``min_easterly`` inches (None: no such bar; both default to
    :func:`default_selection`)
    (early stopping on validation seeds; the test seeds stay untouched). ``best``: the row
    to beat at the start (a resumed run's :func:`previous_best`), so a resumed run replaces
    ``best.zip`` only with a better validated policy.
    """

    def __init__(self, config: SwarmConfig, hparams: HyperParams, every: int,
                 seeds: tuple[int, ...] = EVAL_SEEDS, best_path: str | Path | None = None,
                 min_easterly: float | None = 300.0, best: dict[str, float] | None = None,
                 verbose: int = 0, select_by: str | None = None) -> None:
        super().__init__(verbose)
        if not (isinstance(every, int) and every >= 1):
            raise ValueError(f"eval every={every!r} is invalid: allowed an int >= 1")
        if len(seeds) == 0:
            raise ValueError("eval seeds is empty: allowed one or more ints >= 0")
        self.config = config.replace(track_coverage=True)
        self.metrics = eval_metrics(self.config)
        self.select_by = default_selection(config)[0] if select_by is None else select_by
        if self.select_by not in self.metrics:
            raise ValueError(f"select_by={self.select_by!r} is invalid: allowed one of "
                             f"{self.metrics}")
        self.hparams = hparams
        self.every = every
        self.seeds = tuple(int(s) for s in seeds)
        self.best_path = Path(best_path) if best_path is not None else None
        self.min_easterly = None if min_easterly is None else float(min_easterly)
        self.best: dict[str, float] | None = best
        """The row of the best evaluation so far (None: none qualified yet); a resumed run
        starts from the one of the ``best.zip`` already there (:func:`previous_best`)."""
        self._next = 0
        self.history: list[dict[str, float]] = []
        """One row per evaluation: timesteps, then the LOGGED_METRICS means over the seeds."""

    def _on_training_start(self) -> None:
        self._next = (self.model.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        return True

    def evaluate(self) -> dict[str, float]:
        """Run the episodes now; returns (and logs) the means of their final metrics."""
        from baselines import run_episode

        from .model_policy import LearnedPolicy

        policy = LearnedPolicy(self.model, self.hparams, self.config,
                               self.model.get_vec_normalize_env(), deterministic=True)
        finals = [run_episode(self.config, policy, seed).final for seed in self.seeds]
        row = {"timesteps": float(self.model.num_timesteps)}
        for name in self.metrics:
            row[name] = float(np.mean([getattr(f, name) for f in finals]))
            self.logger.record(f"eval/{name}", row[name])
        self.history.append(row)
        key = self.select_by
        qualifies = self.min_easterly is None or row["easterly"] >= self.min_easterly
        if self.best_path is not None and qualifies and (
                self.best is None or (row[key], row["easterly"])
                > (self.best[key], self.best["easterly"])):
            self.best = row
            save_model(self.model, self.best_path, self.config, self.hparams,
                       extra={"selected_by": {"seeds": list(self.seeds), "metric": key,
                                              "min_easterly": self.min_easterly, **row}})
        if self.best is not None:
            self.logger.record(f"eval/best_{key}", self.best[key])
        return row

    def _on_rollout_end(self) -> None:
        if self.model.num_timesteps >= self._next:
            self.evaluate()
            self._next = (self.model.num_timesteps // self.every + 1) * self.every


def previous_best(best_path: str | Path, seeds: tuple[int, ...] = EVAL_SEEDS,
                  min_easterly: float | None = 300.0,
                  select_by: str = "spacing_in_tolerance") -> dict[str, float] | None:
    """The evaluation row of the ``best.zip`` at ``best_path`` (its sidecar's
    ``selected_by``), when it was selected on the same ``seeds`` by the same metric
    (``select_by``; a sidecar without one was chosen by spacing) and still qualifies
    (easterly >= ``min_easterly``, None: no bar); None otherwise (no best.zip, an
    unreadable one, or one chosen by another rule: the first qualifying evaluation then
    replaces it)."""
    try:
        meta = read_metadata(best_path)
    except (FileNotFoundError, ValueError):
        return None
    chosen = meta.get("selected_by")
    if not isinstance(chosen, dict) or list(chosen.get("seeds", ())) != list(seeds):
        return None
    if chosen.get("metric", "spacing_in_tolerance") != select_by:
        return None
    try:
        row = {"timesteps": float(chosen["timesteps"]),
               **{name: float(chosen[name]) for name in (*LOGGED_METRICS, select_by)}}
    except (KeyError, TypeError, ValueError):
        return None
    return row if min_easterly is None or row["easterly"] >= min_easterly else None


class SaveCallback(BaseCallback):
    """Checkpoint every ``every`` timesteps to ``folder/step_<timesteps>.zip`` (+ sidecars)."""

    def __init__(self, folder: str | Path, every: int, config: SwarmConfig,
                 hparams: HyperParams, verbose: int = 0) -> None:
        super().__init__(verbose)
        if not (isinstance(every, int) and every >= 1):
            raise ValueError(f"checkpoint every={every!r} is invalid: allowed an int >= 1")
        self.folder = Path(folder)
        self.every = every
        self.config = config
        self.hparams = hparams
        self._next = 0
        self.saved: list[Path] = []

    def _on_training_start(self) -> None:
        self._next = (self.model.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self._next:
            path = self.folder / f"step_{self.model.num_timesteps:011d}.zip"
            self.saved.append(save_model(self.model, path, self.config, self.hparams))
            self._next = (self.model.num_timesteps // self.every + 1) * self.every
        return True
