"""In-wheel motor: Eq. 10 torque envelope, first-order torque lag, loss map and Eq. 7-9.

The efficiency map is generated from a physical loss model (:func:`physical_loss_w`) on a uniform
(T, ω) grid covering both quadrants, stored as data in ``hubev_gym/data/<map_file>`` and read back by
:func:`load_map` when it is the map of the parameters given (else the map is generated from them:
loss parameters are never ignored). The stored quantity used in the hot path is the loss power
P_loss(T, ω) [W], interpolated bilinearly; η is derived from it by Eq. 7. (Interpolating η itself
is ill-conditioned near T = 0, where η → 0 and Eq. 7's 1/η blows up; both grids are in the file.)

Idle loss by motor technology (``motor.idle_loss``, docs/design.md §5). A command below
``off_torque_threshold_nm`` asks the inverter to switch off; what an off motor still costs:

=============  ==========================================================================
model          switched-off motor
=============  ==========================================================================
``ideal-off``  nothing: zero shaft torque, zero loss (the paper's reading of Eq. 7; an
               idealisation: iron, friction and windage vanish too)
``induction``  no excitation, so no electromagnetic loss; bearing friction and windage remain,
               as a drag torque (k_f ω + k_w ω³)/ω on the wheel
``pm``         the rotor magnets still induce stator iron loss: iron + friction + windage act as
               a drag torque on the wheel; above ``back_emf_limit_speed_rpm`` (no-load back-EMF
               = bus voltage) the motor cannot be off and stays energised at its commanded
               torque, paying the map's no-load loss (field-weakening current included)
``spinning``   never off: every spinning motor pays the map's no-load loss
=============  ==========================================================================

A drag torque acts on the wheel (the vehicle's kinetic energy pays for it, so the other motors
pay it back), never as battery-side bookkeeping: the off motor's shaft torque is −T_drag, its
"idle drag" power T_drag ω is dissipated in the motor and the battery delivers nothing.
"""

from __future__ import annotations

import importlib.resources
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np

from hubev_gym import detmath
from hubev_gym.config import IDLE_LOSS_MODELS, MotorParams

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

IDLE_IDEAL_OFF, IDLE_INDUCTION, IDLE_PM, IDLE_SPINNING = range(4)  # codes of IDLE_LOSS_MODELS
DRAG_SMOOTHING_RADPS = 0.5
"""Friction-type drags (motor bearings, rolling resistance) change sign through tanh(ω / this)."""

DATA_PACKAGE = "hubev_gym"
"""The stored motor maps are the package data ``hubev_gym/data/<map_file>``, read through
:mod:`importlib.resources` (a real file in a wheel or an editable install)."""


# ------------------------------------------------------------- constants the kernels read (SI)
class MotorEnvelope(NamedTuple):
    """The Eq. 10 torque envelope."""

    peak_torque_nm: float
    max_power_w: float
    rated_speed_radps: float     # ω_N: end of the constant-torque range
    max_speed_radps: float       # ω_max: no torque at or above
    taper_radps: float           # linear taper to 0 over this last range below ω_max


class IdleModel(NamedTuple):
    """What a motor commanded to zero costs (the idle-loss table of the module docstring)."""

    code: int                    # IDLE_* code of ``motor.idle_loss``
    back_emf_limit_radps: float  # pm: no switch-off at or above this wheel speed
    friction_w_per_radps: float  # bearing friction k_f
    windage_w_per_radps3: float  # windage k_w
    iron_loss_max_w: float       # iron loss P_fe,max at ω_max
    iron_loss_exponent: float    # α of P_fe,max (|ω|/ω_max)^α
    max_speed_radps: float       # ω_max


class MotorGrid(NamedTuple):
    """The loss map's uniform grid: ``loss_w[i, j]`` at torque ``torque0_nm + i torque_step_nm``
    (signed in the direction of rotation) and speed ``speed0_radps + j speed_step_radps``."""

    torque0_nm: float
    torque_step_nm: float
    speed0_radps: float
    speed_step_radps: float
    loss_w: np.ndarray


