"""The layers (obstacles, occlusion, terrain, contamination) against the reference, by hand
and through the Swarm; their bad inputs; same-seed rollouts of the missions."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import reference as ref
from conftest import FAST, MAX_U64, SLOW, RecordingSensor, cells
from hypothesis import given
from hypothesis import strategies as st

from swarm_env import (
    MOVES,
    ConfigError,
    NeighbourDetector,
    PositionsError,
    SensingConfig,
    Swarm,
    SwarmConfig,
    cell_grid,
    grid_moves,
    kernels,
)
from swarm_env.directions import EAST, HEADING_ANGLES
from swarm_env.layers import GridLayer, LayersConfig, Plume, segment_hits
from swarm_env.sensors import default_sensors

pytestmark = pytest.mark.usefixtures("one_numba_thread")

MISSIONS = {
    "obstacles": {"n_agents": 60, "max_steps": 40},
    "retask": {"n_agents": 60, "max_steps": 40},
    "perimeter": {"n_agents": 50, "max_steps": 40},
    "mapping": {"n_agents": 200, "side": 450, "max_steps": 60},
}
"""The missions at reduced size."""


# -- helpers ----------------------------------------------------------------------------------
@st.composite
def obstacle_worlds(draw: st.DrawFn, max_agents: int = 40, max_side: int = 12
                    ) -> tuple[np.ndarray, np.ndarray, int, np.ndarray, tuple[int, int]]:
    """Agents in distinct cells of a small square and a random obstacle grid over the square
    and a margin of up to 2 cells (never under an agent): (x, y, side, obstacles (H, W)
    bool, origin)."""
    x, y, side = draw(cells(min_agents=1, max_agents=max_agents, max_side=max_side))
    margin = (draw(st.integers(0, 2)), draw(st.integers(0, 2)))
    h = side + margin[1] + draw(st.integers(0, 2))
    w = side + margin[0] + draw(st.integers(0, 2))
    density = draw(st.sampled_from((0.05, 0.2, 0.5)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    grid = rng.random((h, w)) < density
    origin = (int(x.min()) - margin[0], int(y.min()) - margin[1])
    grid[y - origin[1], x - origin[0]] = False
    return x, y, side, grid, origin


def move_outputs(n: int) -> list[np.ndarray]:
    return [np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, bool), np.empty(n, bool)]


def world_args(arena: tuple[int, int] | None, grid: np.ndarray, origin: tuple[int, int]
               ) -> tuple:
    """The arguments of layers.cell_blocked after the cell, as the core passes them."""
    aw, ah = (np.int64(arena[0]), np.int64(arena[1])) if arena else (np.int64(-1), np.int64(-1))
    return aw, ah, np.ascontiguousarray(grid, np.uint8), np.int64(origin[0]), np.int64(origin[1])


def hashed_moves(x, y, actions, active, present, arena, grid, origin, key) -> list[np.ndarray]:
    n = len(x)
    bits = np.int64(kernels.table_bits(n))
    keys, values = kernels.build_occupancy(x, y, present, bits)
    out = move_outputs(n)
    kernels.resolve_moves(x, y, actions, active, keys, values, bits, MOVES,
                          *world_args(arena, grid, origin), np.uint64(key), *out)
    return out


def dense_moves(x, y, actions, arena, grid, origin, key, shifts, nearest_r2) -> list[np.ndarray]:
    """grid_moves.resolve_moves_on_grid, all agents active, told the true nearest
    neighbours within nearest_r2 (-1: nothing known)."""
    n = len(x)
    active = np.ones(n, bool)
    d2 = (x[:, None] - x[None, :]) ** 2 + (y[:, None] - y[None, :]) ** 2
    d2[np.arange(n), np.arange(n)] = 2**62
    best = d2.min(axis=1)
    nearest = np.where(best <= max(nearest_r2, 0), best, -1).astype(np.int64)
    sx, sy = np.int64(shifts[0]), np.int64(shifts[1])
    min_cx, min_cy, max_cx, max_cy, _ = cell_grid.bounding_cells(x, y, active, sx, sy)
    width, height = max_cx - min_cx + 1, max_cy - min_cy + 1
    starts, ids, xs, ys = cell_grid.build_dense_grid(x, y, active, sx, sy, min_cx, min_cy,
                                                     width, height)
    out = move_outputs(n)
    grid_moves.resolve_moves_on_grid.serial(
        x, y, actions, active, starts, xs, ys, ids, sx, sy, min_cx, min_cy, width, height,
        MOVES, *world_args(arena, grid, origin), np.uint64(key), nearest,
        np.int64(nearest_r2), *out)
    return out


def assert_moves_equal(got, want) -> None:
    for name, g, w in zip(("new_x", "new_y", "moved", "blocked"), got, want):
        assert list(g) == list(w), name


def keys_ahead(swarm: Swarm, count: int) -> list[int]:
    """The next ``count`` per-step keys the swarm will draw (Swarm._next_key: the PCG64
    generator's raw 64-bit output), from a copy of its generator."""
    rng = copy.deepcopy(swarm.np_random)
    assert isinstance(rng.bit_generator, np.random.PCG64)
    return [int(rng.bit_generator.random_raw()) for _ in range(count)]


def recording(config: SwarmConfig) -> tuple[Swarm, tuple[RecordingSensor, ...]]:
    """A Swarm whose sensors (those the config names) record what they are given."""
    sensors = tuple(RecordingSensor(s) for s in default_sensors(config))
    return Swarm(config, sensors=sensors), sensors


def expected_obs(swarm: Swarm, sensors: tuple[RecordingSensor, ...], observer: np.ndarray,
                 obstacles: set[tuple[int, int]]) -> np.ndarray:
    """The observation of a swarm with the sensors its config names, by the reference."""
    cfg = swarm.config
    pos = swarm.positions
    x, y = pos[:, 0], pos[:, 1]
    rec = sensors[0].last
    key = int(rec.ctx.key)
    s = cfg.sensing
    parts = []
    for name in cfg.sensors:
        if name == "neighbours":
            parts.append(ref.neighbour_detector(
                x, y, swarm.headings, swarm.types, observer, swarm.alive, s.n_sectors,
                s.sector_width_deg, rec.state, s.max_range, s.imperfect,
                s.mean_detection_range, key, obstacles if cfg.layers.occlusion else None))
        elif name == "objects":
            parts.append(ref.adjacent_occupied(x, y, observer, swarm.alive | swarm.dormant,
                                               cfg.arena, obstacles).astype(np.float32))
        elif name == "heading":
            parts.append(ref.heading_sensor(swarm.headings, observer))
        elif name == "chemical":
            plumes = [(p.x, p.y, p.sigma, p.amplitude) for p in cfg.layers.plumes]
            parts.append(ref.chemical_sensor(
                x, y, observer, plumes, cfg.layers.contamination_threshold,
                s.chemical_noise if s.chemical_imperfect else None, key))
    return np.concatenate(parts, axis=1)


# -- the obstacle predicate in the move kernels and the object detector ------------------------
def walled_world(x: np.ndarray, y: np.ndarray, side: int, origin: tuple[int, int], walled: bool
                 ) -> tuple[np.ndarray, np.ndarray, tuple[int, int], tuple[int, int] | None]:
    """(x, y, obstacle origin, arena): with ``walled``, the world shifted so that its square
    is the walled arena 0..side-1 (obstacles shifted with it); else as it is, unbounded."""
    if not walled:
        return x, y, origin, None
    dx, dy = int(x.min()), int(y.min())
    return x - dx, y - dy, (origin[0] - dx, origin[1] - dy), (side, side)


@FAST
@given(obstacle_worlds(max_agents=60), st.data(), st.integers(0, MAX_U64), st.booleans())
def test_hashed_moves_with_obstacles_match_reference(world, data, key: int,
                                                     walled: bool) -> None:
    x, y, side, grid, origin = world
    n = len(x)
    x, y, origin, arena = walled_world(x, y, side, origin, walled)
    actions = np.array(data.draw(st.lists(st.integers(0, 8), min_size=n, max_size=n)), np.int64)
    present = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n))) | (
        np.arange(n) % 3 != 0)
    active = present & (np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
                        | (np.arange(n) % 2 == 0))
    got = hashed_moves(x, y, actions, active, present, arena, grid, origin, key)
    want = ref.resolve_moves(x, y, actions, active, present, arena, key,
                             ref.layer_cells(grid, origin))
    assert_moves_equal(got, want)


