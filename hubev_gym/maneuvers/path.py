"""Reference paths for the driver model: a densely sampled planar curve with cheap projection.

A :class:`Path` holds the station ``s`` (arc length, uniform spacing), the global position ``x, y``,
the heading ψ_p (continuous, not wrapped) and the curvature κ (ISO 8855: x forward, y left, κ > 0
turns left) of the reference line. Two queries are used in the closed loop every control step:

- :meth:`Path.point_at` -- (x, y, ψ_p, κ) at a station, O(1) because the station grid is uniform;
  beyond either end the path continues as a straight line along the end heading (κ = 0 there), so a
  preview point past the exit is always defined.
- :meth:`Path.project` -- the foot of the perpendicular from a point: station, signed lateral error
  (left of the path positive), path heading and the nearest sample index. With ``hint_index`` (the
  index returned by the previous call) it walks from the hint to the nearest sample and projects
  onto the adjacent segment: a handful of float operations, no array allocation.

Both are thin wrappers of the compiled (``numba.njit``) functions :func:`path_point_at` and
:func:`path_project`, which take the (4, n) sample array :attr:`Path.samples` (rows x, y, ψ_p, κ)
directly; the driver's per-step kernel (:mod:`hubev_gym.maneuvers.driver`) calls the same
functions, so there is one implementation.

:func:`double_lane_change` builds the benchmark's path from :class:`~hubev_gym.config.scenario.PathParams`:
straight entry, lane change, hold, change back, straight exit. Each lane change is the quintic
minimum-jerk smoothstep y = h (10u³ − 15u⁴ + 6u⁵), u = (x − x_0)/L_c, whose slope and curvature are
zero at both ends, so heading and curvature are continuous along the whole path. Its peak
curvature is κ_max ≈ |y''|_max = 10√3/3 · h/L_c² ≈ 5.7735 h/L_c² (at u = (3 − √3)/6 ≈ 0.211; the
slope term (1 + y'²)^1.5 lowers it by < 1 % for h/L_c < 0.1).

Boundaries (for "hit a cone / left the road" checks in an environment):

- ``cones: iso3888_1`` / ``iso3888_2`` -- :func:`cone_layout` gives the three cone-lined gates of the
  standard (sections 1, 3 and 5; sections 2 and 4 have no cones) with the standard's widths as
  functions of the vehicle width, see :func:`cone_layout` for the dimensions and their sources;
- ``cones: none`` -- :func:`road_edges`: the lane = path offset by ± ``lane_half_width_m`` along
  its normal (``road_half_width_m`` is the wider off-road limit that ends an episode).

:func:`double_lane_change` attaches the corridor to the path, and :meth:`Path.corridor_excess_m`
(:func:`corridor_excess`, compiled: the closed loops and their batch call the same kernel) says
how far a vehicle body at (station, lateral error), half width ``vehicle_width_m / 2``, is beyond
it (0 inside); :meth:`Path.outside_corridor` whether it is.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from hubev_gym import detmath
from hubev_gym._numba import compiled_entry
from hubev_gym.config import PathParams

_SQRT3 = math.sqrt(3.0)
QUINTIC_PEAK_CURVATURE_FACTOR = 10.0 * _SQRT3 / 3.0
"""max |d²/du² (10u³ − 15u⁴ + 6u⁵)| = 10√3/3 ≈ 5.7735 (at u = (3 ∓ √3)/6)."""


# --------------------------------------------------------------------- compiled path queries
# Explicit signatures: one compiled specialization (loaded from the numba cache at import); ints,
# numpy scalars and writable sample arrays are converted to these types by the dispatcher.
SAMPLES_TYPE = numba.types.Array(numba.float64, 2, "C", readonly=True)
"""numba type of :attr:`Path.samples`: rows x, y, ψ_p, κ of the uniform station grid."""
_F8 = numba.float64


@numba.njit(numba.types.UniTuple(_F8, 4)(SAMPLES_TYPE, _F8, _F8, _F8), cache=True)
def path_point_at(samples: np.ndarray, s0: float, ds: float, s: float
                  ) -> tuple[float, float, float, float]:
    """(x, y, ψ_p, κ) at station ``s`` of the path sampled as ``samples`` (rows x, y, ψ_p, κ) on
    the uniform grid s0 + i·ds: linear interpolation, straight-line extrapolation (κ = 0) beyond
    the ends. See :meth:`Path.point_at`."""
    xs, ys, hs, ks = samples[0], samples[1], samples[2], samples[3]
    u = (s - s0) * (1.0 / ds)
    last = xs.size - 1
    if u <= 0.0 or u >= last:
        i = 0 if u <= 0.0 else last
        h = hs[i]
        d = (u - i) * ds
        return (xs[i] + d * detmath.cos(h), ys[i] + d * detmath.sin(h), h,
                ks[i] if d == 0.0 else 0.0)
    i = int(u)
    t = u - i
    return (xs[i] + t * (xs[i + 1] - xs[i]), ys[i] + t * (ys[i + 1] - ys[i]),
            hs[i] + t * (hs[i + 1] - hs[i]), ks[i] + t * (ks[i + 1] - ks[i]))


@numba.njit(numba.int64(SAMPLES_TYPE, _F8, _F8), cache=True)
def path_nearest_index(samples: np.ndarray, x: float, y: float) -> int:
    """Index of the sample nearest to (x, y) (O(n) scan; the first one on ties)."""
    xs, ys = samples[0], samples[1]
    best = np.inf
    k = 0
    for i in range(xs.size):
        dx = xs[i] - x
        dy = ys[i] - y
        d = dx * dx + dy * dy
        if d < best:
            best = d
            k = i
    return k


@numba.njit(cache=True, inline="always")
def _on_segment(xs: np.ndarray, ys: np.ndarray, j: int, x: float, y: float
                ) -> tuple[float, float, float, float, float, float]:
    """Segment j → j+1 as (direction sx, sy; point offset px, py; length², parameter t of the foot
    of the perpendicular from (x, y))."""
    sx = xs[j + 1] - xs[j]
    sy = ys[j + 1] - ys[j]
    px = x - xs[j]
    py = y - ys[j]
    seg2 = sx * sx + sy * sy
    return sx, sy, px, py, seg2, (px * sx + py * sy) / seg2


@numba.njit(numba.types.Tuple((_F8, _F8, _F8, numba.int64))(
    SAMPLES_TYPE, _F8, _F8, _F8, _F8, numba.int64), cache=True)
def path_project(samples: np.ndarray, s0: float, ds: float, x: float, y: float,
                 hint: int) -> tuple[float, float, float, int]:
    """Project (x, y) on the sampled path: (s, lateral error, ψ_p, nearest index); ``hint`` < 0
    starts from the global nearest sample, otherwise the search walks from sample ``hint``
    (clamped to the path). See :meth:`Path.project` for the algorithm."""
    xs, ys, hs = samples[0], samples[1], samples[2]
    last = xs.size - 1
    if hint < 0:
        i = path_nearest_index(samples, x, y)
    else:
        i = hint if hint < last else last
        dx = x - xs[i]
        dy = y - ys[i]
        d = dx * dx + dy * dy
        moved = False
        while i < last:
            dx = x - xs[i + 1]
            dy = y - ys[i + 1]
            dn = dx * dx + dy * dy
            if dn >= d:
                break
            i += 1
            d = dn
            moved = True
        if not moved:
            while i > 0:
                dx = x - xs[i - 1]
                dy = y - ys[i - 1]
                dn = dx * dx + dy * dy
                if dn >= d:
                    break
                i -= 1
                d = dn
    # segment j = i (ahead) unless the point lies behind sample i
    j = i if i < last else last - 1
    sx, sy, px, py, seg2, t = _on_segment(xs, ys, j, x, y)
    if t < 0.0 and j > 0 and j == i:
        j -= 1
        sx, sy, px, py, seg2, t = _on_segment(xs, ys, j, x, y)
    # clamp to the segment, except past the path ends (straight extrapolation there)
    if j > 0 and t < 0.0:
        t = 0.0
    if j < last - 1 and t > 1.0:
        t = 1.0
    e = (sx * py - sy * px) / math.sqrt(seg2)
    tc = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    h = hs[j] + tc * (hs[j + 1] - hs[j])
    return s0 + (j + t) * ds, e, h, i


CORRIDOR_NONE, CORRIDOR_GATES, CORRIDOR_EDGES = range(3)


@numba.njit(cache=True)
def corridor_excess(kind: int, gates: np.ndarray, edge_half_width_m: float, body_half_width_m: float,
                    samples: np.ndarray, s0: float, ds: float, s: float, lateral_error_m: float) -> float:
    """How far a body of half width ``body_half_width_m`` at station ``s`` and lateral error
    ``lateral_error_m`` reaches beyond the corridor [m] (:meth:`Path.corridor_excess_m`): ``kind``
    ``CORRIDOR_GATES``: the cone lines of the gate ``gates`` (rows x_start, x_end, y_right, y_left)
    the body centre is in (the first such row; 0 between gates); ``CORRIDOR_EDGES``: the lane
    edges ± ``edge_half_width_m`` along the normal; ``CORRIDOR_NONE``: 0."""
    if kind == CORRIDOR_EDGES:
        return max(0.0, abs(lateral_error_m) + body_half_width_m - edge_half_width_m)
    if kind != CORRIDOR_GATES:
        return 0.0
    x, y, h, _ = path_point_at(samples, s0, ds, s)
    xb = x - lateral_error_m * detmath.sin(h)
    yb = y + lateral_error_m * detmath.cos(h)
    for g in range(gates.shape[0]):
        if gates[g, 0] <= xb <= gates[g, 1]:
            return max(0.0, yb + body_half_width_m - gates[g, 3], gates[g, 2] - (yb - body_half_width_m))
    return 0.0


class PathConstants(NamedTuple):
    """A path and its corridor as the compiled queries read them (:meth:`Path.kernel_constants`)."""

    samples: np.ndarray        # (4, n) rows x, y, ψ_p, κ on the grid s0 + i·ds
    s0_m: float
    ds_m: float
    corridor_kind: int         # CORRIDOR_*
    gates: np.ndarray          # (g, 4) rows x_start, x_end, y_right, y_left (CORRIDOR_GATES)
    edge_half_width_m: float   # CORRIDOR_EDGES
    body_half_width_m: float


@numba.njit(cache=True, inline="always")
def path_corridor_excess(pc: PathConstants, s: float, lateral_error_m: float) -> float:
    """:func:`corridor_excess` of the path ``pc`` for its body half width."""
    return corridor_excess(pc.corridor_kind, pc.gates, pc.edge_half_width_m, pc.body_half_width_m,
                           pc.samples, pc.s0_m, pc.ds_m, s, lateral_error_m)


class Path:
    """A planar reference curve sampled on a uniform station grid.

    ``s`` must be strictly increasing with uniform spacing (relative tolerance 1e-6); ``heading`` is
    made continuous (unwrapped) on construction. Arrays are stored read-only.
    """

    def __init__(self, s: np.ndarray, x: np.ndarray, y: np.ndarray, heading: np.ndarray,
                 curvature: np.ndarray):
        arrays = [np.array(a, dtype=float) for a in (s, x, y, heading, curvature)]
        n = arrays[0].size
        if any(a.ndim != 1 or a.size != n for a in arrays) or n < 2:
            raise ValueError("s, x, y, heading, curvature must be 1-D arrays of one length >= 2")
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise ValueError("path arrays must be finite")
        s, x, y, heading, curvature = arrays
        d = np.diff(s)
        ds = (s[-1] - s[0]) / (n - 1)
        if not ds > 0 or np.max(np.abs(d - ds)) > 1e-6 * ds:
            raise ValueError("station s must be strictly increasing with uniform spacing")
        samples = np.array((x, y, np.unwrap(heading), curvature))
        for a in (s, samples):
            a.flags.writeable = False
        self.samples = samples
        """(4, n) C-contiguous: rows x, y, heading, curvature (what the compiled queries take)."""
        self.s = s
        self.x, self.y, self.heading, self.curvature = samples  # contiguous read-only row views
        self.ds_m = float(ds)
        self.n = int(n)
        self._s0 = float(s[0])
        self.corridor: ConeLayout | RoadEdges | None = None
        self.body_half_width_m = 0.0
        self.corridor_args: tuple = (CORRIDOR_NONE, np.zeros((0, 4)), 0.0)
        """The corridor as :func:`corridor_excess` reads it: (kind, gate rows, edge half width)."""
        self._corridor_excess = compiled_entry(corridor_excess, *self.corridor_args, 0.0, samples, self._s0,
                                               self.ds_m, 0.0, 0.0)

    def attach_corridor(self, corridor: ConeLayout | RoadEdges | None,
                        body_half_width_m: float = 0.0) -> Path:
        """Set the corridor (cone gates or lane edges) that :meth:`outside_corridor` checks a body
        of half width ``body_half_width_m`` against; returns ``self``."""
        self.corridor = corridor
        self.body_half_width_m = float(body_half_width_m)
        if isinstance(corridor, RoadEdges):
            self.corridor_args = (CORRIDOR_EDGES, np.zeros((0, 4)), float(corridor.half_width_m))
        elif corridor is not None:
            gates = np.array([[g.x_start_m, g.x_end_m, g.y_right_m, g.y_left_m] for g in corridor.gates],
                             dtype=float).reshape(-1, 4)
            self.corridor_args = (CORRIDOR_GATES, gates, 0.0)
        else:
            self.corridor_args = (CORRIDOR_NONE, np.zeros((0, 4)), 0.0)
        return self

    def kernel_constants(self) -> PathConstants:
        """The path and its corridor as the compiled queries read them."""
        kind, gates, edge_half_width = self.corridor_args
        return PathConstants(self.samples, self._s0, self.ds_m, int(kind), gates, float(edge_half_width),
                             self.body_half_width_m)

    # ------------------------------------------------------------------------------- properties
    @property
    def length_m(self) -> float:
        """Arc length from the first to the last sample [m]."""
        return float(self.s[-1] - self.s[0])

    @property
    def s_start_m(self) -> float:
        return self._s0

    @property
    def s_end_m(self) -> float:
        return self._s0 + (self.n - 1) * self.ds_m

    # ---------------------------------------------------------------------------------- queries
    def point_at(self, s: float) -> tuple[float, float, float, float]:
        """(x [m], y [m], heading [rad], curvature [1/m]) at station ``s`` by linear interpolation;
        straight-line extrapolation (κ = 0) beyond the ends."""
        return path_point_at(self.samples, self._s0, self.ds_m, s)

    def corridor_excess_m(self, s: float, lateral_error_m: float,
                          body_half_width_m: float | None = None) -> float:
        """How far the body (centre at station ``s``, lateral error ``lateral_error_m``, half width
        ``body_half_width_m``, default the attached one) reaches beyond the corridor [m]; 0 inside,
        between gates, or without a corridor."""
        hw = self.body_half_width_m if body_half_width_m is None else body_half_width_m
        return self._corridor_excess(*self.corridor_args, float(hw), self.samples, self._s0, self.ds_m,
                                     float(s), float(lateral_error_m))

    def outside_corridor(self, s: float, lateral_error_m: float) -> bool:
        """True when the vehicle body touches a cone line / leaves the lane (see
        :meth:`corridor_excess_m`)."""
        return self.corridor_excess_m(s, lateral_error_m) > 0.0

    def project(self, x: float, y: float,
                hint_index: int | None = None) -> tuple[float, float, float, int]:
        """Project point (x, y) on the path.

        Returns ``(s, lateral_error_m, heading_of_path, index)``: the station of the foot of the
        perpendicular, the signed distance (left of the path positive), the path heading there and
        the nearest sample index (pass it back as ``hint_index`` next step). With a hint the search
        walks sample by sample from the hint to the local minimum of the distance, which is the
        global one as long as the point is closer to the path than the path's radius of curvature
        and the hint is on the right branch (true for a vehicle that moved a few samples since the
        last call). Beyond the ends the station extrapolates along the end segment.
        """
        hint = -1 if hint_index is None else min(max(int(hint_index), 0), self.n - 1)
        return path_project(self.samples, self._s0, self.ds_m, x, y, hint)


# ----------------------------------------------------------------------------- double lane change
def _smoothstep5(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic min-jerk smoothstep S(u) = 10u³ − 15u⁴ + 6u⁵ on [0, 1] and its derivatives in u."""
    u = np.clip(u, 0.0, 1.0)
    u2, w = u * u, 1.0 - u   # products, not ndarray ** (numpy's SIMD pow differs per CPU)
    s = u2 * u * (10.0 + u * (-15.0 + 6.0 * u))
    ds = 30.0 * u2 * (w * w)
    d2s = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
    return s, ds, d2s


