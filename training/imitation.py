"""``swarm imitate``: a shared policy that learns, from its own noisy sensing, to act as a
scripted controller acts that senses without error (DAgger from a privileged teacher).

The teacher is a scripted policy (by default ``paper:residual_decay=0.3``, the paper's
controller with its residual-force remedy, lambda 0.3; or any spec of
``swarm compare --policies``) fed the privileged observations of the same world
(:class:`swarm_env.privileged.PerfectView`: no offset or detection errors, no chemical
noise). The student is the network ``swarm train`` builds (SB3 PPO's ``MlpPolicy`` on the
stacked features of :mod:`swarm_env.features`; ``HyperParams`` gives its features and
layers), trained by cross-entropy to the teacher's action in the states the student itself
visits (DAgger; Ross, Gordon and Bagnell 2011). Iteration i:

1. runs ``episodes`` training episodes in which every agent takes the teacher's action with
   probability beta_i = max(0, 1 - i / beta_iterations), else its own sampled action;
2. labels every active agent's features of every step with the teacher's action there, and
   adds them to the aggregate (float16 features; the newest ``max_samples`` kept);
3. trains ``epochs`` passes over the aggregate (Adam, minibatches of ``batch_size``),
   folding the weights after every step into their exponential moving average
   (:class:`WeightAverage`, ``ema_decay``); the average is the student that acts in the
   next iteration's episodes, is validated and is saved;
4. validates the student (most likely actions) on ``eval_seeds`` seeds (999999 counting
   down, as ``swarm train``), logs a row and saves ``checkpoints/iteration_<i>.zip``.

Unless ``west_moves``, the teacher's westward moves become their north-south part (W -> stay,
NW -> N, SW -> S), so the student learns a formation that never moves west: motion
efficiency 1. That departs from the paper's controller (its repulsion moves robots west;
efficiency 0.76 under perfect sensing) for the issue's bar of efficiency >= 0.95.

Run directory: ``model.zip`` (+ ``model.json``; the last iteration's student, loadable by
``swarm compare --model`` and :class:`~training.model_policy.ModelPolicy`, and by SB3's
``PPO.load`` to go on with ``swarm train``-style PPO), ``checkpoints/``, ``progress.csv``
(``time/total_timesteps``: agent-samples labelled so far; ``time/time_elapsed``;
``eval/...`` the validation means; ``swarm/...`` the training episodes' final metrics;
``imitate/...`` beta, loss, accuracy, aggregate size), ``learning_curve.png`` and
``learning_curve_minutes.png``. Same seed and threads, same weights.
"""

from __future__ import annotations

import argparse
import csv
import io
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarm_env.config import SwarmConfig
from swarm_env.directions import MOVES
from swarm_env.features import FeaturePipeline

from .hparams import LR_SCHEDULES, HyperParams, _doc, add_field_arguments, is_int, is_real

HELP = ("Train a shared policy by imitating a scripted controller that senses without "
        "error (DAgger; stable-baselines3's network).")

DEFAULT_SEED = 0
STUDENT_FIELDS: tuple[str, ...] = ("frame", "n_stack", "band", "net_arch", "activation",
                                   "threads")
"""The :class:`HyperParams` fields ``swarm imitate`` takes: the student's features, network
and threads (the PPO fields do not apply)."""
STUDENT_DEFAULTS = HyperParams(n_stack=8, threads=2)
"""The student of ``swarm imitate`` by default: 8 frames of history, both cores."""


def _west_dropped() -> np.ndarray:
    """(9,) int64: each action with its westward part dropped (W -> stay, NW -> N, SW -> S)."""
    keep = [(max(int(dx), 0), int(dy)) for dx, dy in MOVES]
    index = {(int(dx), int(dy)): a for a, (dx, dy) in enumerate(MOVES)}
    return np.array([index[move] for move in keep], dtype=np.int64)


NO_WEST: np.ndarray = _west_dropped()
"""(9,) int64: action -> the same action without its westward part."""


