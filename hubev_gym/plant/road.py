"""Road friction: the true μ under each wheel and the estimate μ̂ that controllers see.

Kinds (``RoadParams.kind``):

* ``uniform``  — μ everywhere;
* ``split``    — μ_left for global Y > ``split_line_y_m``, μ_right below (split-μ);
* ``segments`` — μ changes along the global X axis: ``segment_mu[k]`` from ``segment_starts_m[k]``
  on (``mu`` before the first start), e.g. a dry-to-ice transition.

The estimate (:class:`FrictionEstimator`) is ``estimate_scale`` × the true μ under each wheel, passed
through a first-order lag of ``estimate_time_constant_s`` (0 = instantaneous), so μ̂ can lag a
surface change or be biased — the case the paper's anti-slip stage is for.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from hubev_gym import detmath
from hubev_gym._numba import compiled_entry
from hubev_gym.config import RoadParams

_KINDS = {"uniform": 0, "split": 1, "segments": 2}


class RoadConstants(NamedTuple):
    """The road's friction map as its kernel reads it (:meth:`Road.kernel_constants`)."""

    kind: int              # 0 uniform, 1 split, 2 segments
    mu: float              # uniform μ (segments: before the first start)
    mu_left: float         # split: Y > split_y_m
    mu_right: float
    split_y_m: float
    starts_m: np.ndarray   # segments: start X of each segment (n,)
    segment_mu: np.ndarray  # (n + 1,): μ before the first start, then each segment's


@numba.njit(cache=True)
def mu_at_wheels(rc: RoadConstants, x: float, y: float, psi: float, wx: np.ndarray, wy: np.ndarray,
                 out: np.ndarray) -> None:
    """μ under the four contact patches of a car at (x, y, ψ) into ``out`` (4,); contact offsets
    ``wx``, ``wy`` (4,) [m] in the body frame."""
    c, s = detmath.cos(psi), detmath.sin(psi)
    for i in range(4):
        gx = x + c * wx[i] - s * wy[i]
        gy = y + s * wx[i] + c * wy[i]
        if rc.kind == 0:
            out[i] = rc.mu
        elif rc.kind == 1:
            out[i] = rc.mu_left if gy > rc.split_y_m else rc.mu_right
        else:
            out[i] = rc.segment_mu[np.searchsorted(rc.starts_m, gx, side="right")]


class Road:
    """True friction coefficient as a function of global position."""

    def __init__(self, params: RoadParams):
        self.params = params
        mu_seg = np.concatenate([[params.mu], np.asarray(params.segment_mu, dtype=float)])
        self._constants = RoadConstants(_KINDS[params.kind], float(params.mu), float(params.mu_left),
                                        float(params.mu_right), float(params.split_line_y_m),
                                        np.asarray(params.segment_starts_m, dtype=float), mu_seg)

    def kernel_constants(self) -> RoadConstants:
        """The friction map as :func:`mu_at_wheels` reads it."""
        return self._constants

    def mu_at(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """μ at global positions (arrays of equal shape)."""
        p = self.params
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        if p.kind == "uniform":
            return np.full(np.broadcast(x, y).shape, p.mu)
        if p.kind == "split":
            return np.where(y > p.split_line_y_m, p.mu_left, p.mu_right)
        rc = self._constants
        return rc.segment_mu[np.searchsorted(rc.starts_m, x, side="right")]

    def mu_at_wheels(self, x_m: float, y_m: float, psi_rad: float, wheel_x_m: np.ndarray,
                     wheel_y_m: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """μ under the four contact patches of a car at (x, y, ψ); wheel offsets in the body frame."""
        out = np.empty(4) if out is None else out
        mu_at_wheels(self._constants, float(x_m), float(y_m), float(psi_rad), wheel_x_m, wheel_y_m, out)
        return out


@numba.njit(cache=True)
def estimator_step(mu_true: np.ndarray, scale: float, tau_s: float, dt_s: float, lag: np.ndarray,
                   mu_hat: np.ndarray) -> None:
    """One update of μ̂ (:class:`FrictionEstimator`): ``mu_hat`` += gain (scale μ − μ̂) with the
    first-order lag's exact gain 1 − exp(−dt/τ), or 1 on the first update after a reset (``lag``
    = [primed, dt the gain was computed for, that gain], updated in place) or for τ = 0."""
    if lag[0] == 0.0 or tau_s == 0.0:
        gain = 1.0
        lag[0] = 1.0
    else:
        if dt_s != lag[1]:
            lag[1] = dt_s
            lag[2] = 1.0 - detmath.exp(-dt_s / tau_s)
        gain = lag[2]
    for i in range(4):
        mu_hat[i] += gain * (scale * mu_true[i] - mu_hat[i])


class EstimatorState(NamedTuple):
    """μ̂ and its lag's memory (:meth:`FrictionEstimator.kernel_state`, updated in place)."""

    lag: np.ndarray     # (3,) primed, dt of the cached gain, the gain
    mu_hat: np.ndarray  # (4,)


class EstimatorConstants(NamedTuple):
    """The estimate's scale on the true μ and its lag's time constant [s]."""

    scale: float
    tau_s: float


class FrictionEstimator:
    """μ̂ per wheel: scaled true μ through a first-order lag (exact discretisation); the first
    update after :meth:`reset` starts the lag at its input (:func:`estimator_step`)."""

    def __init__(self, params: RoadParams):
        self.scale = params.estimate_scale
        self.tau = params.estimate_time_constant_s
        self.mu_hat = np.zeros(4)
        self.lag = np.array([0.0, math.nan, 1.0])
        """[primed, dt of the cached gain, the gain] (:func:`estimator_step`)."""
        self._step = compiled_entry(estimator_step, np.ones(4), 1.0, 0.0, 0.01, np.zeros(3), np.zeros(4))

    def kernel_state(self) -> EstimatorState:
        return EstimatorState(self.lag, self.mu_hat)

    def kernel_constants(self) -> EstimatorConstants:
        return EstimatorConstants(float(self.scale), float(self.tau))

    def reset(self) -> None:
        self.mu_hat[:] = 0.0
        self.lag[0] = 0.0

    def update(self, mu_true: np.ndarray, dt_s: float) -> np.ndarray:
        self._step(mu_true, self.scale, self.tau, dt_s, self.lag, self.mu_hat)
        return self.mu_hat
