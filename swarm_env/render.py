"""Pictures of the swarm: an RGB frame in pure numpy, and a window to show it.

:class:`SwarmRenderer` draws one (H, W, 3) uint8 frame of the world as the
paper's figures show it: a white plane, light grid lines every 100 inches
(world x and y multiples of ``grid_spacing``), alive agents as filled blue
dots, dormant agents as hollow orange rings, dead agents not at all. North is
up. The view follows the swarm: it fits the bounding box of the agents present
(alive or dormant) plus ``margin`` inches, keeps one scale for x and y, and
centres the box in the frame; the frame size stays fixed, so frames can go
straight into a video. Everything is vectorised (a palette image, then one lookup):
a few milliseconds per 480 x 480 frame for thousands of agents.

With ``world`` (a :class:`~swarm_env.layers.World`) the layers lie under the agents:
the contamination field as a heat map (pale orange to dark red, only where
c >= the world's contamination threshold, so the open plane stays white), terrain as
light brown (darker for a higher cost), the grid lines over both, obstacle cells dark
grey over the grid. A cell (x, y) is the unit square centred on the world point (x, y),
where its agent is drawn; each pixel shows the layers at its centre's world point (a
centre on a cell's edge goes to the cell whose point the pixel holds, so at one pixel
per inch the pixel ``View.to_pixel(x, y)`` shows cell (x, y)). A world without layers
costs nothing: the frame is the same as without ``world``, bit for bit.

:class:`HumanViewer` shows frames in a matplotlib window. Where matplotlib is
missing, or its backend is non-interactive (a headless machine picks ``agg``),
or the window cannot be opened, it warns once and shows nothing; it never raises.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .layers import World

GRID_SPACING: float = 100.0
"""Inches between grid lines, as in the paper's figures."""

BACKGROUND = np.array([255, 255, 255], dtype=np.uint8)
GRID_COLOUR = np.array([205, 205, 205], dtype=np.uint8)
ALIVE_COLOUR = np.array([31, 119, 180], dtype=np.uint8)
"""Filled dots: agents alive and acting."""
DORMANT_COLOUR = np.array([255, 127, 14], dtype=np.uint8)
"""Hollow rings: agents present but not yet active."""

OBSTACLE_COLOUR = np.array([64, 64, 64], dtype=np.uint8)
"""Obstacle cells."""
TERRAIN_LIGHT = np.array([238, 224, 200], dtype=np.uint8)
"""Terrain of the lowest cost shown (just above 1)."""
TERRAIN_DARK = np.array([150, 108, 62], dtype=np.uint8)
"""Terrain of cost >= ``TERRAIN_MAX_COST``."""
TERRAIN_MAX_COST: float = 8.0
"""Costs at or above this get the darkest shade; the shade is linear in log(cost)."""
TERRAIN_LEVELS: int = 8
"""Shades of terrain."""
HEAT_RAMP = np.array([[255, 238, 218], [253, 190, 133], [248, 122, 52], [215, 48, 31],
                      [150, 10, 20]], dtype=np.float64)
"""Anchor colours of the heat map, from c = the threshold up to c = the peak amplitude."""
HEAT_LEVELS: int = 64
"""Shades of the heat map."""


def _ramp(anchors: np.ndarray, levels: int) -> np.ndarray:
    """(levels, 3) uint8: ``anchors`` (A, 3) interpolated at ``levels`` evenly spaced points."""
    t = np.linspace(0.0, len(anchors) - 1.0, levels)
    k = np.minimum(t.astype(np.int64), len(anchors) - 2)
    w = (t - k)[:, None]
    return np.round(anchors[k] * (1.0 - w) + anchors[k + 1] * w).astype(np.uint8)


TERRAIN_COLOURS = _ramp(np.stack([TERRAIN_LIGHT, TERRAIN_DARK]).astype(np.float64),
                        TERRAIN_LEVELS)
"""(TERRAIN_LEVELS, 3) uint8: terrain shades, lightest (cheapest) first."""
HEAT_COLOURS = _ramp(HEAT_RAMP, HEAT_LEVELS)
"""(HEAT_LEVELS, 3) uint8: heat-map shades, weakest first."""

