"""The sine-with-dwell figure ``esc_sine_with_dwell.png``: (a) handwheel angle, (b) yaw rate with
the standard's measuring times and limits, (c) κ_c, against time, one line per run.

Marked: BOS, COS, BOS + 1.07 s (lateral displacement, S5.2.3), COS + 1.00 s and COS + 1.75 s
(S5.2.1, S5.2.2); at each yaw-rate measuring time a bar in the run's colour at 35 % and 20 % of
that run's ψ̇_peak (in the second steer's direction), and a dot at its ψ̇_peak. The handwheel
angle is the applied road-wheel angle × the steering ratio (history column ``delta_rad``).
Drawn by ``hubev-report`` on a ``sine_with_dwell`` env, with the figures of :mod:`hubev_gym.tools.figures`.
"""

from __future__ import annotations

import pathlib
from collections.abc import Mapping

import numpy as np

from hubev_gym.criteria import LoopView
from hubev_gym.families.esc.criteria import YAW_RATIO_LIMIT_1_75S, YAW_RATIO_LIMIT_1S, evaluate_trace
from hubev_gym.tools.figures import (
    DEG,
    DPI,
    figure_legend,
    panels,
    tag_panels,
    time_axis,
    validated_runs,
    zero_line,
)

FILE = "esc_sine_with_dwell.png"


def esc_figure(runs: Mapping[str, Mapping[str, np.ndarray]], out_dir: str | pathlib.Path,
               loop: LoopView, *, title: str = "",
               outcomes: Mapping[str, str] | None = None) -> pathlib.Path:
    """Write :data:`FILE` for ``runs`` (label → history with ``delta_rad`` and ``ay_mps2``) of an
    episode of ``loop``, whose handwheel program (``loop.steering``) the figure draws."""
    program = loop.steering
    checked = validated_runs(runs, None, outcomes or {})
    fig, (ax_sw, ax_r, ax_k) = panels(3, 1, size=(9.0, 2.6), sharex=True)
    tag_panels([ax_sw, ax_r, ax_k])
    bos, cos = program.bos_s, program.cos_s  # the program's; each run's S7.11 instants differ by ms
    marks = ((bos, "BOS"), (cos, "COS"), (bos + 1.07, "BOS+1.07 s"), (cos + 1.0, "COS+1 s"),
             (cos + 1.75, "COS+1.75 s"))
    ratio = program.params.steering_ratio
    s2 = -program.sign
    for r in checked:
        h = runs[r.label]
        t = np.asarray(h["t_s"], float)
        style = r.style()
        ax_sw.plot(t, np.asarray(h["delta_rad"], float) * ratio * DEG, **style)
        ax_r.plot(t, r.h["yaw_rate_radps"] * DEG, **style)
        hw = np.array([program.handwheel_rad(x) for x in t])
        m = evaluate_trace(t, hw, r.h["yaw_rate_radps"], np.asarray(h["ay_mps2"], float), program)
        peak = m["esc_yaw_rate_peak_radps"]
        if peak > 0:  # on top of every line; bars side by side, one per run
            ax_r.plot([m["esc_yaw_rate_peak_time_s"]], [s2 * peak * DEG], "o", color=r.color,
                      ms=9 - 1.5 * (r.index % 3), mfc="none", mew=1.6, zorder=5)
            x0 = 0.07 * (r.index - 0.5 * (r.count - 1))
            for at, lim in ((cos + 1.0, YAW_RATIO_LIMIT_1S), (cos + 1.75, YAW_RATIO_LIMIT_1_75S)):
                ax_r.plot([at + x0 - 0.03, at + x0 + 0.03], [s2 * lim * peak * DEG] * 2, color=r.color,
                          lw=3, solid_capstyle="butt", zorder=5)
        if "kappa_c" in r.h:
            ax_k.plot(t, r.h["kappa_c"], **style)
    for ax in (ax_sw, ax_r, ax_k):
        for at, _name in marks:
            ax.axvline(at, color="0.35", lw=0.8, ls=":")
    for at, name in marks:
        ax_sw.annotate(name, (at, 1.0), xycoords=("data", "axes fraction"), rotation=90, va="top",
                       ha="right", fontsize="x-small", color="0.25")
    zero_line(ax_sw)
    zero_line(ax_r)
    ax_r.plot([], [], color="0.3", lw=3, label="35 % / 20 % of ψ̇_peak at COS+1 s / COS+1.75 s")
    ax_r.plot([], [], "o", color="0.3", mfc="none", mew=1.5,
              label="ψ̇_peak (first peak after the sign change)")
    ax_sw.set_ylabel("Handwheel angle [°]")
    ax_r.set_ylabel("Yaw rate [°/s]")
    time_axis(ax_k, r"$\kappa_c$ [-]")
    ax_k.set_ylim(-0.05, 1.05)
    if not any("kappa_c" in r.h for r in checked):
        ax_k.text(0.5, 0.5, "no run records κ_c", transform=ax_k.transAxes, ha="center", va="center")
    figure_legend(fig, [ax_sw, ax_r, ax_k])
    name = (f"Sine with dwell, {program.params.direction} first, "
            f"{program.params.amplitude_factor:.2f} A = {program.amplitude_rad * DEG:.1f}°")
    fig.suptitle(f"{title}: {name}" if title else name)
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    target = out / FILE
    fig.savefig(target, dpi=DPI)
    return target
