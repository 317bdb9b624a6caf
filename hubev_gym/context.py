"""What an allocation policy sees at one control step (:class:`AllocationContext`), and how a batch
of N vehicles keeps N of them (:class:`ContextBlocks`).

A batch keeps N contexts as blocks: the float fields as the columns of a scalar block (N, 12)
(:data:`CONTEXT_SCALARS` order, columns ``C_*``), the (4,) wheel fields as the rows of a wheel
block (N, N_CONTEXT_ROWS, 4) (:data:`WHEEL_FIELDS` order, rows ``R_*``), ``effectiveness`` as B_d
(N, 2, 4) and the step's outcome rows (N, 2, 4) (``O_*``: mean motor loss power [W], true slip).
One vehicle's context is row k of each (:func:`context_from_blocks`); the column and row indices
are derived from the field names, so the compiled stages and the env read one layout.

A vector env's ``info["context"]`` is a :class:`ContextArray`: the N contexts as an object array
(Gymnasium's batching of a value that is not a number or an array) that also holds them as one
batched :class:`AllocationContext` (:attr:`ContextArray.batch`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class AllocationContext(NamedTuple):
    """What an allocation policy may use at one control step (SI, unnormalised; immutable).

    Arrays have shape (4,) in wheel order fl, fr, rl, rr, except ``effectiveness`` (2, 4) = B_d of
    Eq. 37 at the current δ_f. ``loss_coefficient`` is g_i of Eq. 9 at the motor's present torque
    and speed [W/(N·m)] (:func:`~hubev_gym.plant.motor.loss_coefficient_w_per_nm`, floor torque
    and clamp from ``controller.allocation``). ``idle_loss_w`` is what a zero command would cost
    each motor at its present speed under the vehicle's idle-loss model [W] (0 for ``ideal-off``;
    an off motor's drag power where it may switch off; the energised no-load loss where it may not,
    :meth:`~hubev_gym.plant.motor.MotorModel.idle_loss_w`); ``torque_nm`` is the shaft torque (an
    off motor's drag, negative) and ``motor_on`` 1.0 where the motor is energised. ``slip_ratio``
    is the measured slip of Eq. 55-56 (what an anti-slip controller sees), not the plant's true
    κ. The arrays are fresh per step and
    read-only: keeping a context does not alias later states, and a policy cannot change what the
    loop reads back.

    ``torque_min_nm`` / ``torque_max_nm`` are the *announced* bounds of each motor's shaft torque
    [N·m] (docs/design.md §14): ∓``torque_limit_nm`` (Eq. 10) for a healthy motor, and once a motor
    fault is announced (the scenario's ``fault``, ``detection_delay_s`` after it struck) for the
    failed motor: ``open`` 0 and 0 (a command does nothing), ``derated`` ∓ ``derate_factor`` ×
    Eq. 10, ``stuck`` both equal to the torque it holds (its present shaft torque). A policy
    that keeps its commands within them commands what the motors can do (the reference QP
    intersects them with the Eq. 45 adhesion bound). ``torque_limit_nm`` stays the Eq. 10 rating
    at the wheel's speed, faulted or not: before the announcement nothing in the context betrays
    a fault except its effects.
    """

    time_s: float
    fx_demand_n: float
    yaw_moment_demand_nm: float
    delta_rad: float
    speed_mps: float
    lateral_speed_mps: float
    sideslip_rad: float
    sideslip_rate_radps: float
    yaw_rate_radps: float
    yaw_rate_ref_radps: float
    lateral_error_m: float
    heading_error_rad: float
    omega_radps: np.ndarray
    slip_ratio: np.ndarray
    wheel_load_n: np.ndarray
    mu_hat: np.ndarray
    torque_limit_nm: np.ndarray
    torque_nm: np.ndarray
    prev_torque_cmd_nm: np.ndarray
    loss_coefficient: np.ndarray
    idle_loss_w: np.ndarray
    motor_on: np.ndarray
    effectiveness: np.ndarray
    torque_min_nm: np.ndarray
    torque_max_nm: np.ndarray


CONTEXT_SCALARS: tuple[str, ...] = AllocationContext._fields[:12]
"""The context's float fields, in order: the columns of the scalar block."""
WHEEL_FIELDS: tuple[str, ...] = tuple(f for f in AllocationContext._fields[12:] if f != "effectiveness")
"""The context's (4,) fields, in order: the rows of the wheel block."""
N_SCALARS = len(CONTEXT_SCALARS)
N_CONTEXT_ROWS = len(WHEEL_FIELDS)
_B_D_AT = AllocationContext._fields.index("effectiveness") - N_SCALARS  # wheel rows before B_d

# columns of the scalar block
C_TIME = CONTEXT_SCALARS.index("time_s")
C_FX = CONTEXT_SCALARS.index("fx_demand_n")
C_MZ = CONTEXT_SCALARS.index("yaw_moment_demand_nm")
C_DELTA = CONTEXT_SCALARS.index("delta_rad")
C_VX = CONTEXT_SCALARS.index("speed_mps")
C_VY = CONTEXT_SCALARS.index("lateral_speed_mps")
C_BETA = CONTEXT_SCALARS.index("sideslip_rad")
C_BETA_DOT = CONTEXT_SCALARS.index("sideslip_rate_radps")
C_GAMMA = CONTEXT_SCALARS.index("yaw_rate_radps")
C_GAMMA_D = CONTEXT_SCALARS.index("yaw_rate_ref_radps")
C_LAT = CONTEXT_SCALARS.index("lateral_error_m")
C_HEADING = CONTEXT_SCALARS.index("heading_error_rad")

# rows of the wheel block
R_OMEGA = WHEEL_FIELDS.index("omega_radps")
R_SLIP = WHEEL_FIELDS.index("slip_ratio")
R_LOAD = WHEEL_FIELDS.index("wheel_load_n")
R_MU_HAT = WHEEL_FIELDS.index("mu_hat")
R_LIMIT = WHEEL_FIELDS.index("torque_limit_nm")
R_TORQUE = WHEEL_FIELDS.index("torque_nm")
R_PREV_CMD = WHEEL_FIELDS.index("prev_torque_cmd_nm")
R_LOSS_COEFFICIENT = WHEEL_FIELDS.index("loss_coefficient")
R_IDLE_LOSS = WHEEL_FIELDS.index("idle_loss_w")
R_MOTOR_ON = WHEEL_FIELDS.index("motor_on")
R_TORQUE_MIN = WHEEL_FIELDS.index("torque_min_nm")
R_TORQUE_MAX = WHEEL_FIELDS.index("torque_max_nm")

# rows of the outcome block
O_LOSS_POWER, O_TRUE_SLIP = range(2)


class ContextBlocks(NamedTuple):
    """The next contexts of N vehicles (row k: vehicle k; module docstring)."""

    scalars: np.ndarray    # (N, N_SCALARS), columns C_*
    rows: np.ndarray       # (N, N_CONTEXT_ROWS, 4), rows R_*
    b_d: np.ndarray        # (N, 2, 4): B_d of Eq. 37
    step_rows: np.ndarray  # (N, 2, 4), rows O_*: mean motor loss power [W], true slip


def new_blocks(n: int) -> ContextBlocks:
    """Fresh (uninitialised) blocks for ``n`` vehicles."""
    return ContextBlocks(np.empty((n, N_SCALARS)), np.empty((n, N_CONTEXT_ROWS, 4)), np.empty((n, 2, 4)),
                         np.empty((n, 2, 4)))


def context_from_blocks(blocks: ContextBlocks, k: int) -> AllocationContext:
    """Row ``k`` of a batch's blocks as one :class:`AllocationContext`: Python floats and
    read-only views of the blocks."""
    w = blocks.rows[k]
    return AllocationContext(*blocks.scalars[k].tolist(), *w[:_B_D_AT], blocks.b_d[k], *w[_B_D_AT:])


def split_context(batch: AllocationContext) -> list[AllocationContext]:
    """The N single-vehicle contexts of a batched one (floats (N,), wheel arrays (N, 4),
    ``effectiveness`` (N, 2, 4)): floats as Python floats, as a single env's, arrays as row views."""
    cols = [v.tolist() if v.ndim == 1 else v for v in batch]
    return list(map(AllocationContext, *cols))


def stack_contexts(contexts: list[AllocationContext]) -> AllocationContext:
    """N contexts as one of arrays with a leading axis N (fresh arrays)."""
    return AllocationContext(*(np.array(values) for values in zip(*contexts, strict=True)))


class ContextArray(np.ndarray):
    """The contexts of N vehicles as Gymnasium's vector envs batch an info value that is not a
    number or an array: an object array (N,) whose element k is vehicle k's
    :class:`AllocationContext` (what ``SyncVectorEnv`` gives and ``DictInfoToList`` splits), and
    as :attr:`batch` the same N contexts as one :class:`AllocationContext` of arrays with a
    leading axis N (floats (N,), wheel arrays (N, 4), ``effectiveness`` (N, 2, 4)) for policies
    that allocate all N in one call; the batch's fields are attributes too
    (``info["context"].slip_ratio`` is (N, 4)). A slice or an unpickled copy computes its batch
    from its elements."""

    def __new__(cls, contexts: list[AllocationContext],
                batch: AllocationContext | None = None) -> ContextArray:
        out = np.empty(len(contexts), dtype=object).view(cls)
        for k, c in enumerate(contexts):
            out[k] = c
        out.keep_batch(batch)
        return out

    def __array_finalize__(self, obj: object) -> None:
        self._batch = None

    def keep_batch(self, batch: AllocationContext | None) -> None:
        """Hold ``batch`` (the elements' contexts as batched arrays) as :attr:`batch`."""
        self._batch = batch

    @property
    def batch(self) -> AllocationContext:
        """The N contexts as one :class:`AllocationContext` of arrays (leading axis N)."""
        if self._batch is None or len(self._batch.time_s) != len(self):
            self._batch = stack_contexts(list(self))
        return self._batch

    def __getattr__(self, name: str):
        if name in AllocationContext._fields:
            return getattr(self.batch, name)
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")
