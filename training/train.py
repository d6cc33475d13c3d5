"""``swarm train``: one PPO policy shared by every robot, trained on the array core.

``train(config, hparams, total_timesteps, seed, out_dir)`` builds a
:class:`~training.vec_env.SwarmVecEnv` (``n_swarms`` swarms, one robot per
slot), trains SB3 PPO (or sb3-contrib MaskablePPO with ``masked``) with the
live-slot buffer, and writes to ``out_dir``:

- ``model.zip`` + ``model.json`` (+ ``model.vecnormalize.pkl``): the final model,
  loadable with :class:`training.model_policy.ModelPolicy` for evaluation;
- ``checkpoints/step_<timesteps>.zip`` (+ sidecars) every ``checkpoint_every``;
- ``best.zip`` (+ sidecars): of the policies evaluated every ``eval_every``
  timesteps on validation seeds, the one with the highest ``select_by`` metric (the
  world's own: spacing within tolerance on the paper's runs, cohesion, command
  efficiency, on-contour or mapped fraction on the missions) among those moving at
  least ``min_easterly`` inches east where east is the goal;
- ``progress.csv`` and TensorBoard event files: SB3's losses plus the swarm
  metrics of every ended episode (``swarm/...``) and ``time/agent_samples_per_s``;
- ``learning_curve.png``: spacing within tolerance, efficiency and easterly
  motion against timesteps, of the training episodes and of a held-out
  deterministic episode every ``eval_every`` timesteps (``eval/...``);
  ``learning_curve_minutes.png``: the same against wall-clock minutes of training.

Every model and sidecar is written under a temporary name, then renamed
(:mod:`training.atomic_files`): a kill at any moment leaves whole files. SIGINT or
SIGTERM stops training at the next step and saves ``model.zip`` there
(``TrainResult.stopped_by``; ``swarm train`` then exits 130 / 143 with one line).

Resume: ``--resume PATH`` (a checkpoint ``.zip``, or a run directory: its newest complete
save, :func:`~training.run_files.newest_checkpoint`) loads the model (and VecNormalize
statistics) and trains until ``total_timesteps`` in all, by default into the run
directory it came from; ``progress.csv`` is appended to (:mod:`training.progress_log`)
and ``best.zip`` is replaced only by a better validation
(:func:`~training.callbacks.previous_best`). Reproduced exactly: the weights, the
optimiser, VecNormalize's statistics, the timesteps done (hence the schedules), the
adapted progress weight (the metadata's ``reward_weights``) and the best so far. Not
reproduced: the episodes under way, since the swarms restart fresh ones seeded with
``resume_seed(seed, timesteps done)`` (apart from every validation and test seed; torch
is seeded with it too), so a resumed run is not bit-identical to an uninterrupted one,
but the same checkpoint resumed with the same options trains the same weights.

Throughput: the agent-samples per second of the whole loop (collection and
updates) are printed at the end. ``--compare-supersuit`` instead measures ours
and the SuperSuit route side by side on the same world and hyper-parameters
(:mod:`training.supersuit_route`).
"""

from __future__ import annotations

import argparse
import numbers
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarm_env.config import PRESETS, SwarmConfig
from swarm_env.rewards import REWARD_TERMS, TERM_NAMES

from . import hparams as hp_module
from .hparams import HyperParams

HELP = "Train one PPO policy shared by all robots (stable-baselines3 on the array core)."

DEFAULT_SEED = 0


@dataclass(frozen=True)
class TrainResult:
    """What :func:`train` produced."""

    model_path: Path
    """The final model's .zip."""
    timesteps: int
    """Agent-samples trained on, in all (including a resumed run's earlier ones)."""
    seconds: float
    """Wall time of this call's training loop."""
    samples_per_second: float
    """Agent-samples per second of this call's whole training loop."""
    history: list[dict[str, float]]
    """Per-rollout means of the ended swarm episodes' metrics (see SwarmMetricsCallback)."""
    evaluations: list[dict[str, float]]
    """Validation episodes' means (see HeldOutEvalCallback); empty without eval_every."""
    best: dict[str, float] | None
    """The evaluation row of ``best.zip`` (None: no evaluation qualified, or none run)."""
    stopped_by: str | None = None
    """"SIGINT" or "SIGTERM" when a signal ended training early (``model.zip`` then holds
    the model where it stopped), None when it ran to ``total_timesteps``."""


