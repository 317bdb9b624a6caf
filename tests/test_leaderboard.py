"""hubev-leaderboard: outputs, statistics, ranking rule, agreement with hubev-eval."""

from __future__ import annotations

import csv
import json
import math

import pytest
from scipy import stats

from hubev_gym.envs import HELD_OUT_SEEDS
from hubev_gym.evaluation import main as eval_main
from hubev_gym.leaderboard import METRICS, main, mean_ci95, rank

ENV = "HubEV-Random-v0"   # seeds give different scenarios, so the intervals are not degenerate


@pytest.fixture(scope="module")
def tiny_board(tmp_path_factory):
    out = tmp_path_factory.mktemp("board")
    args = ["--policies", "reference", "uniform", "--envs", ENV, "--episodes", "2", "--out", str(out)]
    assert main(args) == 0
    return out


def test_tiny_board_writes_all_three_outputs(tiny_board):
    md = (tiny_board / "leaderboard.md").read_text()
    assert f"## {ENV}" in md and "| rank | policy |" in md
    assert f"seeds {HELD_OUT_SEEDS[0]}..{HELD_OUT_SEEDS[1]}" in md   # the held-out test seeds by default
    with (tiny_board / "leaderboard.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["policy"] for r in rows] and {r["policy"] for r in rows} == {"reference", "uniform"}
    expected = {"env_id", "rank", "policy", "episodes"}
    expected |= {f"{k}_{s}" for k, *_ in METRICS for s in ("mean", "ci95")}
    assert expected <= set(rows[0])
    data = json.loads((tiny_board / "leaderboard.json").read_text())
    entry = data["board"][ENV][0]
    assert len(entry["episode_rows"]) == 2 and entry["seeds"] == list(HELD_OUT_SEEDS[:2])
    assert "hubev-leaderboard" in data["meta"]["command"]


@pytest.mark.parametrize("policy", ["reference", "uniform"])
def test_board_numbers_equal_hubev_eval(tiny_board, tmp_path, policy):
    assert eval_main(["--env", ENV, "--policy", policy, "--episodes", "2", "--seed", str(HELD_OUT_SEEDS[0]),
                      "--out", str(tmp_path), "--no-progress"]) == 0
    ev = json.loads((tmp_path / "summary.json").read_text())
    entry = next(e for e in json.loads((tiny_board / "leaderboard.json").read_text())["board"][ENV]
                 if e["policy"] == policy)
    for key, *_ in METRICS:
        if key in ("controller_ms_per_step", "within_bounds"):   # wall time; a board-only metric
            continue
        scale = 100.0 if key == "completed" else 1.0
        assert entry[f"{key}_mean"] == pytest.approx(scale * ev["mean"][key], rel=1e-12, abs=1e-12), key
    for row_board, row_eval in zip(entry["episode_rows"], ev["episodes"], strict=True):
        assert row_board["energy_loss_kj"] == row_eval["energy_loss_kj"]


def test_reference_beats_uniform_on_energy_with_equal_safety(tiny_board):
    board = json.loads((tiny_board / "leaderboard.json").read_text())["board"][ENV]
    assert [e["policy"] for e in board] == ["reference", "uniform"]
    ref, uni = board
    assert ref["completed_mean"] == uni["completed_mean"] == 100.0
    assert ref["energy_loss_kj_mean"] < 0.9 * uni["energy_loss_kj_mean"]


def test_mean_ci95_is_the_student_t_interval():
    mean, half = mean_ci95([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert half == pytest.approx(stats.t.ppf(0.975, 2) * 1.0 / math.sqrt(3))   # 2.484
    assert half == pytest.approx(2.484, abs=1e-3)
    assert math.isnan(mean_ci95([5.0])[1])
    assert mean_ci95([4.0, 4.0])[1] == 0.0


def _entry(name, completed, within, energy):
    return {"policy": name, "completed_mean": completed, "within_bounds_mean": within,
            "energy_loss_kj_mean": energy}


def test_ranking_rule_safety_before_energy():
    entries = [_entry("frugal_but_spins", 50.0, 100.0, 5.0), _entry("safe_costly", 100.0, 100.0, 30.0),
               _entry("safe_cheap", 100.0, 100.0, 20.0), _entry("completes_unstable", 100.0, 50.0, 10.0),
               _entry("tie", 100.0, 100.0, 20.0)]
    ranked = rank(entries)
    assert [e["policy"] for e in ranked] == ["safe_cheap", "tie", "safe_costly", "completes_unstable",
                                             "frugal_but_spins"]
    assert [e["rank"] for e in ranked] == [1, 1, 3, 4, 5]


def test_bad_input_is_reported(tmp_path, capsys):
    assert main(["--policies", "nope", "--envs", ENV, "--episodes", "1", "--out", str(tmp_path)]) == 2
    assert "unknown policy 'nope'" in capsys.readouterr().err
    assert main(["--policies", "uniform", "--envs", "HubEV-Nope-v0", "--out", str(tmp_path)]) == 2
    assert "unknown env id" in capsys.readouterr().err
    assert main(["--policies", "uniform", "--envs", ENV, "--episodes", "0", "--out", str(tmp_path)]) == 2
