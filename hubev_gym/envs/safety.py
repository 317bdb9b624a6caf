"""The env's ``safety_layer`` stage: the reference's anti-slip (Eq. 55-60,
:class:`~hubev_gym.control.anti_slip.AntiSlip`) after the action's torques, and the count of the
steps on which it reduced a wheel's torque (the episode metric ``safety_layer_active_fraction``)."""

from __future__ import annotations

from hubev_gym.config import AntiSlipParams
from hubev_gym.control.anti_slip import AntiSlip


class SafetyLayer:
    """An anti-slip stage and its per-episode counts; :meth:`count` once per control step."""

    def __init__(self, params: AntiSlipParams, control_dt_s: float):
        self.asr = AntiSlip(params, control_dt_s)
        self.steps = 0
        """Control steps the layer ran this episode."""
        self.acted_steps = 0
        """Of those, the steps on which it reduced a wheel's torque."""
        self._args: tuple = ()

    def kernel_args(self) -> tuple:
        """The stage's arguments of :func:`~hubev_gym.envs.batch_actions.safety_and_signal`: on,
        the ASR state arrays (:meth:`AntiSlip.kernel_state
        <hubev_gym.control.anti_slip.AntiSlip.kernel_state>`) and gains."""
        if not self._args or self._args[1] is not self.asr.active:  # the state moved (a batch's rows)
            self._args = (True, *self.asr.kernel_state(), *self.asr.kernel_constants())
        return self._args

    def reset(self) -> None:
        """Start of an episode: the stage's state and the counts."""
        self.asr.reset()
        self.steps = self.acted_steps = 0

    def count(self, acted: bool) -> None:
        """One control step ran the layer; ``acted``: it reduced a wheel's torque."""
        self.steps += 1
        self.acted_steps += bool(acted)

    @property
    def active_fraction(self) -> float:
        """Steps on which the layer acted over the steps it ran (0 before any)."""
        return self.acted_steps / max(self.steps, 1)