# -- the world ---------------------------------------------------------------------------------
def add_world_flags(group: Any, preset_help: str) -> None:
    """``--preset``, ``--n-agents``, ``--max-steps`` and ``--set`` on ``group`` (an argparse
    group); :func:`world_overrides` reads them."""
    group.add_argument("--preset", choices=PRESETS, default="imperfect", help=preset_help)
    group.add_argument("--n-agents", type=int, default=None,
                       help="Robots per swarm, N (default: the preset's 350).")
    group.add_argument("--max-steps", type=int, default=None,
                       help="Episode length, steps (default: the preset's 500).")
    group.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                       help="Any other field of the world, by its flat name (repeatable): "
                            "--set side=280 drops the swarm in a 280-inch square, --set "
                            "mean_detection_range=60 ... (as in swarm table1).")


def add_world_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags for the world trained on: preset, N, episode length, reward weights."""
    group = parser.add_argument_group("the world")
    add_world_flags(group, "The paper's run to train on (default: imperfect).")
    for term in REWARD_TERMS:
        group.add_argument("--reward-" + term.name.replace("_", "-"), dest=f"reward_{term.name}", type=float,
                           default=None, help=f"Weight of the {term.name!r} reward term, "
                           f"{term.doc} (default: RewardConfig's, {term.default_weight:g}).")


def _row_text(row: dict[str, float]) -> str:
    """A validation row as one line: spacing, efficiency, easterly, then mission metrics."""
    from .callbacks import LOGGED_METRICS

    mission = "".join(f", {name} {value:.3f}" for name, value in row.items()
                      if name not in LOGGED_METRICS and name != "timesteps")
    return (f"spacing within tolerance {row['spacing_in_tolerance']:.3f}, efficiency "
            f"{row['efficiency']:.3f}, easterly {row['easterly']:.1f} in{mission}")


def check_select_by(select_by: str | None, config: SwarmConfig) -> None:
    """ValueError naming --select-by and the allowed metrics if ``config``'s validation
    rows have no such metric."""
    from .callbacks import eval_metrics

    allowed = eval_metrics(config.replace(track_coverage=True))
    if select_by is not None and select_by not in allowed:
        raise ValueError(f"--select-by={select_by!r} is invalid: allowed one of {allowed}")


def _easterly_bar(text: str) -> float | None | str:
    """``--min-easterly``: inches, ``none``, or ``world`` (the world's default)."""
    if text.strip().lower() in ("none", "world"):
        return None if text.strip().lower() == "none" else "world"
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: allowed a number of inches, "
                                         "'none' or 'world'") from None


def world_sets(items: list[str]) -> dict[str, Any]:
    """``--set FIELD=VALUE`` items -> world overrides; ValueError naming a malformed,
    reserved (``--n-agents``, ``--max-steps``) or unknown field, or a controller option."""
    from baselines.cli_common import CONTROLLER_OPTIONS, parse_sets

    sets = parse_sets(items, reserved={"n_agents": "--n-agents", "max_steps": "--max-steps"})
    for name in sets:
        if name in CONTROLLER_OPTIONS:
            raise ValueError(f"--set {name}=... is invalid: {name} is an option of the scripted "
                             "controller, not of the world trained on")
        if name in TERM_NAMES:
            raise ValueError(f"--set {name}=... is invalid: use --reward-"
                             f"{name.replace('_', '-')} instead")
    return sets


