"""The renderer: frame shape, grid lines, the view, alive/dormant/dead agents, the world's
layers (obstacles, terrain, the heat map), the env modes, the mission figures."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from pettingzoo import test as pz_test

from swarm_env.layers import World
from swarm_env.pettingzoo_env import parallel_env
from swarm_env.render import (
    ALIVE_COLOUR,
    BACKGROUND,
    DORMANT_COLOUR,
    GRID_COLOUR,
    HEAT_COLOURS,
    OBSTACLE_COLOUR,
    TERRAIN_COLOURS,
    HumanViewer,
    SwarmRenderer,
    fit_view,
    pixel_points,
)


def is_colour(frame: np.ndarray, rows: np.ndarray, cols: np.ndarray, colour: np.ndarray
              ) -> np.ndarray:
    return np.all(frame[rows, cols] == colour, axis=-1)


def spread(n: int, spacing: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """n agents on a diagonal-ish lattice, spacing inches apart."""
    i = np.arange(n)
    return (i % 5) * spacing + 7, (i // 5) * spacing - 13


# -- the view -------------------------------------------------------------------------------
def test_view_fits_the_members_with_margin_and_keeps_the_aspect() -> None:
    x = np.array([0, 300, 1000], dtype=np.int64)
    y = np.array([0, 100, -5000], dtype=np.int64)
    member = np.array([True, True, False])
    view = fit_view(x, y, member, (240, 480), margin=50.0)
    assert view.x0 <= -50 + 1e-9 and view.x1 >= 350 - 1e-9
    assert view.y_bottom <= -50 + 1e-9 and view.y_top >= 150 - 1e-9
    assert (view.x1 - view.x0) / (view.y_top - view.y_bottom) == pytest.approx(2.0)
    rows, cols = view.to_pixel(x[member], y[member])
    assert ((rows >= 0) & (rows < 240) & (cols >= 0) & (cols < 480)).all()
    r, c = view.to_pixel(0, 0)
    r2, c2 = view.to_pixel(300, 100)
    assert c2 > c and r2 < r  # east is right, north is up


# -- frames ---------------------------------------------------------------------------------
def test_frame_shape_dtype_and_grid_lines_at_multiples_of_100() -> None:
    renderer = SwarmRenderer(size=(200, 320))
    x, y = spread(10)
    alive = np.ones(10, dtype=bool)
    frame = renderer.render(x, y, alive, np.zeros(10, dtype=bool))
    assert frame.shape == (200, 320, 3) and frame.dtype == np.uint8
    view = renderer.view
    xs = np.arange(np.ceil(view.x0 / 100), np.floor(view.x1 / 100) + 1) * 100
    ys = np.arange(np.ceil(view.y_bottom / 100), np.floor(view.y_top / 100) + 1) * 100
    assert len(xs) >= 2 and len(ys) >= 1
    _, grid_cols = view.to_pixel(xs, 0)
    grid_rows, _ = view.to_pixel(0, ys)
    dots = is_colour(frame, slice(None), slice(None), ALIVE_COLOUR)
    for c in grid_cols[(grid_cols >= 0) & (grid_cols < 320)]:
        assert np.all(frame[~dots[:, c], c] == GRID_COLOUR)
    for r in grid_rows[(grid_rows >= 0) & (grid_rows < 200)]:
        assert np.all(frame[r, ~dots[r, :]] == GRID_COLOUR)
    # Between the lines: background (off the horizontal lines and off the dots).
    _, mid_col = view.to_pixel(xs[0] + 50, 0)
    off = np.ones(200, dtype=bool)
    off[grid_rows[(grid_rows >= 0) & (grid_rows < 200)]] = False
    off &= ~dots[:, mid_col]
    assert off.sum() > 100 and np.all(frame[off, mid_col] == BACKGROUND)


def test_alive_dormant_and_dead_agents() -> None:
    renderer = SwarmRenderer(size=(240, 240), dot_radius=3)
    x = np.array([10, 110, 210, 160], dtype=np.int64)
    y = np.array([10, 60, 10, 160], dtype=np.int64)
    alive = np.array([True, False, True, False])
    dormant = np.array([False, True, False, False])  # agent 3 is dead
    frame = renderer.render(x, y, alive, dormant)
    rows, cols = renderer.view.to_pixel(x, y)
    assert is_colour(frame, rows[[0, 2]], cols[[0, 2]], ALIVE_COLOUR).all()
    assert is_colour(frame, rows[[1]] + 3, cols[[1]], DORMANT_COLOUR).all()  # a ring ...
    assert not is_colour(frame, rows[[1]], cols[[1]], ALIVE_COLOUR).any()  # ... not a dot
    dead_patch = frame[rows[3] - 3: rows[3] + 4, cols[3] - 3: cols[3] + 4].reshape(-1, 3)
    assert not np.all(dead_patch == ALIVE_COLOUR, axis=1).any()
    assert not np.all(dead_patch == DORMANT_COLOUR, axis=1).any()
    # The dead do not stretch the view: it is the same without them.
    again = SwarmRenderer(size=(240, 240), dot_radius=3)
    again.render(x[:3], y[:3], alive[:3], dormant[:3])
    assert again.view == renderer.view


def test_nobody_present_gives_an_empty_grid() -> None:
    frame = SwarmRenderer(size=(64, 64)).render(np.zeros(3, np.int64), np.zeros(3, np.int64),
                                                np.zeros(3, bool), np.zeros(3, bool))
    colours = {tuple(c) for c in frame.reshape(-1, 3)}
    assert colours == {tuple(BACKGROUND), tuple(GRID_COLOUR)}


@pytest.mark.parametrize("kwargs", [{"size": (10, 100)}, {"size": [100, 100]},
                                    {"margin": -1.0}, {"dot_radius": 0},
                                    {"grid_spacing": 0.0}])
def test_bad_renderer_settings(kwargs: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(kwargs)).replace("_", ".")):
        SwarmRenderer(**kwargs)


def _rgb_code(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 colours -> (...) int64 codes 0xRRGGBB."""
    rgb = rgb.astype(np.int64)
    return (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]


