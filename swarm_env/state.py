"""The explicit state of one swarm world: everything a step reads and carries to the next.

A :class:`SwarmState` is a plain value of arrays (shape (N,) unless stated); ``Swarm``
is the convenient stateful object over one. ``Swarm.snapshot()`` returns a deep copy,
``Swarm.restore(state)`` continues from one: the same rollout, to the bit.

The last three fields are *derived*: they are functions of the positions and statuses
(the occupancy at the start of the next step, and each agent's nearest occupant within
the spacing band), kept because the observation that ends a step has already computed
them and the next step's moves read them. Nothing else is carried between steps. A state
changed by hand is restored with ``Swarm.restore(state, rebuild=True)``, which recomputes
them (and the action mask) from the positions.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np

from .coverage import SweptArea
from .layers import World


@dataclass
class SwarmState:
    """One episode's state. Cells are int64 inches; time in steps."""

    t: int
    """Steps taken since reset."""
    rng: np.random.Generator
    """The only source of randomness: per-step keys and draws come from it."""
    world: World
    """The layers of this episode (drawn at reset; never change)."""
    x: np.ndarray
    """int64 cell x (meaningless for the dead)."""
    y: np.ndarray
    heading: np.ndarray
    """int64 heading index 0..7 (E, NE, ..., SE): the last successful move."""
    types: np.ndarray
    """int64 neighbour type 0..n_types-1."""
    lifetime: np.ndarray
    """float64 steps of activity before death (inf: immortal)."""
    activation: np.ndarray
    """int64 step at which a dormant agent becomes active."""
    active: np.ndarray
    """bool: alive and acting."""
    dormant: np.ndarray
    """bool: present, not yet acting."""
    present: np.ndarray
    """bool: occupies a cell (active or dormant)."""
    n_active: int
    n_dormant: int
    start_x: np.ndarray
    """int64 cell at activation (the metrics' origin)."""
    start_y: np.ndarray
    x_motion: np.ndarray
    """int64 sum of |dx| over the steps so far."""
    y_motion: np.ndarray
    along_command: np.ndarray
    """float64 displacement along the command in force at each step, summed (inches);
    empty unless the command-efficiency metric is asked for."""
    path_length: np.ndarray
    """float64 path length (a diagonal step counts sqrt 2), inches; empty like along_command."""
    command_starts: np.ndarray
    """int64 (K,) steps at which each operator command takes force (``task.commands``, then
    ``Swarm.set_command``); empty without commands."""
    command_angles: np.ndarray
    """float64 (K,) each command's direction, radians counter-clockwise from east."""
    blocked_total: int
    deaths: int
    sensor_states: list[Any]
    """Each sensor's per-episode state (``Sensor.init_state``), in sensor order."""
    swept: SweptArea
    """Cells covered by the sensor net at any step so far."""
    action_mask: np.ndarray
    """(N, 9) bool: moves into free cells for the next step."""
    # -- derived from the positions, kept from the last observation ---------------------------
    nearest: np.ndarray
    """int64 squared distance to the nearest active agent within the spacing band's upper
    edge (-1: none), for the observers of the last observation."""
    move_grid: tuple | None
    """The dense cell grid over the occupants, (shifts, grid), or None (then ``occupancy``)."""
    occupancy: tuple | None
    """(keys, values, bits) hash table of the occupied cells, when ``move_grid`` is None."""

    def copy(self) -> SwarmState:
        """A deep copy (the generator's position included)."""
        return copy.deepcopy(self)