@FAST
@given(obstacle_worlds(max_agents=60), st.data(), st.integers(0, MAX_U64), st.booleans(),
       st.sampled_from([(0, 0), (1, 0), (2, 1), (4, 7)]), st.sampled_from([-1, 2, 8, 40]))
def test_dense_grid_moves_with_obstacles_match_reference(world, data, key: int, walled: bool,
                                                         shifts, nearest_r2: int) -> None:
    """The dense-grid path, including agents with no near neighbour that skip the grid
    (they must still ask the obstacle grid)."""
    x, y, side, grid, origin = world
    n = len(x)
    x, y, origin, arena = walled_world(x, y, side, origin, walled)
    actions = np.array(data.draw(st.lists(st.integers(0, 8), min_size=n, max_size=n)), np.int64)
    got = dense_moves(x, y, actions, arena, grid, origin, key, shifts, nearest_r2)
    on = np.ones(n, bool)
    want = ref.resolve_moves(x, y, actions, on, on, arena, key, ref.layer_cells(grid, origin))
    assert_moves_equal(got, want)


def test_a_lone_agent_is_blocked_by_every_obstacle_around_it() -> None:
    """One agent ringed by obstacles (no neighbour: both kernels take their shortcut)."""
    grid = np.ones((3, 3), bool)
    grid[1, 1] = False
    x, y = np.array([5], np.int64), np.array([7], np.int64)
    on = np.ones(1, bool)
    for a in range(1, 9):
        acts = np.array([a], np.int64)
        for got in (hashed_moves(x, y, acts, on, on, None, grid, (4, 6), 3),
                    dense_moves(x, y, acts, None, grid, (4, 6), 3, (2, 2), 40)):
            assert_moves_equal(got, ([5], [7], [False], [True]))
        open_grid = grid.copy()
        dx, dy = ref.MOVE_OFFSETS[a]
        open_grid[1 + dy, 1 + dx] = False  # the target opened: the move succeeds
        for got in (hashed_moves(x, y, acts, on, on, None, open_grid, (4, 6), 3),
                    dense_moves(x, y, acts, None, open_grid, (4, 6), 3, (2, 2), 40)):
            assert_moves_equal(got, ([5 + dx], [7 + dy], [True], [False]))


@FAST
@given(obstacle_worlds(max_agents=60), st.data(), st.booleans())
def test_object_detector_reports_obstacles(world, data, walled: bool) -> None:
    x, y, side, grid, origin = world
    n = len(x)
    x, y, origin, arena = walled_world(x, y, side, origin, walled)
    observer = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    present = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    bits = np.int64(kernels.table_bits(n))
    keys, values = kernels.build_occupancy(x, y, present, bits)
    got = np.zeros((n, 8), bool)
    kernels.adjacent_occupancy.serial(x, y, observer, keys, values, bits, MOVES,
                                      *world_args(arena, grid, origin), got)
    want = ref.adjacent_occupied(x, y, observer, present, arena, ref.layer_cells(grid, origin))
    np.testing.assert_array_equal(got, want)