def palette_index(frame: np.ndarray, colours: np.ndarray) -> np.ndarray:
    """(H, W) int: the index of each pixel's colour in ``colours`` (L, 3), -1 if none."""
    keys = _rgb_code(colours)
    order = np.argsort(keys)
    pixels = _rgb_code(frame)
    at = np.clip(np.searchsorted(keys[order], pixels), 0, len(keys) - 1)
    return np.where(keys[order][at] == pixels, order[at], -1)


# -- layers ---------------------------------------------------------------------------------
CORNERS = (np.array([0, 100, 0, 100]), np.array([0, 0, 100, 100]))
"""Four agents whose view (margin 50, 200 x 200 pixels) is exactly one pixel per inch."""


def corners_frame(world: World | None, size: tuple[int, int] = (200, 200)
                  ) -> tuple[np.ndarray, SwarmRenderer]:
    renderer = SwarmRenderer(size=size)
    x, y = CORNERS
    frame = renderer.render(x, y, np.ones(4, bool), np.zeros(4, bool), world=world)
    return frame, renderer


def obstacle_world() -> tuple[World, np.ndarray]:
    """A world with obstacle cells: a 7 x 5 block at x 20..26, y 60..64 and one at (70, 10);
    returns it and the cells (K, 2)."""
    grid = np.zeros((60, 60), np.uint8)  # over cells x 20..79, y 10..69
    grid[50:55, 0:7] = 1
    grid[0, 50] = 1
    world = World(obstacles=grid, obstacles_origin=(20, 10))
    rows, cols = np.nonzero(grid)
    return world, np.stack([cols + 20, rows + 10], axis=1)


