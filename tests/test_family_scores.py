"""The graded scores of the families (``<prefix>score``, ``<prefix>margin_*``): declared with their
direction, positive exactly when the family's pass criterion holds, and ranking passing runs."""

from __future__ import annotations

import math

import pytest

import hubev_gym  # noqa: F401  (registers the envs)
from hubev_gym.criteria import families, family_score, score_directions


def test_every_graded_metric_is_a_criteria_metric_with_a_direction():
    directions = score_directions()
    for f in families():
        if f.criteria is None:
            continue
        names = set(f.criteria.names)
        own = {k: v for k, v in directions.items() if k.startswith(f.prefix)}
        assert set(own) <= names, f.name
        assert all(v in ("higher", "lower") for v in own.values())
    for name in ("sine_with_dwell", "near_limit", "split_mu_launch"):
        assert family_score(name) in directions, name
    assert family_score("path_following") is None


@pytest.mark.slow
def test_near_limit_margins_are_the_runs_extremes_and_the_score_follows_the_pass():
    """Lane margin = 0.85 m − max |e|, sideslip margin = 15° − max |β| (the run's own episode
    metrics); the score is > 0 on a completed, in-lane run and < 0 on a run that left the lane."""
    from hubev_gym.families.near_limit import near_limit_env_id
    from hubev_gym.tools.evaluation import evaluate

    for demand, passes in ((1.0, True), (1.4, False)):
        m = evaluate(near_limit_env_id(demand), "uniform", 1, 0, record=False)[0]["episodes"][0]
        assert m["near_limit_margin_lane_m"] == pytest.approx(0.85 - m["max_lateral_deviation_m"], abs=1e-12)
        beta = m["max_abs_sideslip_deg"]
        assert m["near_limit_margin_sideslip_deg"] == pytest.approx(15.0 - beta, abs=1e-9)
        assert m["near_limit_pass"] is passes and (m["near_limit_score"] > 0) is passes
        assert math.isfinite(m["near_limit_score"])


def test_limit_search_brackets_a_known_threshold():
    """Bisection through the seam: a policy that passes up to 4.3 × A is bracketed within the
    resolution; one that fails the mildest value or passes the harshest is reported so."""
    from hubev_gym.cli.limits import SEVERITIES, find_limit

    calls = []

    def passes(policy, sev, value):
        calls.append(value)
        return value <= {"a": 4.3, "b": 0.0, "c": 99.0}[policy]

    r = find_limit("a", "esc_amplitude", passes=passes)
    assert r["largest_passed"] <= 4.3 < r["smallest_failed"]
    assert r["resolution"] == SEVERITIES["esc_amplitude"].resolution
    assert r["smallest_failed"] - r["largest_passed"] <= r["resolution"]
    assert r["runs"] == len(calls)
    assert find_limit("b", "esc_amplitude", passes=passes)["largest_passed"] is None
    top = find_limit("c", "near_limit", passes=passes)
    assert top["largest_passed"] == SEVERITIES["near_limit"].high and top["smallest_failed"] is None


def test_limits_command_refuses_a_bad_seed_count_in_one_line(capsys):
    from hubev_gym.cli.limits import main

    code = main(["table", "--seeds", "1"])
    err = capsys.readouterr().err
    assert code != 0 and "--seeds 1: must be 2 .. 10" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
