"""The controller file's schema (``configs/controllers/*.yaml``): reference model, MPC,
allocation QP, phase-plane region, anti-slip regulation."""

from __future__ import annotations

from dataclasses import dataclass

from hubev_gym.config.errors import short
from hubev_gym.config.fields import bounded
from hubev_gym.config.limits import MU_MAX, MU_MIN


@dataclass(frozen=True)
class ReferenceModelParams:
    """2-DOF reference (Eq. 1-6)."""

    cornering_stiffness_front_npr: float = bounded(ge=1000, le=1_000_000)  # axle C: 10-500 kN/rad measured
    cornering_stiffness_rear_npr: float = bounded(ge=1000, le=1_000_000)  # as the front's
    # Eq. 6: |γ_d| <= margin μ g / v; below 0.1 the reference asks for almost no yaw at all
    lateral_accel_margin: float = bounded(ge=0.1, le=1)
    min_speed_mps: float = bounded(ge=0.1, le=10)  # the 1/v guard: 0.1-10 m/s


@dataclass(frozen=True)
class MPCParams:
    """Incremental yaw-moment MPC (Eq. 11-34)."""

    sample_time_s: float = bounded(ge=0.001, le=0.1)  # as simulation.control_dt_s
    prediction_horizon: int = bounded(ge=1, le=200)  # N_p steps: 200 = 2 s at 10 ms, past any yaw mode
    control_horizon: int = bounded(ge=1, le=200)  # N_c <= N_p (check)
    weight_sideslip: float = bounded(ge=0, le=1e6)  # QP weights: a ratio beyond 1e15 is lost in float64
    weight_yaw_rate: float = bounded(ge=1e-6, le=1e6)  # > 0: the MPC's tracking objective (as above)
    weight_increment: float = bounded(ge=1e-15, le=1e6)  # 1e-9 shipped (per (N m)^2)
    yaw_moment_max_nm: float = bounded(ge=1, le=100_000)  # 4 x 10 kN m across a 3 m track
    # |Δu| per step (Eq. 30): >= 1 N m per step (the QP scales by it); 200 shipped
    yaw_moment_increment_max_nm: float = bounded(ge=1, le=100_000)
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

    # σ_i of Eq. 39, fl, fr, rl, rr (relative): a ratio of at most 10^4 between wheels
    wheel_weights: tuple[float, ...] = bounded(ge=0.01, le=100)
    kappa_c_min: float = bounded(ge=0, lt=1)       # floor on κ_c: J strictly convex (unique optimum)
    normalisation: str = bounded(choices=("even_split", "none"))
    # g_i evaluated at |T| >= this (Eq. 9 at T -> 0): >= 0.1 N m, below any hub motor's torque resolution
    loss_eval_min_torque_nm: float = bounded(ge=0.1, le=1000)
    # |g| clamp; 120 at 1600 rpm shipped; below 0.1 W per N m it flattens every real motor's g
    loss_coefficient_max_w_per_nm: float = bounded(ge=0.1, le=10_000)
    # F_z floor in H (Eq. 39) for a lifted wheel: >= 1 N (H holds 1 / F_z^2)
    wheel_load_floor_n: float = bounded(ge=1, le=10_000)
    # 'exact': the enumerated KKT solve (baselines/allocation_exact.py); 'piqp' the paper's interior
    # point; 'daqp' an active set through qpsolvers
    solver: str = bounded(choices=("exact", "piqp", "daqp"), default="exact")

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

    slope_per_s: float = bounded(ge=0.1, le=100)    # A* (7.3 fitted): a yaw mode of 0.1 .. 100 /s
    # B* (1.375 fitted) [rad/s]: >= 0.01 rad/s, a yaw-rate sensor's noise (the weight divides by it)
    half_width_radps: float = bounded(ge=0.01, le=10)
    k1_exponent: float = bounded(ge=0, le=3)        # K_1(μ) = μ^p_1
    k2_exponent: float = bounded(ge=0, le=3)        # K_2(μ) = μ^p_2
    steer_shift: float = bounded(ge=-10, le=10)     # Δd/δ_f [rad/rad] (0.92 fitted)
    coordination_ratio: float = bounded(ge=0.01, lt=1)  # ξ of Eq. 52: a band of >= 1 % of the region
    min_mu: float = bounded(ge=MU_MIN, le=MU_MAX)   # K_1, K_2 evaluated at μ̂ >= this (the road's range)


@dataclass(frozen=True)
class AntiSlipParams:
    """Anti-slip regulation, Eq. 55-60."""

    slip_target: float = bounded(ge=0.001, lt=1)  # s_opt: >= 0.1 %, the free-rolling slip of a driven tire
    slip_on: float = bounded(ge=0.001, lt=1)   # s_on (as slip_target)
    slip_off: float = bounded(ge=0, lt=1)      # s_off: slip ratios, below 1 (a wheel at twice the road speed)
    kp_nm: float = bounded(ge=1, le=1e6)       # K_p [N·m per unit slip] (1e4 shipped; 1: no regulation)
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