# -- occlusion: the supercover -----------------------------------------------------------------
def supercover_of_kernel(x0: int, y0: int, x1: int, y1: int) -> set[tuple[int, int]]:
    """The cells segment_hits reports, one obstacle at a time, over the bounding box and a
    margin of one cell."""
    lo_x, lo_y = min(x0, x1) - 1, min(y0, y1) - 1
    w, h = abs(x1 - x0) + 3, abs(y1 - y0) + 3
    out = set()
    for cx in range(lo_x, lo_x + w):
        for cy in range(lo_y, lo_y + h):
            grid = np.zeros((h, w), np.uint8)
            grid[cy - lo_y, cx - lo_x] = 1
            if segment_hits(np.int64(x0), np.int64(y0), np.int64(x1), np.int64(y1), grid,
                            np.int64(lo_x), np.int64(lo_y)):
                out.add((cx, cy))
    return out


@pytest.mark.parametrize(("segment", "cover"), [
    ((0, 0, 3, 0), {(1, 0), (2, 0)}),
    ((0, 0, 0, -2), {(0, -1)}),
    ((0, 0, 1, 0), set()),
    ((0, 0, 1, 1), {(1, 0), (0, 1)}),  # through the shared corner: both side cells
    ((0, 0, 2, 2), {(1, 0), (0, 1), (1, 1), (2, 1), (1, 2)}),
    ((0, 0, -2, 2), {(-1, 0), (0, 1), (-1, 1), (-2, 1), (-1, 2)}),
    ((0, 0, 2, 1), {(1, 0), (1, 1)}),  # through the midpoint of an edge
    ((0, 0, 3, 1), {(1, 0), (2, 0), (1, 1), (2, 1)}),  # through the corner (1.5, 0.5)
    ((0, 0, 4, 1), {(1, 0), (2, 0), (2, 1), (3, 1)}),
    ((0, 0, 3, 3), {(1, 0), (0, 1), (1, 1), (2, 1), (1, 2), (2, 2), (3, 2), (2, 3)}),
])
def test_supercover_by_hand(segment, cover) -> None:
    assert ref.supercover(*segment) == cover
    assert supercover_of_kernel(*segment) == cover
    x0, y0, x1, y1 = segment
    assert supercover_of_kernel(x1, y1, x0, y0) == cover  # the same either way


@FAST
@given(st.integers(-6, 6), st.integers(-6, 6), st.integers(-6, 6), st.integers(-6, 6),
       st.booleans())
def test_segment_hits_is_the_supercover(x0: int, y0: int, x1: int, y1: int,
                                        diagonal: bool) -> None:
    """segment_hits reports exactly the brute-force supercover, one obstacle at a time
    (diagonal: the segment made one of the 45-degree lines, which cross cell corners)."""
    if diagonal:
        d = x1 - x0
        y1 = y0 + (d if y1 >= y0 else -d)
    if (x0, y0) == (x1, y1):
        return
    assert supercover_of_kernel(x0, y0, x1, y1) == ref.supercover(x0, y0, x1, y1)


@FAST
@given(obstacle_worlds(max_agents=40, max_side=14), st.integers(0, MAX_U64), st.booleans(),
       st.sampled_from((3.0, 10.0, 100.0)), st.integers(1, 12))
def test_occluded_neighbour_detector_matches_reference(world, key: int, imperfect: bool,
                                                       max_range: float, grid_cell: int) -> None:
    x, y, _, grid, origin = world
    n = len(x)
    rng = np.random.default_rng(key % 2**32)
    heading = rng.integers(0, 8, n)
    types = rng.integers(0, 2, n)
    observer = rng.random(n) < 0.8
    visible = rng.random(n) < 0.8
    det = NeighbourDetector(SensingConfig(max_range=max_range, imperfect=imperfect,
                                          mean_detection_range=10.0), n_types=2)
    offsets = det.init_state(rng, n)
    bits = kernels.table_bits(int(visible.sum()))
    starts, items = kernels.build_grid(x, y, visible, np.int64(grid_cell), np.int64(bits))
    got = np.zeros((n, det.width), np.float32)
    kernels.sense_neighbours.serial(
        x, y, heading, types, observer, starts, items, np.int64(grid_cell), np.int64(bits),
        max_range, HEADING_ANGLES, det.sector_lo, det.sector_hi, offsets, imperfect, 10.0,
        np.uint64(key), np.ascontiguousarray(grid, np.uint8), np.int64(origin[0]),
        np.int64(origin[1]), got)
    want = ref.neighbour_detector(x, y, heading, types, observer, visible, 5, 45.0, offsets,
                                  max_range, imperfect, 10.0, key,
                                  ref.layer_cells(grid, origin))
    np.testing.assert_array_equal(got[observer], want[observer])


def test_a_wall_of_obstacles_hides_a_neighbour_only_with_occlusion() -> None:
    obstacles = np.zeros((5, 5), bool)
    obstacles[:, 2] = True  # a north-south wall at x = 2
    positions = [[0, 2], [4, 2], [0, 0]]
    for occlusion in (False, True):
        cfg = SwarmConfig(n_agents=3, max_steps=2, track_coverage=False).replace(
            obstacles=GridLayer(obstacles), occlusion=occlusion)
        obs = Swarm(cfg).reset(seed=0, options={"positions": positions})
        # Agent 0 faces east: agent 1 is straight ahead (sector 2), 4 inches, behind the wall.
        assert obs[0, 8] == (0.0 if occlusion else 1.0)
        assert obs[0, 0] == 1.0  # agent 2, to its right (sector 0), is seen either way
        # Agent 2 sees agent 1 at 26.6 degrees (sector 3) through the wall, agent 0 at 90
        # (sector 4) in the open.
        assert obs[2, 12] == (0.0 if occlusion else 1.0)
        assert obs[2, 16] == 1.0


