"""Paper-style figures for any env id and any set of policies: the ``hubev-report`` command.

    hubev-report --env HubEV-DLC-LowMu-v0 --policies reference mpc_uniform \\
        agents/pretrained/bc_oracle_pattern/seed0/model.zip --seed 0 --out runs/report

One episode per policy from ``reset(seed)`` (:func:`hubev_gym.tools.evaluation.evaluate`, the code path
of ``hubev-eval``; labels: :func:`hubev_gym.tools.leaderboard.display_names` with ``-`` for ``_``), then
the seven figures of :mod:`hubev_gym.tools.figures` (the ones ``hubev-paper`` draws): trajectory with
the lane edges or cones and the lateral deviation, yaw rate against the desired γ_d with the error
γ − γ_d, sideslip, β–β̇ phase plane with the Eq. 49-54 region and κ_c, wheel torques, slip ratios
(anti-slip activity shaded) and motor loss power with cumulative energy and energy per distance;
runs that stopped early are marked with their stop time and termination reason; on a
``sine_with_dwell`` env also ``esc_sine_with_dwell.png`` (a family's own figure,
:attr:`hubev_gym.criteria.Family.figure`). Also writes
``metrics.json`` and one history CSV per policy. On ``HubEV-Random-v0`` the seed picks the drawn
scenario (the same for every policy).

A model path is loaded without unpickling anything (:mod:`agents.model_files`); one that needs
unpickling is refused unless ``--trust-pickle`` (``trust_pickle=True``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from hubev_gym.control.phase_region import phase_region
from hubev_gym.criteria import family_figure
from hubev_gym.simulation import write_columns_csv
from hubev_gym.tools.evaluation import (
    evaluate,
    make_env,
    require_hubev_env,
)
from hubev_gym.tools.leaderboard import display_names
from hubev_gym.tools.outputs import OutputSet, check_output_dir

REPORT_FILES = ("metrics.json", "history_*.csv", "trajectory.png", "yaw_rate.png", "sideslip.png",
                "phase_plane.png", "wheel_torques.png", "slip_ratios.png", "power_loss.png", "esc_*.png")
"""What ``hubev-report --out`` writes (glob patterns): ``--overwrite`` replaces all of them."""


def scenario_figures(env_id: str, runs: Mapping[str, Mapping[str, np.ndarray]], out: str | Path, *,
                     seed: int = 0, env_kwargs: dict | None = None, title: str | None = None,
                     outcomes: Mapping[str, str] | None = None) -> list[Path]:
    """The seven PNGs for ``runs`` (label → history) on ``env_id`` reset with ``seed``: the path,
    corridor and the Eq. 49 region at the road's μ (δ_f = 0) come from that env. ``outcomes``
    (label → termination reason) names why a run stopped early in the figures; without it a run
    that ends short of the path's end is marked "stopped at <t> s" with no reason."""
    from hubev_gym.tools.figures import paper_figures

    env = make_env(env_id, **(env_kwargs or {}))
    env.reset(seed=seed)
    base = env.unwrapped
    region = phase_region(base.setup.controller.phase_plane, base.setup.scenario.road.mu)
    title = title or f"{env_id} ({base.setup.scenario.name})"
    f = base.setup.scenario.fault
    fault = None
    if f.mode != "none":
        late = f", announced +{f.detection_delay_s:g} s" if f.detection_delay_s else ""
        fault = (f.time_s, f"{f.wheel.upper()} {f.mode} at {f.time_s:g} s{late}")
    paths = paper_figures(runs, out, path=base.path, corridor=base.path.corridor,
                          phase_region=region, title=title, outcomes=outcomes, fault=fault)
    own_figure = family_figure(base.setup.scenario.family)
    if own_figure is not None:
        paths.append(own_figure(runs, out, base.loop, title=title, outcomes=outcomes))
    env.close()
    return paths


def report(env_id: str, policies: list[str], out: str | Path, seed: int = 0,
           env_kwargs: dict | None = None, overwrite: bool = True, command: str | None = None,
           trust_pickle: bool = False) -> list[Path]:
    """Run every policy for one episode and write the figures, ``metrics.json`` and the CSVs into
    ``out`` as one set (:class:`~hubev_gym.tools.outputs.OutputSet`). ``out`` is checked before the
    first episode (:func:`~hubev_gym.tools.outputs.check_output_dir`; a non-empty ``out`` only with
    ``overwrite``); ``trust_pickle``: see :func:`hubev_gym.tools.evaluation.evaluate`. Returns the
    figures' paths."""
    if not policies:
        raise ValueError("need at least one policy")
    require_hubev_env(env_id)
    out = Path(out)
    check_output_dir(out, overwrite=overwrite)
    runs, metrics, outcomes = {}, {}, {}
    names = display_names(policies)
    for policy in policies:
        label = names[policy].replace("_", "-")
        if label in runs:
            raise ValueError(f"two policies share the label {label!r}: give distinct names or paths")
        _, episodes = evaluate(env_id, policy, 1, seed, env_kwargs, record=True, trust_pickle=trust_pickle)
        runs[label] = episodes[0].history
        metrics[label] = {k: v for k, v in episodes[0].as_dict().items()}
        outcomes[label] = episodes[0].metrics["termination_reason"]
    with OutputSet(out, command=command, replaces=REPORT_FILES) as staged:
        figures = scenario_figures(env_id, runs, staged.dir, seed=seed, env_kwargs=env_kwargs,
                                   outcomes=outcomes)
        (staged.dir / "metrics.json").write_text(json.dumps({"env_id": env_id, "seed": seed,
                                                             "metrics": metrics}, indent=2, default=float))
        for label, history in runs.items():
            write_columns_csv(history, staged.dir / f"history_{label.replace('/', '_')}.csv")
        staged.commit()
    return [out / p.name for p in figures]
