"""Reward terms as components: each term is named, computed and documented here, once.

``reward = sum over terms of weight x term``, per agent and step; the weights are the
fields of ``RewardConfig`` of the same names (made from :data:`REWARD_TERMS`), and every
term is also handed out per agent in ``info["reward_terms"]``. The config, the core, the
VecEnv, the training CLI (``--reward-NAME``) and the docs read :data:`REWARD_TERMS`.

A new term is one :class:`RewardTerm` here: its name, default weight, a line of docs and a
kernel filling its (N,) float32 row (zero for agents that did not act this step).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class RewardTerm:
    """One named reward term.

    ``kernel(acted, dx, blocked, nearest, band_lo2, band_hi2, share, out)`` fills ``out``
    (N,) float32 for one step, from what every term may read (arrays (N,)): ``acted`` bool
    (the agents that acted: only they are rewarded), ``dx`` int64 cells moved east (-1, 0,
    1), ``blocked`` bool (asked to move and stayed), ``nearest`` int64 squared distance to
    the true nearest alive neighbour after the move (-1: none within the spacing band's
    upper edge), the spacing band squared (inches^2) and ``share`` (cells newly swept by
    the sensor net over the acting agents). A numba kernel, or any callable.
    """

    name: str
    default_weight: float
    doc: str
    kernel: Callable[..., None]
    needs_coverage: bool = False
    """True: a non-zero weight needs ``SwarmConfig.track_coverage``."""


@njit(cache=True)
def _progress(acted, dx, blocked, nearest, lo2, hi2, share, out):
    zero = np.float32(0.0)
    for i in range(acted.shape[0]):
        out[i] = np.float32(dx[i]) if acted[i] else zero


@njit(cache=True)
def _spacing(acted, dx, blocked, nearest, lo2, hi2, share, out):
    one = np.float32(1.0)
    zero = np.float32(0.0)
    for i in range(acted.shape[0]):
        out[i] = one if acted[i] & (nearest[i] >= lo2) & (nearest[i] <= hi2) else zero


@njit(cache=True)
def _blocked(acted, dx, blocked, nearest, lo2, hi2, share, out):
    one = np.float32(1.0)
    zero = np.float32(0.0)
    for i in range(acted.shape[0]):
        out[i] = one if acted[i] & blocked[i] else zero


@njit(cache=True)
def _coverage(acted, dx, blocked, nearest, lo2, hi2, share, out):
    value = np.float32(share)
    zero = np.float32(0.0)
    for i in range(acted.shape[0]):
        out[i] = value if acted[i] else zero


@njit(cache=True)
def weighted_sum(terms, weights, out):
    """out[i] = weights[0] terms[0, i] + weights[1] terms[1, i] + ..., in float32, left to
    right. ``terms`` (K, N) float32, ``weights`` (K,) float32."""
    for i in range(terms.shape[1]):
        total = weights[0] * terms[0, i]
        for k in range(1, terms.shape[0]):
            total = total + weights[k] * terms[k, i]
        out[i] = total


REWARD_TERMS: tuple[RewardTerm, ...] = (
    RewardTerm("progress", 0.1, "cells moved east this step (-1, 0 or 1)", _progress),
    RewardTerm("spacing", 1.0, "1 if the true nearest alive neighbour is within "
               "spacing_target +/- spacing_tolerance inches after the move, else 0", _spacing),
    RewardTerm("blocked", -0.2, "1 if the agent asked to move and stayed, else 0", _blocked),
    RewardTerm("coverage", 0.0, "cells newly swept by the team's sensor net this step "
               "divided by the number of acting agents (a team term, shared equally)",
               _coverage, needs_coverage=True),
)
"""Every reward term, in the order of ``info["reward_terms"]`` and of the weights."""

TERM_NAMES: tuple[str, ...] = tuple(t.name for t in REWARD_TERMS)
"""The terms' names (= ``RewardConfig``'s weight fields)."""


def compute_rewards(acted: np.ndarray, dx: np.ndarray, blocked: np.ndarray,
                    nearest: np.ndarray, band_sq: tuple[float, float], share: float,
                    weights: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(rewards (N,) float32, {name: (N,) float32 term}) of one step (the arguments are the
    kernels', see :class:`RewardTerm`); ``weights`` (len(REWARD_TERMS),) float32 in
    ``REWARD_TERMS`` order."""
    rows = np.empty((len(REWARD_TERMS), acted.shape[0]), dtype=np.float32)
    lo2, hi2 = band_sq
    for k, term in enumerate(REWARD_TERMS):
        term.kernel(acted, dx, blocked, nearest, lo2, hi2, share, rows[k])
    rewards = np.empty(acted.shape[0], dtype=np.float32)
    weighted_sum(rows, weights, rewards)
    return rewards, dict(zip(TERM_NAMES, rows))


def describe() -> str:
    """The terms as Markdown bullets (name, default weight, what it measures)."""
    return "\n".join(f"- `{t.name}` ({t.default_weight:g}): {t.doc}" for t in REWARD_TERMS)