def motor_envelope(p: MotorParams) -> MotorEnvelope:
    return MotorEnvelope(p.peak_torque_nm, p.max_power_w, p.rated_speed_radps, p.max_speed_radps,
                         p.overspeed_taper_radps)


def idle_model(p: MotorParams) -> IdleModel:
    return IdleModel(idle_code(p), p.back_emf_limit_speed_radps, p.friction_loss_w_per_radps,
                     p.windage_loss_w_per_radps3, p.iron_loss_w_at_max_speed,
                     p.iron_loss_speed_exponent, p.max_speed_radps)


# --------------------------------------------------------------------------- envelope (Eq. 10)
@numba.njit(cache=True)
def torque_limit_nm(omega: float, env: MotorEnvelope) -> float:
    """Eq. 10: T_peak up to ω_N, P_max/|ω| above, linear taper to 0 over the last ``taper_radps``
    below ω_max, 0 beyond [N·m]."""
    w = abs(omega)
    if w <= env.rated_speed_radps:
        return env.peak_torque_nm
    w_max = env.max_speed_radps
    if w >= w_max:
        return 0.0
    t = env.max_power_w / w
    w_start = w_max - env.taper_radps
    if w > w_start:
        t *= (w_max - w) / env.taper_radps
    return t


# ---------------------------------------------------------------------------- physical losses
def physical_loss_w(torque_nm: np.ndarray, omega_radps: np.ndarray, p: MotorParams) -> np.ndarray:
    """Loss power [W] of the motor + inverter at shaft torque T and speed ω, energised.

    P = k_cu T² + P_fe,max (|ω|/ω_max)^α + k_f |ω| + k_w |ω|³ + P_fw (1 − ω_N/|ω|)²₊
        + P_inv,0 + k_inv |T|
    (copper, iron, friction, windage, field-weakening d-axis copper, inverter idle and conduction).
    The same in both quadrants: losses depend on current and speed, not on the power direction.
    """
    t = np.abs(np.asarray(torque_nm, dtype=float))
    w = np.abs(np.asarray(omega_radps, dtype=float))
    w_n, w_max = p.rated_speed_radps, p.max_speed_radps
    fw = np.where(w > w_n, 1.0 - w_n / np.maximum(w, 1e-9), 0.0)
    return (p.copper_loss_w_per_nm2 * t**2
            + p.iron_loss_w_at_max_speed * power(w / w_max, p.iron_loss_speed_exponent)
            + p.friction_loss_w_per_radps * w + p.windage_loss_w_per_radps3 * (w * w * w)
            + p.field_weakening_loss_w * fw**2
            + p.inverter_idle_loss_w + p.inverter_loss_w_per_nm * t)


def power(x: np.ndarray, exponent: float) -> np.ndarray:
    """``x ** exponent`` element-wise by :func:`hubev_gym.detmath.pow` (numpy's SIMD ``power``
    rounds differently per CPU)."""
    x = np.asarray(x, dtype=float)
    return _power(np.ascontiguousarray(x).reshape(-1), float(exponent)).reshape(x.shape)


@numba.njit(cache=True)
def _power(x: np.ndarray, exponent: float) -> np.ndarray:
    out = np.empty(x.size)
    for i in range(x.size):
        out[i] = detmath.pow(x[i], exponent)
    return out


def idle_code(p: MotorParams) -> int:
    """The kernel code (``IDLE_*``) of ``p.idle_loss``."""
    return IDLE_LOSS_MODELS.index(p.idle_loss)


@numba.njit(cache=True)
def can_switch_off(omega: float, idle: IdleModel) -> bool:
    """Whether a motor of idle model ``idle`` may be switched off at wheel speed ω [rad/s]."""
    if idle.code == IDLE_SPINNING:
        return False
    return idle.code != IDLE_PM or abs(omega) < idle.back_emf_limit_radps


