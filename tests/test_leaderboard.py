"""hubev-leaderboard: outputs, statistics (Wilson rates, bootstrap intervals of non-negative
metrics, Student-t of signed ones, the minimum n, no interval for a policy on a deterministic
scenario), ranking rule, energy against the oracle, training-seed configurations, agreement with
hubev-eval, display names, terminal tables, the timing warm-up. The intervals themselves:
tests/test_board_stats.py."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import re
import shutil

import gymnasium as gym
import pytest
from scipy import stats

from hubev_gym.cli.evaluate import main as eval_main
from hubev_gym.cli.leaderboard import main
from hubev_gym.envs import HELD_OUT_SEEDS
from hubev_gym.text_tables import plain_text
from hubev_gym.tools import leaderboard as lb
from hubev_gym.tools.board_stats import (
    MIN_N,
    NONNEGATIVE,
    REAL,
    add_vs_oracle,
    bootstrap_ci95,
    mean_ci95,
    rate_stats,
    vs_oracle_pct,
    wilson_interval,
)
from hubev_gym.tools.evaluation import evaluate, make_policy, run_episode
from hubev_gym.tools.leaderboard import METRICS, PERCENT, SUPPORT, display_names, rank

ENV = "HubEV-Random-v0"   # seeds give different scenarios, so the intervals are not degenerate


@pytest.fixture(scope="module")
def tiny_board(tmp_path_factory):
    out = tmp_path_factory.mktemp("board")
    args = ["--policies", "reference", "uniform", "exact_loss", "--envs", ENV, "--episodes", "2",
            "--out", str(out)]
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
    assert {r["policy"] for r in rows} == {"reference", "uniform", "exact_loss"}
    expected = {"env_id", "rank", "policy", "episodes", "deterministic", "motor_loss_vs_oracle_pct"}
    expected |= {f"{m.key}_{s}" for m in METRICS for s in ("mean", "lo", "hi", "n")}
    expected |= {f"{m.key}_ci95" for m in METRICS if m.support == REAL}
    assert expected <= set(rows[0])
    assert not {f"{m.key}_ci95" for m in METRICS if m.support != REAL} & set(rows[0])   # t: signed only
    assert rows[0]["deterministic"] == "False" and rows[0]["motor_loss_kj_n"] == "2"
    data = json.loads((tiny_board / "leaderboard.json").read_text())
    entry = data["board"][ENV][0]
    assert len(entry["episode_rows"]) == 2 and entry["seeds"] == list(HELD_OUT_SEEDS[:2])
    assert "hubev-leaderboard" in data["meta"]["command"]
    assert data["meta"]["min_n"] == MIN_N and data["meta"]["support"]["idle_drag_kj"] == NONNEGATIVE
    assert {"numpy", "scipy"} <= set(data["meta"])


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
    assert len(board) == 3 and all(e["completed_mean"] == 100.0 for e in board)
    assert len({e["within_bounds_mean"] for e in board}) == 1
    energy = [e["battery_energy_kj_mean"] for e in board]
    assert energy == sorted(energy)


def test_rates_print_wilson_intervals_not_student_t(tiny_board):
    """Completion and within-bounds cells are ``share [lo, hi]`` (Wilson, inside 0..100) at any n,
    the continuous metrics over 2 episodes (< MIN_N) the mean and ``(n=2)``; 1 of 2 episodes is
    ``50 [9, 91]``, never ``50 ± 635``."""
    md = (tiny_board / "leaderboard.md").read_text()
    header = next(ln for ln in md.splitlines() if ln.startswith("| rank"))
    row = next(ln for ln in md.splitlines() if ln.startswith("| 1 "))
    cells = dict(zip(header.split(" | "), row.split(" | "), strict=True))
    assert cells["completed %"] == cells["within bounds %"] == "100 [34, 100]"   # 2/2
    assert cells["battery kJ"].endswith(" (n=2)") and cells["of it idle drag kJ"].endswith(" (n=2)")
    assert "±" not in row and f"fewer than {MIN_N} samples" in md.split("| rank")[0]   # stated above
    rows = json.loads((tiny_board / "leaderboard.json").read_text())["board"][ENV][0]["episode_rows"]
    half = [{**rows[0], "completed": 1.0}, {**rows[1], "completed": 0.0}]
    entry = {**lb.episode_stats(half), "rank": 1}
    assert lb._cell(entry, "completed", "{:.0f}") == "50 [9, 91]"
    assert entry["completed_mean"] == 50.0 and "completed_ci95" not in entry


@pytest.mark.parametrize(("k", "n"), [(0, 1), (1, 1), (0, 20), (20, 20), (18, 20), (1, 2), (3, 7), (81, 263)])
def test_wilson_interval_equals_scipy(k, n):
    ci = stats.binomtest(k, n).proportion_ci(method="wilson")
    assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)
    rs = rate_stats([{"x": float(i < k)} for i in range(n)], "x")
    assert (rs["x_count"], rs["x_n"]) == (k, n)
    assert (rs["x_lo"], rs["x_hi"]) == pytest.approx((100 * ci.low, 100 * ci.high), abs=1e-10)
    assert 0.0 <= rs["x_lo"] <= rs["x_mean"] <= rs["x_hi"] <= 100.0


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


def _entry(name, completed, within, energy, n=10):
    """A board entry with ``completed`` and ``within`` episodes of ``n`` and a mean energy (kJ)."""
    return {"policy": name, "completed_count": completed, "completed_n": n, "within_bounds_count": within,
            "within_bounds_n": n, "battery_energy_kj_mean": energy}


def test_ranking_rule_safety_before_energy():
    entries = [_entry("frugal_but_spins", 5, 10, 5.0), _entry("safe_costly", 10, 10, 30.0),
               _entry("safe_cheap", 10, 10, 20.0), _entry("completes_unstable", 10, 5, 10.0),
               _entry("tie", 10, 10, 20.0)]
    ranked = rank(entries)
    assert [e["policy"] for e in ranked] == ["safe_cheap", "tie", "safe_costly", "completes_unstable",
                                             "frugal_but_spins"]
    assert [e["rank"] for e in ranked] == [1, 1, 3, 4, 5]
    assert [lb.rank_text(e) for e in ranked] == ["1=", "1=", "3", "4", "5"]


def test_a_failing_policy_ranks_below_every_completer_whatever_its_energy():
    """9 of 10 completed and all within bounds, at a tenth of the energy, still ranks below a
    completer with half its episodes out of bounds."""
    ranked = rank([_entry("fails_one_cheap", 9, 9, 1.0), _entry("completes_wobbly", 10, 5, 100.0)])
    assert [e["policy"] for e in ranked] == ["completes_wobbly", "fails_one_cheap"]


def test_failing_policies_never_rank_by_energy():
    """Among policies that fail an episode: completion, then within bounds; equal ones share a
    rank (``3=``) in name order whatever their energy, also at different episode counts (a
    configuration pools its seeds: 27/30 = 9/10)."""
    entries = [_entry("z_frugal", 9, 8, 1.0), _entry("a_costly", 9, 8, 500.0),
               _entry("pooled", 27, 24, 50.0, n=30), _entry("less_safe", 9, 7, 0.5),
               _entry("completes_less", 8, 8, 0.1), _entry("completer", 10, 10, 900.0)]
    ranked = rank(entries)
    assert [e["policy"] for e in ranked] == ["completer", "a_costly", "pooled", "z_frugal", "less_safe",
                                             "completes_less"]
    assert [lb.rank_text(e) for e in ranked] == ["1", "2=", "2=", "2=", "5", "6"]
    # swapping the energies changes nothing
    swapped = rank([{**e, "battery_energy_kj_mean": -e["battery_energy_kj_mean"]} for e in entries])
    assert [(e["policy"], e["rank"]) for e in swapped] == [(e["policy"], e["rank"]) for e in ranked]


def _rows(losses, completed, training_seed=None):
    rows = [{"seed": s, "motor_loss_kj": loss, "completed": float(c)}
            for s, (loss, c) in enumerate(zip(losses, completed, strict=True))]
    return rows if training_seed is None else [{**r, "training_seed": training_seed} for r in rows]


def test_motor_loss_vs_oracle_is_paired_over_seeds_both_completed():
    oracle = _rows([10.0, 20.0, 5.0], [1, 1, 0])          # the oracle fails seed 2
    policy = _rows([11.0, 23.0, 50.0], [1, 1, 1])
    # seeds 0 and 1 only: L = 17, L_oracle = 15
    assert vs_oracle_pct(policy, oracle) == pytest.approx(100 * (17.0 - 15.0) / 15.0, rel=1e-12)
    assert vs_oracle_pct(_rows([11.0, 23.0, 50.0], [1, 0, 1]), oracle) is None   # failed an episode
    assert vs_oracle_pct(policy, _rows([1.0, 1.0, 1.0], [0, 0, 0])) is None       # nothing paired
    config = {"policy_spec": "cfg", "per_seed": [{"training_seed": 0}, {"training_seed": 1000}],
              "episode_rows": _rows([11.0, 23.0, 50.0], [1, 1, 1], 0)
              + _rows([12.0, 18.0, 1.0], [1, 1, 1], 1000)}
    entries = [{"policy_spec": "exact_loss", "episode_rows": oracle},
               {"policy_spec": "p", "episode_rows": policy}, config]
    assert add_vs_oracle(entries)
    seed_values = [100 * 2.0 / 15.0, 100 * (15.0 - 15.0) / 15.0]
    assert config["motor_loss_vs_oracle_pct"] == pytest.approx(sum(seed_values) / 2, rel=1e-12)
    assert (config["motor_loss_vs_oracle_pct_seed_min"], config["motor_loss_vs_oracle_pct_seed_max"]) == \
        pytest.approx((min(seed_values), max(seed_values)), abs=1e-12)
    assert entries[0]["motor_loss_vs_oracle_pct"] is None   # the oracle itself failed seed 2
    assert not add_vs_oracle(entries[1:])                   # no oracle: no column


def test_board_column_motor_loss_vs_oracle(tiny_board):
    board = json.loads((tiny_board / "leaderboard.json").read_text())["board"][ENV]
    by = {e["policy"]: e for e in board}
    assert all(r["completed"] for e in board for r in e["episode_rows"])   # every seed paired
    for e in board:
        expected = 100 * (e["motor_loss_kj_mean"] / by["exact_loss"]["motor_loss_kj_mean"] - 1)
        assert e["motor_loss_vs_oracle_pct"] == pytest.approx(expected, rel=1e-9, abs=1e-9)
    md = (tiny_board / "leaderboard.md").read_text()
    assert "| motor loss vs oracle % |" in md
    without = [{k: v for k, v in e.items() if k != "motor_loss_vs_oracle_pct"} for e in board
               if e["policy"] != "exact_loss"]
    assert "motor loss vs oracle %" not in lb.markdown({ENV: without})   # no oracle: no column


def test_bad_input_is_reported(tmp_path, capsys):
    assert main(["--policies", "nope", "--envs", ENV, "--episodes", "1", "--out", str(tmp_path)]) == 2
    assert "unknown policy 'nope'" in capsys.readouterr().err
    assert main(["--policies", "uniform", "--envs", "HubEV-Nope-v0", "--out", str(tmp_path)]) == 2
    assert "unknown env id" in capsys.readouterr().err
    assert main(["--policies", "uniform", "--envs", ENV, "--episodes", "0", "--out", str(tmp_path)]) == 2
    (tmp_path / "cfg" / "seed0").mkdir(parents=True)
    assert main(["--policies", str(tmp_path / "cfg"), "--envs", ENV, "--episodes", "1",
                 "--out", str(tmp_path / "out")]) == 2
    assert "a directory without seed<S>/model.zip" in capsys.readouterr().err


def _is_rule(line: str) -> bool:
    return bool(line) and set(line.replace(" ", "")) == {"-"}


def _header(lines: list[str], rule: int) -> list[str]:
    """The header cells of the terminal table whose rule is ``lines[rule]``: each column's
    wrapped header lines (above the rule, up to a blank line) joined."""
    spans = [(m.start(), m.end()) for m in re.finditer(r"-+", lines[rule])]
    top = rule
    while top > 0 and lines[top - 1].strip() and not _is_rule(lines[top - 1]):
        top -= 1
    return [" ".join(ln[a:b].strip() for ln in lines[top:rule] if ln[a:b].strip()) for a, b in spans]


def test_terminal_tables_are_plain_text(tiny_board):
    """What hubev-leaderboard prints has no Markdown escapes and no table pipes; the Markdown file
    keeps its valid escaping."""
    text = (tiny_board / "terminal.txt").read_text()
    assert "\\" not in text and "`" not in text and "**" not in text
    assert not [ln for ln in text.splitlines() if ln.lstrip().startswith("|")]
    lines = text.splitlines()
    blocks = [(i + 1, _header(lines, i)) for i, ln in enumerate(lines)
              if _is_rule(ln) and _header(lines, i)[0] == "rank"]
    start = blocks[0][0]  # the board's first block of columns (the others repeat its first column)
    header = [cell for _, cells in blocks for cell in cells]
    assert "max |γ−γd| rad/s ↓" in header and "max |β| ° ↓" in header and "completed % ↑" in header
    assert "rank" in header and "↑ higher is better, ↓ lower is better" in lines   # the arrows' legend
    assert max(len(ln) for ln in lines if _is_rule(ln)) <= 80  # fits the terminal (80 without one)
    assert sorted(ln.split()[1] for ln in lines[start:start + 3]) == ["exact_loss", "reference", "uniform"]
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


def test_plain_text_marks_which_way_is_better(monkeypatch):
    """Headers named in ``better`` get ↑/↓ bound to their last word (a narrow column never
    wraps the arrow onto a line of its own) and the table gets the legend; the Markdown is not
    changed, and a header with no direction keeps its text."""
    md = "| policy | motor loss kJ | completed % | note |\n|---|---|---|---|\n| a | 1.25 | 100 | x |\n"
    better = {"motor loss kJ": -1, "completed %": 1, "note": 0}
    monkeypatch.setenv("COLUMNS", "40")   # 44 columns at full width: the headers wrap
    lines = plain_text(md, better=better).splitlines()
    assert lines[-1] == "↑ higher is better, ↓ lower is better" and len(lines) > 4
    head = lines[:-3]
    assert any("kJ ↓" in ln for ln in head) and any("% ↑" in ln for ln in head)
    assert not [ln for ln in head if set(ln.split()) & {"↑", "↓"} and len(ln.split()) == 1]
    assert "note ↑" not in "\n".join(lines) and "note ↓" not in "\n".join(lines)
    assert plain_text(md) == plain_text(md, better={}) and "higher is better" not in plain_text(md)


def test_printed_board_arrows_follow_each_columns_direction():
    """The printed board's arrows: each metric column by its ``better`` (motor loss lower, return
    higher, the oracle gap lower), each family's graded metric by its criteria's direction."""
    from hubev_gym.criteria import score_directions

    better = lb.printed_better()
    assert better["motor loss kJ"] == -1 and better["return"] == 1 and better["completed %"] == 1
    assert better["max |β| °"] == -1 and better[lb.VS_ORACLE_HEADER] == -1
    directions = score_directions()
    assert directions and all(better[k] == (1 if d == "higher" else -1) for k, d in directions.items())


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


SEED_FILES = ("model.zip", "model_vecnormalize.json", "model_env.json")


@pytest.fixture(scope="module")
def seed_config(tmp_path_factory):
    """A training-seed configuration of two identical models: the shipped PPO agent as seed0 and
    seed1000."""
    pytest.importorskip("stable_baselines3")
    from agents import pretrained_dir

    shipped = pretrained_dir() / "ppo_axle_split" / "seed0"
    cfg = tmp_path_factory.mktemp("configs") / "ppo_twins"
    for seed in (0, 1000):
        (cfg / f"seed{seed}").mkdir(parents=True)
        for name in SEED_FILES:
            shutil.copy(shipped / name, cfg / f"seed{seed}" / name)
    return cfg, str(shipped / "model.zip")


def test_a_seed_directory_is_one_configuration(seed_config, tmp_path):
    """Identical models as two training seeds: the configuration's means equal the single
    model's, its training-seed spread is zero, its rates' Wilson interval is over the 4 pooled
    episodes, it is compared with the oracle, and the process pool gives the same numbers."""
    cfg, single = seed_config
    policies = [str(cfg), single, "exact_loss"]
    board = lb.leaderboard(policies, [ENV], episodes=2, jobs=2)[ENV]
    by = {e["policy_spec"]: e for e in board}
    conf, one = by[str(cfg)], by[single]
    assert conf["policy"] == "ppo_twins (2 seeds)" and conf["training_seeds"] == [0, 1000]
    for key, *_ in METRICS:
        if key != "controller_ms_per_step":
            assert conf[f"{key}_mean"] == pytest.approx(one[f"{key}_mean"], rel=1e-12, abs=1e-12), key
    for key in lb.SPREAD:
        mean = conf[f"{key}_mean"] if key != "motor_loss_vs_oracle_pct" else conf[key]
        assert conf[f"{key}_seed_min"] == pytest.approx(mean, rel=1e-12)
        assert conf[f"{key}_seed_max"] == pytest.approx(mean, rel=1e-12)
    assert conf["motor_loss_vs_oracle_pct"] == pytest.approx(one["motor_loss_vs_oracle_pct"], rel=1e-12)
    k, n = conf["completed_count"], conf["completed_n"]
    assert (k, n) == (2 * one["completed_count"], 4)
    assert (conf["completed_lo"], conf["completed_hi"]) == pytest.approx(
        tuple(100 * v for v in wilson_interval(k, n)), abs=1e-12)
    assert [r["training_seed"] for r in conf["episode_rows"]] == [0, 0, 1000, 1000]
    assert [s["training_seed"] for s in conf["per_seed"]] == [0, 1000]
    md = lb.markdown({ENV: board})
    row = next(ln for ln in md.splitlines() if "ppo_twins (2 seeds)" in ln)
    assert "(seeds " in row and "(N seeds)" in md
    paths = lb.write_outputs({ENV: board}, tmp_path / "out")
    with next(p for p in paths if p.suffix == ".csv").open() as fh:
        csv_row = next(r for r in csv.DictReader(fh) if r["policy"] == "ppo_twins (2 seeds)")
    assert csv_row["training_seeds"] == "0 1000" and float(csv_row["motor_loss_kj_seed_min"]) == \
        pytest.approx(conf["motor_loss_kj_seed_min"])
    # the suite path pools the configuration's episodes
    from hubev_gym.tools.suites import SuiteEntryParams

    suite = lb.suite_summary(lb.run_entries([str(cfg)], [SuiteEntryParams(env=ENV, seed=HELD_OUT_SEEDS[0],
                                                                           episodes=1)]))
    assert [(r["policy"], r["episodes"]) for r in suite] == [("ppo_twins (2 seeds)", 2)]


def _seed_entry(value: float, episodes: int = 5, spread: float = 0.0, completed: bool = True,
                deterministic_scenario: bool = True) -> dict:
    """A scored entry of ``episodes`` rows, every metric ``value`` (+ ``spread`` × seed), wall
    time varying per episode."""
    from hubev_gym.tools.leaderboard import episode_stats

    rows = [{**{m.key: (float(completed) if m.key in PERCENT else value + spread * s) for m in METRICS},
             "controller_ms_per_step": 0.05 + 0.01 * s, "seed": s} for s in range(episodes)]
    return {"seeds": list(range(episodes)), "episode_rows": rows, "wall_time_s": 1.0, "failures": [],
            "policy_spec": "x", **episode_stats(rows, deterministic_scenario)}


def test_a_deterministic_configuration_takes_its_intervals_from_the_training_seeds():
    """Each seed repeating one episode (a paper scenario): the pooled episodes are copies, so a
    configuration's intervals are over its seeds' values (n = the seeds), its rates the share of
    seeds with their Wilson interval; wall time stays over the pooled episodes. With 3 seeds
    (< MIN_N) no continuous interval, ``(n=3)``; with 6 the bootstrap / Student t over the 6."""
    from hubev_gym.tools.board_stats import combine_seeds
    from hubev_gym.tools.leaderboard import WALL_CLOCK, _cell, episode_stats

    three = combine_seeds([(0, _seed_entry(1.0)), (1000, _seed_entry(2.0)), (2000, _seed_entry(4.0))],
                          episode_stats, pooled=WALL_CLOCK)
    assert three["deterministic"] and three["episodes"] == 15
    assert three["motor_loss_kj_mean"] == pytest.approx(7.0 / 3.0)
    assert three["motor_loss_kj_n"] == 3 and math.isnan(three["motor_loss_kj_lo"])
    assert _cell(three, "motor_loss_kj", "{:.2f}") == "2.33 (n=3) (seeds 1.00 to 4.00)"
    assert (three["completed_count"], three["completed_n"]) == (3, 3)
    assert (three["completed_lo"], three["completed_hi"]) == pytest.approx(
        tuple(100 * v for v in wilson_interval(3, 3)))
    assert three["controller_ms_per_step_n"] == 15   # wall time: pooled

    values = [1.0, 2.0, 4.0, 1.5, 3.0, 2.5]
    seeds = [(1000 * i, _seed_entry(v, completed=i != 2)) for i, v in enumerate(values)]
    six = combine_seeds(seeds, episode_stats, pooled=WALL_CLOCK)
    assert six["motor_loss_kj_n"] == 6
    assert (six["motor_loss_kj_lo"], six["motor_loss_kj_hi"]) == bootstrap_ci95(values)
    assert six["return_ci95"] == pytest.approx(mean_ci95(values)[1])   # 1.2, not the pooled 0.4
    assert (six["completed_count"], six["completed_n"]) == (5, 6)   # a share of seeds
    assert _cell(six, "completed", "{:.0f}").startswith("83 [44, 97]")
    assert _cell(six, "motor_loss_kj", "{:.2f}").startswith("2.33 [")
    pooled = combine_seeds([(0, _seed_entry(1.0, spread=0.1)), (1000, _seed_entry(2.0, spread=0.1))],
                           episode_stats, pooled=WALL_CLOCK)
    assert not pooled["deterministic"]   # a deterministic scenario, but the episodes differ
    rows = [r["motor_loss_kj"] for r in pooled["episode_rows"]]
    assert (pooled["motor_loss_kj_lo"], pooled["motor_loss_kj_hi"]) == bootstrap_ci95(rows)
    assert pooled["return_ci95"] == pytest.approx(mean_ci95([r["return"] for r in pooled["episode_rows"]])[1])


def test_the_issue_three_episodes_print_no_interval_below_zero():
    """The issue: 3 episodes printed ``of it idle drag kJ 1.99 ± 8.58`` and ``max |β| ° 0.68 ±
    1.35`` (Student t, below 0 for non-negative quantities). Now: the mean and ``(n=3)``; from
    MIN_N episodes on an interval in [0, ∞) written ``[lo, hi]``, and no non-negative cell
    prints a number below 0."""
    from hubev_gym.tools.leaderboard import _cell, episode_stats

    idle, beta = [0.0, 0.0, 5.98], [0.37, 0.37, 1.31]
    for x, printed in ((idle, "1.99 ± 8.58"), (beta, "0.68 ± 1.35")):   # what the board printed
        mean, half = mean_ci95(x)
        assert f"{mean:.2f} ± {half:.2f}" == printed and mean - half < 0
    fmts = {m.key: m.fmt for m in METRICS}

    def board_row(idle_kj, beta_deg):
        rows = [{**{m.key: 1.0 for m in METRICS}, "idle_drag_kj": i, "max_abs_sideslip_deg": b, "seed": s}
                for s, (i, b) in enumerate(zip(idle_kj, beta_deg, strict=True))]
        return {**episode_stats(rows), "rank": 1}

    e = board_row(idle, beta)
    assert _cell(e, "idle_drag_kj", "{:.2f}") == "1.99 (n=3)"
    assert _cell(e, "max_abs_sideslip_deg", "{:.2f}") == "0.68 (n=3)"
    more = board_row(idle * 2, beta * 2)   # 6 episodes, as skewed
    cell = _cell(more, "idle_drag_kj", "{:.2f}")
    assert cell.startswith("1.99 [0.00, ") and "±" not in cell
    for m in METRICS:
        if m.support == NONNEGATIVE:
            text = _cell(more, m.key, fmts[m.key])
            assert "-" not in text and "−" not in text and "±" not in text, (m.key, text)
            assert more[f"{m.key}_lo"] >= 0.0


def test_cell_formats():
    """Each support's cell: rate ``share [lo, hi]``, non-negative ``mean [lo, hi]`` (not shown where
    it rounds to the mean), signed ``mean ± h``, ``mean (n=k)`` below MIN_N; a policy on a
    deterministic scenario: the mean only, wall time aside."""
    from hubev_gym.tools.leaderboard import _cell

    def stats(key, mean, lo, hi):
        return {f"{key}_mean": mean, f"{key}_lo": lo, f"{key}_hi": hi, f"{key}_n": 20}

    e = {"deterministic": False, **stats("completed", 90.0, 69.9, 97.2),
         **stats("motor_loss_kj", 1.25, 0.621, 2.11),
         **stats("max_lateral_deviation_m", 0.14, 0.1401, 0.1403),
         **stats("return", 940.2, 791.9, 1088.5), "return_ci95": 148.3,
         **stats("controller_ms_per_step", 0.0861, 0.0801, 0.0952)}
    assert _cell(e, "completed", "{:.0f}") == "90 [70, 97]"
    assert _cell(e, "motor_loss_kj", "{:.2f}") == "1.25 [0.62, 2.11]"
    assert _cell(e, "max_lateral_deviation_m", "{:.2f}") == "0.14"
    assert _cell(e, "return", "{:.0f}") == "940 ± 148"
    assert _cell({**e, "return_n": 5}, "return", "{:.0f}") == "940 (n=5)"
    assert _cell({**e, "completed_n": 5}, "completed", "{:.0f}") == "90 [70, 97]"   # Wilson at any n
    det = {**e, "deterministic": True}
    assert [_cell(det, m.key, m.fmt) for m in METRICS if m.key in ("completed", "motor_loss_kj", "return")] \
        == ["90", "1.25", "940"]
    assert _cell(det, "controller_ms_per_step", "{:.3f}") == "0.086 [0.080, 0.095]"
    assert SUPPORT["return"] == SUPPORT["battery_energy_kj"] == REAL   # net battery: regeneration


def test_envs_know_whether_they_are_deterministic():
    """An env is deterministic when its reset draws nothing from the seed: no randomisation and no
    initial-speed noise (HubEVEnv.deterministic)."""
    for env_id, kwargs, expected in (("HubEV-DLC-HighMu-v0", {}, True), ("HubEV-DLC-LowMu-v0", {}, True),
                                     ("HubEV-Fault-LowMu-Delayed-v0", {}, True), (ENV, {}, False),
                                     (ENV, {"randomize": False}, True),
                                     ("HubEV-DLC-HighMu-v0", {"initial_speed_noise_kmh": 2.0}, False)):
        env = gym.make(env_id, **kwargs)
        assert env.unwrapped.deterministic is expected, (env_id, kwargs)
        env.close()


def test_one_episode_on_a_deterministic_scenario_has_no_interval(tmp_path):
    """The issue's ``100 [21, 100]`` (Wilson of 1/1) on a paper scenario: one policy's repeated
    episode is one observation, so no interval anywhere it is printed (terminal, Markdown); the
    JSON keeps the numbers and says ``deterministic``. The same episode on the random scenario is
    a sample of one: there the Wilson interval stays."""
    out = tmp_path / "board"
    terminal = io.StringIO()
    with contextlib.redirect_stdout(terminal):
        assert main(["--policies", "uniform", "--envs", "HubEV-DLC-HighMu-v0", "--episodes", "1",
                     "--out", str(out)]) == 0
    md = (out / "leaderboard.md").read_text()
    header = next(ln for ln in md.splitlines() if ln.startswith("| rank"))
    row = next(ln for ln in md.splitlines() if ln.startswith("| 1 "))
    cells = dict(zip(header.split(" | "), row.split(" | "), strict=True))
    assert cells["completed %"] == cells["within bounds %"] == "100"
    assert cells.pop("ctrl ms/step").endswith(" (n=1)")   # wall time: a measurement per episode
    assert not [c for c in cells.values() if "[" in c or "(n=" in c or "±" in c], cells
    assert "Deterministic scenario and policies" in md
    text = terminal.getvalue()
    lines = text.splitlines()   # the row in every block of columns (each starts with the rank)
    row = [ln for i, ln in enumerate(lines) if i and _is_rule(lines[i - 1]) and ln.split()[:1] == ["1"]]
    assert len(row) >= 1 and row[0].split()[:4] == ["1", "uniform", "100", "100"]
    line = " ".join(row)
    assert "[" not in line and "±" not in line and line.count("(n=") == 1
    entry = json.loads((out / "leaderboard.json").read_text())["board"]["HubEV-DLC-HighMu-v0"][0]
    assert entry["deterministic"] is True and entry["deterministic_scenario"] is True
    assert entry["completed_lo"] == pytest.approx(100 * wilson_interval(1, 1)[0])   # kept, not printed
    rows = entry["episode_rows"]
    sampled = {**lb.episode_stats(rows, deterministic_scenario=False), "rank": 1}
    assert lb._cell(sampled, "completed", "{:.0f}") == "100 [21, 100]"


def test_suite_summary_has_no_interval_for_a_group_of_deterministic_scenarios():
    """A group of deterministic entries (the near-limit sweep, the paper pair) is a fixed set of
    episodes: ``5/6``; a group with a randomised env keeps ``18/20 (70–97 %)``."""
    def entry(group, deterministic, completed):
        rows = [{"completed": c, "battery_energy_kj": 1.0, "motor_loss_kj": 1.0} for c in completed]
        return {"group": group, "family": "dlc", "policy": "p", "deterministic": deterministic,
                "episode_rows": rows}

    board = {"a": [entry("paper", True, [1.0])], "b": [entry("paper", True, [0.0])],
             "c": [entry("random", False, [1.0] * 18 + [0.0] * 2)]}
    rows = {r["group"]: r for r in lb.suite_summary(board)}
    assert rows["paper"]["completed"] == "1/2"
    assert rows["random"]["completed"] == "18/20 (70–97 %)"
    board["a"][0]["training_seeds"] = [0, 1000]   # a configuration: its seeds are samples
    assert lb.suite_summary(board)[0]["completed"] == "1/2 (9–91 %)"
