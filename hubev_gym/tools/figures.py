"""The paper's result figures (Section 5, Figs. 5-15) from closed-loop time histories.

:func:`paper_figures` takes one history per strategy (:attr:`hubev_gym.simulation.ClosedLoop.history`,
column name → 1-D array) and writes one PNG per figure:

==================  ===========================================================================
file                content (paper figure)
==================  ===========================================================================
trajectory.png      (a) Y vs X of every run, desired path dashed, lane edges / cones; (b) lateral
                    deviation from the path vs X (Figs. 5, 11)
yaw_rate.png        (a) γ of every run and the desired γ_d; (b) the error γ − γ_d (Figs. 6, 12)
sideslip.png        β [deg] against the desired β_d = 0 (Figs. 7, 13)
phase_plane.png     (a) β-β̇ trajectories with the Eq. 49-54 region, (b) κ_c(t) (Figs. 8, 14)
wheel_torques.png   one panel per run, the four wheels' torque commands (Fig. 9)
slip_ratios.png     one panel per run, the four wheels' slip ratios s_i, anti-slip activity shaded
                    (Fig. 15)
power_loss.png      (a) total motor loss power, (b) cumulative loss energy, (c) final energy,
                    (d) energy per distance driven [kJ/km]; runs that stopped early are hatched
                    (Fig. 10)
==================  ===========================================================================

Reading the figures:

- every run has its own colour, line style and marker (in the order of ``runs``), the same in
  every figure, and every wheel its own (``fl, fr, rl, rr``), so traces that coincide stay visible
  (the runs of scenario 1 track γ_d identically); markers are staggered along each line;
- γ_d (and the driver's path) are called *desired*, never "reference": ``reference`` is the name
  of the paper's policy;
- one legend per figure, under the axes (never on the data), listing only what was drawn: the
  anti-slip (ASR) shading and its legend entry appear only for wheels where anti-slip acted;
- a run that stopped before the end of the maneuver (spin-out, leaving the road, ...) is named
  "stopped at 7.8 s (spin-out)" in the legends, and its energy bars are hatched: its energy covers
  a shorter drive, which the energy per distance puts on a common footing;
- the slip ratio is *s* (the paper's symbol in Eq. 55-60: s_opt, s_on, s_off).

History columns: :data:`REQUIRED_COLUMNS`, and optionally ``kappa_c`` (the coordination
coefficient, plotted in the phase-plane figure), ``asr_active_<wheel>`` (shaded in the slip-ratio
panels), ``lateral_error_m`` (the lateral-deviation panel) and ``station_m`` (the distance along
the path: the energy per distance, and whether a run reached the end of ``path``). Matplotlib's
object API with the Agg canvas is used throughout: no pyplot, no global state, no display needed.

The figures of the scenario families (e.g. :mod:`hubev_gym.families.esc.figure`) are drawn with
the same pieces: :func:`validated_runs` (the checked runs, :class:`PlottedRun`) and the layout
helpers :func:`panels`, :func:`tag_panels`, :func:`time_axis`, :func:`zero_line`,
:func:`figure_legend`.
"""

from __future__ import annotations

import math
import os
import pathlib
import re
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from hubev_gym.control.phase_region import PhaseRegion
from hubev_gym.metrics import MAX_SLIP_NAME

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from hubev_gym.maneuvers.path import ConeLayout, Path, RoadEdges

WHEELS = ("fl", "fr", "rl", "rr")
WHEEL_COLORS = dict(zip(WHEELS, ("#1b9e77", "#d95f02", "#7570b3", "#e7298a"), strict=True))
WHEEL_LINESTYLES = dict(zip(WHEELS, ("-", "--", "-.", ":"), strict=True))
WHEEL_MARKERS = dict(zip(WHEELS, ("o", "s", "^", "D"), strict=True))
RUN_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf",
              "#7f7f7f")
# 4 line styles × 9 markers: the (line style, marker) pair repeats only after 36 runs
RUN_LINESTYLES = ("-", "--", "-.", ":")
RUN_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "h")
RUN_LINEWIDTHS = (2.6, 2.0, 1.5, 1.1)  # later runs thinner: the earlier ones show around them
DESIRED_COLOR = "black"