@numba.njit(cache=True)
def off_drag_torque_nm(omega: float, idle: IdleModel) -> float:
    """Drag torque of a switched-off motor [N·m], signed like ω (it opposes the rotation):
    ``induction`` (k_f|ω| + k_w|ω|³)/|ω|, ``pm`` adds the iron loss P_fe,max (|ω|/ω_max)^α / |ω|,
    ``ideal-off`` 0; through tanh(ω / 0.5 rad/s) at standstill."""
    code = idle.code
    if code == IDLE_IDEAL_OFF or code == IDLE_SPINNING:
        return 0.0
    w = abs(omega)
    t = idle.friction_w_per_radps + idle.windage_w_per_radps3 * w * w
    if code == IDLE_PM and w > 0.0:
        t += idle.iron_loss_max_w * detmath.pow(w / idle.max_speed_radps, idle.iron_loss_exponent) / w
    return t * detmath.tanh(omega / DRAG_SMOOTHING_RADPS)


@numba.njit(cache=True)
def zero_command_loss_w(omega: float, idle: IdleModel, grid: MotorGrid) -> float:
    """Power a motor commanded to zero torque dissipates at ω [W]: an off motor's drag power
    T_drag ω where the idle model lets it switch off, else the map's energised no-load loss."""
    if can_switch_off(omega, idle):
        return omega * off_drag_torque_nm(omega, idle)
    return map_loss_w(0.0, omega, grid)


@numba.njit(cache=True)
def command_loss_sum_w(torque_nm: np.ndarray, omega_radps: np.ndarray, off_threshold_nm: float,
                       idle: IdleModel, grid: MotorGrid) -> float:
    """Σ_i of what holding command T_i at ω_i costs [W] (:meth:`MotorModel.loss_w`, compiled): the
    idle model's zero-command loss where |T_i| < ``off_threshold_nm`` and the motor may switch off,
    else the map's loss at (T_i, ω_i)."""
    total = 0.0
    for i in range(torque_nm.shape[0]):
        t, w = torque_nm[i], omega_radps[i]
        if abs(t) < off_threshold_nm and can_switch_off(w, idle):
            total += zero_command_loss_w(w, idle, grid)
        else:
            total += map_loss_w(t, w, grid)
    return total


