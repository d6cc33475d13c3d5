"""``swarm compare``: policies side by side on the same presets and seeds.

By default: the paper's scripted SPF controller, a random policy and the
always-east policy, plus every ``--model PATH`` (a model saved by ``swarm
train``), on the ``imperfect`` preset over seeds 1000..1004 (seeds the
training run never used: it seeds its swarms 0, 1, ...). Prints one table per
preset, mean +/- standard deviation over seeds of: easterly motion (inches),
motion efficiency, spacing within tolerance (fraction of agents), covered
area now and swept area (square inches), blocked moves and deaths. Trained
models take their most likely action (``--stochastic``: a seeded sample).
``--json PATH`` writes the same numbers (and each seed's value); a figure
(``--figure``, default ``runs/compare-<preset>.png``) shows each policy's
swarm at the end of the first seed's episode side by side, and the metrics
over time (means over seeds).

Any :class:`swarm_env.policies.Policy` can join: ``--policies
mypackage.mymodule:make_policy`` calls ``make_policy(config)``.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from swarm_env.config import PRESETS, SwarmConfig
from swarm_env.missions import scaled_steps

from .evaluation import TABLE_METRICS, PolicyRuns, policy_factory, run_policy

HELP = "Compare the scripted controller, trained models, random and always-east on the same seeds."

DEFAULT_SEEDS: tuple[int, ...] = (1000, 1001, 1002, 1003, 1004)
DEFAULT_POLICIES: tuple[str, ...] = ("paper", "random", "east")

_HEADERS: dict[str, str] = {
    "easterly": "easterly (in)", "efficiency": "efficiency",
    "spacing_in_tolerance": "spacing ok", "covered_area": "covered (in^2)",
    "swept_area": "swept (in^2)", "blocked_moves": "blocked", "deaths": "deaths",
}
_FORMATS: dict[str, str] = {
    "easterly": "{:.1f}", "efficiency": "{:.3f}", "spacing_in_tolerance": "{:.3f}",
    "covered_area": "{:.0f}", "swept_area": "{:.0f}", "blocked_moves": "{:.0f}",
    "deaths": "{:.1f}",
}


def compare(config: SwarmConfig, policies: Sequence[str], seeds: Sequence[int],
            deterministic: bool = True, record_every: int = 10) -> list[PolicyRuns]:
    """Run every policy spec on ``config`` for every seed; one PolicyRuns per policy."""
    if len(policies) == 0:
        raise ValueError("policies is empty: allowed one or more policy specs")
    factories = _distinct_names(policies, [policy_factory(s, deterministic) for s in policies])
    built = [(name, factory(config)) for name, factory in factories]  # every model loads,
    return [run_policy(name, lambda _config, p=policy: p, config, seeds, record_every)
            for name, policy in built]  # or fails, before the first episode


def check_inputs(args: argparse.Namespace, policies: Sequence[str]) -> None:
    """Every model file (``model:PATH``, ``--model``) whole and readable, every output
    path writable; ValueError / FileNotFoundError naming the first that is not. Before
    any episode runs."""
    from baselines.cli_common import check_output_path

    from .pretrained import resolve as resolve_pretrained
    from .run_files import check_model_files, sidecar_paths

    for spec in policies:
        policy_factory(spec)  # a known name, model:PATH or module:function
        if spec.startswith(("model:", "pretrained:")):
            path = (spec[len("model:"):] if spec.startswith("model:")
                    else str(resolve_pretrained(spec)))
            if not sidecar_paths(path)[0].exists():
                raise FileNotFoundError(f"--model {path!r}: {sidecar_paths(path)[0]} not found")
            check_model_files(path)
    check_output_path(args.json, "--json", make_folder=True)
    if not args.no_figure:
        for preset in args.presets:
            check_output_path(str(_figure_path(args, preset)), "--figure", make_folder=True)


def _distinct_names(specs: Sequence[str], factories: list[tuple[str, Any]]
                    ) -> list[tuple[str, Any]]:
    """Policies whose display names clash (two runs in folders of the same name, two
    modules' functions of the same name) are shown by their whole spec instead; the same
    spec twice is refused (the table and the JSON are keyed by name)."""
    repeated = sorted({s for s in specs if list(specs).count(s) > 1})
    if repeated:
        raise ValueError(f"policies: {repeated[0]!r} is given twice: allowed each once")
    names = [name for name, _ in factories]
    return [(spec if names.count(name) > 1 else name, factory)
            for spec, (name, factory) in zip(specs, factories)]


def format_table(preset: str, runs: Sequence[PolicyRuns]) -> str:
    """A Markdown table: one row per policy, mean +/- std over seeds per metric."""
    n_seeds = len(runs[0].seeds) if runs else 0
    metrics = runs[0].metric_names() if runs else TABLE_METRICS
    head = ["policy"] + [_HEADERS.get(m, m) for m in metrics]
    lines = [f"{preset}, {n_seeds} seeds (mean +/- std)", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for run in runs:
        summary = run.summary()
        cells = [run.policy]
        for metric in metrics:
            fmt = _FORMATS.get(metric, "{:.3f}")
            cells.append(f"{fmt.format(summary[metric]['mean'])} +/- "
                         f"{fmt.format(summary[metric]['std'])}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def to_json(results: dict[str, list[PolicyRuns]], seeds: Sequence[int]) -> dict[str, Any]:
    """{"seeds", "metrics", "presets": {preset: {policy: {metric: {mean, std, values}}}}}."""
    first = next((runs[0] for runs in results.values() if runs), None)
    metrics = first.metric_names() if first is not None else TABLE_METRICS
    return {"seeds": [int(s) for s in seeds], "metrics": list(metrics),
            "presets": {preset: {run.policy: run.summary() for run in runs}
                        for preset, runs in results.items()}}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--presets", nargs="+", choices=PRESETS, default=["imperfect"],
                        help="Worlds to compare on (default: imperfect).")
    parser.add_argument("--policies", nargs="+", default=list(DEFAULT_POLICIES),
                        help="Policy specs: paper, random, east, paper:residual_decay=0.9,"
                             "angle_gain=-0.5 (the paper's remedies), model:PATH, "
                             "pretrained:NAME, rllib:PATH or module:function "
                             f"(default: {' '.join(DEFAULT_POLICIES)}).")
    parser.add_argument("--model", action="append", default=[], metavar="PATH",
                        help="A trained model (.zip or run directory, or pretrained:NAME); "
                             "repeatable.")
    parser.add_argument("--seeds", nargs="+", type=int, default=list(DEFAULT_SEEDS),
                        help="Evaluation seeds (default: 1000..1004).")
    parser.add_argument("--n-agents", type=int, default=None,
                        help="Robots per swarm (default: the preset's 350).")
    parser.add_argument("--max-steps", type=_max_steps, default=None,
                        help="Episode length: steps, or 'scaled' (the preset's, stretched as "
                             "the drop's side grows with --n-agents: 500 sqrt(N / 350) for the "
                             "paper's runs; swarm_env.missions.scaled_steps) (default: the "
                             "preset's 500).")
    parser.add_argument("--stochastic", dest="deterministic", action="store_false",
                        help="Models sample their actions (seeded) instead of taking the most "
                             "likely one.")
    parser.add_argument("--json", default=None, metavar="PATH", help="Write the numbers here.")
    parser.add_argument("--figure", default=None, metavar="PATH",
                        help="Figure path (default: runs/compare-<preset>.png; several presets "
                             "get -<preset> appended).")
    parser.add_argument("--no-figure", action="store_true", help="Do not draw the figure.")
    parser.add_argument("--bars", default=None, metavar="PATH",
                        help="Also draw the trade-off figure here: efficiency, spacing, covered "
                             "and swept area per policy, as bars (several presets get "
                             "-<preset> appended).")
    parser.add_argument("--threads", type=int, default=1, help="Torch and numba threads.")


SCALED = "scaled"
"""``--max-steps scaled``: the preset's episode stretched with the swarm's side."""


def _max_steps(text: str) -> int | str:
    """``--max-steps``: a positive int, or ``SCALED``."""
    if text == SCALED:
        return SCALED
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"invalid value {text!r}: allowed an int >= 1 or "
                                         f"{SCALED!r}")
    return value


def _preset_configs(presets: list[str], n_agents: int | None,
                    max_steps: int | str | None) -> dict[str, SwarmConfig]:
    """Each preset's config at ``n_agents`` (its density kept) and ``max_steps`` (an int, or
    ``SCALED``: ``missions.scaled_steps``; None: the preset's)."""
    configs = {}
    for preset in presets:
        overrides: dict[str, Any] = {}
        if n_agents is not None:
            overrides["n_agents"] = n_agents
        if max_steps == SCALED:
            base = SwarmConfig.preset(preset)
            overrides["max_steps"] = scaled_steps(base, base.n_agents if n_agents is None
                                                  else n_agents)
        elif max_steps is not None:
            overrides["max_steps"] = max_steps
        configs[preset] = SwarmConfig.preset(preset, **overrides)
    return configs


def _figure_path(args: argparse.Namespace, preset: str, given: str | None = None) -> Path:
    safe = preset.replace("+", "_")
    given = args.figure if given is None else given
    if given is None:
        return Path("runs") / f"compare-{safe}.png"
    path = Path(given)
    if len(args.presets) == 1:
        return path
    return path.with_name(f"{path.stem}-{safe}{path.suffix or '.png'}")


def run(args: argparse.Namespace) -> int:
    from .train import set_threads

    policies = list(args.policies) + [path if path.startswith("pretrained:") else f"model:{path}"
                                      for path in args.model]
    try:
        set_threads(args.threads)
        configs = _preset_configs(args.presets, args.n_agents, args.max_steps)
        check_inputs(args, policies)
        results = {p: compare(c, policies, args.seeds, args.deterministic)
                   for p, c in configs.items()}
    except (ValueError, FileNotFoundError) as err:
        print(f"swarm compare: {err}")
        return 2
    for preset, runs in results.items():
        print(format_table(preset, runs))
        print()
        if not args.no_figure:
            from .compare_figure import draw_comparison

            path = draw_comparison(preset, runs, _figure_path(args, preset))
            print(f"figure: {path}")
        if args.bars:
            from .tradeoff_figure import draw_tradeoff

            n = len(runs[0].seeds) if runs else 0
            path = draw_tradeoff(f"{preset}, {n} seeds: what each policy buys", runs,
                                 _figure_path(args, preset, args.bars))
            print(f"bars: {path}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(to_json(results, args.seeds), indent=2) + "\n")
        print(f"json: {args.json}")
    return 0