TORQUE_CMD = "torque_cmd_{}_nm"
SLIP = "slip_ratio_{}"
ASR = "asr_active_{}"
REQUIRED_COLUMNS = (
    "t_s", "x_m", "y_m", "yaw_rate_radps", "yaw_rate_ref_radps", "beta_rad", "beta_dot_radps",
    *(TORQUE_CMD.format(w) for w in WHEELS), *(SLIP.format(w) for w in WHEELS),
    "loss_power_w", "motor_loss_j",
)
OPTIONAL_COLUMNS = ("kappa_c", *(ASR.format(w) for w in WHEELS), "lateral_error_m", "station_m")
FIGURE_FILES = ("trajectory.png", "yaw_rate.png", "sideslip.png", "phase_plane.png",
                "wheel_torques.png", "slip_ratios.png", "power_loss.png")
DPI = 120
DEG = 180.0 / math.pi
MARKER_SPACING = 0.12  # distance between a line's markers, as a fraction of its samples
END_TOLERANCE_M = 1.0  # a run whose last station is this far short of the path's end stopped early
STOPPED_HATCH = "///"
# legend layout [inches]: width of a character and of the handle + gaps at "small" size, row height
LEGEND_CHAR_IN, LEGEND_HANDLE_IN, LEGEND_ROW_IN = 0.065, 0.8, 0.2
ZOOM_SHARE = 0.1  # runs within this share of the largest |β|, |β̇| get a zoomed phase-plane panel
REGION_VIEW_SHARE = 0.2  # the phase plane shows the whole Eq. 49 region once the data reach this share


class PlottedRun(NamedTuple):
    """One run as the figures draw it (:func:`validated_runs`): its checked history and its style."""

    label: str
    index: int  # position in ``runs``: picks colour, line style, marker and marker offset
    count: int  # number of runs (staggers the markers)
    h: dict[str, np.ndarray]  # column → 1-D float array, all of one length (SI units, as the history)
    stopped: str | None = None  # "stopped at 7.8 s (spin-out)" for a run that ended early

    @property
    def color(self) -> str:
        return RUN_COLORS[self.index % len(RUN_COLORS)]

    @property
    def legend(self) -> str:
        """The run's name in legends and panel titles, with how it ended if it stopped early."""
        return f"{self.label}: {self.stopped}" if self.stopped else self.label

    def style(self, *, lw_scale: float = 1.0, spacing: float = MARKER_SPACING) -> dict[str, Any]:
        """Keyword arguments of ``Axes.plot`` for this run's line: its colour, line style, width,
        marker (every ``spacing`` of the run's samples, staggered against the other runs'
        markers: :func:`marker_every`) and ``gid`` = ``"run:<label>"``."""
        k = self.index
        return {"color": self.color, "ls": RUN_LINESTYLES[k % len(RUN_LINESTYLES)],
                "lw": lw_scale * RUN_LINEWIDTHS[k % len(RUN_LINEWIDTHS)],
                "marker": RUN_MARKERS[k % len(RUN_MARKERS)], "ms": 5.5, "mec": "white", "mew": 0.6,
                "markevery": marker_every(len(self.h["t_s"]), spacing, (k + 0.5) / self.count),
                "label": self.legend, "gid": f"run:{self.label}"}


def marker_every(samples: int, spacing: float, phase: float) -> tuple[int, int]:
    """``markevery`` of a line of ``samples`` points: a marker every ``spacing`` of the samples
    (about 1/spacing markers per line), the first at ``phase`` of that step. By samples, not by
    the drawn length: a chattering line (a policy switching each step) is a long path on the
    page, and markers by distance would cover it solid."""
    step = max(round(samples * spacing), 1)
    return min(round(phase * step), samples - 1 if samples else 0), step


def wheel_style(wheel: str, samples: int) -> dict[str, Any]:
    """Keyword arguments of ``Axes.plot`` for one wheel's line of ``samples`` points (colour,
    line style, marker)."""
    k = WHEELS.index(wheel)
    return {"color": WHEEL_COLORS[wheel], "ls": WHEEL_LINESTYLES[wheel], "lw": 1.8 - 0.25 * k,
            "marker": WHEEL_MARKERS[wheel], "ms": 4.5, "mec": "white", "mew": 0.5,
            "markevery": marker_every(samples, MARKER_SPACING, (k + 0.5) / len(WHEELS)),
            "label": wheel.upper(), "gid": f"wheel:{wheel}"}


