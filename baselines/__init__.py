"""Model-based allocation policies on hubev_gym: the paper's reference lower layer (allocation QP,
phase-plane weight, anti-slip) and the uniform / stability-only / no-control baselines.

Importing the package registers them (:mod:`baselines.registration`); ``make_policy`` is the
registry's (:func:`hubev_gym.registry.make_policy`).
"""

from baselines.registration import register as _register
from hubev_gym.registry import make_policy, policy_registry

_register()

__all__ = ["make_policy", "policy_registry"]