def world_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The ``SwarmConfig.preset`` overrides of :func:`add_world_flags`' ``--n-agents``,
    ``--max-steps`` and ``--set`` (unset flags give none)."""
    overrides: dict[str, Any] = {}
    if args.n_agents is not None:
        overrides["n_agents"] = args.n_agents
    if args.max_steps is not None:
        overrides["max_steps"] = args.max_steps
    overrides.update(world_sets(getattr(args, "set", [])))
    return overrides


def config_from_args(args: argparse.Namespace) -> SwarmConfig:
    """The :class:`SwarmConfig` of the world flags (unset flags keep the preset's values).

    Coverage tracking is turned off unless the coverage reward or the world's metrics
    (``mapped_fraction``) use it (it costs time and only feeds those and the swept-area
    metric).
    """
    overrides = world_overrides(args)
    for name in TERM_NAMES:
        value = getattr(args, f"reward_{name}")
        if value is not None:
            overrides[name] = value
    config = SwarmConfig.preset(args.preset, **overrides)
    needs_coverage = config.rewards.coverage != 0.0 or "mapped_fraction" in config.task.metrics
    return config.replace(track_coverage=needs_coverage)


# -- building blocks ---------------------------------------------------------------------------
def set_threads(threads: int) -> None:
    """Torch and numba threads of this process (ValueError naming --threads if not 1..)."""
    import numba
    import torch

    if isinstance(threads, bool) or not isinstance(threads, numbers.Integral) or threads < 1:
        raise ValueError(f"--threads={threads!r} is invalid: allowed an int >= 1")
    torch.set_num_threads(int(threads))
    numba.set_num_threads(min(int(threads), numba.config.NUMBA_NUM_THREADS))


def make_env(config: SwarmConfig, hparams: HyperParams, seed: int | None,
             render_mode: str | None = None, normalize_path: str | Path | None = None) -> Any:
    """The training VecEnv (a SwarmVecEnv, under VecNormalize if asked), seeded.

    ``normalize_path``: VecNormalize statistics to restore (a resumed run).
    """
    from stable_baselines3.common.vec_env import VecNormalize

    from .vec_env import SwarmVecEnv

    venv: Any = SwarmVecEnv(config, hparams.n_swarms, hparams.features,
                            stagger=hparams.stagger, render_mode=render_mode)
    if seed is not None:
        venv.seed(seed)
    if normalize_path is not None:
        venv = VecNormalize.load(str(normalize_path), venv)
    elif hparams.normalize_obs or hparams.normalize_reward:
        venv = VecNormalize(venv, norm_obs=hparams.normalize_obs,
                            norm_reward=hparams.normalize_reward, gamma=hparams.gamma)
    return venv


def algorithm_class(hparams: HyperParams) -> type:
    """PPO, or sb3-contrib's MaskablePPO when ``hparams.masked``."""
    if hparams.masked:
        from sb3_contrib import MaskablePPO

        return MaskablePPO
    from stable_baselines3 import PPO

    return PPO


def make_model(env: Any, hparams: HyperParams, seed: int | None,
               live_slots: bool = True) -> Any:
    """A fresh PPO/MaskablePPO on ``env``, with the live-slot rollout buffer unless
    ``live_slots`` is False (SB3's own buffer, for VecEnvs other than SwarmVecEnv)."""
    import torch

    from .live_slots import LiveSlotRolloutBuffer, MaskableLiveSlotRolloutBuffer

    lr: Any = hparams.learning_rate
    if hparams.lr_schedule == "linear":
        from stable_baselines3.common.utils import LinearSchedule

        lr = LinearSchedule(hparams.learning_rate, 0.0, 1.0)
    layers = hparams.hidden_layers
    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[hparams.activation]
    buffer = MaskableLiveSlotRolloutBuffer if hparams.masked else LiveSlotRolloutBuffer
    policy = "MlpPolicy"
    return algorithm_class(hparams)(
        policy, env, learning_rate=lr, n_steps=hparams.n_steps, batch_size=hparams.batch_size,
        n_epochs=hparams.n_epochs, gamma=hparams.gamma, gae_lambda=hparams.gae_lambda,
        clip_range=hparams.clip_range, ent_coef=hparams.ent_coef, vf_coef=hparams.vf_coef,
        max_grad_norm=hparams.max_grad_norm, target_kl=hparams.target_kl,
        rollout_buffer_class=buffer if live_slots else None,
        policy_kwargs={"net_arch": {"pi": layers, "vf": list(layers)},
                       "activation_fn": activation},
        seed=seed, device="cpu", verbose=0)


RESUME_MUST_MATCH: tuple[str, ...] = ("frame", "n_stack", "band", "normalize_obs",
                                      "normalize_reward", "masked", "net_arch", "activation")
"""HyperParams a resumed run must share with its checkpoint (the features the network
reads, their normalisation, the algorithm and the network)."""


def check_resume(path: str | Path, hparams: HyperParams,
                 total_timesteps: int | None = None) -> Path:
    """The checkpoint ``--resume PATH`` continues from (a run directory: its newest
    checkpoint, :func:`~training.run_files.newest_checkpoint`), once its files are whole
    and its ``RESUME_MUST_MATCH`` settings equal ``hparams``' and it has fewer than
    ``total_timesteps`` done. FileNotFoundError or ValueError (``ModelFileError`` for a
    bad file) naming the file or setting otherwise; nothing is loaded."""
    from .run_files import check_model_files, resume_source

    zip_path = resume_source(path)
    meta = check_model_files(zip_path)
    saved: HyperParams = meta["hparams"]
    for name in RESUME_MUST_MATCH:  # what the network was trained on, and how
        if getattr(saved, name) != getattr(hparams, name):
            raise ValueError(f"resume: {name}={getattr(hparams, name)!r} is invalid for "
                             f"{zip_path}: allowed {getattr(saved, name)!r}, as it was trained")
    if total_timesteps is not None and total_timesteps <= meta["timesteps"]:
        raise ValueError(f"total_timesteps={total_timesteps} is invalid: {zip_path} has "
                         f"{meta['timesteps']} already; allowed more than that")
    return zip_path


def load_for_resume(path: str | Path, config: SwarmConfig, hparams: HyperParams) -> Any:
    """A saved model (checkpoint .zip or run directory: its newest checkpoint) on a fresh
    training env, its random generators seeded with :func:`resume_seed`; checked first
    (:func:`check_resume`). A file SB3 cannot load raises ModelFileError naming it."""
    from .run_files import ModelFileError, sidecar_paths

    zip_path = check_resume(path, hparams)
    _, _, norm_path = sidecar_paths(zip_path)
    normalized = hparams.normalize_obs or hparams.normalize_reward
    try:
        env = make_env(config, hparams, None, normalize_path=norm_path if normalized else None)
    except (EOFError, OSError, ValueError, TypeError, AttributeError, KeyError) as err:
        raise ModelFileError(f"{norm_path} is invalid: not VecNormalize statistics this "
                             f"world can use ({type(err).__name__}: {err})") from err
    try:
        model = algorithm_class(hparams).load(zip_path, env=env, device="cpu")
    except Exception as err:  # SB3 and torch raise many kinds for a damaged archive
        raise ModelFileError(f"{zip_path} is invalid: stable-baselines3 cannot load it "
                             f"({type(err).__name__}: {err})") from err
    return model


RESUME_SEED_BASE = 10**9
"""Resumed runs seed their swarms from [RESUME_SEED_BASE, 2 RESUME_SEED_BASE)."""


def resume_seed(seed: int, timesteps: int) -> int:
    """The seed a resumed run's swarms restart from (swarm k: this + k): it depends on the
    run's seed and the timesteps done, and lies in [10**9, 2 * 10**9), apart from the run
    seeds people pass, the validation seeds (``callbacks.EVAL_SEEDS``) and ``swarm
    compare``'s test seeds (``seed + timesteps``, the rule before, could meet those)."""
    return RESUME_SEED_BASE + (seed * 1_000_003 + timesteps) % RESUME_SEED_BASE


def restore_progress_weight(env: Any, path: str | Path) -> float | None:
    """Set the progress weight ProgressWeightCallback had reached when the checkpoint at
    ``path`` was saved (its metadata's ``reward_weights``); returns it, or None (and leaves
    the weight alone) for a checkpoint that did not record it."""
    from .run_files import read_metadata, sidecar_paths

    weights = read_metadata(sidecar_paths(path)[0]).get("reward_weights")
    if not isinstance(weights, dict) or "progress" not in weights:
        return None
    env.set_reward_weight("progress", float(weights["progress"]))
    return float(weights["progress"])


# -- training ----------------------------------------------------------------------------------
def check_train_inputs(total_timesteps: Any, seed: Any, checkpoint_every: Any,
                       resume: str | Path | None, hparams: HyperParams) -> Path | None:
    """The arguments of :func:`train` other than the config; raises ValueError
    (FileNotFoundError, or ModelFileError for a bad file to resume from) naming the bad
    one, before any work. Returns the checkpoint a resume continues from
    (:func:`check_resume`), None without resume."""
    if not (isinstance(total_timesteps, int) and total_timesteps >= 1):
        raise ValueError(f"total_timesteps={total_timesteps!r} is invalid: allowed an int >= 1")
    if not (isinstance(seed, int) and seed >= 0):
        raise ValueError(f"seed={seed!r} is invalid: allowed an int >= 0")
    if checkpoint_every is not None and not (isinstance(checkpoint_every, int)
                                             and checkpoint_every >= 0):
        raise ValueError(f"checkpoint_every={checkpoint_every!r} is invalid: allowed an int "
                         ">= 1, or 0 / None for none")
    if resume is None:
        return None
    return check_resume(resume, hparams, total_timesteps)


def train(config: SwarmConfig, hparams: HyperParams, total_timesteps: int,
          seed: int = DEFAULT_SEED, out_dir: str | Path = "runs/train",
          resume: str | Path | None = None, checkpoint_every: int | None = None,
          progress_bar: bool = False, log_formats: tuple[str, ...] = ("csv", "tensorboard"),
          plot: bool = True, eval_every: int | None = None,
          min_easterly: float | None | str = "world", select_by: str | None = None,
          n_eval_seeds: int = 2) -> TrainResult:
    """Train, save and return a :class:`TrainResult` (module docstring for the files).

    ``best.zip`` is chosen by ``select_by`` (None: the world's own metric) among the
    policies moving at least ``min_easterly`` inches east (None: no bar; ``"world"``: 300
    where east is the world's goal, else none; :func:`~training.callbacks.default_selection`).
    """
    from stable_baselines3.common.callbacks import CallbackList

    from .atomic_files import remove_stale_temps
    from .callbacks import (
        EntropyScheduleCallback,
        HeldOutEvalCallback,
        ProgressWeightCallback,
        SaveCallback,
        SwarmMetricsCallback,
        default_selection,
        eval_seeds,
        previous_best,
        save_model,
    )
    from .interrupt import StopOnSignal, StopTrainingCallback
    from .live_slots import LiveSlotCallback
    from .progress_log import make_logger

    source = check_train_inputs(total_timesteps, seed, checkpoint_every, resume, hparams)
    set_threads(hparams.threads)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for folder in (out, out / "checkpoints"):  # what a killed run was writing
        remove_stale_temps(folder)
    if source is not None:
        model = load_for_resume(source, config, hparams)
        model.set_random_seed(resume_seed(seed, model.num_timesteps))  # torch, and the swarms
        env = model.get_env()
        if hparams.easterly_target is not None:  # the adapted weight, where it had got to
            restore_progress_weight(env, source)
        remaining = total_timesteps - model.num_timesteps
    else:
        env = make_env(config, hparams, seed)
        model = make_model(env, hparams, seed)
        remaining = total_timesteps
    model.set_logger(make_logger(out, log_formats, append=source is not None))
    metrics = SwarmMetricsCallback()
    callbacks = [LiveSlotCallback(), metrics]
    if hparams.easterly_target is not None:
        callbacks.append(ProgressWeightCallback(metrics, hparams.easterly_target,
                                                hparams.easterly_rate,
                                                schedule=hparams.easterly_schedule))
    if hparams.ent_schedule == "linear":
        callbacks.append(EntropyScheduleCallback(hparams.ent_coef))
    evaluator = None
    if eval_every:
        world_metric, world_bar = default_selection(config)
        metric = world_metric if select_by is None else select_by
        bar = world_bar if min_easterly == "world" else min_easterly
        seeds = eval_seeds(n_eval_seeds)
        best = (previous_best(out / "best.zip", seeds, bar, metric)
                if source is not None else None)  # a resumed run keeps what it had found
        evaluator = HeldOutEvalCallback(config, hparams, eval_every, seeds=seeds,
                                        best_path=out / "best.zip", min_easterly=bar, best=best,
                                        select_by=metric)
        callbacks.append(evaluator)
    if checkpoint_every:
        callbacks.append(SaveCallback(out / "checkpoints", checkpoint_every, config, hparams))
    start = time.perf_counter()
    with StopOnSignal() as stop:
        callbacks.append(StopTrainingCallback(stop))
        model.learn(remaining, callback=CallbackList(callbacks), progress_bar=progress_bar,
                    reset_num_timesteps=source is None)
        seconds = time.perf_counter() - start
        if evaluator is not None and stop.received is None:  # the final policy, logged at
            evaluator.evaluate()  # the final timestep
            model.logger.record("time/total_timesteps", model.num_timesteps)
            model.logger.dump(model.num_timesteps)
        done = model.num_timesteps - (total_timesteps - remaining)
        rate = done / seconds if seconds > 0 else 0.0
        extra: dict[str, Any] = {"seed": seed, "samples_per_second": round(rate, 1)}
        if stop.received is not None:
            extra["stopped_by"] = stop.received
        path = save_model(model, out / "model.zip", config, hparams, extra=extra)
    model.logger.close()
    env.close()
    if plot and metrics.history:
        from .curves import plot_learning_curve

        plot_learning_curve(out / "progress.csv", out / "learning_curve.png",
                            eval_seeds=n_eval_seeds)
        plot_learning_curve(out / "progress.csv", out / "learning_curve_minutes.png",
                            x="minutes", eval_seeds=n_eval_seeds)
    return TrainResult(path, model.num_timesteps, seconds, rate, metrics.history,
                       evaluator.history if evaluator is not None else [],
                       evaluator.best if evaluator is not None else None, stop.received)


# -- the sub-command ---------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_world_arguments(parser)
    run = parser.add_argument_group("the run")
    run.add_argument("--total-timesteps", type=int, default=36_000_000,
                     help="Agent-samples to train on in all (default: 36,000,000).")
    run.add_argument("--seed", type=int, default=DEFAULT_SEED,
                     help="Seed of the training swarms (swarm k: seed + k) and of PPO "
                          f"(default: {DEFAULT_SEED}).")
    run.add_argument("--out", default=None,
                     help="Run directory (default: runs/train-<preset>-seed<seed>).")
    run.add_argument("--resume", default=None, metavar="PATH",
                     help="Continue from a checkpoint .zip, or a run directory (its newest "
                          "checkpoint; --out defaults to it).")
    run.add_argument("--checkpoint-every", type=int, default=4_000_000,
                     help="Timesteps between checkpoints (0: none; default: 4,000,000).")
    run.add_argument("--eval-every", type=int, default=1_000_000,
                     help="Timesteps between validation episodes (most likely actions), "
                          "logged as eval/... and feeding best.zip (0: none; default: "
                          "1,000,000).")
    run.add_argument("--eval-seeds", type=int, default=2, metavar="K",
                     help="Validation episodes each time, on seeds 999999 counting down "
                          "(default: 2; more make a settled policy visible and cost an "
                          "episode each).")
    run.add_argument("--select-by", default=None, metavar="METRIC",
                     help="best.zip keeps the evaluated policy with the highest of this "
                          "metric (a SwarmMetrics field: spacing_in_tolerance, efficiency, "
                          "easterly, ... or the world's mission metric; default: the "
                          "world's own metric, spacing on the paper's runs).")
    run.add_argument("--min-easterly", type=_easterly_bar, default="world",
                     metavar="INCHES|none",
                     help="... among those moving at least this far east, inches, or none "
                          "(default: 300 where east is the world's goal, none in a world "
                          "with commands or contamination).")
    run.add_argument("--no-progress", dest="progress", action="store_false",
                     help="No progress bar.")
    run.add_argument("--compare-supersuit", action="store_true",
                     help="Instead of training: measure agent-samples/s of our VecEnv and of "
                          "the SuperSuit route side by side for --total-timesteps each.")
    hp_module.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    try:
        config = config_from_args(args)
        hparams = hp_module.from_args(args)
    except ValueError as err:
        print(f"swarm train: {err}")
        return 2
    if args.compare_supersuit:
        from .supersuit_route import compare_throughput, format_throughput

        set_threads(hparams.threads)
        print(format_throughput(compare_throughput(config, hparams, args.total_timesteps,
                                                   args.seed)))
        return 0
    from baselines.cli_common import check_output_folder

    from .callbacks import eval_seeds
    from .interrupt import EXIT_CODES
    from .run_files import run_dir_of

    if args.out is not None:
        out = args.out
    elif args.resume is not None:  # continue the run where it is
        out = str(run_dir_of(args.resume))
    else:
        out = f"runs/train-{args.preset}-seed{args.seed}"
    try:
        source = check_train_inputs(args.total_timesteps, args.seed, args.checkpoint_every,
                                    args.resume, hparams)
        check_select_by(args.select_by, config)
        eval_seeds(args.eval_seeds)  # ValueError naming --eval-seeds
        check_output_folder(out, "--out")
    except (ValueError, FileNotFoundError) as err:
        print(f"swarm train: {err}")
        return 2
    if source is not None:
        print(f"resuming from {source}")
    try:
        result = train(config, hparams, args.total_timesteps, args.seed, out,
                       resume=source, checkpoint_every=args.checkpoint_every or None,
                       progress_bar=args.progress, eval_every=args.eval_every or None,
                       min_easterly=args.min_easterly, select_by=args.select_by,
                       n_eval_seeds=args.eval_seeds)
    except KeyboardInterrupt:
        print(f"swarm train: interrupted before the model could be saved; {out} keeps its "
              f"checkpoints (continue with: swarm train --resume {out} ...)", file=sys.stderr)
        return EXIT_CODES["SIGINT"]
    if result.stopped_by is not None:
        print(f"swarm train: stopped by {result.stopped_by} at {result.timesteps:,} "
              f"agent-samples; saved {result.model_path} (continue with: swarm train --resume "
              f"{out} and the same options)", file=sys.stderr)
        return EXIT_CODES[result.stopped_by]
    last = result.history[-1] if result.history else {}
    print(f"trained {result.timesteps:,} agent-samples in {result.seconds:.1f} s: "
          f"{result.samples_per_second:,.0f} agent-samples/s")
    if last:
        print(f"last training episodes: spacing within tolerance "
              f"{last['spacing_in_tolerance']:.3f}, efficiency {last['efficiency']:.3f}, "
              f"easterly {last['easterly']:.1f} in")
    if result.evaluations:
        print(f"validation episodes (most likely actions): {_row_text(result.evaluations[-1])}")
    if result.best is not None:
        print(f"best.zip (at {result.best['timesteps']:,.0f} agent-samples): "
              f"{_row_text(result.best)}")
    print(f"model: {result.model_path}")
    return 0