# ------------------------------------------------------------------------------- entry point
def paper_figures(runs: Mapping[str, Mapping[str, np.ndarray]], out_dir: str | os.PathLike, *,
                  path: Path | None = None, corridor: ConeLayout | RoadEdges | None = None,
                  phase_region: PhaseRegion | None = None, title: str = "",
                  outcomes: Mapping[str, str] | None = None,
                  fault: tuple[float, str] | None = None) -> list[pathlib.Path]:
    """Write the seven figures (see the module docstring) for ``runs`` (label → history) into
    ``out_dir`` (created if needed) and return their paths in :data:`FIGURE_FILES` order.

    ``path`` adds the desired path to the trajectory plot, ``corridor`` (a
    :class:`~hubev_gym.maneuvers.path.ConeLayout` or :class:`~hubev_gym.maneuvers.path.RoadEdges`,
    e.g. ``path.corridor``) the cones or lane edges, ``phase_region`` the Eq. 49-54 lines in the
    phase plane; ``title`` prefixes every figure title (e.g. "Scenario 1"). ``outcomes`` (label →
    termination reason, e.g. ``"completed"``, ``"spin_out"``) says which runs stopped early and
    why; a run without one counts as stopped early if its ``station_m`` ends more than
    :data:`END_TOLERANCE_M` short of ``path``'s end (the reason is then not known). ``fault``
    (time [s], label) marks a motor fault on the wheel-torque panels (docs/design.md §14).

    Raises ``ValueError`` for an empty ``runs``, a run missing a required column
    (:data:`REQUIRED_COLUMNS`) or with columns of unequal length, or an invalid ``phase_region``,
    before anything is written.
    """
    checked = validated_runs(runs, path, outcomes or {})
    if phase_region is not None:
        _check_region(phase_region)
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = (
        _trajectory(checked, path, corridor),
        _yaw_rate(checked),
        _sideslip(checked),
        _phase_plane(checked, phase_region),
        _per_wheel(checked, TORQUE_CMD, r"Torque command $T_i$ [N·m]", "Wheel torque commands",
                   marker=fault),
        _per_wheel(checked, SLIP, r"Slip ratio $s_i$ [-]", "Wheel slip ratios", shade=ASR,
                   peak=_peak_slip),
        _power_loss(checked),
    )
    written = []
    for (fig, name), file in zip(figures, FIGURE_FILES, strict=True):
        fig.suptitle(f"{title}: {name}" if title else name)
        target = out / file
        fig.savefig(target, dpi=DPI)
        written.append(target)
    return written


# -------------------------------------------------------------------------------- validation
def validated_runs(runs: Mapping[str, Mapping[str, np.ndarray]], path: Path | None = None,
                   outcomes: Mapping[str, str] | None = None) -> list[PlottedRun]:
    """``runs`` (label → history) checked and in drawing order: one :class:`PlottedRun` per run
    with the :data:`REQUIRED_COLUMNS` and whichever :data:`OPTIONAL_COLUMNS` it has, as 1-D float
    arrays of one length. ``outcomes`` (label → termination reason) and ``path`` (its end against
    a run's last ``station_m``) say which runs stopped early (:attr:`PlottedRun.stopped`).

    Raises ``ValueError`` for an empty ``runs``, a history that is not a mapping, a missing
    required column, a column that is not 1-D or of another length than ``t_s``, or no samples.
    """
    if not runs:
        raise ValueError("runs is empty: give at least one label → history")
    checked = []
    for k, (label, hist) in enumerate(runs.items()):
        if not isinstance(hist, Mapping):
            raise ValueError(f"run {label!r}: history must be a mapping column → array, "
                             f"got {type(hist).__name__}")
        h = {}
        for col in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
            if col not in hist:
                if col in REQUIRED_COLUMNS:
                    raise ValueError(f"run {label!r}: missing required column {col!r}")
                continue
            a = np.asarray(hist[col], dtype=float)
            if a.ndim != 1:
                raise ValueError(f"run {label!r}: column {col!r} must be 1-D, got shape {a.shape}")
            n = h["t_s"].size if h else a.size
            if a.size != n:
                raise ValueError(f"run {label!r}: column {col!r} has {a.size} samples, 't_s' has {n}")
            h[col] = a
        if h["t_s"].size == 0:
            raise ValueError(f"run {label!r}: no samples (column 't_s' is empty)")
        stopped = _stopped(h, (outcomes or {}).get(label), path)
        checked.append(PlottedRun(str(label), k, len(runs), h, stopped))
    return checked


