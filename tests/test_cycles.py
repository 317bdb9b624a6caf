"""The drive-cycle tables (hubev_gym/data/cycles): checksums against the regulations' published
figures, and the loader's refusals (hubev_gym.maneuvers.cycle)."""

from __future__ import annotations

import hashlib
from importlib import resources

import numpy as np
import pytest

from hubev_gym.config.errors import ConfigError
from hubev_gym.maneuvers.cycle import CYCLE_FILES, load_cycle, parse_cycle, trace_outside, trace_ref

# name: (duration s, published distance m, its rounding m, sum of the tabulated speeds in the
# file's unit, max speed km/h)
# WLTC class 3b: UN GTR No. 15 Annex 1: 1800 s, 23 266 m, v_max 131.3 km/h.
# UDDS 7.45 mi, HWFET 10.26 mi, US06 8.01 mi (US EPA, "Dynamometer Drive Schedules"), rounded to 0.01 mi.
MI = 1609.344
PUBLISHED = {
    "wltc": (1800.0, 23266.0, 1.0, 83758.6, 131.3),
    "udds": (1369.0, 7.45 * MI, 0.01 * MI, 26821.4, 56.7 * 1.609344),
    "hwfet": (765.0, 10.26 * MI, 0.01 * MI, 36924.1, 59.9 * 1.609344),
    "us06": (600.0, 8.01 * MI, 0.01 * MI, 28828.7, 80.3 * 1.609344),
}
SHA256 = {
    "wltc": "df41a28261a0a118afeffbc84ce41bd578829d3e2cda5c6ccdfcc64980fce169",
    "udds": "99f33011ad85bcf23e45cf992b8709c68ce2108522a36886333b91f4a62a552a",
    "hwfet": "ae333047578fd527688ad0853187b22b93ba48135d05c5ef7fe736ca1b15142e",
    "us06": "7aa66956c27c08ec902abf8381bffd514175495c8336c251b6abad0185b035f7",
}


@pytest.mark.parametrize("name", sorted(CYCLE_FILES))
def test_cycle_checksums_durations_distances(name):
    duration, dist, rounding, speed_sum, vmax_kmh = PUBLISHED[name]
    data = (resources.files("hubev_gym") / "data" / "cycles" / CYCLE_FILES[name]).read_bytes()
    assert hashlib.sha256(data).hexdigest() == SHA256[name]
    c = load_cycle(name)
    assert c.duration_s == duration
    assert c.step_s == 1.0
    assert abs(c.distance_m - dist) <= 0.5 * rounding + 1e-6
    unit = 3.6 if name == "wltc" else 1.0 / 0.44704
    assert float(np.sum(c.speed_mps)) * unit == pytest.approx(speed_sum, abs=0.05)
    assert float(c.speed_mps.max()) * 3.6 == pytest.approx(vmax_kmh, abs=0.01)
    assert c.speed_mps[0] == 0.0 and c.speed_mps[-1] == 0.0  # each cycle starts and ends at rest


GOOD = "# a comment\ntime_s,speed_kmh\n0,0\n1,3.6\n2,7.2\n"


def test_loader_reads_units():
    c = parse_cycle(GOOD, "t.csv", "t")
    assert c.speed_mps.tolist() == pytest.approx([0.0, 1.0, 2.0])
    assert c.distance_m == pytest.approx(2.0)


@pytest.mark.parametrize(
    "text, expect",
    [
        ("time_s,speed_kmh\n0,0\n1,3.6\n3,7.2\n", "line 4: a gap"),
        ("time_s,speed_kmh\n0,0\n1,-3.6\n", "line 3: negative speed"),
        ("time_s,speed_kmh\n0,0\n1,3.6\n1,3.6\n", "line 4: time_s = 1.0 does not increase"),
        ("time_s,speed_kmh\n0,0\n1,40\n", "line 3: acceleration 11.1"),
        ("time_s,speed_kmh\n0,0\n1,nan\n", "line 3: 'nan' is not finite"),
        ("time_s,speed_kmh\n0,0\n1,x\n", "line 3: 'x' is not a number"),
        ("time_s,speed_kmh\n1,0\n2,0\n", "line 2: the table must start at time_s = 0"),
        ("time,speed\n0,0\n", "line 1: header must be"),
        ("time_s,speed_kmh\n0,0\n", "at least 2 rows"),
    ],
)
def test_loader_refuses_bad_tables_naming_the_row(text, expect):
    with pytest.raises(ConfigError, match=expect):
        parse_cycle(text, "bad.csv", "bad")


def test_trace_reference_and_wltp_band():
    trace = np.array([0.0, 2.0, 2.0, 0.0])
    assert trace_ref(0.5, trace, 1.0) == pytest.approx((1.0, 2.0))
    assert trace_ref(1.5, trace, 1.0) == pytest.approx((2.0, 0.0))
    assert trace_ref(5.0, trace, 1.0) == (0.0, 0.0)
    tol = 2.0 / 3.6
    # at t = 1.5 the trace over [0.5, 2.5] spans 1 .. 2 m/s: the band is [1 − tol, 2 + tol]
    assert not trace_outside(1.5, 1.0 - 0.9 * tol, trace, 1.0, tol, 1.0)
    assert trace_outside(1.5, 1.0 - 1.1 * tol, trace, 1.0, tol, 1.0)
    assert trace_outside(1.5, 2.0 + 1.1 * tol, trace, 1.0, tol, 1.0)
