"""The configuration's error and the checks every config value goes through.

A bad value raises :class:`ConfigError` (a ``ValueError``) naming the field and the
allowed values, before any state is touched.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class ConfigError(ValueError):
    """A configuration value out of range; the message names the field."""


def check(ok: bool, name: str, value: Any, allowed: str) -> None:
    """Raise ConfigError("{name}={value!r} is invalid: allowed {allowed}") unless ``ok``."""
    if not ok:
        raise ConfigError(f"{name}={value!r} is invalid: allowed {allowed}")


def is_int(value: Any) -> bool:
    """An int (Python or numpy), not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def is_real(value: Any) -> bool:
    """A finite real number (Python or numpy), not a bool."""
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)) and math.isfinite(value))