def _stopped(h: dict[str, np.ndarray], outcome: str | None, path: Path | None) -> str | None:
    """"stopped at <t> s (<reason>)" for a run that ended before the maneuver did, else None:
    from its termination reason if given, else from its last station against the path's end."""
    if outcome is not None:
        if outcome == "completed":
            return None
        return f"stopped at {h['t_s'][-1]:.1f} s ({outcome.replace('_', '-')})"
    if path is not None and "station_m" in h and h["station_m"][-1] < path.length_m - END_TOLERANCE_M:
        return f"stopped at {h['t_s'][-1]:.1f} s"
    return None


def _check_region(r: PhaseRegion) -> None:
    if not all(math.isfinite(v) for v in r):
        raise ValueError(f"phase_region values must be finite, got {r}")
    if not r.half_width_radps > 0:
        raise ValueError(f"phase_region.half_width_radps must be > 0, got {r.half_width_radps}")
    if not 0.0 <= r.coordination_ratio < 1.0:
        raise ValueError(f"phase_region.coordination_ratio ξ must be in [0, 1), "
                         f"got {r.coordination_ratio}")


# ------------------------------------------------------------------------------ layout helpers
def panels(nrows: int = 1, ncols: int = 1, *, size: tuple[float, float] = (7.0, 3.2),
           sharex: bool = False, sharey: bool = False, height_ratios: list[float] | None = None,
           ) -> tuple[Figure, list[Axes]]:
    """A constrained-layout figure of nrows × ncols panels of about ``size`` inches each (Agg
    canvas); the axes in row-major order."""
    rows = nrows if height_ratios is None else sum(height_ratios) / max(height_ratios)
    fig = Figure(figsize=(size[0] * ncols, size[1] * rows + 0.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=sharex, sharey=sharey,
                        gridspec_kw=None if height_ratios is None else {"height_ratios": height_ratios})
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        ax.set_axisbelow(True)
    return fig, list(axes.flat)


def time_axis(ax: Axes, ylabel: str) -> None:
    """Label ``ax``'s x axis as time t [s] and its y axis ``ylabel``."""
    ax.set_xlabel("Time $t$ [s]")
    ax.set_ylabel(ylabel)


def figure_legend(fig: Figure, axes: list[Axes], *, extra: list[tuple[Any, str]] = ()) -> None:
    """One legend for the whole figure, under every axes (constrained layout makes room; above or
    beside them it can collide with the title): the labelled artists of ``axes`` (each label once;
    the runs first, then the rest in drawing order), then ``extra`` (handle, label) pairs, in as
    many columns as the figure's width holds."""
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    order = sorted(range(len(handles)), key=lambda i: not str(handles[i].get_gid()).startswith("run:"))
    handles, labels = [handles[i] for i in order], [labels[i] for i in order]
    for h, lab in extra:
        handles.append(h)
        labels.append(lab)
    if not handles:
        return
    longest = max(len(re.sub(r"\\[a-zA-Z]+|[${}_^]", lambda m: "x" if len(m[0]) > 1 else "", lab))
                  for lab in labels)  # characters as drawn (mathtext commands count as one)
    fit = int(fig.get_figwidth() // (LEGEND_CHAR_IN * longest + LEGEND_HANDLE_IN))
    ncols = max(1, min(len(handles), fit, 4))
    fig.set_figheight(fig.get_figheight() + LEGEND_ROW_IN * (-(-len(handles) // ncols) + 0.5))
    fig.legend(handles, labels, loc="outside lower center", ncols=ncols, fontsize="small")


def tag_panels(axes: list[Axes]) -> None:
    """Panel letters (a), (b), ... as in the paper's captions."""
    for k, ax in enumerate(axes):
        ax.set_title(f"({chr(ord('a') + k)})", loc="left", fontsize="medium")


def zero_line(ax: Axes, label: str | None = None) -> None:
    """A horizontal line at y = 0 under the data: thin grey, or the dashed desired-value line
    (:data:`DESIRED_COLOR`) with a legend entry ``label`` when one is given."""
    ax.axhline(0.0, color=DESIRED_COLOR if label else "0.5", lw=0.9 if label else 0.6,
               ls="--" if label else "-", label=label, zorder=1.5)


# ----------------------------------------------------------------------------------- figures
def _trajectory(runs: list[PlottedRun], path: Path | None, corridor) -> tuple[Figure, str]:
    with_dev = [r for r in runs if "lateral_error_m" in r.h]
    if with_dev:
        fig, (ax, axd) = panels(2, 1, size=(10.0, 3.8), sharex=True, height_ratios=[1.6, 1.0])
        tag_panels([ax, axd])
    else:
        fig, (ax,) = panels(size=(10.0, 3.8))
    if corridor is not None:
        _draw_corridor(ax, corridor)
    if path is not None:
        ax.plot(path.x, path.y, "--", color=DESIRED_COLOR, lw=1.0, label="desired path", zorder=1.5)
    for r in runs:
        ax.plot(r.h["x_m"], r.h["y_m"], **r.style())
    ax.set_ylabel("$Y$ [m] (exaggerated scale)")
    if with_dev:
        zero_line(axd)
        for r in with_dev:
            axd.plot(r.h["x_m"], r.h["lateral_error_m"], **r.style())
        axd.set_ylabel("Lateral deviation\nfrom the path [m]")
        axd.set_xlabel("$X$ [m]")
    else:
        ax.set_xlabel("$X$ [m]")
    figure_legend(fig, [ax])
    return fig, "Vehicle trajectory"


def _draw_corridor(ax: Axes, corridor) -> None:
    if hasattr(corridor, "gates"):  # ConeLayout: cone lines of the gates, cones as markers
        for k, g in enumerate(corridor.gates):
            ax.hlines((g.y_left_m, g.y_right_m), g.x_start_m, g.x_end_m, color="tab:orange",
                      lw=0.8, label="cone lines" if k == 0 else None)
        cones = corridor.positions()
        ax.plot(cones[:, 0], cones[:, 1], ls="none", marker="^", ms=6, color="tab:orange",
                mec="black", mew=0.5, label="cones")
    elif hasattr(corridor, "left_xy"):  # RoadEdges
        for k, edge in enumerate((corridor.left_xy, corridor.right_xy)):
            ax.plot(edge[:, 0], edge[:, 1], color="0.45", lw=0.9,
                    label=f"lane edges (±{corridor.half_width_m:g} m)" if k == 0 else None)
    else:
        raise TypeError(f"corridor must be a ConeLayout or RoadEdges, got {type(corridor).__name__}")


def _yaw_rate(runs: list[PlottedRun]) -> tuple[Figure, str]:
    fig, (ax, axe) = panels(2, 1, size=(7.0, 3.0), sharex=True, height_ratios=[1.5, 1.0])
    tag_panels([ax, axe])
    for r in runs:
        ax.plot(r.h["t_s"], r.h["yaw_rate_radps"], **r.style())
    if _same_desired(runs):
        longest = max(runs, key=lambda r: r.h["t_s"][-1])
        ax.plot(longest.h["t_s"], longest.h["yaw_rate_ref_radps"], "--", color=DESIRED_COLOR, lw=1.0,
                label=r"desired $\gamma_d$", zorder=2.5)
    else:  # each run's driver produced its own γ_d
        for r in runs:
            ax.plot(r.h["t_s"], r.h["yaw_rate_ref_radps"], "--", color=r.color, lw=0.9,
                    label=rf"desired $\gamma_d$ of {r.label}", zorder=2.5)
    ax.set_ylabel(r"Yaw rate $\gamma$ [rad/s]")
    zero_line(axe)
    for r in runs:
        axe.plot(r.h["t_s"], r.h["yaw_rate_radps"] - r.h["yaw_rate_ref_radps"], **r.style())
    time_axis(axe, r"Error $\gamma - \gamma_d$ [rad/s]")
    figure_legend(fig, [ax])
    return fig, "Yaw rate"


def _same_desired(runs: list[PlottedRun], rel_tol: float = 0.02) -> bool:
    """True if every run's γ_d matches the first one's (on their common time span) within
    ``rel_tol`` of its peak: then one γ_d line is drawn."""
    t0, g0 = runs[0].h["t_s"], runs[0].h["yaw_rate_ref_radps"]
    for r in runs[1:]:
        t, g = r.h["t_s"], r.h["yaw_rate_ref_radps"]
        common = t[(t >= t0[0]) & (t <= t0[-1])]
        if common.size == 0:
            return False
        scale = max(np.max(np.abs(g0)), np.max(np.abs(g)), 1e-9)
        if np.max(np.abs(np.interp(common, t, g) - np.interp(common, t0, g0))) > rel_tol * scale:
            return False
    return True


def _sideslip(runs: list[PlottedRun]) -> tuple[Figure, str]:
    fig, (ax,) = panels()
    zero_line(ax, r"desired $\beta_d = 0$")
    for r in runs:
        ax.plot(r.h["t_s"], DEG * r.h["beta_rad"], **r.style())
    time_axis(ax, r"Sideslip angle $\beta$ [deg]")
    figure_legend(fig, [ax])
    return fig, "Sideslip angle"


def _phase_plane(runs: list[PlottedRun], region: PhaseRegion | None) -> tuple[Figure, str]:
    """(a) β-β̇ of every run, (b) a zoom on the runs that stay near the origin when others go far
    (their traces would be a dot in (a)), then κ_c(t)."""
    small = _near_origin(runs)
    fig, axes = panels(1, 3 if small else 2, size=(4.6, 4.0) if small else (5.4, 4.2))
    tag_panels(axes)
    _phase_axes(axes[0], runs, region)
    if small:
        _phase_axes(axes[1], small, region, zoom=True)

    axk = axes[-1]
    with_kappa = [r for r in runs if "kappa_c" in r.h]
    for r in with_kappa:
        axk.plot(r.h["t_s"], r.h["kappa_c"], **r.style())
    axk.set_ylim(-0.05, 1.05)
    if not with_kappa:
        axk.text(0.5, 0.5, r"no run recorded $\kappa_c$", transform=axk.transAxes, ha="center",
                 va="center", color="0.4")
    time_axis(axk, r"Coordination coefficient $\kappa_c$ [-]")
    figure_legend(fig, axes)
    return fig, "Phase-plane trajectory and coordination coefficient"


def _near_origin(runs: list[PlottedRun]) -> list[PlottedRun]:
    """The runs whose |β| and |β̇| both stay below :data:`ZOOM_SHARE` of the largest run's (none if
    every run is that small)."""
    b = np.array([np.max(np.abs(r.h["beta_rad"])) for r in runs])
    bd = np.array([np.max(np.abs(r.h["beta_dot_radps"])) for r in runs])
    small = (b < ZOOM_SHARE * b.max()) & (bd < ZOOM_SHARE * bd.max())
    return [] if small.all() else [r for r, s in zip(runs, small, strict=True) if s]


def _phase_axes(ax: Axes, runs: list[PlottedRun], region: PhaseRegion | None, zoom: bool = False) -> None:
    """β-β̇ traces of ``runs`` [deg, deg/s], their start points and the Eq. 49-54 region."""
    note = _draw_region(ax, runs, region) if region is not None else ""
    for r in runs:
        b, bd = DEG * r.h["beta_rad"], DEG * r.h["beta_dot_radps"]
        ax.plot(b, bd, **r.style(lw_scale=0.8, spacing=2.0 * MARKER_SPACING))
    starts = np.array([[DEG * r.h["beta_rad"][0], DEG * r.h["beta_dot_radps"][0]] for r in runs])
    ax.plot(starts[:, 0], starts[:, 1], ls="none", marker="o", ms=7, mfc="none", mec="black", mew=1.0,
            label="start", zorder=3)
    if zoom:
        note = "zoom on " + ", ".join(r.label for r in runs) + ("\n" + note if note else "")
    if note:
        ax.set_title(note, loc="right", fontsize="small")
    ax.set_xlabel(r"Sideslip angle $\beta$ [deg]")
    ax.set_ylabel(r"Sideslip rate $\dot\beta$ [deg/s]")


def _draw_region(ax: Axes, runs: list[PlottedRun], region: PhaseRegion) -> str:
    """Eq. 49 stability lines β̇ = −K1A*(β − Δd) ± K2B* and the coordination lines at ±ξ K2B*,
    in degree units (the slope is unit-free in the scaling). The view fits the runs' data; it
    takes in the whole region only if the data reach :data:`REGION_VIEW_SHARE` of it, else lines
    outside the view get no legend entry and the returned note (for the panel's title) gives
    their offsets; "" when the whole region is in view."""
    k, hw = region.slope_per_s, DEG * region.half_width_radps
    shift, xi = DEG * region.shift_rad, region.coordination_ratio
    b = np.concatenate([DEG * r.h["beta_rad"] for r in runs])
    bd = np.concatenate([DEG * r.h["beta_dot_radps"] for r in runs])
    xr = max(1.3 * np.max(np.abs(b - shift)), 0.5)
    beta = np.linspace(shift - xr, shift + xr, 2)
    centre = -k * (beta - shift)
    y_data = max(1.3 * float(np.max(np.abs(bd))), 1e-3)
    whole = float(np.max(np.abs(bd + k * (b - shift)))) >= REGION_VIEW_SHARE * hw  # Eq. 49's |d| / d_s
    yr = max(y_data, 1.25 * hw) if whole else y_data

    def shown(lo: float, hi: float, label: str) -> str | None:
        """``label`` if the band centre + [lo, hi] crosses the view, else None."""
        return label if centre.min() + lo < yr and centre.max() + hi > -yr else None

    ax.fill_between(beta, centre - xi * hw, centre + xi * hw, color="tab:green", alpha=0.08,
                    lw=0, label=shown(-xi * hw, xi * hw, r"stable ($\kappa_c = 0$)"))
    for sign in (1.0, -1.0):
        lo, hi = sorted((sign * xi * hw, sign * hw))
        ax.fill_between(beta, centre + lo, centre + hi, color="tab:orange", alpha=0.10, lw=0,
                        label=shown(lo, hi, "coordination region") if sign > 0 else None)
        ax.plot(beta, centre + sign * hw, color="0.25", lw=1.3,
                label=shown(hw, hw, "stability boundary (Eq. 49)") if sign > 0 else None)
        ax.plot(beta, centre + sign * xi * hw, "--", color="tab:orange", lw=1.1,
                label=shown(xi * hw, xi * hw, rf"coordination boundary ($\xi$ = {xi:g})")
                if sign > 0 else None)
    ax.plot(beta, centre, ":", color="0.4", lw=0.8)
    ax.set_xlim(beta[0], beta[-1])
    ax.set_ylim(-yr, yr)
    if whole:
        return ""
    return (rf"Eq. 49 boundary at $\pm${hw:.3g} deg/s, coordination at $\pm${xi * hw:.3g} deg/s"
            "\nfrom the centre line (dotted): beyond this view")


def _per_wheel(runs: list[PlottedRun], column: str, ylabel: str, name: str, shade: str | None = None,
               peak: Callable[[PlottedRun], str] | None = None,
               marker: tuple[float, str] | None = None) -> tuple[Figure, str]:
    """One panel per run, one line per wheel (``column`` formatted with the wheel name); spans
    where the optional ``shade`` column is > 0.5 (anti-slip active) are shaded in the wheel's
    colour, with a legend entry for each wheel where that happened in some run. ``peak(run)``
    adds a note to each panel's title (the panels share the y scale); ``marker`` (time, label)
    draws a labelled vertical line on every panel (a motor fault)."""
    fig, axes = panels(len(runs), 1, size=(7.0, 2.4), sharex=True, sharey=True)
    tag_panels(axes)
    shaded: set[str] = set()
    for ax, r in zip(axes, runs, strict=True):
        t = r.h["t_s"]
        for w in WHEELS:
            ax.plot(t, r.h[column.format(w)], **wheel_style(w, len(t)))
            active = r.h.get(shade.format(w)) if shade is not None else None
            if active is not None and np.any(active > 0.5):
                ax.fill_between(t, 0, 1, where=active > 0.5, color=WHEEL_COLORS[w], alpha=0.15, lw=0,
                                transform=ax.get_xaxis_transform())
                shaded.add(w)
        ax.set_title(r.legend if peak is None else f"{r.legend} — {peak(r)}")
        ax.set_ylabel(ylabel)
        if marker is not None:
            ax.axvline(marker[0], color="black", lw=0.9, ls=(0, (4, 2)))
            ax.annotate(marker[1], (marker[0], 0.97), xycoords=("data", "axes fraction"),
                        xytext=(3, 0), textcoords="offset points", ha="left", va="top", fontsize=8)
    axes[-1].set_xlabel("Time $t$ [s]")
    extra = [(Patch(color=WHEEL_COLORS[w], alpha=0.3, lw=0), f"anti-slip active {w.upper()}")
             for w in WHEELS if w in shaded]
    figure_legend(fig, axes[:1], extra=extra)
    return fig, name


def _peak_slip(r: PlottedRun) -> str:
    """The panel's note: the ``max_slip_ratio`` metric of the run (:mod:`hubev_gym.metrics`: the
    driving slip, κ floored at 0, over wheels and time), under the tables' name."""
    peak = max(float(np.max(np.maximum(r.h[SLIP.format(w)], 0.0))) for w in WHEELS)
    return f"{MAX_SLIP_NAME} = {peak:.3f}"


def _distance_m(h: dict[str, np.ndarray]) -> float:
    """Distance driven [m]: the last station along the path if recorded, else the length of the
    (x, y) trace."""
    if "station_m" in h:
        return float(h["station_m"][-1])
    return float(np.sum(np.hypot(np.diff(h["x_m"]), np.diff(h["y_m"]))))


def _power_loss(runs: list[PlottedRun]) -> tuple[Figure, str]:
    fig, axes = panels(2, 2, size=(5.2, 3.3))
    axp, axe, axb, axd = axes
    tag_panels(axes)
    for r in runs:
        axp.plot(r.h["t_s"], 1e-3 * r.h["loss_power_w"], **r.style())
        axe.plot(r.h["t_s"], 1e-3 * r.h["motor_loss_j"], **r.style())
    stopped = [r for r in runs if r.stopped]
    if stopped:  # where the stopped runs' curves end
        axe.plot([r.h["t_s"][-1] for r in stopped], [1e-3 * r.h["motor_loss_j"][-1] for r in stopped],
                 ls="none", marker="|", ms=14, mew=2.0, color="black", label="run stopped here")
        axe.set_ymargin(0.1)  # room for the end marks
    time_axis(axp, r"Total motor loss power $P_\mathrm{loss}$ [kW]")
    time_axis(axe, r"Cumulative motor loss $E_\mathrm{loss}$ [kJ]")
    finals = np.array([1e-3 * r.h["motor_loss_j"][-1] for r in runs])
    dist = np.array([_distance_m(r.h) for r in runs])
    per_km = np.where(dist > 0, finals / np.maximum(dist, 1e-9) * 1e3, np.nan)
    _bars(axb, runs, finals, [f"{e:.2f} kJ" for e in finals], r"Final $E_\mathrm{loss}$ [kJ]")
    _bars(axd, runs, per_km, [f"{e:.0f} kJ/km\nover {d:.0f} m" for e, d in zip(per_km, dist, strict=True)],
          r"$E_\mathrm{loss}$ per distance driven [kJ/km]")
    extra = []
    if any(r.stopped for r in runs):
        extra.append((Patch(fc="white", ec="0.3", hatch=STOPPED_HATCH), "stopped early (hatched)"))
    figure_legend(fig, [axp, axe], extra=extra)
    return fig, "Motor power loss and energy loss"


def _bars(ax: Axes, runs: list[PlottedRun], values: np.ndarray, texts: list[str], ylabel: str) -> None:
    """One bar per run in its colour, labelled with ``texts``; the bars of runs that stopped early
    are hatched and say when and why they stopped."""
    x = np.arange(len(runs))
    bars = ax.bar(x, np.nan_to_num(values), color=[r.color for r in runs], edgecolor="white",
                  hatch=[STOPPED_HATCH if r.stopped else None for r in runs], lw=0.0)
    labels = [f"{t}\n" + r.stopped.replace(" (", "\n(") if r.stopped else t
              for t, r in zip(texts, runs, strict=True)]
    ax.bar_label(bars, labels, fontsize="x-small", padding=2)
    ax.set_xticks(x, [r.label for r in runs], rotation=20 if len(runs) > 2 else 0)
    ax.set_ylabel(ylabel)
    top = float(np.nanmax(values)) if np.any(np.isfinite(values)) else 0.0
    lines = max(t.count("\n") + 1 for t in labels)
    ax.set_ylim(0, (1.12 + 0.1 * lines) * max(top, 1e-9))
    ax.grid(False, axis="x")
