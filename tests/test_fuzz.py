"""The fault campaign (``hubev-fuzz``, :mod:`hubev_gym.tools.fuzz`) at a small budget.

One run of ``--steps 2000 --configs 60 --determinism 8 --seed 0`` (module fixture, ~15-25 s on two
cores) and then:

- every category is tried (the budget reaches each of them);
- no failure of a *new* kind appears: the kinds the run finds today are listed in ``KNOWN``, each
  with the branch whose work removes it; anything else failing is a regression;
- each known kind has its own ``xfail(strict=True)`` test, so it turns into an XPASS (a failure
  of the suite) the day the fix lands: then delete its line from ``KNOWN``;
- the categories without a known failure must pass outright (asserted per category).

The campaign is deterministic for a given seed (hypothesis ``@seed`` for the action programs, with
hypothesis's constants from loaded local modules switched off, so the draws do not depend on which
tests ran before; a fixed sweep program per (id, mode) that reaches every bad dtype and shape; a
seeded generator for the configs), so the set of kinds found is stable.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hubev_gym.cli import fuzz as fuzz_cli
from hubev_gym.tools import fuzz

KNOWN: dict[tuple[str, str], str] = {}
"""(category, failure kind) → the work that removes it: kinds the small run finds and that are
accepted for now. Empty: the eleven kinds found before the issue-15 hardening landed are fixed."""


@pytest.fixture(scope="module")
def report():
    return fuzz.run_campaign(steps=2000, configs=60, seed=0, determinism=8, config_steps=20,
                             timeout=120.0, workers=2)  # generous: a loaded CI machine is no hang


def _kinds(report) -> set[tuple[str, str]]:
    return {tuple(key.split(": ", 1)) for key in report["kinds"]}


def test_every_category_is_tried(report):
    untried = [c for c in fuzz.CATEGORIES if report["tried"].get(c, 0) == 0]
    assert not untried, f"the small budget never reaches {untried}"
    assert sum(report["tried"].get(c, 0) for c in fuzz.ACTION_CATEGORIES) >= 2000


def test_no_new_kind_of_failure(report):
    new = sorted(_kinds(report) - set(KNOWN))
    shown = [f for f in report["failures"] if (f["category"], f["kind"]) in set(new)][:5]
    assert not new, "new failures:\n" + "\n".join(
        f"[{f['category']}] {f['kind']}: {f['detail']}\n  reproduce: {f['repro']}" for f in shown)


@pytest.mark.parametrize("category", [c for c in fuzz.CATEGORIES if not any(k[0] == c for k in KNOWN)])
def test_category_passes(report, category):
    assert report["failed"].get(category, 0) == 0, [
        f for f in report["failures"] if f["category"] == category][:3]


if KNOWN:  # an accepted failure turns into an XPASS (a failure of the suite) the day it is fixed
    @pytest.mark.parametrize("known", [pytest.param(k, id=f"{k[0]}:{k[1]}",
                                                    marks=pytest.mark.xfail(strict=True, reason=reason))
                                       for k, reason in KNOWN.items()])
    def test_known_failure_is_fixed(report, known):
        assert known not in _kinds(report), [
            f for f in report["failures"] if (f["category"], f["kind"]) == known][:2]


# --------------------------------------------------------------------- the machinery itself
def test_a_hang_is_killed_and_reported():
    results = {}
    fuzz.Pool(1).run([("selftest_sleep", {"seconds": 60}, 1.0), ("selftest_sleep", {"seconds": 0}, 10.0)],
                     lambda i, r: results.__setitem__(i, r))
    assert results[0] == {"hang": 1.0}
    assert results[1] == {"slept": 0}  # a fresh worker took the next task


def test_a_dead_worker_is_reported():
    results = {}
    fuzz.Pool(1).run([("selftest_exit", {}, 10.0)], lambda i, r: results.__setitem__(i, r))
    assert "died" in results[0]


def test_the_fingerprint_sees_a_step_and_not_a_refused_action():
    import gymnasium as gym

    env = gym.make("HubEV-DLC-LowMu-v0")
    env.reset(seed=1)
    before = fuzz.state_fingerprint(env)
    with pytest.raises(ValueError):
        env.step(np.array([np.nan, 0.0, 0.0, 0.0]))
    assert fuzz.state_fingerprint(env) == before
    env.step(np.zeros(4, np.float32))
    assert fuzz.state_fingerprint(env) != before


def test_config_values_follow_the_metadata():
    leaves = fuzz.config_leaves()
    plant_dt = next(lf for lf in leaves["scenario"] if lf.path == ("simulation", "plant_dt_s"))
    value, invalid = fuzz.value_for("HubEV-DLC-LowMu-v0", plant_dt, "out_of_range", 0.5, 0)
    assert invalid and not (0 < value <= 0.01)
    value, invalid = fuzz.value_for("HubEV-DLC-LowMu-v0", plant_dt, "in_range", 0.5, 0)
    assert not invalid and 0 < value <= 0.01
    for k in range(4):
        value, invalid = fuzz.value_for("HubEV-DLC-LowMu-v0", plant_dt, "at_bound", 0.5, k)
        assert invalid == (value <= 0)
    cases = fuzz.draw_config_cases(fuzz.hubev_env_ids(), 40, seed=3)
    assert cases == fuzz.draw_config_cases(fuzz.hubev_env_ids(), 40, seed=3)  # seeded
    assert {c["category"] for c in cases} >= {f"configs.{c}" for c in fuzz.VALUE_CLASSES}


def test_cli_prints_the_table_and_replays(capsys):
    code = fuzz_cli.main(["--steps", "80", "--configs", "3", "--determinism", "1", "--ids",
                      "HubEV-DLC-LowMu-v0", "--workers", "1"])
    out = capsys.readouterr().out
    assert code in (0, 1) and "category" in out and "actions.valid" in out and "total" in out
    program = {"seed": 5, "segments": [{"kind": "uniform", "n": 3, "rng": 1, "dtype": "float32"},
                                       {"kind": "nonfinite", "values": [float("nan"), 0.0, 0.0, 0.0]}]}
    spec = json.dumps({"id": "HubEV-DLC-LowMu-v0", "mode": "absolute", "program": program})
    assert fuzz_cli.main(["--replay", spec]) == 0
    assert "4 calls; failures: 0" in capsys.readouterr().out
