"""LoopBatch: the second half of a control step (:meth:`ClosedLoop.finish_step
<hubev_gym.simulation.ClosedLoop.finish_step>`) for N closed loops in two compiled calls.

A :class:`LoopBatch` holds N loops' records (:meth:`ClosedLoop.kernel_record
<hubev_gym.simulation.ClosedLoop.kernel_record>`, their own arrays by reference) in one
:class:`~hubev_gym.loop_stages.LoopStages` and runs the stages of :mod:`hubev_gym.loop_stages`
for the loops of a mask: the same kernels a single loop runs as a batch of one, so every loop
reads as if it had stepped alone, bit for bit (tests/test_loop_batch.py). The next contexts are
rows of the batch's blocks (:meth:`ClosedLoop.show_context
<hubev_gym.simulation.ClosedLoop.show_context>`).

A loop is *batchable* (:func:`batchable`) unless it records a history (Python at every step);
the caller steps the others with :meth:`ClosedLoop.finish_step`. A handwheel program's δ is
evaluated per loop in Python and handed to the stages (the driver still runs).
A family's criteria (:mod:`hubev_gym.criteria`) are updated after the batch, per loop, in Python.
"""

from __future__ import annotations

import numpy as np

from hubev_gym.context import ContextBlocks
from hubev_gym.loop_stages import LoopStages
from hubev_gym.simulation import ClosedLoop
from hubev_gym.status import TERMINATION_CODES

__all__ = ["FAILED", "TERMINATION_CODES", "TRUNCATED", "LoopBatch", "batchable"]

FAILED = np.array([r.failed for r in TERMINATION_CODES])
"""By termination code: a failure (the env's ``terminated``)."""
TRUNCATED = np.array([r.truncated for r in TERMINATION_CODES])
"""By termination code: ended without failing (the env's ``truncated``)."""


def batchable(loop: ClosedLoop) -> bool:
    """Whether :class:`LoopBatch` can step ``loop``: it records no history (Python at every step)."""
    return not loop.record


class LoopBatch:
    """N :class:`~hubev_gym.simulation.ClosedLoop` s whose :meth:`finish_step` runs as one
    batch (module docstring). Slot ``k`` holds a loop (:meth:`set`, again whenever the slot's
    loop is replaced or reset); :meth:`finish` steps the batchable ones of a mask."""

    def __init__(self, n: int, threaded: bool = False):
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"LoopBatch size must be an integer >= 1, got {n!r}")
        self.n = int(n)
        self.threaded = bool(threaded)
        """Run the loops' upper layers on numba's threads."""
        self.loops: list[ClosedLoop | None] = [None] * self.n
        self._stages = LoopStages(self.n, self.threaded)
        self._delta_in = np.full(self.n, np.nan)  # no handwheel program: the drivers steer

    def set(self, k: int, loop: ClosedLoop) -> None:
        """Slot ``k`` holds ``loop`` (its record as of now: call again after the loop's reset or
        after replacing it)."""
        self.loops[k] = loop
        self._stages.set(k, loop.kernel_record(), loop.mpc)
        self._delta_in[k] = np.nan

    @property
    def steps(self) -> np.ndarray:
        """Each slot's step count (a copy; 0 for an empty slot)."""
        return np.array([0 if loop is None else loop.steps for loop in self.loops], np.int64)

    def finish(self, ks: np.ndarray, cmd: np.ndarray, residual: np.ndarray,
               allocation_time_s: np.ndarray) -> tuple[ContextBlocks, np.ndarray]:
        """:meth:`ClosedLoop.finish_step` for the loops ``ks`` (int64 indices of batchable slots,
        plants advanced) with commands ``cmd`` (N, 4), residuals ``residual`` (N, 2) [N, N·m] and
        allocation times (N,) [s]. Returns the blocks of the next contexts — scalars (N, 12),
        wheel rows (N, N_CONTEXT_ROWS, 4), B_d (N, 2, 4), outcome rows (N, 2, 4) (loss power [W],
        true slip), read-only, rows outside ``ks`` undefined — and the termination codes (N,)
        (:data:`TERMINATION_CODES`; each loop's :attr:`ClosedLoop.termination_reason` follows)."""
        loops = self.loops
        for k in ks.tolist():
            program = loops[k].steering
            if program is not None:  # the program steers; the driver measures and sets the pedal
                self._delta_in[k] = program.road_wheel_rad(loops[k].plant.time_s)
        blocks = self._stages.run(ks, cmd, residual, allocation_time_s, self._delta_in, True, "LoopBatch")
        codes = np.zeros(self.n, np.int64)
        codes[ks] = self._stages.termination[ks]
        for k in ks.tolist():
            loop = loops[k]
            loop.show_context(blocks, k)
            for c in loop.criteria:
                c.update(loop)
        return blocks, codes
