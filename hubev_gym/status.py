"""Statuses shared by the closed loop, the allocation QP, the evaluation and the benchmarks.

Both are string enums: a member equals its value (``TerminationReason.COMPLETED == "completed"``),
prints as it, and is written to JSON as it, so tables and files keep plain words.
"""

from __future__ import annotations

from enum import Enum


class _Words(str, Enum):
    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


class TerminationReason(_Words):
    """Why an episode ended (``RUNNING`` while it goes on)."""

    RUNNING = "running"
    COMPLETED = "completed"      # end of the maneuver reached (truncation)
    TIME_LIMIT = "time_limit"    # simulation.max_duration_s reached (truncation)
    SPIN_OUT = "spin_out"        # |β| or the heading error beyond its limit (failure)
    OFF_ROAD = "off_road"        # CG beyond the road edge (failure)
    BOUNDARY = "boundary"        # body outside the lane or a cone gate, when that ends it (failure)

    @property
    def failed(self) -> bool:
        """A failure (the env's ``terminated``)."""
        return self in _FAILURES

    @property
    def truncated(self) -> bool:
        """Stopped without failing (the env's ``truncated``)."""
        return self in (TerminationReason.COMPLETED, TerminationReason.TIME_LIMIT)


_FAILURES = frozenset((TerminationReason.SPIN_OUT, TerminationReason.OFF_ROAD, TerminationReason.BOUNDARY))

TERMINATION_CODES = (TerminationReason.RUNNING, TerminationReason.SPIN_OUT, TerminationReason.OFF_ROAD,
                     TerminationReason.BOUNDARY, TerminationReason.COMPLETED, TerminationReason.TIME_LIMIT)
"""The termination reasons by the integer code the compiled stages write (``T_*``)."""
T_RUNNING, T_SPIN_OUT, T_OFF_ROAD, T_BOUNDARY, T_COMPLETED, T_TIME_LIMIT = range(6)


class AllocationStatus(_Words):
    """Outcome of one allocation solve (Eq. 35-48 with the prioritised fallback)."""

    OPTIMAL = "optimal"              # the demand met exactly at the QP's optimum
    SCALED_FX = "scaled_fx"          # infeasible: ΔM_z kept, F_x scaled back to the reachable set
    SCALED_FX_MZ = "scaled_fx_mz"    # ΔM_z alone out of reach: both scaled
    FAILED = "failed"                # solver failure: clipped least-norm torques

    @property
    def code(self) -> int:
        """Integer code for numeric time histories (0 optimal ... 3 failed)."""
        return list(AllocationStatus).index(self)