def efficiency_from_loss(torque_nm, omega_radps, loss_w) -> np.ndarray:
    """η by inverting Eq. 7: motoring Tω/(Tω + P), generating (|Tω| − P)/|Tω|; 0 where Tω = 0,
    floored at 0 (regeneration that cannot cover its own losses)."""
    pm = np.asarray(torque_nm, dtype=float) * np.asarray(omega_radps, dtype=float)
    loss = np.asarray(loss_w, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = np.where(pm > 0, pm / (pm + loss), (np.abs(pm) - loss) / np.abs(pm))
    return np.where(pm == 0, 0.0, np.clip(eta, 0.0, 1.0))


# ----------------------------------------------------------------------------------- the map
@dataclass(frozen=True)
class MotorMap:
    """Uniform grid: ``torque_nm`` (signed shaft torque in the direction of rotation, −T_peak ..
    T_peak), ``speed_radps`` (0 .. ω_max); ``loss_w[i, j]`` and ``efficiency[i, j]`` at
    (torque_nm[i], speed_radps[j])."""

    torque_nm: np.ndarray
    speed_radps: np.ndarray
    loss_w: np.ndarray
    efficiency: np.ndarray


def generate_map(p: MotorParams) -> MotorMap:
    """Evaluate the physical loss model on the grid the parameters ask for."""
    t = np.linspace(-p.peak_torque_nm, p.peak_torque_nm, 2 * p.map_torque_points - 1)
    w = np.linspace(0.0, p.max_speed_radps, p.map_speed_points)
    tt, ww = np.meshgrid(t, w, indexing="ij")
    loss = physical_loss_w(tt, ww, p)
    return MotorMap(t, w, loss, efficiency_from_loss(tt, ww, loss))


def map_path(p: MotorParams) -> Path | Traversable:
    """The stored map of ``p.map_file`` (package data ``hubev_gym/data/``)."""
    return importlib.resources.files(DATA_PACKAGE) / "data" / p.map_file


def save_map(m: MotorMap, path: Path) -> None:
    np.savez_compressed(path, torque_nm=m.torque_nm, speed_radps=m.speed_radps, loss_w=m.loss_w,
                        efficiency=m.efficiency)


_MAP_CACHE: dict[MotorParams, MotorMap] = {}
_MAP_CACHE_SIZE = 32


def read_stored_map(p: MotorParams) -> MotorMap | None:
    """The stored map ``hubev_gym/data/<map_file>`` (``None`` if there is none)."""
    path = map_path(p)
    if not path.is_file():
        return None
    with path.open("rb") as fh, np.load(fh) as z:
        return MotorMap(z["torque_nm"], z["speed_radps"], z["loss_w"], z["efficiency"])


def _same_map(a: MotorMap, b: MotorMap) -> bool:
    return all(x.shape == y.shape and np.allclose(x, y, rtol=1e-9, atol=1e-9)
               for x, y in ((a.torque_nm, b.torque_nm), (a.speed_radps, b.speed_radps),
                            (a.loss_w, b.loss_w)))


def load_map(p: MotorParams) -> MotorMap:
    """The loss map of the motor parameters ``p``: the stored map (``map_file``) when it is the map
    the parameters' loss model generates, else the map generated from them (:func:`generate_map`).

    The stored map is the generated map of the shipped vehicle (``python -m
    hubev_gym.plant.motor_map`` writes it; a test checks they agree), so the parameters are never
    ignored: a vehicle with 60x the copper loss runs on its own map. Maps are cached per parameter
    set (a randomised env rebuilds its plant every episode); each call returns fresh arrays.
    """
    m = _MAP_CACHE.get(p)
    if m is None:
        m = generate_map(p)
        stored = read_stored_map(p)
        if stored is not None and _same_map(stored, m):
            m = stored  # bit for bit the shipped file
        if len(_MAP_CACHE) >= _MAP_CACHE_SIZE:
            _MAP_CACHE.clear()
        _MAP_CACHE[p] = m
    return MotorMap(m.torque_nm.copy(), m.speed_radps.copy(), m.loss_w.copy(), m.efficiency.copy())


@numba.njit(cache=True)
def map_loss_w(torque: float, omega: float, grid: MotorGrid) -> float:
    """Bilinear interpolation of the loss grid at (T·sgn ω, |ω|), clamped to the grid [W]."""
    tq = torque if omega >= 0.0 else -torque
    loss = grid.loss_w
    nt, nw = loss.shape
    x = (tq - grid.torque0_nm) / grid.torque_step_nm
    y = (abs(omega) - grid.speed0_radps) / grid.speed_step_radps
    x = min(max(x, 0.0), nt - 1.000001)
    y = min(max(y, 0.0), nw - 1.000001)
    i = int(x)
    j = int(y)
    fx = x - i
    fy = y - j
    return ((1.0 - fx) * ((1.0 - fy) * loss[i, j] + fy * loss[i, j + 1])
            + fx * ((1.0 - fy) * loss[i + 1, j] + fy * loss[i + 1, j + 1]))


@numba.njit(cache=True)
def loss_coefficient_w_per_nm(torque: float, omega: float, min_torque_nm: float,
                              max_abs_w_per_nm: float, grid: MotorGrid) -> float:
    """Eq. 9 loss coefficient g = P_loss/T [W/(N·m)] of the loss grid: ω(1/η − 1) motoring,
    ω(η − 1) generating.

    Eq. 7 gives P_loss = g T, so g is the secant of the loss map at the operating point. η is taken
    at |T| ≥ ``min_torque_nm`` (as T → 0 the map's η → 0 and g explodes, docs/design.md §7) and |g| is
    clamped to ``max_abs_w_per_nm``. The sign follows T (T = 0 counts as motoring): g < 0 when
    generating, so that g T stays the (positive) loss.
    """
    sign = -1.0 if torque < 0.0 else 1.0
    t_eval = sign * max(abs(torque), min_torque_nm)
    g = map_loss_w(t_eval, omega, grid) / t_eval
    return min(max(g, -max_abs_w_per_nm), max_abs_w_per_nm)


# ------------------------------------------------------------------------------ user-facing model
class MotorModel:
    """Vectorised view of one motor type: envelope, loss, efficiency and loss coefficient.

    The plant's compiled kernel uses the same functions (:func:`torque_limit_nm`,
    :func:`map_loss_w`); this class is for controllers, tests and plots.
    """

    def __init__(self, params: MotorParams, motor_map: MotorMap | None = None):
        self.params = params
        self.map = motor_map if motor_map is not None else load_map(params)
        t, w = self.map.torque_nm, self.map.speed_radps
        self.grid = MotorGrid(float(t[0]), float(t[1] - t[0]), float(w[0]), float(w[1] - w[0]),
                              np.ascontiguousarray(self.map.loss_w))
        """The loss grid as the kernels read it (:class:`MotorGrid`; ``*grid`` gives its fields)."""
        self.envelope = motor_envelope(params)
        """The Eq. 10 envelope as the kernels read it (:class:`MotorEnvelope`)."""
        self.idle_model = idle_model(params)
        """The idle-loss model as the kernels read it (:class:`IdleModel`)."""

    def can_switch_off(self, omega_radps) -> np.ndarray:
        """Whether the motor may be off at wheel speed ω (the idle model and, for ``pm``, the
        back-EMF limit speed)."""
        idle = self.idle_model
        return np.vectorize(lambda w: can_switch_off(w, idle), otypes=[bool])(omega_radps)

    def off_drag_torque_nm(self, omega_radps) -> np.ndarray:
        """Drag torque of a switched-off motor at ω [N·m], signed like ω (0 where it cannot be off
        or the model has none)."""
        idle = self.idle_model
        drag = np.vectorize(lambda w: off_drag_torque_nm(w, idle), otypes=[float])(omega_radps)
        return np.where(self.can_switch_off(omega_radps), drag, 0.0)

    def idle_loss_w(self, omega_radps) -> np.ndarray:
        """Power a motor commanded to zero torque dissipates at ω [W]: the off motor's drag power
        T_drag ω where it may switch off, else the map's energised no-load loss."""
        idle, grid = self.idle_model, self.grid
        return np.vectorize(lambda w: zero_command_loss_w(w, idle, grid), otypes=[float])(omega_radps)

    def torque_limit_nm(self, omega_radps) -> np.ndarray:
        """Eq. 10 available torque magnitude at wheel speed ω [N·m]."""
        env = self.envelope
        return np.vectorize(lambda w: torque_limit_nm(w, env), otypes=[float])(omega_radps)

    def loss_w(self, torque_nm, omega_radps) -> np.ndarray:
        """Power the motor dissipates holding a command T at ω [W]: the Eq. 7 map loss when
        energised, the idle model's loss (:meth:`idle_loss_w`) below the switch-off threshold
        where the motor may switch off."""
        t, w = np.broadcast_arrays(np.asarray(torque_nm, float), np.asarray(omega_radps, float))
        grid = self.grid
        out = np.vectorize(lambda a, b: map_loss_w(a, b, grid), otypes=[float])(t, w)
        off = (np.abs(t) < self.params.off_torque_threshold_nm) & self.can_switch_off(w)
        return np.where(off, self.idle_loss_w(w), out)

    def efficiency(self, torque_nm, omega_radps) -> np.ndarray:
        """η(T, ω) consistent with Eq. 7 and the map (0 where Tω = 0)."""
        return efficiency_from_loss(torque_nm, omega_radps, self.loss_w(torque_nm, omega_radps))

    def loss_coefficient(self, torque_nm, omega_radps, min_torque_nm: float = 20.0,
                         max_abs_w_per_nm: float = 200.0) -> np.ndarray:
        """Eq. 9 loss coefficient g_i = P_loss/T (= ω(1/η − 1) motoring, ω(η − 1) generating) [W/N·m],
        vectorised :func:`loss_coefficient_w_per_nm`."""
        return np.vectorize(
            lambda t, w: loss_coefficient_w_per_nm(t, w, min_torque_nm, max_abs_w_per_nm, self.grid),
            otypes=[float])(np.asarray(torque_nm, float), np.asarray(omega_radps, float))