# -- whole observations through the Swarm -------------------------------------------------------
@st.composite
def layered_swarms(draw: st.DrawFn) -> tuple[SwarmConfig, dict, int, set, dict]:
    """A small random world with obstacles (and maybe terrain, plumes, occlusion, walls,
    dormant agents): (config, reset options, seed, obstacle cells, terrain costs)."""
    x, y, side, grid, origin = draw(obstacle_worlds(max_agents=30, max_side=12))
    n = len(x)
    arena = None
    if draw(st.booleans()):
        x, y, origin = x - x.min(), y - y.min(), (origin[0] - int(x.min()), origin[1] - int(y.min()))
        arena = (side, side)
    overrides: dict = {
        "obstacles": GridLayer(grid, origin), "occlusion": draw(st.booleans()),
        "imperfect": draw(st.booleans()), "max_range": draw(st.sampled_from((3.0, 10.0, 100.0))),
        "mean_detection_range": 10.0, "track_coverage": False,
    }
    costs: dict = {}
    if draw(st.booleans()):
        h, w = grid.shape
        values = np.random.default_rng(draw(st.integers(0, 2**32 - 1))).choice(
            [1.0, 1.0, 2.0, 4.0, 3.0, 1e6], size=(h + 2, w + 2))
        t_origin = (origin[0] - 1, origin[1] - 1)
        overrides["terrain"] = GridLayer(values, t_origin)
        costs = ref.layer_costs(values, t_origin)
    sensors = ("neighbours", "objects", "heading")
    if draw(st.booleans()):
        cx, cy = float(x.mean()), float(y.mean())
        overrides["plumes"] = (Plume(cx + draw(st.floats(-5, 5)), cy, draw(st.floats(2, 20)),
                                     draw(st.floats(0.03, 2.0))),
                               Plume(cx, cy + 3.0, 4.0, 0.5))
        overrides["chemical_imperfect"] = draw(st.booleans())
        sensors = (*sensors, "chemical")
    cfg = SwarmConfig(n_agents=n, max_steps=draw(st.integers(1, 6)), arena=arena).replace(
        sensors=sensors, **overrides)
    options: dict = {"positions": np.stack([x, y], 1)}
    if draw(st.booleans()):  # some agents dormant, at least one
        activation = np.array(draw(st.lists(st.sampled_from((0, 0, 1, 3)), min_size=n,
                                            max_size=n)), np.int64)
        activation[draw(st.integers(0, n - 1))] = draw(st.integers(1, 3))
        options["activation_step"] = activation
    return cfg, options, draw(st.integers(0, 2**32 - 1)), ref.layer_cells(grid, origin), costs


@SLOW
@given(layered_swarms())
def test_swarm_with_layers_matches_reference(case) -> None:
    """Every step's moves (either move path: the dense grid when no agent is dormant and
    occlusion is off, else the hash tables), headings and whole observations (neighbours,
    with occlusion when on; objects with obstacles; heading; chemical) == the reference."""
    check_layered_rollout(case)


