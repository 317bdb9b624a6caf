"""``hubev-sim``: run one closed-loop episode of a scenario with a named allocation.

    hubev-sim --scenario dlc_low_mu --allocation uniform [--no-mpc] [--out DIR]

The allocation is any registered torque policy (:mod:`hubev_gym.registry`: ``uniform``,
``reference``, ... and what plugins add), run on the bare closed loop without an env.

Prints the episode metrics (:mod:`hubev_gym.metrics`) and writes ``DIR/history.csv`` (one row per
control step) and ``DIR/metrics.json``.
"""

from __future__ import annotations

import math

from hubev_gym.config import ConfigError
from hubev_gym.policy import is_torque_policy
from hubev_gym.registry import policy_names, policy_registry


def allocation_names() -> tuple[str, ...]:
    """Registered policies that run on a bare closed loop (their class has ``allocate``)."""
    out = []
    for name in policy_names():
        try:
            factory = policy_registry[name].load()
        except ConfigError:
            continue
        if not isinstance(factory, type) or is_torque_policy(factory):
            out.append(name)
    return tuple(out)


def format_metrics(metrics: dict) -> str:
    width = max(len(k) for k in metrics)
    lines = []
    for k, v in metrics.items():
        text = f"{v:.4g}" if isinstance(v, float) and math.isfinite(v) else str(v)
        lines.append(f"{k:<{width}}  {text}")
    return "\n".join(lines)
