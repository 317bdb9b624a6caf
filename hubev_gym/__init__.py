"""HubEV-Gym: torque-allocation benchmark for four-wheel hub-motor electric vehicles.

``import hubev_gym`` registers the Gymnasium environments (:mod:`hubev_gym.envs`, by entry-point
strings: nothing else is imported and no config file is read until an id is made); policies are
made through the policy registry (:mod:`hubev_gym.registry`). The public names below and every
submodule are imported at their first use.
"""

__version__ = "0.1.0"

from hubev_gym._startup import one_line_interrupts as _one_line_interrupts

_one_line_interrupts()  # first: Ctrl-C while the rest imports (for a hubev-* command only)

from hubev_gym._lazy import lazy_getattr, when_imported  # noqa: E402
from hubev_gym.envs.specs import register_envs as _register_envs  # noqa: E402


def _numba_hooks() -> None:
    """Once numba is imported, before any kernel of this project is defined: :mod:`hubev_gym._numba`,
    whose import installs the compile notice (one line on stderr when a kernel compiles) and keys
    every cached kernel on all project sources."""
    import hubev_gym._numba  # noqa: F401


when_imported("numba", _numba_hooks)
_register_envs()

__all__ = ["make_batched_policy", "make_policy", "policy_registry", "register_policy"]
__getattr__ = lazy_getattr(__name__, dict.fromkeys(__all__, "hubev_gym.registry"))