@pytest.mark.parametrize("size", [(200, 200), (600, 600), (333, 333)])
def test_obstacle_cells_and_only_those_are_obstacle_coloured(size: tuple[int, int]) -> None:
    world, cells = obstacle_world()
    frame, renderer = corners_frame(world, size)
    view = renderer.view
    rows, cols = view.to_pixel(cells[:, 0], cells[:, 1])
    assert is_colour(frame, rows, cols, OBSTACLE_COLOUR).all()  # every cell's own pixel
    # Every obstacle pixel's centre lies in the unit square of an obstacle cell.
    px, py = pixel_points(view)
    dark_r, dark_c = np.nonzero(is_colour(frame, slice(None), slice(None), OBSTACLE_COLOUR))
    gap = np.maximum(np.abs(px[dark_c][:, None] - cells[None, :, 0]),
                     np.abs(py[dark_r][:, None] - cells[None, :, 1]))
    assert (gap.min(axis=1) <= 0.5 + 1e-9).all()
    scale2 = view.scale ** 2
    assert abs(len(dark_r) - len(cells) * scale2) <= 2 * view.scale * 2 * (7 + 5 + 2) + 4
    # Elsewhere the frame is the open plane's.
    plain, _ = corners_frame(None, size)
    differs = np.any(frame != plain, axis=-1)
    assert differs.any() and np.array_equal(differs, is_colour(frame, slice(None), slice(None),
                                                               OBSTACLE_COLOUR) & differs)
    assert not is_colour(plain, slice(None), slice(None), OBSTACLE_COLOUR).any()


def test_at_one_pixel_per_inch_each_obstacle_cell_is_one_pixel() -> None:
    world, cells = obstacle_world()
    frame, renderer = corners_frame(world)
    assert renderer.view.scale == pytest.approx(1.0)
    dark = is_colour(frame, slice(None), slice(None), OBSTACLE_COLOUR)
    rows, cols = renderer.view.to_pixel(cells[:, 0], cells[:, 1])
    expected = np.zeros_like(dark)
    expected[rows, cols] = True
    np.testing.assert_array_equal(dark, expected)


def test_obstacles_are_drawn_over_the_grid_and_under_the_agents() -> None:
    grid = np.ones((30, 30), np.uint8)  # cells x -15..14, y -15..14: the grid lines x = y = 0
    world = World(obstacles=grid, obstacles_origin=(-15, -15))
    frame, renderer = corners_frame(world)
    r0, c0 = renderer.view.to_pixel(0, 0)
    assert is_colour(frame, r0, c0, ALIVE_COLOUR)  # the agent at (0, 0), on top
    r, c = renderer.view.to_pixel(np.array([0, 10, -10]), np.array([10, 0, 0]))
    assert is_colour(frame, r, c, OBSTACLE_COLOUR).all()  # on the grid lines: obstacle


def test_terrain_is_shaded_darker_for_a_higher_cost() -> None:
    success = np.ones((40, 60), np.float32)  # cells x 0..59, y 20..59
    success[:, :20] = 1 / 2.0
    success[:, 20:40] = 1 / 6.0
    world = World(terrain=success, terrain_origin=(0, 20))
    frame, renderer = corners_frame(world)
    view = renderer.view
    cheap = frame[view.to_pixel(10, 40)]
    dear = frame[view.to_pixel(30, 40)]
    free = frame[view.to_pixel(50, 40)]
    palette = {tuple(c) for c in TERRAIN_COLOURS}
    assert tuple(cheap) in palette and tuple(dear) in palette
    assert int(dear.astype(int).sum()) < int(cheap.astype(int).sum())  # darker
    assert tuple(free) == tuple(BACKGROUND)  # cost 1: no shade
    assert tuple(frame[view.to_pixel(10, 70)]) == tuple(BACKGROUND)  # outside the layer


def test_heat_map_is_strongest_at_the_plume_and_white_below_the_threshold() -> None:
    world = World(plumes=np.array([[40.0, 60.0, 30.0, 1.0]]))
    frame, renderer = corners_frame(world)
    view = renderer.view
    px, py = pixel_points(view)
    c = np.exp(-((px[None, :] - 40.0) ** 2 + (py[:, None] - 60.0) ** 2) / (2 * 30.0 ** 2))
    shade = palette_index(frame, HEAT_COLOURS)
    open_ = np.all(frame == BACKGROUND, axis=-1)
    assert (shade[c >= 0.06] >= 0).mean() > 0.9  # shaded where c >= 0.05 (less grid, dots)
    assert not (shade[c < 0.05] >= 0).any()  # white (or grid, dots) elsewhere
    assert open_[c < 0.04].mean() > 0.8
    r, col = view.to_pixel(40, 60)
    strongest = shade.max()
    assert shade[r, col] == strongest == len(HEAT_COLOURS) - 1
    # Shades fall away from the centre along a ray (ignoring grid-line pixels).
    ray = shade[r, col:][shade[r, col:] >= 0]
    assert np.all(np.diff(ray) <= 0) and ray[-1] < ray[0]


