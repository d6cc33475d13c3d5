"""The renderer: frame shape, grid lines, the view, alive/dormant/dead agents, the env modes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo import test as pz_test

from swarm_env.pettingzoo_env import parallel_env
from swarm_env.render import (
    ALIVE_COLOUR,
    BACKGROUND,
    DORMANT_COLOUR,
    GRID_COLOUR,
    HumanViewer,
    SwarmRenderer,
    fit_view,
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