@dataclass(frozen=True)
class ImitationParams:
    """How the student imitates (module docstring); a bad value raises ValueError naming it."""

    teacher: str = _doc("paper:residual_decay=0.3",
                        "The teacher: a policy spec of swarm compare (paper, "
                        "paper:residual_decay=0.3: the paper's controller acting on the moving "
                        "average of its forces, model:PATH, ...), given error-free "
                        "observations of the same world.")
    west_moves: bool = _doc(False, "Keep the westward part of the teacher's moves; without "
                                   "it W -> stay, NW -> N, SW -> S (motion efficiency 1).")
    iterations: int = _doc(16, "DAgger iterations (each: episodes, training, validation).")
    episodes: int = _doc(2, "Training episodes collected per iteration.")
    beta_iterations: int = _doc(4, "Iterations over which the teacher's share of the "
                                   "actions taken falls from 1 to 0 (beta_i = 1 - i / this).")
    epochs: int = _doc(2, "Passes over the aggregate per iteration.")
    batch_size: int = _doc(4096, "Minibatch size, samples.")
    learning_rate: float = _doc(1e-3, "Adam step size.")
    lr_schedule: str = _doc("linear", f"One of {LR_SCHEDULES} (linear: learning_rate x "
                                        "(1 - i / iterations) in iteration i = 0, 1, ...).")
    max_samples: int = _doc(3_000_000, "Newest labelled samples kept (float16 features: "
                                       "n_stack * frame width * 2 bytes each).")
    eval_seeds: int = _doc(5, "Validation episodes per iteration, seeds 999999 counting down.")
    ema_decay: float = _doc(0.9995, "Decay of the weights' exponential moving average per "
                                    "minibatch (the average is validated and saved; 0: the "
                                    "raw weights).")

    def __post_init__(self) -> None:
        def check(ok: bool, name: str, allowed: str) -> None:
            if not ok:
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid: allowed {allowed}")

        check(isinstance(self.teacher, str) and bool(self.teacher), "teacher",
              "a policy spec (paper, paper:OPTION=VALUE,..., model:PATH, ...)")
        check(isinstance(self.west_moves, bool), "west_moves", "True or False")
        for name in ("iterations", "episodes", "beta_iterations", "epochs", "batch_size",
                     "max_samples", "eval_seeds"):
            check(is_int(getattr(self, name)) and getattr(self, name) >= 1, name,
                  "an int >= 1")
        check(is_real(self.learning_rate) and self.learning_rate > 0, "learning_rate",
              "a number > 0")
        check(self.lr_schedule in LR_SCHEDULES, "lr_schedule", f"one of {LR_SCHEDULES}")
        check(is_real(self.ema_decay) and 0 <= self.ema_decay < 1, "ema_decay",
              "a number in [0, 1)")

    def beta(self, iteration: int) -> float:
        """The teacher's share of the actions taken in iteration ``iteration`` (0-based)."""
        return max(0.0, 1.0 - iteration / self.beta_iterations)

    def lr(self, iteration: int) -> float:
        """Adam's step size in iteration ``iteration`` (0-based)."""
        if self.lr_schedule == "linear":
            return self.learning_rate * (1.0 - iteration / self.iterations)
        return self.learning_rate


class Teacher:
    """A scripted policy acting on the privileged observations of a swarm.

    ``spec``: a policy spec (:func:`training.evaluation.policy_factory`), built for the
    error-free world; ``config``: the world the student acts in; ``west_moves``: keep
    the westward part of its moves (else W -> stay, NW -> N, SW -> S).
    """

    def __init__(self, spec: str, config: SwarmConfig, west_moves: bool) -> None:
        from swarm_env.privileged import PerfectView

        from .evaluation import policy_factory

        self.view = PerfectView(config)
        self.name, factory = policy_factory(spec)
        self.policy = factory(self.view.config)
        self.west_moves = west_moves

    def reset(self, seed: int | None = None) -> None:
        self.policy.reset(seed)

    def __call__(self, swarm: Any) -> np.ndarray:
        """(N,) int64: the teacher's action for every agent of ``swarm`` now."""
        actions = np.asarray(self.policy(self.view.observe(swarm)), dtype=np.int64)
        return actions if self.west_moves else NO_WEST[actions]