@pytest.mark.parametrize("dormant", [False, True])
def test_both_move_paths_with_obstacles_and_terrain(dormant: bool) -> None:
    """A crowd in a 6 x 6 square among obstacles and terrain, every agent active (the
    dense-grid path) or a third of them dormant for 3 steps (the hash tables)."""
    rng = np.random.default_rng(4)
    grid = rng.random((10, 10)) < 0.3
    gx, gy = np.meshgrid(np.arange(2, 8), np.arange(2, 8))
    grid[gy.ravel(), gx.ravel()] = False
    costs = rng.choice([1.0, 2.0, 1e6], size=(10, 10))
    n = 30
    cells_ = rng.choice(36, n, replace=False)
    positions = np.stack([cells_ % 6 + 2, cells_ // 6 + 2], 1)
    cfg = SwarmConfig(n_agents=n, max_steps=8, track_coverage=False).replace(
        obstacles=GridLayer(grid), terrain=GridLayer(costs), max_range=10.0)
    options = {"positions": positions}
    if dormant:
        options["activation_step"] = np.where(np.arange(n) % 3 == 0, 3, 0)
    paths = check_layered_rollout((cfg, options, 5, ref.layer_cells(grid, (0, 0)),
                                   ref.layer_costs(costs, (0, 0))))
    assert paths == ([False] * 3 + [True] * 5 if dormant else [True] * 8)


def check_layered_rollout(case) -> list[bool]:
    """Roll out a layered_swarms case against the reference; returns, per step, whether
    the dense-grid move path was taken."""
    cfg, options, seed, obstacles, costs = case
    paths = []
    n = cfg.n_agents
    swarm, sensors = recording(cfg)
    obs = swarm.reset(seed=seed, options=options)
    np.testing.assert_array_equal(obs, expected_obs(swarm, sensors, swarm.alive, obstacles))
    rng = np.random.default_rng(seed)
    while not swarm.done:
        state = swarm.snapshot()
        dense_path = state.move_grid is not None
        paths.append(dense_path)
        if state.n_dormant:
            assert not dense_path
        elif cfg.sensing.max_range >= 2.0:
            assert dense_path  # small worlds always fit the dense grid
        keys = keys_ahead(swarm, 2)
        before, heading = swarm.positions, swarm.headings
        active, present = swarm.alive, swarm.alive | swarm.dormant
        actions = rng.integers(0, 9, n)
        obs, *_, info = swarm.step(actions)
        want = ref.resolve_moves(before[:, 0], before[:, 1], actions, active, present,
                                 cfg.arena, keys[0], obstacles, costs, keys[1])
        assert swarm.positions[:, 0].tolist() == want[0], dense_path
        assert swarm.positions[:, 1].tolist() == want[1], dense_path
        assert info["moved"].tolist() == want[2] and info["blocked"].tolist() == want[3]
        want_heading = np.where(want[2], actions - 1, heading)
        assert swarm.headings.tolist() == want_heading.tolist()
        np.testing.assert_array_equal(obs, expected_obs(swarm, sensors, info["alive"],
                                                        obstacles))
    return paths


# -- terrain ----------------------------------------------------------------------------------
def terrain_swarm(costs: np.ndarray, origin: tuple[int, int], positions,
                  max_steps: int) -> Swarm:
    cfg = SwarmConfig(n_agents=len(positions), max_steps=max_steps, track_coverage=False)
    return Swarm(cfg.replace(terrain=GridLayer(costs, origin)))


def test_terrain_cost_one_never_fails_and_a_huge_cost_always_does() -> None:
    """Agents step east and back over a row of cost 1 (never fails), a row of cost 1e6
    (fails but for a chance of 1e-6 a try) and, below both, the open plane."""
    n_cols = 40
    costs = np.ones((2, n_cols + 1))
    costs[1, 1::2] = 1e6  # y = 1: odd x cost 1e6
    positions = [[2 * k, 0] for k in range(n_cols // 2)] + \
                [[2 * k, 1] for k in range(n_cols // 2)] + \
                [[2 * k, -5] for k in range(n_cols // 2)]
    swarm = terrain_swarm(costs, (0, 0), positions, max_steps=60)
    swarm.reset(seed=0, options={"positions": positions})
    m = n_cols // 2
    for t in range(60):
        acts = np.full(3 * m, 1 if t % 2 == 0 else 5)
        if t % 2:
            acts[m:2 * m] = 0  # the blocked row stays on its cost-1 cells
        *_, info = swarm.step(acts)
        if t % 2 == 0:
            assert info["moved"][:m].all() and not info["blocked"][:m].any()
            assert info["blocked"][m:2 * m].all() and not info["moved"][m:2 * m].any()
            assert info["moved"][2 * m:].all()
    assert swarm.metrics().blocked_moves == 30 * m
    assert (swarm.positions[m:2 * m, 0] % 2 == 0).all()


def test_a_failed_terrain_move_keeps_the_heading() -> None:
    costs = np.full((1, 1), 1e6)
    swarm = terrain_swarm(costs, (0, 1), [[0, 0]], max_steps=10)
    swarm.reset(seed=1, options={"positions": [[0, 0]]})
    assert swarm.headings.tolist() == [EAST]
    *_, info = swarm.step(np.array([3]))  # north, into the cost-1e6 cell
    assert info["blocked"].tolist() == [True] and swarm.positions.tolist() == [[0, 0]]
    assert swarm.headings.tolist() == [EAST]
    swarm.step(np.array([8]))  # south-east, free: the heading becomes SE (7)
    assert swarm.headings.tolist() == [7] and swarm.positions.tolist() == [[1, -1]]
    swarm.step(np.array([4]))  # north-west, back to (0, 0)
    assert swarm.headings.tolist() == [3]
    *_, info = swarm.step(np.array([3]))
    assert info["blocked"].tolist() == [True] and swarm.headings.tolist() == [3]
    obs = swarm.step(np.array([0]))[0]
    assert obs[0, -2:].tolist() == [np.float32(math.cos(3 * math.pi / 4)),
                                    np.float32(math.sin(3 * math.pi / 4))]


@pytest.mark.parametrize("cost", [2.0, 4.0])
def test_terrain_success_rate_is_one_over_cost(cost: float) -> None:
    """Agents on x = 0 step east into a column of cost c and back (cost 1) until some 4000
    tries east are made: the success rate is 1 / c within 5 sigma."""
    n = 200
    costs = np.ones((3 * n, 2))
    costs[:, 1] = cost
    positions = [[0, 3 * k] for k in range(n)]
    swarm = terrain_swarm(costs, (0, 0), positions, max_steps=1000)
    swarm.reset(seed=7, options={"positions": positions})
    tries = successes = 0
    while tries < 4000:
        on_terrain = swarm.positions[:, 0] == 1
        acts = np.where(on_terrain, 5, 1)
        *_, info = swarm.step(acts)
        assert info["moved"][on_terrain].all()  # back west: cost 1
        tries += int((~on_terrain).sum())
        successes += int(info["moved"][~on_terrain].sum())
    p = 1.0 / cost
    sigma = math.sqrt(p * (1 - p) / tries)
    assert abs(successes / tries - p) < 5 * sigma, (successes / tries, p)


def test_terrain_draws_are_independent_across_agents_and_steps() -> None:
    """Two agents stepping into cost-2 cells side by side fail together about 1/4 of the
    time (not 1/2, as one shared draw would give)."""
    costs = np.full((3, 2), 2.0)
    costs[:, 0] = 1.0
    positions = [[0, 0], [0, 2]]
    swarm = terrain_swarm(costs, (0, 0), positions, max_steps=2000)
    swarm.reset(seed=3, options={"positions": positions})
    both_fail = tries = 0
    while not swarm.done:
        if (swarm.positions[:, 0] == 0).all():
            *_, info = swarm.step(np.array([1, 1]))
            tries += 1
            both_fail += int(info["blocked"].all())
        else:
            swarm.step(np.where(swarm.positions[:, 0] == 1, 5, 0))
    p = 0.25
    assert tries > 500
    assert abs(both_fail / tries - p) < 5 * math.sqrt(p * (1 - p) / tries)


# -- chemical sensor ---------------------------------------------------------------------------
PLUMES = (Plume(3.0, -2.0, 6.0, 1.0), Plume(-8.0, 5.0, 3.5, 0.7))


def chemical_swarm(n: int, imperfect: bool, noise: float = 0.1, **overrides) -> Swarm:
    cfg = SwarmConfig(n_agents=n, max_steps=50, track_coverage=False).replace(
        sensors=("chemical",), plumes=PLUMES, chemical_imperfect=imperfect,
        chemical_noise=noise, **overrides)
    return Swarm(cfg)


def grid_positions(side: int, origin: tuple[int, int]) -> np.ndarray:
    gx, gy = np.meshgrid(np.arange(side), np.arange(side))
    return np.stack([gx.ravel() + origin[0], gy.ravel() + origin[1]], 1)


def test_chemical_readings_exact_under_perfect_sensing() -> None:
    positions = grid_positions(30, (-20, -15))
    swarm = chemical_swarm(len(positions), imperfect=False)
    obs = swarm.reset(seed=0, options={"positions": positions})
    plumes = [(p.x, p.y, p.sigma, p.amplitude) for p in PLUMES]
    want = ref.chemical_sensor(positions[:, 0], positions[:, 1], np.ones(len(positions), bool),
                               plumes, 0.05)
    np.testing.assert_array_equal(obs, want)
    assert (obs > 0).sum() > 50 and (obs == 0).sum() > 50  # both sides of the threshold
    assert obs.max() == np.float32(ref.concentration(3, -2, plumes))
    # By hand: the reading at (3, -2), the first plume's centre.
    assert obs.max() == np.float32(1.0 + 0.7 * math.exp(-(11**2 + 7**2) / (2 * 3.5**2)))


def test_readings_below_the_threshold_read_zero() -> None:
    """One plume, a = 1, sigma = 10: c = 0.05 at r = 10 sqrt(2 ln 20) ~ 24.48 inches."""
    swarm = Swarm(SwarmConfig(n_agents=4, max_steps=5, track_coverage=False).replace(
        sensors=("chemical",), plumes=(Plume(0.0, 0.0, 10.0),)))
    obs = swarm.reset(seed=0, options={"positions": [[24, 0], [25, 0], [0, 0], [100, 0]]})
    assert obs[:, 0].tolist() == [np.float32(math.exp(-24**2 / 200)), 0.0, 1.0, 0.0]
    assert math.exp(-24**2 / 200) > 0.05 > math.exp(-25**2 / 200)
    # A raised threshold cuts more: 0.5 at r = 10 sqrt(2 ln 2) ~ 11.77.
    swarm = Swarm(swarm.config.replace(contamination_threshold=0.5))
    obs = swarm.reset(seed=0, options={"positions": [[11, 0], [12, 0], [0, 0], [100, 0]]})
    assert obs[:, 0].tolist() == [np.float32(math.exp(-121 / 200)), 0.0, 1.0, 0.0]


def test_imperfect_chemical_readings_match_reference() -> None:
    positions = grid_positions(12, (-6, -8))
    n = len(positions)
    swarm = Swarm(SwarmConfig(n_agents=n, max_steps=5, track_coverage=False).replace(
        sensors=("chemical",), plumes=PLUMES, chemical_imperfect=True, chemical_noise=0.3))
    plumes = [(p.x, p.y, p.sigma, p.amplitude) for p in PLUMES]
    observer = np.ones(n, bool)
    obs = swarm.reset(seed=11, options={"positions": positions})
    # Nothing is drawn at this reset before the observation's key.
    reset_key = int(np.random.default_rng(11).bit_generator.random_raw())
    np.testing.assert_array_equal(obs, ref.chemical_sensor(
        positions[:, 0], positions[:, 1], observer, plumes, 0.05, 0.3, reset_key))
    for _ in range(4):
        key = keys_ahead(swarm, 2)[1]  # the move key, then the observation's
        obs = swarm.step(np.zeros(n, np.int64))[0]
        np.testing.assert_array_equal(obs, ref.chemical_sensor(
            positions[:, 0], positions[:, 1], observer, plumes, 0.05, 0.3, key))


def test_imperfect_chemical_noise_mean_and_std() -> None:
    """Agents where c is ~1 (a wide plume, far above the threshold): over many agents and
    steps, reading / c - 1 has mean ~0 and standard deviation ~chemical_noise."""
    positions = grid_positions(20, (-10, -10))
    n = len(positions)
    noise = 0.1
    swarm = Swarm(SwarmConfig(n_agents=n, max_steps=50, track_coverage=False).replace(
        sensors=("chemical",), plumes=(Plume(0.0, 0.0, 1e4),), chemical_imperfect=True,
        chemical_noise=noise))
    c = np.array([ref.concentration(int(px), int(py), [(0.0, 0.0, 1e4, 1.0)])
                  for px, py in positions])
    errors = [swarm.reset(seed=5, options={"positions": positions})[:, 0] / c - 1]
    while not swarm.done:
        errors.append(swarm.step(np.zeros(n, np.int64))[0][:, 0] / c - 1)
    e = np.concatenate(errors)
    m = len(e)
    assert abs(e.mean()) < 5 * noise / math.sqrt(m)
    assert abs(e.std() - noise) < 5 * noise / math.sqrt(2 * m)
    assert len(np.unique(e)) > 0.99 * m  # fresh each step and agent
    # Clipped at 0: with a noise of 20 about half the readings would be negative; with a
    # threshold of 0 (nothing cut) they read 0, none is negative.
    swarm = Swarm(swarm.config.replace(chemical_noise=20.0, contamination_threshold=0.0))
    obs = swarm.reset(seed=5, options={"positions": positions})
    assert (obs >= 0).all() and 0.4 < (obs == 0).mean() < 0.6


# -- Swarm.blocked ------------------------------------------------------------------------------
def test_swarm_blocked_on_walls_and_obstacles() -> None:
    grid = np.zeros((3, 4), bool)
    grid[0, 1] = grid[2, 3] = True  # cells (3, 5) and (5, 7)
    cfg = SwarmConfig(n_agents=1, max_steps=2, arena=(10, 8)).replace(
        obstacles=GridLayer(grid, (2, 5)))
    swarm = Swarm(cfg)
    swarm.reset(seed=0, options={"positions": [[0, 0]]})
    cells_ = np.array([[3, 5], [5, 7], [2, 5], [4, 6], [-1, 0], [0, -1], [10, 0], [9, 7],
                       [0, 8], [9, 8], [0, 0]])
    assert swarm.blocked(cells_).tolist() == [True, True, False, False, True, True, True, False,
                                              True, True, False]
    open_plane = Swarm(SwarmConfig(n_agents=1, max_steps=2).replace(
        obstacles=GridLayer(grid, (2, 5))))
    open_plane.reset(seed=0)
    assert open_plane.blocked(cells_).tolist() == [True, True] + [False] * 9
    with pytest.raises(ValueError, match="cells"):
        swarm.blocked(np.array([1.5, 2.0]))


# -- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("build", "error", "field"), [
    (lambda: LayersConfig(obstacles=GridLayer(np.zeros((3, 3), np.int64))), ConfigError,
     "obstacles"),
    (lambda: SwarmConfig().replace(obstacles=GridLayer(np.ones((2, 2), np.float64))),
     ConfigError, "obstacles"),
    (lambda: GridLayer(np.zeros(5, bool)), ConfigError, "values"),
    (lambda: GridLayer(np.zeros((2, 2, 2), bool)), ConfigError, "values"),
    (lambda: LayersConfig(terrain=GridLayer(np.array([[1.0, np.nan]]))), ConfigError,
     "terrain"),
    (lambda: LayersConfig(terrain=GridLayer(np.array([[1.0, 0.5]]))), ConfigError, "terrain"),
    (lambda: LayersConfig(terrain=GridLayer(np.array([[1.0, np.inf]]))), ConfigError,
     "terrain"),
    (lambda: Plume(0.0, 0.0, 0.0), ConfigError, "sigma"),
    (lambda: Plume(0.0, 0.0, -3.0), ConfigError, "sigma"),
    (lambda: SwarmConfig().replace(commands=((0, "EAST"),)), ConfigError, "commands"),
    (lambda: SwarmConfig().replace(commands=((0, "E"), (10, None))), ConfigError, "commands"),
    (lambda: SwarmConfig().replace(commands=((0, float("nan")),)), ConfigError, "commands"),
])
def test_bad_layer_and_task_values_name_the_field(build, error, field: str) -> None:
    with pytest.raises(error, match=field):
        build()


def test_given_positions_on_an_obstacle_are_refused() -> None:
    grid = np.zeros((4, 4), bool)
    grid[1, 2] = True  # cell (12, 11)
    swarm = Swarm(SwarmConfig(n_agents=2, max_steps=3).replace(
        obstacles=GridLayer(grid, (10, 10))))
    with pytest.raises(PositionsError, match=r"positions.*agent 1 at \(12, 11\)"):
        swarm.reset(seed=0, options={"positions": [[0, 0], [12, 11]]})
    swarm.reset(seed=0, options={"positions": [[0, 0], [11, 12]]})  # beside it: fine


def test_a_drop_square_too_full_of_obstacles_is_refused() -> None:
    """A 10 x 10 drop square whose cells but 5 are obstacles cannot hold 6 agents."""
    grid = np.ones((10, 10), bool)
    grid[0, :5] = False
    cfg = SwarmConfig(n_agents=6, max_steps=3).replace(side=10,
                                                       obstacles=GridLayer(grid, (0, 0)))
    with pytest.raises(PositionsError, match="side"):
        Swarm(cfg).reset(seed=0)
    swarm = Swarm(cfg.replace(n_agents=5))  # exactly the free cells
    swarm.reset(seed=0)
    assert sorted(map(tuple, swarm.positions.tolist())) == [(k, 0) for k in range(5)]


@pytest.mark.parametrize("seed", range(5))
def test_no_agent_is_dropped_on_an_obstacle(seed: int) -> None:
    cfg = SwarmConfig.preset("obstacles", n_agents=300, max_steps=5, side=300,
                             origin=(400, 0))
    swarm = Swarm(cfg)
    swarm.reset(seed=seed)
    assert swarm.world.has_obstacles
    assert not swarm.blocked(swarm.positions).any()


# -- missions: same seed, same rollout ------------------------------------------------------------
def rollout(config: SwarmConfig, seed: int, steps: int | None = None,
            swarm: Swarm | None = None) -> list[np.ndarray]:
    """Observations, rewards and positions of a rollout with random actions from ``seed``."""
    swarm = swarm or Swarm(config)
    out = [swarm.reset(seed=seed)]
    rng = np.random.default_rng(seed + 1)
    while not swarm.done and (steps is None or swarm.t < steps):
        obs, rewards, *_ = swarm.step(rng.integers(0, 9, swarm.n_agents))
        out += [obs, rewards, swarm.positions]
    return out


@pytest.mark.parametrize("name", list(MISSIONS))
def test_mission_same_seed_same_rollout(name: str) -> None:
    cfg = SwarmConfig.preset(name, **MISSIONS[name])
    first, second = rollout(cfg, 3), rollout(cfg, 3)
    assert len(first) == len(second)
    for a, b in zip(first, second):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
    other = rollout(cfg, 4)
    assert any(a.tobytes() != b.tobytes() for a, b in zip(first, other))


@pytest.mark.parametrize("name", list(MISSIONS))
def test_mission_snapshot_restore_continues_identically(name: str) -> None:
    cfg = SwarmConfig.preset(name, **MISSIONS[name])
    swarm = Swarm(cfg)
    swarm.reset(seed=9)
    rng = np.random.default_rng(0)
    for _ in range(10):
        swarm.step(rng.integers(0, 9, swarm.n_agents))
    state = swarm.snapshot()
    actions = [rng.integers(0, 9, swarm.n_agents) for _ in range(15)]

    def continue_from(target: Swarm) -> list[bytes]:
        out = []
        for a in actions:
            obs, rewards, terminated, truncated, info = target.step(a)
            out += [obs.tobytes(), rewards.tobytes(), terminated.tobytes(),
                    truncated.tobytes(), target.positions.tobytes(), info["blocked"].tobytes()]
        m = target.metrics()
        return out + [repr(m).encode()]

    first = continue_from(swarm)
    swarm.restore(state)
    assert continue_from(swarm) == first
    fresh = Swarm(cfg)
    fresh.restore(state)
    assert continue_from(fresh) == first


def test_generated_disc_radii_must_cover_a_cell() -> None:
    """A disc of radius < 1 may cover no cell at all, so the drawing could never reach its
    fraction: such radii are refused by the config (naming the field)."""
    from swarm_env.config import ConfigError
    from swarm_env.layers import ObstacleField, TerrainField

    with pytest.raises(ConfigError, match=r"obstacle_field\.radius=.*1 <= lo"):
        ObstacleField(radius=(0.0, 0.4))
    with pytest.raises(ConfigError, match=r"terrain_field\.radius=.*1 <= lo"):
        TerrainField(radius=(0.5, 2.0))
    # Radius 1 discs fill a small field quickly (the count is kept as the discs land).
    config = SwarmConfig(n_agents=10).replace(
        obstacle_field=ObstacleField(x=(100, 199), y=(100, 199), radius=(1.0, 1.0),
                                     fraction=0.5))
    swarm = Swarm(config)
    swarm.reset(seed=0)
    assert np.count_nonzero(swarm.world.obstacles) >= 5000


@pytest.mark.parametrize("name", ["perfect", "obstacles"])
def test_restore_with_rebuild_continues_bit_for_bit(name: str) -> None:
    """restore(state, rebuild=True) recomputes the derived fields from the positions (the
    hash-table move path instead of the grid's): the same rollout, to the bit; a state
    edited by hand onto an occupied or obstacle cell is refused."""
    config = SwarmConfig.preset(name, n_agents=80, max_steps=60, side=120)
    a, b = Swarm(config), Swarm(config)
    a.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(10):
        a.step(rng.integers(0, 9, 80))
    snap = a.snapshot()
    b.reset(seed=99)
    b.restore(snap, rebuild=True)
    assert np.array_equal(b.action_mask, a.action_mask)
    for _ in range(30):
        acts = rng.integers(0, 9, 80)
        for u, v in zip(a.step(acts), b.step(acts)):
            if isinstance(u, dict):
                assert all(np.array_equal(u[k], v[k]) for k in ("moved", "blocked", "alive"))
            else:
                assert np.array_equal(u, v)
    bad = a.snapshot()
    bad.x[1], bad.y[1] = bad.x[0], bad.y[0]
    with pytest.raises(PositionsError, match="shares cell"):
        b.restore(bad, rebuild=True)


@pytest.mark.parametrize("imperfect", [False, True])
def test_occlusion_dense_and_hashed_kernels_agree(imperfect: bool) -> None:
    """With occlusion on, the dense-grid detector (candidates behind an obstacle dropped
    after detection) and the hashed one (checked per candidate) give the same rollout, bit
    for bit, on the obstacles mission at reduced size, and occlusion changes it."""
    from swarm_env import HeadingSensor, NeighbourDetector, ObjectDetector

    base = SwarmConfig.preset("obstacles", n_agents=150, max_steps=40, side=300,
                              origin=(500, 100), imperfect=imperfect)
    runs = {}
    for occlusion in (True, False):
        config = base.replace(occlusion=occlusion)
        for kernel in ("dense", "hashed"):
            sensors = (NeighbourDetector(config.sensing, 1, kernel=kernel), ObjectDetector(),
                       HeadingSensor())
            swarm = Swarm(config, sensors=sensors)
            obs = [swarm.reset(seed=1)]
            rng = np.random.default_rng(2)
            while not swarm.done:
                obs.append(swarm.step(rng.integers(0, 9, 150))[0])
            runs[occlusion, kernel] = np.stack(obs)
    np.testing.assert_array_equal(runs[True, "dense"], runs[True, "hashed"])
    np.testing.assert_array_equal(runs[False, "dense"], runs[False, "hashed"])
    assert not np.array_equal(runs[True, "dense"], runs[False, "dense"])