_GRID, _DORMANT, _ALIVE, _OBSTACLE = 1, 2, 3, 4
_TERRAIN0 = 5
_HEAT0 = _TERRAIN0 + TERRAIN_LEVELS
_PALETTE = np.concatenate([np.stack([BACKGROUND, GRID_COLOUR, DORMANT_COLOUR, ALIVE_COLOUR,
                                     OBSTACLE_COLOUR]), TERRAIN_COLOURS, HEAT_COLOURS])
"""(P, 3) uint8: the colours of the palette image's values (0 background, 1 grid, 2 dormant,
3 alive, 4 obstacle, then the terrain and heat-map shades)."""


@dataclass(frozen=True)
class View:
    """The world window of one frame: world point (x, y) -> pixel (row, col).

    ``col = floor((x - x0) * scale)``, ``row = floor((y_top - y) * scale)``;
    ``scale`` in pixels per inch, the same along x and y.
    """

    x0: float
    """World x at the left edge of the frame, inches."""
    y_top: float
    """World y at the top edge of the frame, inches."""
    scale: float
    """Pixels per inch (> 0)."""
    height: int
    width: int

    @property
    def x1(self) -> float:
        """World x at the right edge, inches."""
        return self.x0 + self.width / self.scale

    @property
    def y_bottom(self) -> float:
        """World y at the bottom edge, inches."""
        return self.y_top - self.height / self.scale

    def to_pixel(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) int64 of world points (arrays of the same shape); may lie off-frame."""
        cols = np.floor((np.asarray(x, dtype=np.float64) - self.x0) * self.scale)
        rows = np.floor((self.y_top - np.asarray(y, dtype=np.float64)) * self.scale)
        return rows.astype(np.int64), cols.astype(np.int64)


def fit_view(x: np.ndarray, y: np.ndarray, member: np.ndarray, size: tuple[int, int],
             margin: float = 50.0, min_extent: float = 200.0) -> View:
    """The view of a (height, width) frame that fits the member agents plus ``margin``.

    ``x``, ``y``: (N,) cells; ``member``: (N,) bool. The box is at least
    ``min_extent`` inches on a side; with no member it is centred on the origin.
    """
    height, width = size
    if member.any():
        xs, ys = x[member], y[member]
        lo_x, hi_x = float(xs.min()), float(xs.max())
        lo_y, hi_y = float(ys.min()), float(ys.max())
    else:
        lo_x = hi_x = lo_y = hi_y = 0.0
    extent_x = max(hi_x - lo_x + 2.0 * margin, min_extent)
    extent_y = max(hi_y - lo_y + 2.0 * margin, min_extent)
    scale = min(width / extent_x, height / extent_y)
    cx, cy = (lo_x + hi_x) / 2.0, (lo_y + hi_y) / 2.0
    return View(x0=cx - width / (2.0 * scale), y_top=cy + height / (2.0 * scale), scale=scale,
                height=height, width=width)


def _disc(radius: int, hollow: bool) -> tuple[np.ndarray, np.ndarray]:
    """(K,) row and column offsets of a pixel disc (or ring, one pixel wide) of ``radius``."""
    d = np.arange(-radius, radius + 1)
    dr, dc = np.meshgrid(d, d, indexing="ij")
    dist2 = dr * dr + dc * dc
    inside = dist2 <= radius * radius + radius  # a rounder disc than <= r**2
    if hollow:
        inside &= dist2 > (radius - 1) * (radius - 1) + (radius - 1)
    return dr[inside].astype(np.int64), dc[inside].astype(np.int64)


def _stamp(index: np.ndarray, rows: np.ndarray, cols: np.ndarray,
           offsets: tuple[np.ndarray, np.ndarray], value: int) -> None:
    """Set ``offsets`` around each (row, col) of the (H, W) palette image to ``value``, clipped."""
    if rows.size == 0:
        return
    r = (rows[:, None] + offsets[0][None, :]).ravel()
    c = (cols[:, None] + offsets[1][None, :]).ravel()
    height, width = index.shape
    keep = (r >= 0) & (r < height) & (c >= 0) & (c < width)
    index.reshape(-1)[r[keep] * width + c[keep]] = value


def _grid_lines(lo: float, hi: float, spacing: float) -> np.ndarray:
    """World coordinates k * spacing inside [lo, hi]."""
    first, last = math.ceil(lo / spacing), math.floor(hi / spacing)
    return np.arange(first, last + 1, dtype=np.float64) * spacing


# -- layers ---------------------------------------------------------------------------------
def has_layers(world: World | None) -> bool:
    """Whether ``world`` has anything to draw (obstacles, terrain or plumes)."""
    return world is not None and (world.has_obstacles or world.has_terrain
                                  or len(world.plumes) > 0)


def pixel_points(view: View) -> tuple[np.ndarray, np.ndarray]:
    """World points of the pixel centres: px (width,) and py (height,) float64, inches."""
    px = view.x0 + (np.arange(view.width, dtype=np.float64) + 0.5) / view.scale
    py = view.y_top - (np.arange(view.height, dtype=np.float64) + 0.5) / view.scale
    return px, py


def pixel_cells(px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cells (cx, cy) int64 under the world points ``px``, ``py``: the nearest cell
    centre, a tie going to the cell whose point ``View.to_pixel`` puts in that pixel (west
    along x, north along y)."""
    return (np.ceil(px - 0.5).astype(np.int64), np.floor(py + 0.5).astype(np.int64))


