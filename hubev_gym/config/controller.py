"""The controller file's schema (``configs/controllers/*.yaml``): reference model, MPC,
allocation QP, phase-plane region, anti-slip regulation."""

from __future__ import annotations

from dataclasses import dataclass

from hubev_gym.config.errors import short
from hubev_gym.config.fields import bounded
from hubev_gym.config.limits import MU_MAX


@dataclass(frozen=True)
class ReferenceModelParams:
    """2-DOF reference (Eq. 1-6)."""

    cornering_stiffness_front_npr: float = bounded(ge=1000, le=1_000_000)  # axle C: 10-500 kN/rad measured
    cornering_stiffness_rear_npr: float = bounded(ge=1000, le=1_000_000)
    lateral_accel_margin: float = bounded(gt=0, le=1)
    min_speed_mps: float = bounded(ge=0.1, le=10)  # the 1/v guard: 0.1-10 m/s


@dataclass(frozen=True)
class MPCParams:
    """Incremental yaw-moment MPC (Eq. 11-34)."""

    sample_time_s: float = bounded(ge=0.001, le=0.1)  # as simulation.control_dt_s
    prediction_horizon: int = bounded(ge=1, le=200)
    control_horizon: int = bounded(ge=1, le=200)
    weight_sideslip: float = bounded(ge=0, le=1e6)  # QP weights: a ratio beyond 1e15 is lost in float64
    weight_yaw_rate: float = bounded(ge=1e-6, le=1e6)
    weight_increment: float = bounded(ge=1e-15, le=1e6)  # 1e-9 shipped (per (N m)^2)
    yaw_moment_max_nm: float = bounded(ge=1, le=100_000)  # 4 x 10 kN m across a 3 m track
    yaw_moment_increment_max_nm: float = bounded(gt=0, le=100_000)
    discretization: str = bounded(choices=("euler", "exact"))
    min_speed_mps: float = bounded(ge=0.1, le=10)  # the 1/v guard: 0.1-10 m/s
    unconstrained_shortcut: bool = bounded(default=True)

    def check(self) -> list[str]:
        if self.control_horizon > self.prediction_horizon:
            return [f"control_horizon = {self.control_horizon} must be <= prediction_horizon = "
                    f"{self.prediction_horizon} (N_c <= N_p)"]
        return []


@dataclass(frozen=True)
class AllocationParams:
    """Lower layer, torque distribution QP (Eq. 35-48) and the docs/design.md §7 care it needs."""

    wheel_weights: tuple[float, ...] = bounded(gt=0, le=100)  # σ_i of Eq. 39, fl, fr, rl, rr (relative)
    kappa_c_min: float = bounded(ge=0, lt=1)       # floor on κ_c: J strictly convex (unique optimum)
    normalisation: str = bounded(choices=("even_split", "none"))
    loss_eval_min_torque_nm: float = bounded(gt=0, le=1000)  # g_i evaluated at |T| >= this (Eq. 9 at T -> 0)
    loss_coefficient_max_w_per_nm: float = bounded(gt=0, le=10_000)  # |g| clamp; 120 at 1600 rpm shipped
    wheel_load_floor_n: float = bounded(gt=0, le=10_000)  # F_z floor in H (Eq. 39) for a lifted wheel
    solver: str = bounded(choices=("piqp", "daqp"), default="piqp")

    def check(self) -> list[str]:
        if len(self.wheel_weights) != 4 or min(self.wheel_weights) <= 0:
            return [f"wheel_weights = {short(list(self.wheel_weights))}: need four values > 0 (fl, fr, "
                    "rl, rr)"]
        return []


@dataclass(frozen=True)
class PhasePlaneParams:
    """β–β̇ stability region of Eq. 49-54: |β̇ + K_1 A* (β − Δd)| = K_2 B*.

    A*, B* hold on the standard road μ = 1; K_1 = μ̂^p_1 and K_2 = μ̂^p_2 (so K(1) = 1);
    Δd = ``steer_shift`` · δ_f.
    """

    slope_per_s: float = bounded(gt=0, le=100)      # A* (7.3 fitted; no car's yaw mode is 100/s)
    half_width_radps: float = bounded(gt=0, le=10)  # B* (1.375 fitted) [rad/s]
    k1_exponent: float = bounded(ge=0, le=3)        # K_1(μ) = μ^p_1
    k2_exponent: float = bounded(ge=0, le=3)        # K_2(μ) = μ^p_2
    steer_shift: float = bounded(ge=-10, le=10)     # Δd/δ_f [rad/rad] (0.92 fitted)
    coordination_ratio: float = bounded(gt=0, lt=1)  # ξ of Eq. 52
    min_mu: float = bounded(gt=0, le=MU_MAX)        # K_1, K_2 evaluated at μ̂ >= this


@dataclass(frozen=True)
class AntiSlipParams:
    """Anti-slip regulation, Eq. 55-60."""

    slip_target: float = bounded(gt=0, lt=1)   # s_opt
    slip_on: float = bounded(gt=0, lt=1)       # s_on
    slip_off: float = bounded(ge=0, lt=1)      # s_off
    kp_nm: float = bounded(gt=0, le=1e6)       # K_p [N·m per unit slip] (1e4 shipped)
    kd_nms: float = bounded(ge=0, le=1e5)      # K_d [N·m·s per unit slip] (50 shipped)

    def check(self) -> list[str]:
        if not self.slip_off < self.slip_target < self.slip_on:
            return [f"need slip_off < slip_target < slip_on, got {self.slip_off}, {self.slip_target}, "
                    f"{self.slip_on}"]
        return []


@dataclass(frozen=True)
class ControllerParams:
    """The paper's controller: upper layer (reference model, MPC) and lower layer (allocation QP,
    phase-plane weight, anti-slip regulation)."""

    name: str = bounded()
    reference_model: ReferenceModelParams = bounded()
    mpc: MPCParams = bounded()
    allocation: AllocationParams = bounded()
    phase_plane: PhasePlaneParams = bounded()
    anti_slip: AntiSlipParams = bounded()
