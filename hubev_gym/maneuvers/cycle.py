"""Standard drive cycles: the speed tables as package data, their loader and the trace kernel.

Shipped tables (``hubev_gym/data/cycles/*.csv``; each file's header comment names its source
and licence; tests/test_cycles.py checks duration, distance and the sum of the tabulated speeds):

========  ===================================================  ========  =========
name      regulation                                           duration  distance
========  ===================================================  ========  =========
wltc      WLTC class 3b, UN GTR No. 15 Annex 1                 1800 s    23.266 km
udds      US EPA UDDS (FTP-72), 40 CFR 86 App. I               1369 s    11.99 km
hwfet     US EPA HWFET, 40 CFR 600 App. I                      765 s     16.51 km
us06      US EPA US06, 40 CFR 86 App. I (596 s driven + idle)  600 s     12.89 km
========  ===================================================  ========  =========

A table is ``time_s`` and one speed column, ``speed_kmh``, ``speed_mph`` or ``speed_mps``, with
``#`` comment lines before the header. :func:`load_cycle` refuses, with a
:class:`~hubev_gym.config.errors.ConfigError` naming the file and the line: a missing or
unknown column, a value that is not a finite number, a time that does not start at 0, a time
that does not increase, a gap (a step other than the table's first step), a negative speed and
an acceleration |Δv/Δt| above :data:`MAX_CYCLE_ACCEL_MPS2`.

The trace the driver follows (:func:`trace_ref`): v_ref(t) linear between the tabulated points,
a_ref(t) the slope of the segment t lies in (the feed-forward of the speed PI,
:mod:`hubev_gym.maneuvers.driver`); past the last point the last speed and a_ref = 0. The WLTP
tolerance (UN GTR No. 15 Annex 6, 2.6.8.3: ±2 km/h within ±1 s) is :func:`trace_violation`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numba
import numpy as np

from hubev_gym.config.errors import ConfigError
from hubev_gym.maneuvers.speed import SpeedProfileConstants

CYCLE_FILES = {"wltc": "wltc_class3b.csv", "udds": "udds.csv", "hwfet": "hwfet.csv", "us06": "us06.csv"}
"""The shipped cycles by name (files in ``hubev_gym/data/cycles``)."""
SPEED_UNITS = {"speed_kmh": 1.0 / 3.6, "speed_mph": 0.44704, "speed_mps": 1.0}
"""The speed column a table may carry and its factor to m/s (1 mph = 0.44704 m/s exactly)."""
MAX_CYCLE_ACCEL_MPS2 = 10.0
"""|Δv/Δt| above this (about 1 g) is refused: no regulatory cycle comes near (US06: 3.8 m/s²)."""
MAX_CYCLE_ROWS = 100_000
"""Longest table read (the shipped ones have at most 1801 rows)."""
WLTP_SPEED_TOLERANCE_MPS = 2.0 / 3.6
"""UN GTR No. 15 Annex 6, 2.6.8.3: the speed band ±2 km/h ..."""
WLTP_TIME_TOLERANCE_S = 1.0
"""... around the trace shifted by up to ±1 s."""


@dataclass(frozen=True)
class DriveCycle:
    """A speed table: ``time_s`` (0, dt, 2 dt, ...) and ``speed_mps`` (≥ 0), float64 arrays."""

    name: str
    time_s: np.ndarray
    speed_mps: np.ndarray

    @property
    def step_s(self) -> float:
        return float(self.time_s[1] - self.time_s[0])

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])

    @property
    def distance_m(self) -> float:
        """∫ v dt of the linear trace (the trapezoid rule is exact for it) [m]."""
        v = self.speed_mps
        return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(self.time_s)))

    def window(self, start_s: float, length_s: float) -> tuple[np.ndarray, float]:
        """The trace from the table point at or before ``start_s`` for ``length_s``: (speeds at
        the table's step from that point, the window's start time [s])."""
        dt = self.step_s
        i0 = int(math.floor(start_s / dt + 1e-9))
        i1 = min(len(self.speed_mps) - 1, i0 + int(math.ceil(length_s / dt - 1e-9)))
        return np.ascontiguousarray(self.speed_mps[i0 : i1 + 1]), i0 * dt


def _number(text: str, where: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ConfigError(f"{where}: {text.strip()!r} is not a number") from None
    if not math.isfinite(x):
        raise ConfigError(f"{where}: {text.strip()!r} is not finite")
    return x


def _header(lines: list[str], label: str) -> tuple[int, float]:
    """(index of the header line, the speed column's factor to m/s)."""
    for n, line in enumerate(lines):
        if line.strip() and not line.lstrip().startswith("#"):
            cols = [c.strip() for c in line.lstrip("\ufeff").split(",")]
            if len(cols) != 2 or cols[0] != "time_s" or cols[1] not in SPEED_UNITS:
                raise ConfigError(
                    f"{label} line {n + 1}: header must be 'time_s,<speed column>' with "
                    f"the speed column one of {', '.join(SPEED_UNITS)}; got {line.strip()!r}"
                )
            return n, SPEED_UNITS[cols[1]]
    raise ConfigError(f"{label}: no header line 'time_s,<speed column>'")


def _check_row(t: float, v: float, prev: tuple[float, float] | None, step: float | None, where: str) -> None:
    if v < 0.0:
        raise ConfigError(f"{where}: negative speed {v}")
    if prev is None:
        if t != 0.0:
            raise ConfigError(f"{where}: the table must start at time_s = 0, got {t}")
        return
    dt = t - prev[0]
    if not dt > 0.0:
        raise ConfigError(f"{where}: time_s = {t} does not increase (previous {prev[0]})")
    if step is not None and abs(dt - step) > 1e-9 * max(step, 1.0):
        raise ConfigError(f"{where}: a gap: time step {dt:g} s where the table steps {step:g} s")
    accel = (v - prev[1]) / dt
    if abs(accel) > MAX_CYCLE_ACCEL_MPS2:
        raise ConfigError(f"{where}: acceleration {accel:.3g} m/s² beyond ±{MAX_CYCLE_ACCEL_MPS2:g} m/s²")


def parse_cycle(text: str, label: str, name: str) -> DriveCycle:
    """A :class:`DriveCycle` from a table's text (``label`` names it in errors)."""
    lines = text.splitlines()
    head, factor = _header(lines, label)
    t_list: list[float] = []
    v_list: list[float] = []
    prev = None
    step = None
    for n in range(head + 1, len(lines)):
        line = lines[n]
        if not line.strip():
            continue
        where = f"{label} line {n + 1}"
        cols = line.split(",")
        if len(cols) != 2:
            raise ConfigError(f"{where}: expected 2 columns (time_s, speed), got {len(cols)}")
        t, v = _number(cols[0], where), _number(cols[1], where) * factor
        _check_row(t, v, prev, step, where)
        if prev is not None and step is None:
            step = t - prev[0]
        prev = (t, v)
        t_list.append(t)
        v_list.append(v)
        if len(t_list) > MAX_CYCLE_ROWS:
            raise ConfigError(f"{label}: more than {MAX_CYCLE_ROWS} rows")
    if len(t_list) < 2:
        raise ConfigError(f"{label}: a cycle needs at least 2 rows, got {len(t_list)}")
    return DriveCycle(name, np.array(t_list), np.array(v_list))


def load_cycle(name_or_path: str) -> DriveCycle:
    """A shipped cycle by name (:data:`CYCLE_FILES`) or a table file by path."""
    if name_or_path in CYCLE_FILES:
        ref = resources.files("hubev_gym") / "data" / "cycles" / CYCLE_FILES[name_or_path]
        return parse_cycle(ref.read_text(encoding="utf-8"), f"cycle {name_or_path}", name_or_path)
    path = Path(name_or_path)
    if path.suffix != ".csv":
        raise ConfigError(
            f"cycle {name_or_path!r}: not a shipped cycle ({', '.join(CYCLE_FILES)}) nor a .csv file"
        )
    try:
        if path.stat().st_size > 8 * MAX_CYCLE_ROWS * 4:
            raise ConfigError(f"{path}: larger than a cycle table may be")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return parse_cycle(text, str(path), path.stem)


@numba.njit(cache=True, inline="always")
def trace_ref(t_s: float, trace: np.ndarray, step_s: float) -> tuple[float, float]:
    """(v_ref, a_ref) of the speed table ``trace`` (speeds at 0, step_s, 2 step_s, ...) at time
    ``t_s`` from the trace's start: linear between points, a_ref the segment's slope; before
    the start the first speed, past the end the last, both with a_ref = 0."""
    n = trace.shape[0]
    if t_s <= 0.0:
        return trace[0], 0.0
    u = t_s / step_s
    i = int(math.floor(u))
    if i >= n - 1:
        return trace[n - 1], 0.0
    slope = (trace[i + 1] - trace[i]) / step_s
    return trace[i] + slope * (t_s - i * step_s), slope


@numba.njit(cache=True)
def trace_outside(
    t_s: float, v_mps: float, trace: np.ndarray, step_s: float, speed_tol_mps: float, time_tol_s: float
) -> bool:
    """Whether speed ``v_mps`` at ``t_s`` lies outside the WLTP band: below the trace's minimum
    − ``speed_tol_mps`` or above its maximum + ``speed_tol_mps`` over [t − time_tol_s,
    t + time_tol_s] (the linear trace's extremes there: the interval's ends and the table points
    inside)."""
    lo = trace_ref(t_s - time_tol_s, trace, step_s)[0]
    hi = lo
    b = trace_ref(t_s + time_tol_s, trace, step_s)[0]
    lo, hi = min(lo, b), max(hi, b)
    n = trace.shape[0]
    i0 = max(0, int(math.ceil((t_s - time_tol_s) / step_s)))
    i1 = min(n - 1, int(math.floor((t_s + time_tol_s) / step_s)))
    for i in range(i0, i1 + 1):
        lo = min(lo, trace[i])
        hi = max(hi, trace[i])
    return v_mps < lo - speed_tol_mps or v_mps > hi + speed_tol_mps


class CycleTrace:
    """A drive cycle's trace as the driver's speed profile (what
    :class:`~hubev_gym.maneuvers.driver.Driver` and the closed loop read of a
    :class:`~hubev_gym.maneuvers.speed.SpeedProfile`): the whole cycle, or a window of
    ``length_s`` from the table point at or before ``start_s`` (time 0 of the episode is the
    window's start)."""

    def __init__(self, cycle: DriveCycle, start_s: float = 0.0, length_s: float | None = None):
        if length_s is None:
            speeds, start = np.array(cycle.speed_mps, dtype=float), 0.0
        else:
            speeds, start = cycle.window(start_s, length_s)
        self.cycle = cycle
        self.start_s = float(start)
        """Where the trace starts in the cycle [s]."""
        self.trace_mps = np.ascontiguousarray(speeds, dtype=float)
        self.trace_step_s = cycle.step_s
        self.duration_s = (self.trace_mps.shape[0] - 1) * self.trace_step_s
        v0 = float(self.trace_mps[0])
        self.constants = SpeedProfileConstants(v0, v0, 0.0, 0.0, 0.0, 0.0)
        """A hold at the trace's first speed (the driver reads the trace itself)."""

    @property
    def max_speed_mps(self) -> float:
        return float(self.trace_mps.max())

    @property
    def distance_m(self) -> float:
        v = self.trace_mps
        return float(np.sum(0.5 * (v[1:] + v[:-1]))) * self.trace_step_s

    def v_ref(self, t_s: float) -> float:
        return trace_ref(t_s, self.trace_mps, self.trace_step_s)[0]

    def a_ref(self, t_s: float) -> float:
        return trace_ref(t_s, self.trace_mps, self.trace_step_s)[1]
