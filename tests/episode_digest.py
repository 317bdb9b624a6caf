"""Episode metrics of the model-based policies and every shipped agent on both paper scenarios, of
the reference and one agent on every other registered id, printed as JSON with every float in
``repr`` (all 17 significant digits): the subprocess that ``test_reproducible.py`` runs under
different BLAS kernels, thread counts and instruction sets, and compares for equality.

    python tests/episode_digest.py [--quick]

``--quick``: one shipped agent (``bc_oracle_pattern/seed0``, the one whose episode turned on the
last bit of a BLAS product) and the reference only.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

KEYS = ("motor_loss_kj", "battery_energy_kj", "max_abs_yaw_rate_error", "max_abs_sideslip_deg",
        "max_slip_ratio", "max_lateral_deviation_m", "duration_s", "return")
PAPER_ENVS = ("HubEV-DLC-HighMu-v0", "HubEV-DLC-LowMu-v0")
MODEL_BASED = ("reference", "exact_loss", "stability_only", "uniform", "no_control")
HELD_OUT = ("HubEV-Random-v0", 100_000, 2)   # env id, first seed, episodes


def digest(quick: bool) -> dict:
    import gymnasium as gym

    from agents import pretrained_dir
    from hubev_gym.registry import make_policy
    from hubev_gym.tools.evaluation import evaluate, policy_env_kwargs

    models = sorted(pretrained_dir().glob("*/seed*/model.zip"))
    if quick:
        models = [m for m in models if m.parent.parent.name == "bc_oracle_pattern"][:1]
    policies = [*(MODEL_BASED[:1] if quick else MODEL_BASED), *map(str, models)]
    runs = [(p, e, 0, 1, {}) for p in policies for e in PAPER_ENVS]
    runs += [(p, *HELD_OUT, {}) for p in (policies[0], policies[-1])]
    if not quick:
        from hubev_gym.envs import ENV_SCENARIOS

        others = [e for e in ENV_SCENARIOS if e not in (*PAPER_ENVS, HELD_OUT[0])]
        model_kwargs = {"fault_features": False}   # a model trained without the fault features
        runs += [(p, e, 0, 1, model_kwargs if p.endswith(".zip") and "Fault" in e else {})
                 for e in others for p in (policies[0], policies[-1])]
    out: dict = {"inference": {}}
    for model in models:
        env = gym.make(PAPER_ENVS[0], **policy_env_kwargs(str(model)))
        out["inference"][str(model.relative_to(pretrained_dir()))] = make_policy(str(model), env).inference
    for policy, env_id, seed, n, kwargs in runs:
        summary, _ = evaluate(env_id, policy, n, seed, env_kwargs=kwargs, record=False)
        name = policy if policy in MODEL_BASED else str(Path(policy).relative_to(pretrained_dir()))
        out[f"{name} {env_id} {seed}"] = [{k: repr(float(ep[k])) for k in KEYS} for ep in summary["episodes"]]
    return out


if __name__ == "__main__":
    print(json.dumps(digest("--quick" in sys.argv[1:]), indent=0, sort_keys=True))
