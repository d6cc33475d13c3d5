"""Initial dispersions: where the agents stand at reset.

Each function returns (N, 2) int64 positions in distinct cells. Agent ids are
given in row-major order of the cells (south to north, then west to east), so
that agents near in space are near in memory: a large swarm's step then reads
its per-agent arrays almost in order (at a million agents, about twice as fast
as with ids in random order).
"""

from __future__ import annotations

import math

import numpy as np

from .config import DispersionConfig, SwarmConfig
from .layers import World


class PositionsError(ValueError):
    """Positions passed in ``reset(options={"positions": ...})`` that cannot be used."""


def _distinct_cells_in_square(rng: np.random.Generator, n: int, side: int,
                              origin: tuple[int, int], world: World | None = None,
                              name: str = "side") -> np.ndarray:
    """n distinct cells uniform in the square, row-major order; with a world whose
    obstacles reach into the square, uniform over its free cells (PositionsError naming
    ``name`` when fewer than n are free)."""
    free = _free_cells(side, origin, world)
    if free is None:  # no obstacle in the square: the paper's draw
        flat = np.sort(rng.choice(side * side, size=n, replace=False).astype(np.int64))
    else:
        if len(free) < n:
            raise PositionsError(f"{name}={side} is too small: the square at {origin} has "
                                 f"{len(free)} cells free of obstacles, {n} agents need {n}")
        flat = np.sort(free[rng.choice(len(free), size=n, replace=False)])
    return np.stack([flat % side + origin[0], flat // side + origin[1]], axis=1)


def _free_cells(side: int, origin: tuple[int, int], world: World | None) -> np.ndarray | None:
    """Row-major indices (int64) of the square's cells that are not obstacles, or None when
    the world has no obstacle inside the square."""
    if world is None or not world.has_obstacles:
        return None
    h, w = world.obstacles.shape
    ox, oy = world.obstacles_origin
    if ox >= origin[0] + side or oy >= origin[1] + side or ox + w <= origin[0] \
            or oy + h <= origin[1]:
        return None
    blocked = np.zeros((side, side), dtype=bool)
    x0, y0 = max(ox, origin[0]), max(oy, origin[1])
    x1, y1 = min(ox + w, origin[0] + side), min(oy + h, origin[1] + side)
    blocked[y0 - origin[1]:y1 - origin[1], x0 - origin[0]:x1 - origin[0]] = \
        world.obstacles[y0 - oy:y1 - oy, x0 - ox:x1 - ox] != 0
    if not blocked.any():
        return None
    return np.flatnonzero(~blocked.ravel()).astype(np.int64)


def batch_drop(rng: np.random.Generator, n: int, cfg: DispersionConfig,
               world: World | None = None) -> np.ndarray:
    """The paper's batch drop: distinct cells uniform in a ``side`` x ``side`` square
    (its cells free of obstacles)."""
    return _distinct_cells_in_square(rng, n, cfg.side, cfg.origin, world, "side")


def uniform_spread(rng: np.random.Generator, n: int, cfg: DispersionConfig,
                   world: World | None = None) -> np.ndarray:
    """Distinct cells uniform over a larger square (one agent per uniform_spacing**2 by default)."""
    side = cfg.spread_side or max(1, math.ceil(cfg.uniform_spacing * math.sqrt(n)))
    return _distinct_cells_in_square(rng, n, side, cfg.origin, world, "spread_side")


def line(rng: np.random.Generator, n: int, cfg: DispersionConfig,
         world: World | None = None) -> np.ndarray:
    """A north-south line of agents ``line_spacing`` apart (no randomness)."""
    del rng
    ys = np.arange(n, dtype=np.int64) * cfg.line_spacing + cfg.origin[1]
    positions = np.stack([np.full(n, cfg.origin[0], dtype=np.int64), ys], axis=1)
    if world is not None:
        check_not_blocked(positions, world, "dispersion (line)")
    return positions


def check_not_blocked(positions: np.ndarray, world: World, field: str) -> None:
    """PositionsError naming ``field`` and the first agent on an obstacle cell."""
    if not world.has_obstacles:
        return
    on = world.blocked(positions)
    if on.any():
        i = int(np.flatnonzero(on)[0])
        raise PositionsError(f"{field}: agent {i} at {tuple(int(v) for v in positions[i])} "
                             f"stands on an obstacle cell ({int(on.sum())} agents do)")


DISPERSION_FUNCTIONS = {"batch": batch_drop, "uniform": uniform_spread, "line": line}


def initial_positions(rng: np.random.Generator, config: SwarmConfig,
                      world: World | None = None) -> np.ndarray:
    """Positions (N, 2) int64 from the configured dispersion (checked first, before any
    draw), never on an obstacle of ``world``."""
    check_dispersion(config)
    return DISPERSION_FUNCTIONS[config.dispersion.kind](rng, config.n_agents, config.dispersion,
                                                        world)


def check_dispersion(config: SwarmConfig) -> None:
    """The dispersion must hold n_agents distinct cells within |x|, |y| < 2**30, and lie
    inside the arena if there is one; ``PositionsError`` names the field otherwise."""
    d, n = config.dispersion, config.n_agents
    x0, y0 = d.origin
    if d.kind == "line":
        x1, y1 = x0, y0 + (n - 1) * d.line_spacing
    else:
        name = "side" if d.kind == "batch" else "spread_side"
        side = d.side if d.kind == "batch" else (
            d.spread_side or max(1, math.ceil(d.uniform_spacing * math.sqrt(n))))
        if side * side < n:
            raise PositionsError(f"{name}={side} is too small: {n} agents need at least {n} "
                                 f"cells (side >= {math.isqrt(n - 1) + 1})")
        x1, y1 = x0 + side - 1, y0 + side - 1
    if max(abs(x0), abs(y0), abs(x1), abs(y1)) >= 2**30:
        raise PositionsError(f"origin={d.origin} is invalid: the {d.kind} dispersion must stay "
                             "within |x|, |y| < 2**30")
    if config.arena is not None:
        width, height = config.arena
        if x0 < 0 or y0 < 0 or x1 >= width or y1 >= height:
            raise PositionsError(
                f"dispersion: the {d.kind} over x {x0}..{x1}, y {y0}..{y1} is outside the arena "
                f"0..{width - 1} x 0..{height - 1} (change origin, side, spread_side or "
                "line_spacing, or pass options['positions'])")


def check_in_arena(positions: np.ndarray, arena: tuple[int, int] | None, field: str) -> None:
    if arena is None:
        return
    width, height = arena
    outside = ((positions[:, 0] < 0) | (positions[:, 0] >= width)
               | (positions[:, 1] < 0) | (positions[:, 1] >= height))
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise PositionsError(f"{field}: agent {i} at {tuple(int(v) for v in positions[i])} is "
                             f"outside the arena 0..{width - 1} x 0..{height - 1}")


def validate_positions(value: object, n_agents: int, arena: tuple[int, int] | None) -> np.ndarray:
    """Check explicit positions: shape (N, 2), integers, inside the arena.

    Collisions are checked by the caller. Returns a fresh int64 copy.
    """
    array = np.asarray(value)
    if array.shape != (n_agents, 2):
        raise PositionsError(f"options['positions'] has shape {array.shape}: allowed "
                             f"({n_agents}, 2), one (x, y) row per agent")
    if array.dtype.kind == "f":
        if not np.all(np.isfinite(array)) or not np.all(array == np.round(array)):
            raise PositionsError("options['positions'] must hold whole numbers (cells): "
                                 "found a non-integer value")
    elif array.dtype.kind not in "iu":
        raise PositionsError(f"options['positions'] has dtype {array.dtype}: allowed integers")
    # Compare the extremes as Python numbers: np.abs overflows on the most negative int64.
    if array.size and (int(array.min()) <= -2**30 or int(array.max()) >= 2**30):
        raise PositionsError("options['positions'] out of range: allowed |x|, |y| < 2**30")
    positions = array.astype(np.int64)
    check_in_arena(positions, arena, "options['positions']")
    return positions
