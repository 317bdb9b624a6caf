"""The layout of a step's context blocks as the env's kernels read them, named after the fields of
:class:`~hubev_gym.simulation.AllocationContext`.

A batch keeps N contexts as blocks (:meth:`LoopBatch.finish <hubev_gym.loop_batch.LoopBatch.finish>`):
the float fields as the columns of a scalar block (N, 12) (:data:`~hubev_gym.simulation.CONTEXT_SCALARS`
order), the (4,) wheel fields as the rows of a wheel block (N, N_CONTEXT_ROWS, 4) (field order),
``effectiveness`` as B_d (N, 2, 4), and the outcome rows (N, 2, 4) (loss power [W], true slip). One
vehicle's context is one row of each (:attr:`ClosedLoop.context_rows
<hubev_gym.simulation.ClosedLoop.context_rows>` is its wheel block).
"""

from __future__ import annotations

from hubev_gym.loop_stages import N_CONTEXT_ROWS
from hubev_gym.simulation import CONTEXT_SCALARS, AllocationContext

WHEEL_FIELDS = tuple(f for f in AllocationContext._fields[len(CONTEXT_SCALARS):] if f != "effectiveness")
"""The wheel block's rows, in order (the context's (4,) fields)."""
assert len(WHEEL_FIELDS) == N_CONTEXT_ROWS

# columns of the scalar block
C_FX = CONTEXT_SCALARS.index("fx_demand_n")
C_MZ = CONTEXT_SCALARS.index("yaw_moment_demand_nm")
C_DELTA = CONTEXT_SCALARS.index("delta_rad")
C_VX = CONTEXT_SCALARS.index("speed_mps")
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
R_PREV_CMD = WHEEL_FIELDS.index("prev_torque_cmd_nm")
R_LOSS_COEFFICIENT = WHEEL_FIELDS.index("loss_coefficient")
R_IDLE_LOSS = WHEEL_FIELDS.index("idle_loss_w")
R_TORQUE_MIN = WHEEL_FIELDS.index("torque_min_nm")
R_TORQUE_MAX = WHEEL_FIELDS.index("torque_max_nm")

# rows of the outcome block
O_LOSS_POWER, O_TRUE_SLIP = range(2)
