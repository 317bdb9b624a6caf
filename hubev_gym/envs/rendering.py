"""Top-view rendering of a :class:`~hubev_gym.simulation.ClosedLoop` (``rgb_array`` / ``human`` modes).

:class:`TopViewRenderer` draws, in the world frame (x forward along the path, y left), a window of
``view_length_m`` around the car (the camera follows the car, looking ahead of it; scale equal in x
and y):

- the road friction as background colour: grey asphalt for μ ≥ 0.5, a light-blue tint below that,
  stronger for lower μ (``road.mu_at`` sampled on a coarse grid of the window, so uniform, split and
  segment roads are all drawn the same way), each surface labelled with its value ("μ = 0.25");
- the reference path (dashed), the lane edges (path ± ``lane_half_width_m``, ``cones: none``) or the
  ISO 3888 cones (orange markers);
- the driven trail of the CG (what was rendered since :meth:`TopViewRenderer.reset`);
- the car body (wheelbase + overhangs, ``vehicle_width_m`` wide) at (X, Y, ψ), its wheels (front
  ones steered by δ_f) and per-wheel torque bars outboard of the wheels: length ∝ T / T_lim
  (forward and green when driving, backward and red when regenerating);
- a status line (t, v, β, γ, ΔM_z, κ_c) at the top;
- bottom left, a torque panel: one labelled bar per wheel (FL, FR, RL, RR), ±T_lim(ω) at full
  length, green driving / red regenerating, with the torque in N·m;
- bottom right, an inset with the β–β̇ phase trajectory [deg, deg/s] (its scale written above
  it) and, with ``phase_region=(slope, half_width)``, the stability lines
  β̇ = −slope·β ± half_width (dashed).

The figure is built once on a matplotlib Agg canvas (``matplotlib.figure.Figure``, no pyplot, so it
runs headless without touching the global backend); each frame only updates artist data.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from hubev_gym.maneuvers.path import ConeLayout, RoadEdges
from hubev_gym.plant.vehicle import WHEEL_SIDE

# colours (RGB in [0, 1])
_ASPHALT = np.array([0.86, 0.86, 0.84])
_ICE = np.array([0.55, 0.78, 1.00])
_BODY = "#f2c230"  # yellow: distinct from the road, ice, cones and torque bars
_WHEEL = "#111111"
_DRIVE = "#1a9e3a"
_REGEN = "#d62728"
_CONE = "#ff7f0e"
_LOW_MU = 0.5  # below this μ the road gets the ice tint

_REGION = "#9467bd"
_PANEL_ALPHA = 0.85  # opacity of the white boxes under text, torque panel and inset
_WHEEL_NAMES = ("FL", "FR", "RL", "RR")

BODY_LENGTH_M = 4.5
TORQUE_BAR_MAX_M = 1.6  # bar length at |T| = T_lim
TORQUE_BAR_WIDTH_M = 0.3
TEXT_PT = 8.0  # size of every text in the frame
INSET_RECT = (0.705, 0.025, 0.28, 0.37)  # β–β̇ inset box (left, bottom, width, height), figure fraction
INSET_TEXT_LINES = 3  # lines of text above the inset's plot area


def mu_colour(mu: np.ndarray) -> np.ndarray:
    """Background RGB [0, 1] for friction ``mu`` (any shape → shape + (3,)): asphalt grey for
    μ ≥ 0.5, below that a blue tint from 30 % (μ just under 0.5) to 100 % (μ ≤ 0.1)."""
    mu = np.asarray(mu, dtype=float)
    w = np.where(mu < _LOW_MU, 0.3 + 0.7 * np.clip((_LOW_MU - mu) / 0.4, 0.0, 1.0), 0.0)
    return (1.0 - w)[..., None] * _ASPHALT + w[..., None] * _ICE


def _checked_phase_region(phase_region) -> tuple[float, float] | None:
    """``(slope_per_s, half_width_radps)`` as floats, or ``ValueError``; ``None`` passes."""
    if phase_region is None:
        return None
    slope, half = (float(v) for v in phase_region)
    if not (math.isfinite(slope) and math.isfinite(half) and half > 0):
        raise ValueError("phase_region must be (finite slope_per_s, half_width_radps > 0)")
    return slope, half


def _boxes(cx: np.ndarray, cy: np.ndarray, length: np.ndarray, width: float | np.ndarray,
           angle: np.ndarray) -> np.ndarray:
    """Corners (n, 4, 2) of n rectangles centred at (cx, cy), ``length`` along ``angle``."""
    c, s = np.cos(angle), np.sin(angle)
    hl, hw = 0.5 * np.asarray(length, dtype=float), 0.5 * np.asarray(width, dtype=float)
    lx = np.array([1.0, 1.0, -1.0, -1.0])[None, :] * np.atleast_1d(hl)[:, None]
    ly = np.array([1.0, -1.0, -1.0, 1.0])[None, :] * np.atleast_1d(hw)[:, None]
    c, s = np.atleast_1d(c)[:, None], np.atleast_1d(s)[:, None]
    x = np.atleast_1d(cx)[:, None] + c * lx - s * ly
    y = np.atleast_1d(cy)[:, None] + s * lx + c * ly
    return np.stack((x, y), axis=-1)


def _fill(frame: np.ndarray, r0: int, r1: int, c0: int, c1: int, rgb, alpha: float = 1.0) -> None:
    """Paint rows r0:r1, columns c0:c1 of the uint8 RGB ``frame`` with ``rgb`` (0-255) at opacity
    ``alpha``, clipped to the frame."""
    r0, r1 = max(r0, 0), min(r1, frame.shape[0])
    c0, c1 = max(c0, 0), min(c1, frame.shape[1])
    if r1 <= r0 or c1 <= c0:
        return
    region = frame[r0:r1, c0:c1].astype(np.float32)
    frame[r0:r1, c0:c1] = (region * (1.0 - alpha) + np.asarray(rgb, np.float32) * alpha).astype(np.uint8)


def _rgb255(colour: str) -> np.ndarray:
    from matplotlib.colors import to_rgb

    return np.round(255.0 * np.asarray(to_rgb(colour))).astype(np.float32)


def _nice_ceil(v: float) -> float:
    """Smallest 1/2/5·10^k ≥ v (inset limits that do not jitter frame to frame)."""
    k = 10.0 ** math.floor(math.log10(v))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * k >= v:
            return m * k
    return 10.0 * k


class _GlyphText:
    """Monospace text blitted into a frame from cached glyph bitmaps.

    A matplotlib ``Text`` lays out and rasterises every glyph on each draw (~10 ms for the status
    line, half the frame budget); here each character is rasterised once (by matplotlib, on a small
    transparent Agg canvas) and then only alpha-composited with numpy.
    """

    def __init__(self, figure_cls, canvas_cls, size_pt: float, dpi: float):
        from matplotlib.font_manager import FontProperties

        px = size_pt * dpi / 72.0
        self.height = int(math.ceil(1.35 * px))
        self._pad = int(math.ceil(0.4 * px))  # glyphs may overhang their advance a little
        prop = FontProperties(family="monospace", size=size_pt)
        probe = canvas_cls(figure_cls(figsize=(1, 1), dpi=dpi)).get_renderer()
        w, _, _ = probe.get_text_width_height_descent("0" * 20, prop, ismath=False)
        self.advance = max(1, int(round(w / 20.0)))
        self._cell_w = self.advance + 2 * self._pad
        fig = figure_cls(figsize=((self._cell_w + 1e-3) / dpi, (self.height + 1e-3) / dpi), dpi=dpi)
        fig.patch.set_alpha(0.0)
        self._canvas = canvas_cls(fig)
        baseline = 0.27 * self.height
        self._artist = fig.text(self._pad / self._cell_w, baseline / self.height, "", fontproperties=prop,
                                color="black", ha="left", va="baseline")
        self._cache: dict[str, np.ndarray] = {}

    def _glyph(self, ch: str) -> np.ndarray:
        g = self._cache.get(ch)
        if g is None:
            self._artist.set_text(ch)
            self._canvas.draw()
            rgba = np.asarray(self._canvas.buffer_rgba())
            g = rgba[: self.height, : self._cell_w, 3].astype(np.float32) / 255.0
            self._cache[ch] = g
        return g

    def width(self, text: str) -> int:
        return len(text) * self.advance + 2 * self._pad

    def draw(self, frame: np.ndarray, row: int, col: int, text: str, box_alpha: float = 0.85) -> None:
        """Write ``text`` (black, on a white box of opacity ``box_alpha``) with its box's top-left
        corner at pixel (row, col) of the uint8 RGB ``frame``, clipped to the frame."""
        if not text:
            return
        h, w = self.height, self.width(text)
        cover = np.zeros((h, w), dtype=np.float32)
        for i, ch in enumerate(text):
            if ch != " ":
                cell = cover[:, i * self.advance:i * self.advance + self._cell_w]
                np.maximum(cell, self._glyph(ch), out=cell)
        r0, c0 = max(row, 0), max(col, 0)
        r1, c1 = min(row + h, frame.shape[0]), min(col + w, frame.shape[1])
        if r1 <= r0 or c1 <= c0:
            return
        a = cover[r0 - row:r1 - row, c0 - col:c1 - col, None]
        region = frame[r0:r1, c0:c1].astype(np.float32)
        region = region * (1.0 - box_alpha) + 255.0 * box_alpha  # the box
        frame[r0:r1, c0:c1] = (region * (1.0 - a)).astype(np.uint8)  # black text over it


class TopViewRenderer:
    """Top-view frames of a closed loop (see the module docstring for the content).

    Parameters
    ----------
    loop:
        The :class:`~hubev_gym.simulation.ClosedLoop` to draw (read only).
    width_px, height_px:
        Frame size; :meth:`render` returns ``(height_px, width_px, 3)`` uint8.
    view_length_m:
        Width of the camera window along x [m]; the height follows from the frame's aspect ratio.
    phase_region:
        ``(slope_per_s, half_width_radps)`` of a β–β̇ stability region |β̇ + slope·β| ≤ half_width,
        drawn as two lines in the phase inset; ``None`` draws none.
    """

    LOOK_AHEAD = 0.15  # camera centre this fraction of view_length_m ahead of the car
    MU_GRID = (48, 36)  # μ samples (columns, rows) across the window

    def __init__(self, loop, width_px: int = 640, height_px: int = 480, view_length_m: float = 60.0,
                 phase_region: tuple[float, float] | None = None):
        try:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("TopViewRenderer needs matplotlib (a core dependency of hubev-gym): "
                              "pip install matplotlib") from exc
        if int(width_px) < 16 or int(height_px) < 16:
            raise ValueError("width_px and height_px must be >= 16")
        if not view_length_m > 0:
            raise ValueError("view_length_m must be > 0")
        self.loop = loop
        self.width_px, self.height_px = int(width_px), int(height_px)
        self.view_length_m = float(view_length_m)
        self.view_height_m = self.view_length_m * self.height_px / self.width_px
        self.phase_region = _checked_phase_region(phase_region)
        self._car_geometry(loop.setup)

        dpi = 100.0
        # + 1e-3 px: the canvas size is truncated to whole pixels
        self._fig = fig = Figure(figsize=((self.width_px + 1e-3) / dpi, (self.height_px + 1e-3) / dpi),
                                 dpi=dpi, facecolor=tuple(_ASPHALT))
        self._canvas = FigureCanvasAgg(fig)
        ax = self._ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_axis_off()
        ax.set_xlim(0.0, self.view_length_m)
        ax.set_ylim(0.0, self.view_height_m)
        self._font = _GlyphText(Figure, FigureCanvasAgg, TEXT_PT, dpi)
        self._road_artists(ax, loop.path, loop.setup.scenario.path.lane_half_width_m)
        self._car_artists(ax)
        self._inset_artists(fig)
        self._status = ""
        self._drive_rgb, self._regen_rgb = _rgb255(_DRIVE), _rgb255(_REGEN)
        self.origin_m = (0.0, 0.0)  # world (x, y) of the frame's lower-left corner
        self.reset()

    def _car_geometry(self, setup) -> None:
        """Body, wheel and torque-bar positions in the car frame [m] (x forward from the CG, y left)."""
        ch = setup.vehicle.chassis
        self._a, self._b = ch.cg_to_front_axle_m, ch.cg_to_rear_axle_m
        self._half_track = 0.5 * ch.track_width_m
        self._wheel_len = 2.0 * ch.wheel_radius_m
        body_len = max(BODY_LENGTH_M, ch.wheelbase_m + 0.8)
        overhang = 0.5 * (body_len - ch.wheelbase_m)
        self._body_len = body_len
        self._body_width = setup.scenario.path.vehicle_width_m
        self._body_dx = 0.5 * ((self._a + overhang) - (self._b + overhang))  # body centre ahead of CG
        self._wheel_x = np.array([self._a, self._a, -self._b, -self._b])
        self._side = np.array(WHEEL_SIDE)
        self._wheel_y = self._half_track * self._side
        self._bar_y = (max(0.5 * self._body_width, self._half_track + 0.15) + 0.3) * self._side
        self._peak_torque = setup.vehicle.motor.peak_torque_nm

    def _road_artists(self, ax, path, lane_half_width_m: float) -> None:
        """The friction patches (filled per frame), the dashed reference path and the corridor:
        ISO cones or lane edges (drawn once, in world coordinates)."""
        from matplotlib.collections import PolyCollection

        nx, ny = self.MU_GRID
        self._mu_u = (np.arange(nx) + 0.5) / nx
        self._mu_v = (np.arange(ny) + 0.5) / ny
        # μ patches: a few rectangles (runs of equal μ on the grid), cheaper to draw than an image
        self._mu_patches = PolyCollection([], closed=True, edgecolors="none", antialiased=False,
                                          zorder=0)
        ax.add_collection(self._mu_patches)
        self._mu_labels: list[tuple[int, int, str]] = []  # (row, column, text) of the μ labels
        step = max(1, int(round(0.5 / path.ds_m)))  # ≈ 0.5 m between drawn vertices
        ax.plot(path.x[::step], path.y[::step], color="0.35", lw=1.0, ls=(0, (6, 4)), zorder=2)
        corridor = getattr(path, "corridor", None)
        if isinstance(corridor, ConeLayout):
            cones = corridor.positions()
            ax.plot(cones[:, 0], cones[:, 1], ls="none", marker="^", ms=4.5, mfc=_CONE,
                    mec="0.2", mew=0.5, zorder=4)
            return
        if not isinstance(corridor, RoadEdges):  # no corridor attached: path ± lane half width
            from hubev_gym.maneuvers.path import road_edges
            corridor = road_edges(path, lane_half_width_m)
        for edge in (corridor.left_xy, corridor.right_xy):
            ax.plot(edge[::step, 0], edge[::step, 1], color="white", lw=1.8, zorder=2)

    def _car_artists(self, ax) -> None:
        """The driven trail, the body, the wheels and the torque bars (moved per frame)."""
        from matplotlib.patches import Polygon

        (self._trail,) = ax.plot([], [], color="#8c564b", lw=1.4, alpha=0.9, zorder=3)
        self._body = Polygon(np.zeros((4, 2)), closed=True, fc=_BODY, ec="black", lw=0.6, zorder=5)
        ax.add_patch(self._body)
        self._wheels = [Polygon(np.zeros((4, 2)), closed=True, fc=_WHEEL, ec="none", zorder=6)
                        for _ in range(4)]
        self._bars = [Polygon(np.zeros((4, 2)), closed=True, fc=_DRIVE, ec="none", zorder=6)
                      for _ in range(4)]
        for p in self._wheels + self._bars:
            ax.add_patch(p)

    def _inset_artists(self, fig) -> None:
        """The β–β̇ inset: a white box, text lines at its top (title, scale, legend), the plot below
        them; no axis machinery (ticks are slow to lay out): the scale is written out."""
        from matplotlib.patches import Rectangle

        left, bottom, width, height = INSET_RECT
        fig.add_artist(Rectangle((left, bottom), width, height, transform=fig.transFigure, fc="white",
                                 ec="0.5", lw=0.8, alpha=_PANEL_ALPHA, zorder=1))
        text_h = (INSET_TEXT_LINES * self._font.height + 4) / self.height_px
        pad_x, pad_y = 6.0 / self.width_px, 6.0 / self.height_px
        ins = self._inset = fig.add_axes((left + pad_x, bottom + pad_y, max(width - 2 * pad_x, 0.01),
                                          max(height - text_h - 2 * pad_y, 0.01)), zorder=2)
        ins.set_axis_off()
        ins.axhline(0.0, color="0.6", lw=0.7)
        ins.axvline(0.0, color="0.6", lw=0.7)
        self._region = [ins.plot([], [], color=_REGION, lw=1.3, ls="--")[0]
                        for _ in range(2 if self.phase_region else 0)]
        (self._phase,) = ins.plot([], [], color="#1f77b4", lw=1.4)
        (self._phase_now,) = ins.plot([], [], "o", color="#d62728", ms=5)
        self._phase_lim = (0.0, 0.0)
        self._phase_label: list[str] = []

    # ------------------------------------------------------------------------------ episode
    def reset(self) -> None:
        """Forget the trail and the phase trajectory (call at the environment's reset)."""
        self._trail_xy: list[tuple[float, float]] = []
        self._phase_pts: list[tuple[float, float]] = []
        self._last_key: tuple[int, float] | None = None

    # -------------------------------------------------------------------------------- frame
    def world_to_pixel(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(row, column) of world point (x, y) in the last rendered frame (may lie outside it)."""
        x0, y0 = self.origin_m
        col = (x_m - x0) / self.view_length_m * self.width_px
        row = (1.0 - (y_m - y0) / self.view_height_m) * self.height_px
        return int(math.floor(row)), int(math.floor(col))

    def render(self, kappa_c: float | None = None) -> np.ndarray:
        """Draw the loop's current state; returns a ``(height_px, width_px, 3)`` uint8 RGB frame.
        ``kappa_c`` (e.g. an anti-slip threshold the agent set) is shown in the status line."""
        if self._fig is None:
            raise RuntimeError("TopViewRenderer is closed")
        loop = self.loop
        body, ctx = loop.plant.body_state(), loop.context
        self._record(body)
        self._follow(body)
        trail = np.asarray(self._trail_xy)
        self._trail.set_data(trail[:, 0], trail[:, 1])
        torque = loop.plant.wheels.shaft_torque_nm
        limit = np.asarray(ctx.torque_limit_nm, dtype=float)
        limit = np.where(limit > 1e-6, limit, self._peak_torque)
        frac = np.clip(torque / limit, -1.0, 1.0)
        self._update_car(body, ctx.delta_rad, frac)
        self._status = self._status_line(body, ctx, kappa_c)
        self._update_phase()
        self._canvas.draw()
        out = self._frame()
        self._font.draw(out, 4, 5, self._status)
        for row, col, text in self._mu_labels:
            self._font.draw(out, row, col, text)
        self._draw_torque_panel(out, torque, limit, frac)
        left, bottom, _, height = INSET_RECT
        top = int(round((1.0 - bottom - height) * self.height_px)) + 2
        for k, text in enumerate(self._phase_label):
            self._font.draw(out, top + k * self._font.height, int(left * self.width_px) + 3, text,
                            box_alpha=0.0)
        return out

    def _record(self, body) -> None:
        """Trail and phase points: one per distinct step; an earlier step means the loop was reset."""
        key = (int(self.loop.steps), float(self.loop.plant.time_s))
        if self._last_key is not None and key[1] < self._last_key[1]:
            self.reset()
        if key != self._last_key:
            self._trail_xy.append((body.x_m, body.y_m))
            self._phase_pts.append((math.degrees(body.sideslip_rad),
                                    math.degrees(body.sideslip_rate_radps)))
            self._last_key = key

    def _follow(self, body) -> None:
        """Camera: the window ahead of the car, axis-aligned in the world frame; the μ patches in it."""
        x, y, psi = body.x_m, body.y_m, body.psi_rad
        cx = x + self.LOOK_AHEAD * self.view_length_m * math.cos(psi)
        cy = y + self.LOOK_AHEAD * self.view_length_m * math.sin(psi)
        x0, x1 = cx - 0.5 * self.view_length_m, cx + 0.5 * self.view_length_m
        y0, y1 = cy - 0.5 * self.view_height_m, cy + 0.5 * self.view_height_m
        self.origin_m = (x0, y0)
        self._ax.set_xlim(x0, x1)
        self._ax.set_ylim(y0, y1)
        self._update_mu(x0, x1, y0, y1)

    def _update_car(self, body, delta_rad: float, frac: np.ndarray) -> None:
        """Body, wheels (front steered by ``delta_rad``) and torque bars of length ∝ ``frac`` = T/T_lim."""
        x, y, psi = body.x_m, body.y_m, body.psi_rad
        c, s = math.cos(psi), math.sin(psi)
        self._body.set_xy(_boxes(x + c * self._body_dx, y + s * self._body_dx, self._body_len,
                                 self._body_width, psi)[0])
        wx = x + c * self._wheel_x - s * self._wheel_y
        wy = y + s * self._wheel_x + c * self._wheel_y
        steer = np.array([delta_rad, delta_rad, 0.0, 0.0])
        for p, box in zip(self._wheels, _boxes(wx, wy, self._wheel_len, 0.22, psi + steer), strict=True):
            p.set_xy(box)
        length = np.maximum(np.abs(frac) * TORQUE_BAR_MAX_M, 1e-3)
        bx_body = self._wheel_x + 0.5 * frac * TORQUE_BAR_MAX_M  # bar starts at the wheel centre
        bx = x + c * bx_body - s * self._bar_y
        by = y + s * bx_body + c * self._bar_y
        for p, box, f in zip(self._bars, _boxes(bx, by, length, TORQUE_BAR_WIDTH_M, psi), frac,
                             strict=True):
            p.set_xy(box)
            p.set_facecolor(_DRIVE if f >= 0.0 else _REGEN)

    @staticmethod
    def _status_line(body, ctx, kappa_c: float | None) -> str:
        v_kmh = 3.6 * math.hypot(body.vx_mps, body.vy_mps)
        line = (f"t={ctx.time_s:5.2f} s  v={v_kmh:5.1f} km/h  β={math.degrees(body.sideslip_rad):+5.2f}°  "
                f"γ={math.degrees(body.yaw_rate_radps):+6.2f}°/s  ΔMz={ctx.yaw_moment_demand_nm:+6.0f} N·m")
        if kappa_c is not None:
            line += f"  κc={float(kappa_c):.3f}"
        return line

    def _frame(self) -> np.ndarray:
        """The drawn canvas as a fresh (height_px, width_px, 3) uint8 array."""
        buf = np.asarray(self._canvas.buffer_rgba())
        frame = buf[: self.height_px, : self.width_px, :3]
        if frame.shape[:2] != (self.height_px, self.width_px):  # pragma: no cover - canvas rounding
            out = np.zeros((self.height_px, self.width_px, 3), dtype=np.uint8)
            out[: frame.shape[0], : frame.shape[1]] = frame
            return out
        return np.ascontiguousarray(frame)

    def _draw_torque_panel(self, frame: np.ndarray, torque: np.ndarray, limit: np.ndarray,
                           frac: np.ndarray) -> None:
        """Bottom-left panel: a header and one row per wheel: its name, a bar of T / T_lim from the
        centre (right and green driving, left and red regenerating) and the torque [N·m]."""
        f = self._font
        pad, row_h = 4, f.height + 2
        name_w, value_w = f.width("FL"), f.width("+0000 N·m")
        bar_w = max(40, int(0.15 * self.width_px)) // 2 * 2
        width = max(pad + name_w + bar_w + value_w + pad, f.width("torque, bar = ±Tmax") + 2 * pad)
        height = 2 * pad + 5 * row_h
        r0, c0 = self.height_px - height - int(0.025 * self.height_px), 6
        _fill(frame, r0, r0 + height, c0, c0 + width, 255.0, _PANEL_ALPHA)
        f.draw(frame, r0 + pad, c0 + pad, "torque, bar = ±Tmax", box_alpha=0.0)
        bar_c0 = c0 + pad + name_w
        mid = bar_c0 + bar_w // 2
        for k, name in enumerate(_WHEEL_NAMES):
            row = r0 + pad + (k + 1) * row_h
            f.draw(frame, row, c0 + pad, name, box_alpha=0.0)
            b0, b1 = row + 3, row + row_h - 3
            _fill(frame, b0, b1, bar_c0, bar_c0 + bar_w, 215.0)   # the ±T_lim track
            reach = int(round(frac[k] * bar_w / 2))
            lo, hi = sorted((mid, mid + reach))
            _fill(frame, b0, b1, lo, max(hi, lo + 1), self._drive_rgb if frac[k] >= 0.0 else self._regen_rgb)
            _fill(frame, b0 - 2, b1 + 2, mid, mid + 1, 60.0)   # zero mark
            f.draw(frame, row, bar_c0 + bar_w + 2, f"{torque[k]:+5.0f} N·m", box_alpha=0.0)

    def _update_mu(self, x0: float, x1: float, y0: float, y1: float) -> None:
        """Sample μ on the grid over the window; draw runs of equal μ as rectangles (runs along x
        per grid row, identical consecutive rows merged), each cell's sample at its centre."""
        nx, ny = self.MU_GRID
        gx, gy = np.meshgrid(x0 + self._mu_u * (x1 - x0), y0 + self._mu_v * (y1 - y0))
        mu = np.asarray(self.loop.road.mu_at(gx, gy), dtype=float).reshape(ny, nx)
        xe = x0 + np.arange(nx + 1) / nx * (x1 - x0)
        ye = y0 + np.arange(ny + 1) / ny * (y1 - y0)
        polys, values = [], []
        r = 0
        while r < ny:
            r1 = r + 1
            while r1 < ny and np.array_equal(mu[r1], mu[r]):
                r1 += 1
            row = mu[r]
            cuts = np.flatnonzero(row[1:] != row[:-1]) + 1
            starts = np.concatenate(([0], cuts))
            ends = np.concatenate((cuts, [nx]))
            for a, b in zip(starts, ends, strict=True):
                xa, xb, ya, yb = xe[a], xe[b], ye[r], ye[r1]
                polys.append(((xa, ya), (xb, ya), (xb, yb), (xa, yb)))
                values.append(row[a])
            r = r1
        self._mu_patches.set_verts(polys)
        self._mu_patches.set_facecolor(mu_colour(np.array(values)))
        self._mu_labels = self._label_mu(polys, values, x0, y0)

    def _label_mu(self, polys: list, values: list[float], x0: float, y0: float) -> list[tuple[int, int, str]]:
        """One "μ = 0.80" label per friction value in the window, at the top-left corner of its
        largest patch (below the status line), where the patch has room for it."""
        f = self._font
        sx, sy = self.width_px / self.view_length_m, self.height_px / self.view_height_m
        top_free = 4 + f.height + 4  # below the status line
        best: dict[float, tuple[float, tuple]] = {}
        for (pa, _, pc, _), mu in zip(polys, values, strict=True):
            area = (pc[0] - pa[0]) * (pc[1] - pa[1])
            if mu not in best or area > best[mu][0]:
                best[mu] = (area, (pa, pc))
        labels = []
        for mu, (_, (pa, pc)) in sorted(best.items()):
            text = f"μ = {mu:.2f}"
            c_left, c_right = int((pa[0] - x0) * sx), int((pc[0] - x0) * sx)
            y1 = y0 + self.view_height_m
            r_top, r_bottom = int((y1 - pc[1]) * sy), int((y1 - pa[1]) * sy)
            row, col = max(r_top, top_free) + 4, max(c_left, 0) + 6
            if col + f.width(text) <= min(c_right, self.width_px) - 2 and row + f.height <= r_bottom - 2:
                labels.append((row, col, text))
        return labels

    def _update_phase(self) -> None:
        pts = np.asarray(self._phase_pts)
        self._phase.set_data(pts[:, 0], pts[:, 1])
        self._phase_now.set_data(pts[-1:, 0], pts[-1:, 1])
        bl = _nice_ceil(max(1.0, 1.1 * float(np.max(np.abs(pts[:, 0])))))
        bdl_min = 5.0 if self.phase_region is None else max(5.0, 1.2 * math.degrees(self.phase_region[1]))
        bdl = _nice_ceil(max(bdl_min, 1.1 * float(np.max(np.abs(pts[:, 1])))))
        if (bl, bdl) != self._phase_lim:
            self._phase_lim = (bl, bdl)
            self._inset.set_xlim(-bl, bl)
            self._inset.set_ylim(-bdl, bdl)
            self._phase_label = ["phase plane β - dβ/dt", f"β ±{bl:g}°, dβ/dt ±{bdl:g}°/s"]
            if self.phase_region is not None:
                self._phase_label.append("- - stability bound")
            if self.phase_region is not None:
                slope, half = self.phase_region
                b = np.array([-bl, bl])
                for sign, ln in zip((1.0, -1.0), self._region, strict=True):
                    ln.set_data(b, -slope * b + sign * math.degrees(half))

    # ------------------------------------------------------------------------------ display
    def show(self, frame: np.ndarray | None = None) -> None:
        """Display ``frame`` (default: a new :meth:`render`) in a non-blocking pyplot window."""
        if frame is None:
            frame = self.render()
        import matplotlib.pyplot as plt

        if plt.get_backend().lower() == "agg" and not getattr(self, "_warned_headless", False):
            warnings.warn("TopViewRenderer.show: matplotlib uses the non-interactive Agg backend "
                          "(headless?), nothing is displayed; use render() for rgb frames",
                          RuntimeWarning, stacklevel=2)
            self._warned_headless = True
        win = getattr(self, "_win", None)
        if win is None or not plt.fignum_exists(win[0].number):
            plt.ion()
            fig = plt.figure("HubEV-Gym", figsize=(self.width_px / 100.0, self.height_px / 100.0))
            fig.clf()
            wax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
            wax.set_axis_off()
            img = wax.imshow(frame, interpolation="nearest")
            self._win = (fig, img)
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*non-interactive.*")
                plt.show(block=False)
        else:
            fig, img = win
            img.set_data(frame)
        fig.canvas.draw_idle()
        fig.canvas.flush_events()

    def close(self) -> None:
        """Close the display window (if any) and release the figure."""
        win = getattr(self, "_win", None)
        if win is not None:
            import matplotlib.pyplot as plt

            plt.close(win[0])
            self._win = None
        if self._fig is not None:
            self._fig.clear()
            self._fig = None