def layer_block(values: np.ndarray, origin: tuple[int, int], cx: np.ndarray, cy: np.ndarray
                ) -> tuple[slice, slice, np.ndarray] | None:
    """The frame rectangle a layer covers and the layer there.

    ``values`` (H, W) over cells ``origin``..; ``cx`` (width,) / ``cy`` (height,) int64:
    the cells under the pixel columns / rows (monotone). Returns (rows, cols, block) with
    ``block`` (h, w) the values at the pixels ``[rows, cols]``, or None off-frame.
    """
    ox = cx - origin[0]
    oy = cy - origin[1]
    cols = np.flatnonzero((ox >= 0) & (ox < values.shape[1]))
    rows = np.flatnonzero((oy >= 0) & (oy < values.shape[0]))
    if cols.size == 0 or rows.size == 0:
        return None
    block = np.take(np.take(values, oy[rows], axis=0), ox[cols], axis=1)
    return slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1), block


def terrain_level(success: np.ndarray) -> np.ndarray:
    """Shade index 0..TERRAIN_LEVELS-1 of move-success probabilities 1 / cost (any shape;
    -1 where the cost is 1: no terrain). Linear in log(cost) up to ``TERRAIN_MAX_COST``."""
    success = np.asarray(success, dtype=np.float64)
    with np.errstate(divide="ignore"):
        t = -np.log(np.maximum(success, 1e-12)) / math.log(TERRAIN_MAX_COST)
    level = np.clip(np.ceil(t * TERRAIN_LEVELS) - 1, 0, TERRAIN_LEVELS - 1).astype(np.int64)
    return np.where(success < 1.0, level, -1)