@dataclass(frozen=True)
class DlcStations:
    """Longitudinal positions x [m] of the section boundaries of a double lane change (the path's
    x equals the road's longitudinal coordinate; the lane changes are functions y(x))."""

    change_start: float
    change_end: float
    return_start: float
    return_end: float
    end: float


def dlc_stations(p: PathParams) -> DlcStations:
    if p.kind == "straight":  # no sections: every boundary at the end
        return DlcStations(*([p.length_m] * 5))
    x1 = p.entry_length_m
    x2 = x1 + p.change_length_m
    x3 = x2 + p.hold_length_m
    x4 = x3 + p.return_length_m
    return DlcStations(x1, x2, x3, x4, x4 + p.exit_length_m)


def dlc_lateral(p: PathParams, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """y(x), dy/dx, d²y/dx² of the double lane change (vectorised)."""
    x = np.asarray(x, dtype=float)
    if p.kind == "straight":
        zero = np.zeros_like(x)
        return zero, zero.copy(), zero.copy()
    st = dlc_stations(p)
    h = p.lateral_offset_m
    s1, d1, dd1 = _smoothstep5((x - st.change_start) / p.change_length_m)
    s2, d2, dd2 = _smoothstep5((x - st.return_start) / p.return_length_m)
    y = h * (s1 - s2)
    dy = h * (d1 / p.change_length_m - d2 / p.return_length_m)
    d2y = h * (dd1 / p.change_length_m ** 2 - dd2 / p.return_length_m ** 2)
    return y, dy, d2y


def double_lane_change(p: PathParams, ds_m: float = 0.1) -> Path:
    """The reference path of ``p`` (a double lane change, or ``kind: straight``: the x axis from
    0 to ``length_m``) sampled every ≈ ``ds_m`` of arc length.

    Exact geometry: y(x) is analytic, the arc length s(x) = ∫√(1 + y'²) dx is integrated on a 10×
    finer x grid (trapezoid; differs from a 1000× grid by < 1e-9 m), x(s) is found on the uniform
    station grid by
    interpolation, and heading = atan(y'(x)), κ = y''/(1 + y'²)^1.5 are evaluated analytically there.
    The path starts at (0, 0) heading along +x; lateral_offset_m > 0 changes to the left first.
    """
    if p.kind not in ("dlc", "straight"):
        raise ValueError(f"unsupported path kind {p.kind!r}")
    if not ds_m > 0:
        raise ValueError("ds_m must be > 0")
    total_x = dlc_stations(p).end
    nf = int(math.ceil(total_x / (ds_m / 10.0))) + 1
    xf = np.linspace(0.0, total_x, nf)
    _, dyf, _ = dlc_lateral(p, xf)
    g = np.sqrt(1.0 + dyf * dyf)
    sf = np.concatenate(([0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(xf))))
    n = int(math.ceil(sf[-1] / ds_m)) + 1
    s = np.linspace(0.0, sf[-1], n)
    x = np.interp(s, sf, xf)
    y, dy, d2y = dlc_lateral(p, x)
    heading, curvature = _heading_curvature(dy, d2y)
    path = Path(s, x, y, heading, curvature)
    return path.attach_corridor(boundaries(p, path), 0.5 * p.vehicle_width_m)


@numba.njit(cache=True)
def _heading_curvature(dy: np.ndarray, d2y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """heading = atan(y') [rad] and κ = y''/(1 + y'²)^1.5 [1/m] per sample, in CPU-independent
    arithmetic (:mod:`hubev_gym.detmath`; q^1.5 as q·√q)."""
    heading, curvature = np.empty(dy.size), np.empty(dy.size)
    for i in range(dy.size):
        q = 1.0 + dy[i] * dy[i]
        heading[i] = detmath.atan(dy[i])
        curvature[i] = d2y[i] / (q * math.sqrt(q))
    return heading, curvature


@numba.njit(cache=True)
def _normal(heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The left unit normal (−sin ψ, cos ψ) per heading ψ [rad], CPU-independent (detmath)."""
    nx, ny = np.empty(heading.size), np.empty(heading.size)
    for i in range(heading.size):
        nx[i], ny[i] = -detmath.sin(heading[i]), detmath.cos(heading[i])
    return nx, ny


def quintic_peak_curvature(lateral_offset_m: float, change_length_m: float) -> float:
    """Small-slope peak curvature of one quintic lane change: 5.7735 |h| / L_c² [1/m]."""
    return QUINTIC_PEAK_CURVATURE_FACTOR * abs(lateral_offset_m) / change_length_m ** 2


def peak_lateral_accel_mps2(path: Path, speed_fn: Callable[[np.ndarray], np.ndarray] | float) -> float:
    """max over the path of v(s)² |κ(s)| [m/s²] for a station → speed [m/s] function (or a constant).

    ``speed_fn`` is called once with the station array; a scalar-only function is evaluated
    sample by sample instead.
    """
    if callable(speed_fn):
        try:
            v = np.asarray(speed_fn(path.s), dtype=float)
            if v.shape != path.s.shape:
                raise ValueError
        except (TypeError, ValueError):
            v = np.array([float(speed_fn(float(si))) for si in path.s])
    else:
        v = np.full(path.s.shape, float(speed_fn))
    return float(np.max(v * v * np.abs(path.curvature)))


# ---------------------------------------------------------------------------------- boundaries
@dataclass(frozen=True)
class Gate:
    """One cone-lined section: the lane between two straight cone lines over x ∈ [x_start, x_end]."""

    name: str
    x_start_m: float
    x_end_m: float
    y_right_m: float
    y_left_m: float

    @property
    def width_m(self) -> float:
        return self.y_left_m - self.y_right_m

    @property
    def center_m(self) -> float:
        return 0.5 * (self.y_left_m + self.y_right_m)


@dataclass(frozen=True)
class ConeLayout:
    """The gates of an ISO 3888 track placed along a double lane change (see :func:`cone_layout`)."""

    standard: str
    vehicle_width_m: float
    gates: tuple[Gate, ...]
    cones_per_line: int = 3

    def positions(self) -> np.ndarray:
        """Cone centres (N, 2) [m]: ``cones_per_line`` evenly spaced cones (ends included) on each
        cone line of each gate, left line first."""
        pts = []
        for g in self.gates:
            xs = np.linspace(g.x_start_m, g.x_end_m, self.cones_per_line)
            for yline in (g.y_left_m, g.y_right_m):
                pts.extend((xi, yline) for xi in xs)
        return np.array(pts, dtype=float)



@dataclass(frozen=True)
class RoadEdges:
    """Corridor of ± ``half_width_m`` around the path along its normal (``cones: none``)."""

    half_width_m: float
    left_xy: np.ndarray
    right_xy: np.ndarray


def road_edges(path: Path, half_width_m: float) -> RoadEdges:
    """Left/right edge polylines (n, 2) of the corridor path ± ``half_width_m`` (normal offset)."""
    nx, ny = _normal(path.heading)
    left = np.column_stack((path.x + half_width_m * nx, path.y + half_width_m * ny))
    right = np.column_stack((path.x - half_width_m * nx, path.y - half_width_m * ny))
    return RoadEdges(float(half_width_m), left, right)


ISO3888_1_SECTIONS_M = (15.0, 30.0, 25.0, 25.0, 15.0)
ISO3888_2_SECTIONS_M = (12.0, 13.5, 11.0, 12.5, 12.0)


def iso3888_widths(standard: str, vehicle_width_m: float) -> tuple[float, float, float]:
    """Lane widths of sections 1, 3, 5 [m] for vehicle width w (ISO 3888-1 / -2 Table 1)."""
    w = vehicle_width_m
    if standard == "iso3888_1":
        return 1.1 * w + 0.25, 1.2 * w + 0.25, 1.3 * w + 0.25
    if standard == "iso3888_2":
        return 1.1 * w + 0.25, w + 1.0, max(1.3 * w + 0.25, 3.0)
    raise ValueError(f"unknown cone standard {standard!r}")


def cone_layout(p: PathParams, cones_per_line: int = 3) -> ConeLayout | None:
    """Cone gates of ISO 3888-1 (double lane change) or ISO 3888-2 (obstacle avoidance) for the
    vehicle width ``p.vehicle_width_m`` = w; ``None`` for ``cones: none``.

    Dimensions (ISO 3888-1:2018 / ISO 3888-2:2011 Table 1, as reproduced in public implementations:
    Project Chrono ``demo_VEH_HMMWV_DoubleLaneChange`` (ISO3888_Wrapper) and
    github.com/AhmadAmine998/iso_maneuvers; ISO 3888-2's total length 61 m is confirmed by the
    BS ISO 3888-2:2011 text, §4.1):

    ====================  ============================  ===========================================
    section               ISO 3888-1                    ISO 3888-2
    ====================  ============================  ===========================================
    1 (entry lane)        15 m, width 1.1 w + 0.25      12 m, width 1.1 w + 0.25
    2 (lane change)       30 m, no cones                13.5 m, no cones
    3 (side lane)         25 m, width 1.2 w + 0.25,     11 m, width w + 1, its right cone line 1 m
                          lane offset 3.5 m             left of section 1's left cone line
    4 (change back)       25 m, no cones                12.5 m, no cones
    5 (exit lane)         15 m, width 1.3 w + 0.25      12 m, width 1.3 w + 0.25, at least 3 m
    ====================  ============================  ===========================================

    Lateral placement (y = 0 is the entry lane centre, offset to the side of ``lateral_offset_m``):
    ISO 3888-1's 3.5 m lane offset (here |lateral_offset_m|, 3.5 m in the standard) is read as the
    distance between the right-hand cone lines of sections 1 and 3 (so the side-lane centre sits
    offset + 0.05 w m from the entry centre; Project
    Chrono instead puts section 3's near cone line 3.5 m from the entry *centre*). Section 5 shares
    its right-hand cone line with section 1 in both standards (as in Chrono). The gates sit on the
    path's straight parts: section 1 ends where the lane change starts, section 3 is centred on the
    hold, section 5 starts where the change back ends; with change/hold/return lengths equal to the
    standard's sections 2/3/4 the layout is exactly the standard track, otherwise sections 2 and 4
    stretch to the path's lane-change lengths (the calibrated benchmark paths are longer than the
    standard's, see docs/design.md §8).
    """
    if p.cones == "none":
        return None
    sections = ISO3888_1_SECTIONS_M if p.cones == "iso3888_1" else ISO3888_2_SECTIONS_M
    w1, w3, w5 = iso3888_widths(p.cones, p.vehicle_width_m)
    side = 1.0 if p.lateral_offset_m >= 0 else -1.0
    if p.cones == "iso3888_1":
        near3 = -0.5 * w1 + abs(p.lateral_offset_m)  # right cone line of section 3 (left change)
    else:
        near3 = 0.5 * w1 + 1.0
    st = dlc_stations(p)
    l1, _, l3, _, l5 = sections
    hold_mid = 0.5 * (st.change_end + st.return_start)

    def gate(name, x0, x1, y_near, width):
        # y_near: the cone line on the side the path leaves from (right for a left change)
        lo, hi = side * y_near, side * (y_near + width)
        return Gate(name, x0, x1, min(lo, hi), max(lo, hi))

    gates = (
        gate("section_1", st.change_start - l1, st.change_start, -0.5 * w1, w1),
        gate("section_3", hold_mid - 0.5 * l3, hold_mid + 0.5 * l3, near3, w3),
        gate("section_5", st.return_end, st.return_end + l5, -0.5 * w1, w5),
    )
    return ConeLayout(p.cones, p.vehicle_width_m, gates, cones_per_line)


def cone_positions(p: PathParams, cones_per_line: int = 3) -> np.ndarray:
    """(N, 2) cone centres [m] of ``p``'s ISO layout; an empty (0, 2) array for ``cones: none``."""
    layout = cone_layout(p, cones_per_line)
    return np.zeros((0, 2)) if layout is None else layout.positions()


def boundaries(p: PathParams, path: Path | None = None) -> ConeLayout | RoadEdges:
    """The corridor a run should stay in (violations are counted, docs/design.md §9): the ISO cone
    gates, or for ``cones: none`` the lane path ± ``lane_half_width_m``. (``road_half_width_m`` is
    the wider off-road limit on the CG's lateral error that ends an episode.)"""
    layout = cone_layout(p)
    if layout is not None:
        return layout
    return road_edges(path if path is not None else double_lane_change(p), p.lane_half_width_m)
