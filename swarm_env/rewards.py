"""Reward terms as components: each term is named, computed and documented here, once.

``reward = sum over terms of weight x term``, per agent and step; the weights are the
fields of ``RewardConfig`` of the same names (made from :data:`REWARD_TERMS`), and every
term is also handed out per agent in ``info["reward_terms"]``. The config, the core, the
VecEnv, the training CLI (``--reward-NAME``) and the docs read :data:`REWARD_TERMS`.

A new term is one :class:`RewardTerm` here: its name, default weight, a line of docs and a
compiled function giving its value for one agent (zero for agents that did not act this
step). One kernel, generated from the registry (:func:`_build_step_kernel`), computes every
term and the weighted sum in a single pass over the agents.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class RewardTerm:
    """One named reward term.

    ``value(i, acted, dx, blocked, nearest, band_lo2, band_hi2, share, along, gap, approach,
    contour_band) -> float32``: the term of agent i for one step, a numba function
    (``@njit(inline="always")``) reading what every term may read (arrays (N,)): ``acted``
    bool (the agents that acted: only they are rewarded), ``dx`` int64 cells moved east
    (-1, 0, 1), ``blocked`` bool (asked to move and stayed), ``nearest`` int64 squared
    distance to the true nearest alive neighbour after the move (-1: none within the spacing
    band's upper edge), the spacing band squared (inches^2), ``share`` (cells newly swept by
    the sensor net over the acting agents), ``along`` float32 inches moved along the
    operator's command, ``gap`` float32 inches from the mission's contour after the move,
    ``approach`` float32 inches that gap shrank this step and ``contour_band`` (inches,
    ``task.contour_band``). ``along``, ``gap`` and ``approach`` are computed only where a
    term that reads them has a non-zero weight (else ``TaskSignals.zeros``: no motion along
    a command, no agent on a contour).
    """

    name: str
    default_weight: float
    doc: str
    value: Callable[..., np.float32]
    needs: str | None = None
    """What a non-zero weight needs of the world: ``"coverage"`` (``track_coverage``),
    ``"command"`` (``task.commands``) or ``"contour"`` (exactly one plume in
    ``layers.plumes``: the contour ``task.contour_level`` of it); None: nothing."""


_ZERO = np.float32(0.0)
_ONE = np.float32(1.0)


@njit(cache=True, inline="always")
def _progress(i, acted, dx, blocked, nearest, lo2, hi2, share, along, gap, approach, band):
    return np.float32(dx[i]) if acted[i] else _ZERO


@njit(cache=True, inline="always")
def _spacing(i, acted, dx, blocked, nearest, lo2, hi2, share, along, gap, approach, band):
    return _ONE if acted[i] & (nearest[i] >= lo2) & (nearest[i] <= hi2) else _ZERO


@njit(cache=True, inline="always")
def _blocked(i, acted, dx, blocked, nearest, lo2, hi2, share, along, gap, approach, band):
    return _ONE if acted[i] & blocked[i] else _ZERO


@njit(cache=True, inline="always")
def _coverage(i, acted, dx, blocked, nearest, lo2, hi2, share, along, gap, approach, band):
    return np.float32(share) if acted[i] else _ZERO


@njit(cache=True, inline="always")
def _command(i, acted, dx, blocked, nearest, lo2, hi2, share, along, gap, approach, band):
    return along[i] if acted[i] else _ZERO


@njit(cache=True, inline="always")
def _contour(i, acted, dx, blocked, nearest, lo2, hi2, share, along, gap, approach, band):
    return _ONE if acted[i] & (gap[i] <= band) else _ZERO


@njit(cache=True, inline="always")
def _contour_approach(i, acted, dx, blocked, nearest, lo2, hi2, share, along, gap, approach, band):
    return approach[i] if acted[i] else _ZERO


REWARD_TERMS: tuple[RewardTerm, ...] = (
    RewardTerm("progress", 0.1, "cells moved east this step (-1, 0 or 1)", _progress),
    RewardTerm("spacing", 1.0, "1 if the true nearest alive neighbour is within "
               "spacing_target +/- spacing_tolerance inches after the move, else 0", _spacing),
    RewardTerm("blocked", -0.2, "1 if the agent asked to move and stayed, else 0", _blocked),
    RewardTerm("coverage", 0.0, "cells newly swept by the team's sensor net this step "
               "divided by the number of acting agents (a team term, shared equally)",
               _coverage, needs="coverage"),
    RewardTerm("command", 0.0, "inches moved along the operator's command in force "
               "(task.commands; -1.41..1.41)", _command, needs="command"),
    RewardTerm("contour", 0.0, "1 if the agent is within task.contour_band inches of the "
               "contour c = task.contour_level of the one plume after the move, else 0",
               _contour, needs="contour"),
    RewardTerm("contour_approach", 0.0, "inches the agent came closer to that contour this "
               "step (its distance to it before the move minus after)", _contour_approach,
               needs="contour"),
)
"""Every reward term, in the order of ``info["reward_terms"]`` and of the weights."""

TERM_NAMES: tuple[str, ...] = tuple(t.name for t in REWARD_TERMS)
"""The terms' names (= ``RewardConfig``'s weight fields)."""


def _build_step_kernel(terms: Sequence[RewardTerm]) -> Callable[..., None]:
    """A kernel ``(acted, dx, blocked, nearest, lo2, hi2, share, weights, rows, rewards)`` that
    writes rows[k, i] = terms[k].value(i, ...) and rewards[i] = weights[0] rows[0, i] +
    weights[1] rows[1, i] + ... (float32, left to right) in one pass: generated from the
    registry, so a term is named nowhere else and a step makes one call however many terms
    there are. Compiled on first use in each process (generated code is not cached)."""
    args = "i, acted, dx, blocked, nearest, lo2, hi2, share, along, gap, approach, band"
    head = ("def step_kernel(acted, dx, blocked, nearest, lo2, hi2, share, along, gap, approach, "
            "band, weights, rows, rewards):")
    lines = [head, "    for i in range(acted.shape[0]):"]
    for k in range(len(terms)):
        lines.append(f"        v{k} = term{k}({args})")
        lines.append(f"        rows[{k}, i] = v{k}")
    total = " + ".join(f"weights[{k}] * v{k}" for k in range(len(terms)))
    lines.append(f"        rewards[i] = {total}")
    namespace: dict[str, object] = {f"term{k}": t.value for k, t in enumerate(terms)}
    exec("\n".join(lines), namespace)  # noqa: S102 - source made above from the registry
    return njit(namespace["step_kernel"])


_step_kernel = _build_step_kernel(REWARD_TERMS)


@dataclass(frozen=True)
class TaskSignals:
    """What the mission terms read of one step, (N,) float32 each: ``along`` (inches moved
    along the command), ``gap`` (inches from the contour after the move), ``approach``
    (inches that gap shrank), and the contour band (inches). Those no term with a non-zero
    weight reads are :meth:`zeros`'s."""

    along: np.ndarray
    gap: np.ndarray
    approach: np.ndarray
    contour_band: float = 0.0

    @staticmethod
    def zeros(n: int) -> TaskSignals:
        """No mission signal: ``along`` and ``approach`` zeros, ``gap`` infinite (no agent
        is on a contour that is not computed)."""
        zero = np.zeros(n, dtype=np.float32)
        return TaskSignals(zero, np.full(n, np.inf, dtype=np.float32), zero)


