"""HubEV-Gym: torque-allocation benchmark for four-wheel hub-motor electric vehicles.

``import hubev_gym`` registers the Gymnasium environments (:mod:`hubev_gym.envs`); policies are
made through the policy registry (:mod:`hubev_gym.registry`).
"""

__version__ = "0.1.0"

from hubev_gym._numba import install_compile_notice as _install_compile_notice
from hubev_gym._numba import install_source_stamp as _install_source_stamp

_install_compile_notice()  # before any kernel compiles: one line on stderr when one does
_install_source_stamp()    # before any kernel is defined: its cache keyed on all project sources

from hubev_gym.envs import register_envs as _register_envs  # noqa: E402
from hubev_gym.registry import make_batched_policy, make_policy, policy_registry, register_policy  # noqa: E402

_register_envs()

__all__ = ["make_batched_policy", "make_policy", "policy_registry", "register_policy"]