class LabelledSamples:
    """The aggregate: (features, teacher action) pairs, the newest ``capacity`` kept.

    Features are stored as float16 (the features are within [-1, 1]; 3 significant digits).
    """

    def __init__(self, capacity: int, dim: int) -> None:
        self.capacity = int(capacity)
        self._x = np.empty((self.capacity, dim), dtype=np.float16)  # pages touched as filled
        self._y = np.empty(self.capacity, dtype=np.int64)
        self._next = 0
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(self, features: np.ndarray, labels: np.ndarray) -> None:
        """Append (M, dim) features and their (M,) labels, overwriting the oldest if full."""
        m = len(features)
        if m > self.capacity:
            features, labels, m = features[-self.capacity:], labels[-self.capacity:], \
                self.capacity
        first = min(m, self.capacity - self._next)
        self._x[self._next:self._next + first] = features[:first]
        self._y[self._next:self._next + first] = labels[:first]
        if first < m:
            self._x[:m - first] = features[first:]
            self._y[:m - first] = labels[first:]
        self._next = (self._next + m) % self.capacity
        self._size = min(self.capacity, self._size + m)

    def minibatches(self, batch_size: int, rng: np.random.Generator
                    ) -> Any:
        """Yield (features (B, dim) float32, labels (B,) int64): one pass in random order."""
        order = rng.permutation(self._size)
        for start in range(0, self._size, batch_size):
            rows = np.sort(order[start:start + batch_size])  # sorted: fewer cache misses
            yield self._x[rows].astype(np.float32), self._y[rows]


@dataclass(frozen=True)
class ImitationResult:
    """What :func:`imitate` did: the final model, the rows it logged, its time."""

    model_path: Path
    samples: int
    """Agent-samples labelled in all."""
    seconds: float
    rows: list[dict[str, float]]
    """One row per iteration (the columns of ``progress.csv``)."""


class WeightAverage:
    """An exponential moving average of ``params`` (torch tensors), updated per minibatch.

    The decay of update t is min(``decay``, (1 + t) / (10 + t)), so the early average is
    not held back by the initial weights. :meth:`swap` exchanges the average and the raw
    weights in place: the student acts, validates and is saved with the average, and trains
    its raw weights.
    """

    def __init__(self, params: list[Any], decay: float) -> None:
        self.params = list(params)
        self.decay = float(decay)
        self.average = [p.detach().clone() for p in self.params]
        self.updates = 0

    def update(self) -> None:
        """Fold the current weights into the average."""
        import torch

        decay = min(self.decay, (1 + self.updates) / (10 + self.updates))
        self.updates += 1
        with torch.no_grad():
            for average, param in zip(self.average, self.params):
                average.mul_(decay).add_(param.detach(), alpha=1.0 - decay)

    def swap(self) -> None:
        """Exchange the weights in place with the average (twice: back as they were)."""
        import torch

        with torch.no_grad():
            for average, param in zip(self.average, self.params):
                raw = param.detach().clone()
                param.copy_(average)
                average.copy_(raw)


def student_logits(policy: Any, features: Any) -> Any:
    """The SB3 policy's action logits (M, 9) of a (M, dim) float32 tensor."""
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def collect_episode(config: SwarmConfig, policy: Any, hparams: HyperParams,
                    teacher: Teacher, seed: int, beta: float
                    ) -> tuple[np.ndarray, np.ndarray, Any]:
    """One training episode from ``reset(seed)``: every agent takes the teacher's action with
    probability ``beta``, else its own sampled one. Returns (features (M, dim) float16,
    teacher actions (M,) int64, the final SwarmMetrics), M the active agent-steps."""
    import torch

    from swarm_env import Swarm

    swarm = Swarm(config)
    obs = swarm.reset(seed=seed)
    teacher.reset(seed)
    pipeline = FeaturePipeline.for_config(hparams.features, config, swarm.obs_columns,
                                          config.n_agents)
    rng = np.random.default_rng(seed)
    features, labels = [], []
    while not swarm.done:
        stacked = pipeline.push(obs)
        with torch.no_grad():
            logits = student_logits(policy, torch.as_tensor(stacked)).numpy()
        own = np.argmax(logits + rng.gumbel(size=logits.shape), axis=1)
        taught = teacher(swarm)
        active = swarm.alive
        features.append(stacked[active].astype(np.float16))
        labels.append(taught[active])
        acts = np.where(rng.random(len(own)) < beta, taught, own) if beta > 0 else own
        obs, *_ = swarm.step(acts.astype(np.int64))
    return np.concatenate(features), np.concatenate(labels), swarm.metrics()


def train_epochs(policy: Any, optimizer: Any, samples: LabelledSamples, epochs: int,
                 batch_size: int, rng: np.random.Generator,
                 average: WeightAverage | None = None) -> tuple[float, float]:
    """``epochs`` passes of cross-entropy over ``samples`` (``average`` updated after each
    step); returns (mean loss, accuracy) of the last pass (accuracy: the student's most
    likely action is the teacher's)."""
    import torch

    loss_sum = hits = 0.0
    for _ in range(epochs):
        loss_sum = hits = 0.0
        for x, y in samples.minibatches(batch_size, rng):
            target = torch.as_tensor(y)
            logits = student_logits(policy, torch.as_tensor(x))
            loss = torch.nn.functional.cross_entropy(logits, target)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            if average is not None:
                average.update()
            loss_sum += float(loss.detach()) * len(y)
            hits += float((logits.detach().argmax(1) == target).sum())
    return loss_sum / len(samples), hits / len(samples)