def concentration_image(world: World, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """(len(py), len(px)) float64: c at the world points (px[j], py[i]), inches.

    Each plume is separable (exp(-dx^2 / 2s^2) exp(-dy^2 / 2s^2)), so the image is one
    (H, K) x (K, W) product over the K plumes. Exponents are clamped at -300 (c below
    1e-130 is not shown anyway) so that no subnormal number slows the product down.
    """
    sx, sy, sigma, amplitude = (world.plumes[:, k] for k in range(4))
    two_s2 = 2.0 * sigma * sigma
    ex = np.exp(np.maximum(-((px[None, :] - sx[:, None]) ** 2) / two_s2[:, None], -300.0))
    ey = np.exp(np.maximum(-((py[:, None] - sy[None, :]) ** 2) / two_s2[None, :], -300.0))
    ey *= amplitude[None, :]
    if len(amplitude) <= 32:  # a plain loop beats BLAS (and its threads) for a few plumes
        return np.einsum("hk,kw->hw", ey, ex)
    return ey @ ex


def heat_level(c: np.ndarray, threshold: float, top: float) -> np.ndarray:
    """Shade index 0..HEAT_LEVELS-1 of concentrations ``c`` (any shape), linear from
    ``threshold`` to ``top`` (int64; -1 below ``threshold``)."""
    q = (np.asarray(c, dtype=np.float64) - threshold) * (HEAT_LEVELS / max(top - threshold,
                                                                          1e-12))
    return np.where(q >= 0, np.minimum(q, HEAT_LEVELS - 1), -1).astype(np.int64)


def heat_top(world: World) -> float:
    """The concentration of the heat map's darkest shade: the largest plume amplitude."""
    return max(float(world.plumes[:, 3].max()), 2.0 * world.contamination_threshold, 1e-9)


def _draw_ground(index: np.ndarray, world: World, px: np.ndarray, py: np.ndarray,
                 cx: np.ndarray, cy: np.ndarray) -> None:
    """Heat map, then terrain, into the (H, W) palette image ``index``; ``px`` (W,), ``py``
    (H,): the pixel centres' world points, inches; ``cx``, ``cy``: their cells."""
    if len(world.plumes):  # heat_level's arithmetic, in place (a few ms less per frame)
        q = concentration_image(world, px, py)
        threshold = world.contamination_threshold
        q -= threshold
        q *= HEAT_LEVELS / max(heat_top(world) - threshold, 1e-12)
        np.minimum(q, HEAT_LEVELS - 1, out=q)
        hot = q >= 0
        index[hot] = q[hot].astype(np.uint8) + np.uint8(_HEAT0)
    if world.has_terrain:
        found = layer_block(world.terrain, world.terrain_origin, cx, cy)
        if found is not None:
            rows, cols, block = found
            level = terrain_level(block)
            sub = index[rows, cols]
            rough = level >= 0
            sub[rough] = (_TERRAIN0 + level[rough]).astype(np.uint8)


def _draw_obstacles(index: np.ndarray, world: World, cx: np.ndarray, cy: np.ndarray) -> None:
    """Obstacle cells into the (H, W) palette image ``index``."""
    found = layer_block(world.obstacles, world.obstacles_origin, cx, cy)
    if found is not None:
        rows, cols, block = found
        index[rows, cols][block != 0] = _OBSTACLE


class SwarmRenderer:
    """Draws frames of a swarm; ``view`` is the window of the latest frame.

    Parameters
    ----------
    size: (height, width) of every frame, pixels (each >= 16).
    margin: inches kept around the swarm's bounding box (>= 0).
    dot_radius: radius of an agent's dot, pixels (>= 1).
    grid_spacing: inches between grid lines (> 0).
    """

    def __init__(self, size: tuple[int, int] = (480, 480), margin: float = 50.0,
                 dot_radius: int = 2, grid_spacing: float = GRID_SPACING) -> None:
        if (not isinstance(size, tuple) or len(size) != 2
                or not all(isinstance(v, int) and not isinstance(v, bool) and 16 <= v <= 8192
                           for v in size)):
            raise ValueError(f"render size={size!r} is invalid: allowed a tuple (height, width) "
                             "of ints in 16..8192")
        if not (isinstance(margin, (int, float)) and math.isfinite(margin) and margin >= 0):
            raise ValueError(f"render margin={margin!r} is invalid: allowed a number >= 0 (inches)")
        if not (isinstance(dot_radius, int) and 1 <= dot_radius <= 32):
            raise ValueError(f"dot_radius={dot_radius!r} is invalid: allowed an int in 1..32")
        if not (isinstance(grid_spacing, (int, float)) and math.isfinite(grid_spacing)
                and grid_spacing > 0):
            raise ValueError(f"grid_spacing={grid_spacing!r} is invalid: allowed a number > 0")
        self.size = size
        self.margin = float(margin)
        self.grid_spacing = float(grid_spacing)
        self._filled = _disc(dot_radius, hollow=False)
        self._ring = _disc(dot_radius, hollow=True)
        self.view: View | None = None
        """The window of the latest frame (None before the first)."""

    def render(self, x: np.ndarray, y: np.ndarray, alive: np.ndarray,
               dormant: np.ndarray, world: World | None = None) -> np.ndarray:
        """(H, W, 3) uint8 frame. ``x``, ``y``: (N,) cells; ``alive``, ``dormant``: (N,) bool;
        ``world``: the layers to draw under the agents (None or a world without layers:
        the open plane).

        Agents neither alive nor dormant (the dead) are not drawn and do not move the view.
        """
        present = alive | dormant
        view = fit_view(x, y, present, self.size, self.margin,
                        min_extent=2.0 * self.grid_spacing)
        self.view = view
        index = np.zeros((view.height, view.width), dtype=np.uint8)  # palette image
        layered = has_layers(world)
        if layered:
            px, py = pixel_points(view)
            cx, cy = pixel_cells(px, py)
            _draw_ground(index, world, px, py, cx, cy)
        _, cols = view.to_pixel(_grid_lines(view.x0, view.x1, self.grid_spacing), 0.0)
        rows, _ = view.to_pixel(0.0, _grid_lines(view.y_bottom, view.y_top, self.grid_spacing))
        index[:, cols[(cols >= 0) & (cols < view.width)]] = _GRID
        index[rows[(rows >= 0) & (rows < view.height)], :] = _GRID
        if layered and world.has_obstacles:
            _draw_obstacles(index, world, cx, cy)
        r, c = view.to_pixel(x[dormant], y[dormant])
        _stamp(index, r, c, self._ring, _DORMANT)
        r, c = view.to_pixel(x[alive], y[alive])
        _stamp(index, r, c, self._filled, _ALIVE)
        return np.take(_PALETTE, index, axis=0)  # (H, W, 3); much faster than _PALETTE[index]


class HumanViewer:
    """A matplotlib window showing frames; a warning and a no-op where none can open."""

    def __init__(self, fps: float, title: str = "swarm") -> None:
        self.fps = float(fps)
        self.title = title
        self._figure: Any = None
        self._image: Any = None
        self._disabled = False

    @property
    def available(self) -> bool:
        """False once it is known that no window can be shown here."""
        return not self._disabled

    def _disable(self, why: str) -> None:
        self._disabled = True
        warnings.warn(f"render_mode='human' shows nothing: {why}. Use render_mode='rgb_array' "
                      "to get frames as arrays.", RuntimeWarning, stacklevel=4)

    def _open(self, frame: np.ndarray) -> bool:
        try:
            import matplotlib
        except ImportError:
            self._disable("matplotlib is not installed")
            return False
        backend = str(matplotlib.get_backend()).lower()
        if backend in _non_interactive_backends():
            self._disable(f"matplotlib's backend {backend!r} is non-interactive "
                          "(no display on this machine?)")
            return False
        try:
            import matplotlib.pyplot as plt

            plt.ion()
            self._figure, ax = plt.subplots(num=self.title)
            ax.set_axis_off()
            self._image = ax.imshow(frame, interpolation="nearest")
            self._figure.tight_layout()
        except Exception as err:  # noqa: BLE001  (a window that cannot open must not crash)
            self._disable(f"the window could not be opened ({type(err).__name__}: {err})")
            return False
        return True

    def show(self, frame: np.ndarray) -> None:
        """Show ``frame`` (H, W, 3) uint8 and wait 1 / fps seconds for the window to draw."""
        if self._disabled:
            return
        if self._figure is None:
            if not self._open(frame):
                return
        else:
            self._image.set_data(frame)
        try:
            import matplotlib.pyplot as plt

            if not plt.fignum_exists(self._figure.number):  # the user closed the window
                self._disabled = True
                return
            plt.pause(1.0 / self.fps)
        except Exception as err:  # noqa: BLE001
            self._disable(f"drawing failed ({type(err).__name__}: {err})")

    def close(self) -> None:
        if self._figure is not None:
            try:
                import matplotlib.pyplot as plt

                plt.close(self._figure)
            except Exception:  # noqa: BLE001,S110  (closing a broken window is best effort)
                pass
        self._figure = None
        self._image = None


def _non_interactive_backends() -> set[str]:
    """Names of matplotlib's built-in non-interactive backends (lower case)."""
    try:
        from matplotlib.backends import BackendFilter, backend_registry

        return {b.lower() for b in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE)}
    except ImportError:  # matplotlib < 3.9
        return {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}
