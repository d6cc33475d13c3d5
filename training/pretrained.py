"""Trained policies that ship with the package, loaded by name: ``pretrained:NAME``.

``swarm compare --policies pretrained:imperfect`` (or ``--model pretrained:imperfect``)
and ``training.ModelPolicy("pretrained:imperfect")`` load
``training/pretrained/imperfect.zip`` with its sidecars (``.json``: the world and the
hyper-parameters it was trained with; ``.vecnormalize.pkl`` where it normalised), the files
``swarm train`` and ``swarm imitate`` write. ``imperfect`` is the imitation recipe's last
model, ``imperfect-ppo`` the PPO recipe's ``best.zip``, each mission's its PPO recipe's
``best.zip`` (``obstacles-imitation``: the imitation recipe's last model on ``obstacles``).
``docs/training.md`` says how each was trained (the recipe's command) and what it scored.
"""

from __future__ import annotations

from pathlib import Path

PREFIX: str = "pretrained:"
"""The spec prefix naming a shipped policy."""

PRETRAINED_DIR: Path = Path(__file__).with_name("pretrained")
"""Where the shipped policies lie (``NAME.zip`` and its sidecars)."""


def names() -> tuple[str, ...]:
    """The shipped policies' names, sorted."""
    return tuple(sorted(p.stem for p in PRETRAINED_DIR.glob("*.zip")))


def resolve(path: str | Path) -> str | Path:
    """``"pretrained:NAME"`` -> the path of ``NAME.zip``; any other path as it is.
    ValueError naming the allowed names for an unknown NAME."""
    if not (isinstance(path, str) and path.startswith(PREFIX)):
        return path
    name = path[len(PREFIX):]
    if name not in names():
        raise ValueError(f"policy {path!r} is invalid: allowed "
                         f"{', '.join(PREFIX + n for n in names()) or 'none (none shipped)'}")
    return PRETRAINED_DIR / f"{name}.zip"
