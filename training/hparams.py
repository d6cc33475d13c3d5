"""The training hyper-parameters: one dataclass, each field documented, each a CLI flag.

:class:`HyperParams` holds everything about *how* to train (PPO, the network,
the VecEnv layout, the observation features, threads); *what* to train on
(the world: preset, N, reward weights) is a :class:`swarm_env.SwarmConfig`.
Each field's ``help`` is its documentation and its ``--flag`` help text
(``add_arguments`` / ``from_args``); a bad value raises ``ValueError`` naming
the field and the allowed values.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, TypeVar

from swarm_env.features import FRAMES, FeatureSpec

LR_SCHEDULES: tuple[str, ...] = ("constant", "linear")
ACTIVATIONS: tuple[str, ...] = ("tanh", "relu")

_D = TypeVar("_D")


def _doc(default: Any, help: str) -> Any:
    """A dataclass field with its documentation (its ``--flag``'s help)."""
    return field(default=default, metadata={"help": help})


def is_int(v: Any) -> bool:
    """An int, not a bool."""
    return isinstance(v, int) and not isinstance(v, bool)


def is_real(v: Any) -> bool:
    """A finite int or float, not a bool."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class HyperParams:
    """How to train a shared policy with PPO (defaults: the documented recipe)."""

    learning_rate: float = _doc(1e-3, "Adam step size at the start of training.")
    lr_schedule: str = _doc("linear", f"Learning-rate schedule, one of {LR_SCHEDULES} "
                                      "(linear: decays to 0 at the last timestep).")
    n_steps: int = _doc(32, "Steps collected per slot (robot) per rollout; a rollout holds "
                            "n_steps * n_swarms * n_agents samples.")
    batch_size: int = _doc(5600, "Minibatch size, samples (default: a quarter of a rollout).")
    n_epochs: int = _doc(3, "Passes over each rollout.")
    gamma: float = _doc(0.98, "Discount factor per step.")
    gae_lambda: float = _doc(0.95, "GAE lambda (bias/variance trade-off of the advantage).")
    clip_range: float = _doc(0.2, "PPO's policy-ratio clip.")
    ent_coef: float = _doc(0.01, "Entropy bonus weight (at the start of training).")
    ent_schedule: str = _doc("constant", f"Entropy-weight schedule, one of {LR_SCHEDULES} "
                                         "(linear: decays to 0 at the last timestep).")
    vf_coef: float = _doc(0.5, "Value-loss weight.")
    max_grad_norm: float = _doc(0.5, "Gradient-norm clip.")
    target_kl: float | None = _doc(None, "Stop an update's epochs early past this KL "
                                         "(None: never).")
    net_arch: str = _doc("128,128", "Hidden layer sizes of the policy and of the value "
                                    "network (separate), comma-separated.")
    activation: str = _doc("tanh", f"Hidden activation, one of {ACTIVATIONS}.")
    n_swarms: int = _doc(2, "Independent swarms side by side in the VecEnv (decorrelation).")
    stagger: bool = _doc(True, "Cut the swarms' first episodes short at different steps, so "
                               "rollouts mix early and late episode phases.")
    frame: str = _doc("world", f"Observation features: sector directions in the {FRAMES[0]!r} "
                               f"or {FRAMES[1]!r} frame, or the core's {FRAMES[2]!r} columns.")
    n_stack: int = _doc(4, "Most recent observation frames stacked for the network.")
    band: bool = _doc(True, "Add each sector's range relative to the spacing band "
                             "(a well-scaled feature around the target spacing).")
    normalize_obs: bool = _doc(False, "Wrap the VecEnv in VecNormalize for observations.")
    normalize_reward: bool = _doc(False, "Wrap the VecEnv in VecNormalize for rewards.")
    easterly_target: float | None = _doc(
        400.0, "Adapt the progress reward's weight after each batch of ended training episodes "
              "so their mean easterly motion stays near this many inches (None: fixed weight).")
    easterly_rate: float = _doc(0.15, "How fast that weight adapts: it is multiplied by "
                                      "exp(rate * (target - easterly) / target) each time.")
    easterly_schedule: str = _doc("constant", "Schedule of that rate, one of "
                                              f"{LR_SCHEDULES} (linear: decays to 0 at the "
                                              "last timestep, so the weight settles as the "
                                              "learning rate does).")
    masked: bool = _doc(False, "Train sb3-contrib's MaskablePPO with the action masks "
                               "(moves into occupied cells are never sampled).")
    threads: int = _doc(1, "Torch and numba threads of this process.")

    def __post_init__(self) -> None:
        def check(ok: bool, name: str, allowed: str) -> None:
            if not ok:
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid: allowed {allowed}")

        check(is_real(self.learning_rate) and self.learning_rate > 0, "learning_rate",
              "a number > 0")
        check(self.lr_schedule in LR_SCHEDULES, "lr_schedule", f"one of {LR_SCHEDULES}")
        check(self.ent_schedule in LR_SCHEDULES, "ent_schedule", f"one of {LR_SCHEDULES}")
        for name in ("n_steps", "batch_size", "n_epochs", "n_swarms", "threads"):
            check(is_int(getattr(self, name)) and getattr(self, name) >= 1, name, "an int >= 1")
        check(is_int(self.n_steps) and self.n_steps >= 2, "n_steps", "an int >= 2")
        check(is_int(self.batch_size) and self.batch_size >= 2, "batch_size",
              "an int >= 2 (PPO normalises advantages over a minibatch)")
        for name in ("gamma", "gae_lambda"):
            check(is_real(getattr(self, name)) and 0 <= getattr(self, name) <= 1, name,
                  "a number in [0, 1]")
        check(is_real(self.clip_range) and self.clip_range > 0, "clip_range", "a number > 0")
        for name in ("ent_coef", "vf_coef"):
            check(is_real(getattr(self, name)) and getattr(self, name) >= 0, name,
                  "a number >= 0")
        check(is_real(self.max_grad_norm) and self.max_grad_norm > 0, "max_grad_norm",
              "a number > 0")
        check(self.target_kl is None or (is_real(self.target_kl) and self.target_kl > 0),
              "target_kl", "None or a number > 0")
        check(isinstance(self.net_arch, str) and _parse_arch(self.net_arch) is not None,
              "net_arch", "comma-separated ints >= 1, e.g. '128,128' ('' for none)")
        check(self.activation in ACTIVATIONS, "activation", f"one of {ACTIVATIONS}")
        for name in ("stagger", "normalize_obs", "normalize_reward", "masked", "band"):
            check(isinstance(getattr(self, name), bool), name, "True or False")
        check(self.frame in FRAMES, "frame", f"one of {FRAMES}")
        check(is_int(self.n_stack) and 1 <= self.n_stack <= 64, "n_stack", "an int in 1..64")
        check(is_real(self.easterly_rate) and self.easterly_rate > 0, "easterly_rate",
              "a number > 0")
        check(self.easterly_schedule in LR_SCHEDULES, "easterly_schedule",
              f"one of {LR_SCHEDULES}")
        check(self.easterly_target is None
              or (is_real(self.easterly_target) and self.easterly_target > 0),
              "easterly_target", "None or a number > 0 (inches)")

    @property
    def features(self) -> FeatureSpec:
        """The observation features these hyper-parameters ask for."""
        return FeatureSpec(frame=self.frame, n_stack=self.n_stack, band=self.band)

    @property
    def hidden_layers(self) -> list[int]:
        """``net_arch`` as a list of layer sizes."""
        return _parse_arch(self.net_arch) or []

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> HyperParams:
        """Build from a dict (e.g. a saved run); unknown keys are an error."""
        return fields_from_dict(cls, values, "hyper-parameter")

    def replace(self, **changes: Any) -> HyperParams:
        return dataclasses.replace(self, **changes)


def _parse_arch(text: str) -> list[int] | None:
    if text.strip() == "":
        return []
    try:
        sizes = [int(part) for part in text.split(",")]
    except ValueError:
        return None
    return sizes if all(s >= 1 for s in sizes) else None


def _optional_float(text: str) -> float | None:
    return None if text.strip().lower() in ("none", "") else float(text)


FIELD_CHOICES: dict[str, tuple[str, ...]] = {
    "lr_schedule": LR_SCHEDULES, "ent_schedule": LR_SCHEDULES, "easterly_schedule": LR_SCHEDULES,
    "activation": ACTIVATIONS, "frame": FRAMES}


def fields_from_dict(cls: type[_D], values: dict[str, Any], what: str) -> _D:
    """``cls(**values)`` of a dataclass, refusing unknown keys (ValueError naming them and
    the allowed ``what`` names)."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ValueError(f"unknown {what}(s) {unknown}: allowed {sorted(names)}")
    return cls(**values)


def add_field_arguments(group: Any, cls: type, choices: dict[str, tuple[str, ...]],
                        optional_floats: tuple[str, ...] = (),
                        only: tuple[str, ...] | None = None, defaults: Any = None) -> None:
    """One ``--flag`` per field of the documented dataclass ``cls`` (its ``help`` metadata
    and default): booleans as ``--x / --no-x``, ``optional_floats`` as ``FLOAT|none``,
    ``choices`` where given; ``only``: just these fields; ``defaults``: an instance whose
    values are the defaults (``cls()`` if None)."""
    defaults = cls() if defaults is None else defaults
    for f in dataclasses.fields(cls):
        if only is not None and f.name not in only:
            continue
        flag = "--" + f.name.replace("_", "-")
        default = getattr(defaults, f.name)
        text = f"{f.metadata['help']} (default: {default})"
        if isinstance(default, bool):
            group.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction,
                               default=default, help=text)
        elif f.name in optional_floats:
            group.add_argument(flag, dest=f.name, type=_optional_float, default=default,
                               metavar="FLOAT|none", help=text)
        else:
            group.add_argument(flag, dest=f.name, type=type(default), default=default,
                               choices=choices.get(f.name), help=text)


def fields_from_args(cls: type[_D], args: argparse.Namespace) -> _D:
    """The dataclass ``cls`` of parsed arguments (the flags of :func:`add_field_arguments`)."""
    return cls(**{f.name: getattr(args, f.name) for f in dataclasses.fields(cls)})


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """One ``--flag`` per :class:`HyperParams` field (``--n-steps``, ``--no-stagger``, ...)."""
    group = parser.add_argument_group("PPO and training hyper-parameters")
    add_field_arguments(group, HyperParams, FIELD_CHOICES, ("target_kl", "easterly_target"))


def from_args(args: argparse.Namespace) -> HyperParams:
    """The :class:`HyperParams` of parsed arguments (the flags of :func:`add_arguments`)."""
    return fields_from_args(HyperParams, args)