def compute_rewards(acted: np.ndarray, dx: np.ndarray, blocked: np.ndarray,
                    nearest: np.ndarray, band_sq: tuple[float, float], share: float,
                    weights: np.ndarray, task: TaskSignals | None = None,
                    rows: np.ndarray | None = None
                    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(rewards (N,) float32, {name: (N,) float32 term}) of one step (the arguments are the
    terms', see :class:`RewardTerm`; ``task`` None: zeros); ``weights``
    (len(REWARD_TERMS),) float32 in ``REWARD_TERMS`` order. ``rows``: a (len(REWARD_TERMS),
    N) float32 C-ordered array the terms are written to (and the dict's values are views
    of), or None for a new one."""
    n = acted.shape[0]
    task = TaskSignals.zeros(n) if task is None else task
    if rows is None:
        rows = np.empty((len(REWARD_TERMS), n), dtype=np.float32)
    rewards = np.empty(n, dtype=np.float32)
    _step_kernel(acted, dx, blocked, nearest, band_sq[0], band_sq[1], np.float32(share),
                 task.along, task.gap, task.approach, np.float32(task.contour_band),
                 weights, rows, rewards)
    return rewards, dict(zip(TERM_NAMES, rows))


def describe() -> str:
    """The terms as Markdown bullets (name, default weight, what it measures)."""
    return "\n".join(f"- `{t.name}` ({t.default_weight:g}): {t.doc}" for t in REWARD_TERMS)
