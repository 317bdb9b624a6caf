"""hubev-leaderboard: outputs, statistics, ranking rule, agreement with hubev-eval, display names,
terminal tables, the timing warm-up."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math

import gymnasium as gym
import pytest
from scipy import stats

from hubev_gym import leaderboard as lb
from hubev_gym.envs import HELD_OUT_SEEDS
from hubev_gym.evaluation import evaluate, make_policy, run_episode
from hubev_gym.evaluation import main as eval_main
from hubev_gym.leaderboard import METRICS, display_names, main, mean_ci95, plain_text, rank

ENV = "HubEV-Random-v0"   # seeds give different scenarios, so the intervals are not degenerate


@pytest.fixture(scope="module")
def tiny_board(tmp_path_factory):
    out = tmp_path_factory.mktemp("board")
    args = ["--policies", "reference", "uniform", "--envs", ENV, "--episodes", "2", "--out", str(out)]
    terminal = io.StringIO()
    with contextlib.redirect_stdout(terminal):
        assert main(args) == 0
    (out / "terminal.txt").write_text(terminal.getvalue())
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
        assert row_board["motor_loss_kj"] == row_eval["motor_loss_kj"]


def test_equally_safe_policies_rank_by_battery_energy(tiny_board):
    board = json.loads((tiny_board / "leaderboard.json").read_text())["board"][ENV]
    assert len(board) == 2 and board[0]["completed_mean"] == board[1]["completed_mean"] == 100.0
    assert board[0]["within_bounds_mean"] == board[1]["within_bounds_mean"]
    assert board[0]["battery_energy_kj_mean"] <= board[1]["battery_energy_kj_mean"]


def test_reference_ranks_first_on_scenario_1_under_ideal_off(tmp_path):
    """Paper scenario 1 (ideal-off, its default): the reference's 43 % motor-loss saving is 6 % of
    battery energy, enough to rank it above the even split at equal safety; under pm (a motor
    that cannot switch off at 100 km/h) the even split ranks first."""
    for idle, first in (("ideal-off", "reference"), ("pm", "uniform")):
        out = tmp_path / idle
        assert main(["--policies", "reference", "uniform", "--envs", "HubEV-DLC-HighMu-v0",
                     "--episodes", "1", "--env-kwarg", f"idle_loss={idle}", "--out", str(out)]) == 0
        board = json.loads((out / "leaderboard.json").read_text())["board"]["HubEV-DLC-HighMu-v0"]
        assert board[0]["policy"] == first, idle
        ref = next(e for e in board if e["policy"] == "reference")
        uni = next(e for e in board if e["policy"] == "uniform")
        if idle == "ideal-off":
            assert ref["motor_loss_kj_mean"] < 0.6 * uni["motor_loss_kj_mean"]
            assert ref["battery_energy_kj_mean"] < 0.95 * uni["battery_energy_kj_mean"]


def test_mean_ci95_is_the_student_t_interval():
    mean, half = mean_ci95([1.0, 2.0, 3.0])
    assert mean == 2.0
    assert half == pytest.approx(stats.t.ppf(0.975, 2) * 1.0 / math.sqrt(3))   # 2.484
    assert half == pytest.approx(2.484, abs=1e-3)
    assert math.isnan(mean_ci95([5.0])[1])
    assert mean_ci95([4.0, 4.0])[1] == 0.0


def _entry(name, completed, within, energy):
    return {"policy": name, "completed_mean": completed, "within_bounds_mean": within,
            "battery_energy_kj_mean": energy}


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


def test_terminal_tables_are_plain_text(tiny_board):
    """What hubev-leaderboard prints has no Markdown escapes and no table pipes; the Markdown file
    keeps its valid escaping."""
    text = (tiny_board / "terminal.txt").read_text()
    assert "\\" not in text and "`" not in text and "**" not in text
    assert not [ln for ln in text.splitlines() if ln.lstrip().startswith("|")]
    header = next(ln for ln in text.splitlines() if ln.startswith("rank"))
    assert "max |γ−γd| rad/s" in header and "max |β| °" in header
    lines = text.splitlines()
    start = lines.index(header) + 2   # after the header's rule
    assert sorted(ln.split()[1] for ln in lines[start:start + 2]) == ["reference", "uniform"]
    md = (tiny_board / "leaderboard.md").read_text()
    assert "max \\|γ−γd\\| rad/s" in md


def test_plain_text_aligns_columns_and_unescapes_cells():
    md = ("# Board\n\n| policy | max \\|β\\| ° | note |\n|---|---|---|\n"
          "| a/best/model | 1.50 ± 0.20 | `x` |\n| uniform | 12.00 | **y** |\n")
    lines = plain_text(md).splitlines()
    assert lines[:2] == ["Board", "====="]
    head, rule, first, second = lines[3:7]
    assert head.split("  ")[0].rstrip() == "policy" and "max |β| °" in head
    assert set(rule.replace(" ", "")) == {"-"}
    assert first.index("0.20") + 4 == second.index("12.00") + 5   # numbers right-aligned
    assert first.endswith("x") and second.endswith("y")


def test_display_names_are_unique():
    policies = ["reference", "a/best/model.zip", "b/best/model.zip", "runs/c/other/model.zip",
                "x/m.zip", "x/m.pt", "b/best/model.zip"]
    names = display_names(policies)
    assert names == {"reference": "reference", "a/best/model.zip": "a/best/model",
                     "b/best/model.zip": "b/best/model", "runs/c/other/model.zip": "other/model",
                     "x/m.zip": "x/m.zip", "x/m.pt": "x/m.pt"}   # same stem, whole path: the spec
    assert display_names(["/abs/a/best/model.zip", "/abs/b/best/model.zip"]) == {
        "/abs/a/best/model.zip": "a/best/model", "/abs/b/best/model.zip": "b/best/model"}
    assert display_names(["reference.zip", "reference"])["reference.zip"] == "reference.zip"


def test_board_shows_unique_names(tmp_path, monkeypatch):
    """Two models saved as best/model.zip in different runs get different names on the board."""
    summary, _ = evaluate("HubEV-DLC-HighMu-v0", "uniform", 1, 0, record=False)
    paths = []
    for run in ("a", "b"):
        (tmp_path / run / "best").mkdir(parents=True)
        paths.append(str(tmp_path / run / "best" / "model.zip"))
        (tmp_path / run / "best" / "model.zip").write_bytes(b"")
    monkeypatch.setattr(lb, "_run", lambda env_id, policy, *_: {**summary, "policy": policy,
                                                                 "wall_time_s": 0.0})
    monkeypatch.setattr(lb, "check_policies", lambda *_: None)  # the files are empty stand-ins
    board = lb.leaderboard(paths, ["HubEV-DLC-HighMu-v0"], episodes=1)
    assert sorted(e["policy"] for e in board["HubEV-DLC-HighMu-v0"]) == ["a/best/model", "b/best/model"]


def test_warm_up_leaves_the_episodes_unchanged():
    """evaluate() warms the policy and env up with one untimed step; the episode that follows is
    the one a fresh env and policy give."""
    seed = HELD_OUT_SEEDS[0]
    env = gym.make(ENV, record_history=False)
    cold = run_episode(env, make_policy("reference", env), seed, record=False)
    env.close()
    _, (warm,) = evaluate(ENV, "reference", 1, seed, record=False)
    assert warm.steps == cold.steps and warm.episode_return == cold.episode_return
    for key, value in cold.metrics.items():
        if key != "controller_ms_per_step":
            assert warm.metrics[key] == value, key