def test_a_world_without_layers_gives_the_open_plane_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    x, y = rng.integers(-300, 900, 500), rng.integers(-200, 400, 500)
    alive = rng.random(500) < 0.8
    dormant = ~alive & (rng.random(500) < 0.5)
    for world in (World(), World(arena=(1000, 1000))):
        a = SwarmRenderer(size=(240, 320)).render(x, y, alive, dormant)
        b = SwarmRenderer(size=(240, 320)).render(x, y, alive, dormant, world=world)
        np.testing.assert_array_equal(a, b)
    # ... and a world with layers out of view changes nothing either.
    far = World(obstacles=np.ones((5, 5), np.uint8), obstacles_origin=(10**6, 10**6))
    c = SwarmRenderer(size=(240, 320)).render(x, y, alive, dormant, world=far)
    np.testing.assert_array_equal(a, c)


def test_env_frames_show_the_missions_layers() -> None:
    e = parallel_env("perimeter", n_agents=20, side=200, render_mode="rgb_array",
                     render_size=(120, 120))
    e.reset(seed=0)
    assert (palette_index(e.render(), HEAT_COLOURS) >= 0).mean() > 0.5
    e = parallel_env(n_agents=20, render_mode="rgb_array", render_size=(120, 120))
    e.reset(seed=0)
    assert not (palette_index(e.render(), HEAT_COLOURS) >= 0).any()