def episode_seeds(seed: int, count: int) -> list[int]:
    """``count`` training-episode seeds of run ``seed``, in 10,000..899,999 (never a test
    seed 1000..1004 of swarm compare, nor a validation seed from 999999 down)."""
    return [int(s) for s in np.random.default_rng(seed).integers(10_000, 900_000, size=count)]


def _write_progress(path: Path, rows: list[dict[str, float]]) -> None:
    from .atomic_files import write_text

    columns: list[str] = []
    for row in rows:
        columns += [c for c in row if c not in columns]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    write_text(path, text.getvalue())


def imitate(config: SwarmConfig, params: ImitationParams, hparams: HyperParams = STUDENT_DEFAULTS,
            seed: int = DEFAULT_SEED, out_dir: str | Path = "runs/imitate",
            plot: bool = True, log: Any = print) -> ImitationResult:
    """Run DAgger (module docstring), write the run directory, return what it did.

    ``config``: the student's world (its sensing errors are the student's; the teacher's
    are off); ``hparams``: the student's features, network and threads (``masked`` and
    ``normalize_obs`` are refused); ``log``: called with one line per iteration (None: quiet).
    """
    import torch

    from baselines import run_episode

    from .callbacks import eval_metrics, eval_seeds, save_model
    from .model_policy import LearnedPolicy
    from .train import make_env, make_model, set_threads

    if hparams.masked or hparams.normalize_obs or hparams.normalize_reward:
        raise ValueError("hparams is invalid for imitation: allowed masked=False, "
                         "normalize_obs=False and normalize_reward=False")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed={seed!r} is invalid: allowed an int >= 0")
    validation = eval_seeds(params.eval_seeds)
    teacher = Teacher(params.teacher, config, params.west_moves)
    set_threads(hparams.threads)
    out = Path(out_dir)
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    env = make_env(config, hparams.replace(n_swarms=1), seed)  # the spaces of the model
    model = make_model(env, hparams.replace(batch_size=hparams.n_steps * config.n_agents), seed)
    policy = model.policy
    actor = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    optimizer = torch.optim.Adam(actor, lr=params.learning_rate)
    average = WeightAverage(actor, params.ema_decay)
    eval_config = config.replace(track_coverage=True)
    metrics = eval_metrics(eval_config)
    rng = np.random.default_rng(seed)
    samples: LabelledSamples | None = None
    seeds = episode_seeds(seed, params.iterations * params.episodes)
    rows: list[dict[str, float]] = []
    labelled = 0
    start = time.perf_counter()
    extra = {"seed": seed, "imitation": asdict(params)}
    for i in range(params.iterations):
        beta = params.beta(i)
        finals = []
        for e in range(params.episodes):
            x, y, final = collect_episode(config, policy, hparams, teacher,
                                          seeds[i * params.episodes + e], beta)
            if samples is None:
                samples = LabelledSamples(params.max_samples, x.shape[1])
            samples.add(x, y)
            labelled += len(y)
            finals.append(final)
        for group in optimizer.param_groups:
            group["lr"] = params.lr(i)
        average.swap()  # the raw weights in place to train
        loss, accuracy = train_epochs(policy, optimizer, samples, params.epochs,
                                      params.batch_size, rng, average)
        average.swap()  # the average in place to act, validate and be saved
        model.num_timesteps = labelled
        student = LearnedPolicy(model, hparams, eval_config, deterministic=True)
        checks = [run_episode(eval_config, student, s).final for s in validation]
        row: dict[str, float] = {"time/total_timesteps": float(labelled),
                                 "time/time_elapsed": time.perf_counter() - start,
                                 "time/iterations": float(i + 1)}
        for name in metrics:
            row[f"swarm/{name}"] = float(np.mean([getattr(f, name) for f in finals]))
            row[f"eval/{name}"] = float(np.mean([getattr(f, name) for f in checks]))
        row.update({"imitate/beta": beta, "imitate/learning_rate": params.lr(i),
                    "imitate/loss": loss, "imitate/accuracy": accuracy,
                    "imitate/samples_kept": float(len(samples))})
        rows.append(row)
        _write_progress(out / "progress.csv", rows)
        save_model(model, out / "checkpoints" / f"iteration_{i + 1}.zip", config, hparams,
                   extra=extra)
        if log is not None:
            log(f"iteration {i + 1}/{params.iterations}: beta {beta:.2f}, loss {loss:.3f}, "
                f"accuracy {accuracy:.3f}, {labelled:,} samples, "
                f"{row['time/time_elapsed']:.0f} s | validation: spacing "
                f"{row['eval/spacing_in_tolerance']:.3f}, efficiency "
                f"{row['eval/efficiency']:.3f}, easterly {row['eval/easterly']:.1f} in")
    seconds = time.perf_counter() - start
    path = save_model(model, out / "model.zip", config, hparams,
                      extra={**extra, "seconds": round(seconds, 1)})
    env.close()
    if plot:
        from .curves import plot_learning_curve

        legends = {"eval_seeds": params.eval_seeds,
                   "training": "sampled actions, the teacher's with probability beta"}
        plot_learning_curve(out / "progress.csv", out / "learning_curve.png", **legends)
        plot_learning_curve(out / "progress.csv", out / "learning_curve_minutes.png",
                            x="minutes", **legends)
    return ImitationResult(path, labelled, seconds, rows)


