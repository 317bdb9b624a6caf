"""The paper's family: follow the path; no criteria beyond the episode metrics of
:mod:`hubev_gym.metrics` (the default ``family`` of a scenario)."""

from __future__ import annotations

from hubev_gym.criteria import Family, register_family

PATH_FOLLOWING = register_family(Family(
    name="path_following", module=__name__,
    doc="follow the path (the paper's scenarios, the ISO lane change, the training distribution)"))