# -- mission figures ------------------------------------------------------------------------
def test_mission_figures_at_reduced_size(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    import numba
    from PIL import Image

    from swarm_env.cli import main

    threads = numba.get_num_threads()
    try:
        assert main(["figures", "--configs", "obstacles", "perimeter", "retask", "--n-agents",
                     "40", "--steps", "30", "--out", str(tmp_path), "--animate", "obstacles",
                     "--frame-every", "15", "--quiet", "--threads", "1"]) == 0
    finally:
        numba.set_num_threads(threads)
    listed = [Path(p).name for p in capsys.readouterr().out.split()]
    assert listed == ["mission_obstacles.png", "mission_perimeter.png", "mission_retask.png",
                      "animation_obstacles.gif"]  # no paper figure among them
    for name in listed[:-1]:
        with Image.open(tmp_path / name) as im:
            assert im.format == "PNG" and im.size[0] > 400
            pixels = np.asarray(im.convert("RGB"))
        assert pixels.std() > 5  # drawn, not blank
        colours = {tuple(c) for c in pixels.reshape(-1, 3)[::7]}
        if name == "mission_obstacles.png":
            assert tuple(OBSTACLE_COLOUR) in colours  # the layers are drawn
        if name == "mission_perimeter.png":
            assert len(colours & {tuple(c) for c in HEAT_COLOURS}) > 10
    with Image.open(tmp_path / "animation_obstacles.gif") as gif:
        assert gif.n_frames == 3  # steps 0, 15, 30


# -- through the env ------------------------------------------------------------------------
def line_positions(n: int, spacing: int = 30) -> np.ndarray:
    return np.stack([np.zeros(n, np.int64), np.arange(n) * spacing], axis=1)


def test_env_rgb_array_frames_follow_motion() -> None:
    e = parallel_env(n_agents=12, render_mode="rgb_array", render_size=(160, 240))
    e.reset(seed=0, options={"positions": line_positions(12)})
    first = e.render()
    first_x0 = e.renderer.view.x0
    assert first.shape == (160, 240, 3) and first.dtype == np.uint8
    e.step(dict.fromkeys(e.agents, 0))  # everyone stays: the same picture
    np.testing.assert_array_equal(e.render(), first)
    for _ in range(7):
        e.step(dict.fromkeys(e.agents, 1))  # everyone east: the grid slides west
    assert not np.array_equal(e.render(), first)
    assert e.renderer.view.x0 == pytest.approx(first_x0 + 7)  # the view followed the swarm


def test_env_does_not_draw_the_dead() -> None:
    e = parallel_env(n_agents=10, render_mode="rgb_array", enabled=True, mean_lifetime=5.0,
                     render_size=(240, 240))
    positions = line_positions(10, spacing=40)
    e.reset(seed=1, options={"positions": positions})
    dead: list[int] = []
    for _ in range(60):
        _, _, terms, _, _ = e.step({})  # all stay: positions never change
        dead = [int(a.split("_")[1]) for a, t in terms.items() if t]
        if dead and e.agents:
            break
    assert dead and e.agents
    frame = e.render()
    rows, cols = e.renderer.view.to_pixel(positions[:, 0], positions[:, 1])
    alive = np.array([f"robot_{i}" in e.agents for i in range(10)])
    assert is_colour(frame, rows[alive], cols[alive], ALIVE_COLOUR).all()
    inside = (rows >= 0) & (rows < 240) & (cols >= 0) & (cols < 240)
    gone = ~alive & inside
    assert gone.any()
    assert not is_colour(frame, rows[gone], cols[gone], ALIVE_COLOUR).any()


def test_env_draws_dormant_agents_as_rings() -> None:
    e = parallel_env(n_agents=6, render_mode="rgb_array", render_size=(200, 200))
    activation = np.array([0, 0, 0, 5, 0, 0])
    e.reset(seed=0, options={"positions": line_positions(6), "activation_step": activation})
    frame = e.render()
    rows, cols = e.renderer.view.to_pixel(*line_positions(6).T)
    assert not is_colour(frame, rows[[3]], cols[[3]], ALIVE_COLOUR).any()
    ring = frame[rows[3] - 2: rows[3] + 3, cols[3] - 2: cols[3] + 3].reshape(-1, 3)
    assert np.all(ring == DORMANT_COLOUR, axis=1).any()


def test_render_without_a_mode_warns_and_returns_none() -> None:
    e = parallel_env(n_agents=4)
    e.reset(seed=0)
    with pytest.warns(UserWarning, match="without specifying any render mode"):
        assert e.render() is None


def test_human_mode_on_a_headless_machine_warns_once_and_goes_on() -> None:
    import matplotlib

    matplotlib.use("agg")
    e = parallel_env(n_agents=4, render_mode="human")
    with pytest.warns(RuntimeWarning, match="shows nothing"):
        e.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        e.step(dict.fromkeys(e.agents, 1))
        assert e.render() is None
    e.close()


def test_viewer_without_a_display_is_a_no_op() -> None:
    import matplotlib

    matplotlib.use("agg")
    viewer = HumanViewer(fps=10)
    with pytest.warns(RuntimeWarning, match="non-interactive"):
        viewer.show(np.zeros((16, 16, 3), np.uint8))
    assert not viewer.available


def test_pettingzoo_render_test() -> None:
    import matplotlib

    matplotlib.use("agg")
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="render_mode='human' shows nothing")
        pz_test.render_test(lambda render_mode=None: _aec(render_mode))


def _aec(render_mode: str | None):
    from swarm_env.pettingzoo_env import env

    return env(n_agents=8, render_mode=render_mode)


def test_render_takes_the_mode_rllib_passes() -> None:
    """RLlib's PettingZoo wrappers call ``render(render_mode)``: the env's own mode is taken,
    another is refused naming both."""
    e = parallel_env(n_agents=10, render_mode="rgb_array", render_size=(40, 40))
    e.reset(seed=0)
    np.testing.assert_array_equal(e.render("rgb_array"), e.render())
    with pytest.raises(ValueError, match=r"render\(mode='human'\) is invalid: this env renders "
                                         r"render_mode='rgb_array'"):
        e.render("human")
