"""The plant's sub-step against the independent stiff reference (tests/substep_study.py): the
default 1 ms meets the stated tolerances on every straight-line case; no sub-step up to 5 ms lets
a tire hand over more than its friction limit; the errors are those of a first-order scheme
(they grow with the sub-step), which is why a larger default would cost accuracy."""

from __future__ import annotations

import pytest
from substep_study import TOL, study, within


@pytest.mark.slow
def test_substep_accuracy_against_the_stiff_reference():
    rows = study((1e-3, 2e-3, 5e-3))
    for row in rows:
        print(row)
        assert row["friction_use"] <= TOL["friction_use"], row
    default = [r for r in rows if r["dt_ms"] == 1.0]
    assert len(default) == 4 and all(within(r) for r in default), default
    for case in {r["case"] for r in rows}:
        v = {r["dt_ms"]: r["v_mps"] for r in rows if r["case"] == case}
        assert v[1.0] < v[2.0] < v[5.0], (case, v)