def settled(rows: list[dict[str, float]], last: int = 5, within: float = 0.05) -> bool:
    """Whether the validation spacing of the ``last`` rows spans at most ``within``."""
    values = [r["eval/spacing_in_tolerance"] for r in rows[-last:]]
    return len(values) == last and max(values) - min(values) <= within


# -- the sub-command ---------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    from .hparams import FIELD_CHOICES
    from .train import add_world_flags

    add_world_flags(parser.add_argument_group("the world the student acts in"),
                    "The world (default: imperfect; the teacher sees it without error).")
    run = parser.add_argument_group("the run")
    run.add_argument("--seed", type=int, default=DEFAULT_SEED,
                     help=f"Seed of the episodes, the weights and the minibatches "
                          f"(default: {DEFAULT_SEED}).")
    run.add_argument("--out", default=None,
                     help="Run directory (default: runs/imitate-<preset>-seed<seed>).")
    add_field_arguments(parser.add_argument_group("imitation"), ImitationParams,
                        {"lr_schedule": LR_SCHEDULES})
    add_field_arguments(parser.add_argument_group("the student's features and network"),
                        HyperParams, FIELD_CHOICES, only=STUDENT_FIELDS, defaults=STUDENT_DEFAULTS)


def config_from_args(args: argparse.Namespace) -> SwarmConfig:
    """The student's world of the flags (coverage tracking off: imitation does not use it)."""
    from .train import world_overrides

    config = SwarmConfig.preset(args.preset, **world_overrides(args))
    return config.replace(track_coverage="mapped_fraction" in config.task.metrics)


def run(args: argparse.Namespace) -> int:
    from baselines.cli_common import check_output_folder

    from .hparams import fields_from_args

    out = args.out or f"runs/imitate-{args.preset}-seed{args.seed}"
    try:
        config = config_from_args(args)
        params = fields_from_args(ImitationParams, args)
        hparams = STUDENT_DEFAULTS.replace(**{name: getattr(args, name)
                                              for name in STUDENT_FIELDS})
        Teacher(params.teacher, config, params.west_moves)  # a bad spec: refused before any work
        if isinstance(args.seed, bool) or args.seed < 0:
            raise ValueError(f"--seed={args.seed!r} is invalid: allowed an int >= 0")
        check_output_folder(out, "--out")
    except (ValueError, FileNotFoundError) as err:
        print(f"swarm imitate: {err}")
        return 2
    result = imitate(config, params, hparams, args.seed, out)
    last = result.rows[-1]
    print(f"labelled {result.samples:,} agent-samples in {result.seconds:.1f} s "
          f"({result.seconds / 60:.1f} min); last validation (most likely actions, "
          f"{params.eval_seeds} seed{'s' if params.eval_seeds > 1 else ''}): spacing within "
          "tolerance "
          f"{last['eval/spacing_in_tolerance']:.3f}, efficiency {last['eval/efficiency']:.3f}, "
          f"easterly {last['eval/easterly']:.1f} in; settled (last 5 within 0.05): "
          f"{'yes' if settled(result.rows) else 'no'}")
    print(f"model: {result.model_path}")
    return 0
