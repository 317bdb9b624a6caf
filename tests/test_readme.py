"""The manual's numbers are the code's: every table marked ``<!-- pinned: NAME -->`` in README.md or
a page of docs/ is recomputed here and compared cell by cell, to the precision it is printed with
(half a unit of its last digit, plus 1e-9 for platform round-off). A change of code or text that
moves a number fails. The tests that recompute episodes are ``slow`` (``pytest -m slow``)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from agents import pretrained_dir
from hubev_gym.tools.paper import PAPER, ablation, accel_sweep, idle_model_table

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = (README, *sorted((ROOT / "docs").glob("*.md")))
"""Every page that may hold a pinned table."""
_CELL_BORDER = re.compile(r"(?<!\\)\|")
_NUMBER = re.compile(r"[-+−]?\d+(?:\.\d+)?")
slow = pytest.mark.slow


def page_of(marker: str) -> Path:
    """The one page that holds ``marker``."""
    holders = [p for p in PAGES for _ in range(p.read_text(encoding="utf-8").count(marker))]
    assert len(holders) == 1, f"{marker} must stand once in README.md or docs/*.md, found in {holders}"
    return holders[0]


def page_text(name: str) -> str:
    """The text of the page that holds the pinned table ``name``."""
    return page_of(f"<!-- pinned: {name} -->").read_text(encoding="utf-8")


def pinned_table(name: str) -> list[list[str]]:
    """Rows (header first, rule dropped) of the Markdown table right after the marker (other
    markers between them skipped)."""
    marker = f"<!-- pinned: {name} -->"
    rows = []
    for line in page_text(name).split(marker, 1)[1].lstrip("\n").splitlines():
        line = line.strip()
        if line.startswith("<!--") and not rows:
            continue
        if not line.startswith("|"):
            break
        rows.append([c.strip().replace("**", "").replace("`", "").replace("\\|", "|")
                     for c in _CELL_BORDER.split(line.strip("|"))])
    assert len(rows) >= 3, f"no table after {marker}"
    return [rows[0]] + rows[2:]


def numbers(cell: str) -> list[str]:
    return _NUMBER.findall(cell)


def same(printed: str, value: float) -> bool:
    """``value`` rounds to ``printed`` (a number as a page prints it, − for minus)."""
    text = printed.replace("−", "-")
    decimals = len(text.split(".")[1]) if "." in text else 0
    return abs(float(text) - value) <= 0.5 * 10.0 ** -decimals + 1e-9


def check(cell: str, *values: float) -> None:
    found = numbers(cell)
    assert len(found) >= len(values), (cell, values)
    for printed, value in zip(found, values, strict=False):
        assert same(printed, value), f"pinned {cell!r}: code gives {value!r}"


def result_text(m: dict) -> str:
    reason = m["termination_reason"].replace("_", "-")
    if m["completed"]:
        return "completed"
    return f"{reason} at {m['duration_s']:.1f} s"


# --------------------------------------------------------------------------------- environments
@slow
def test_returns(paper_results):
    from hubev_gym.tools.evaluation import evaluate

    rows = pinned_table("returns")[1:]
    for row in rows:
        policy = row[0]
        for col, env_id in ((1, "HubEV-DLC-HighMu-v0"), (2, "HubEV-DLC-LowMu-v0")):
            summary, _ = evaluate(env_id, policy, record=False)
            check(row[col], summary["episodes"][0]["return"])


# ------------------------------------------------------------------------------ physics: idle
def test_idle_model_table(vehicle):
    import dataclasses

    from hubev_gym.plant.motor import MotorModel

    r = vehicle.chassis.wheel_radius_m
    for row in pinned_table("idle-models")[1:]:
        model = MotorModel(dataclasses.replace(vehicle.motor, idle_loss=row[0]))
        for col, kmh in ((2, 60.0), (3, 100.0)):
            w = kmh / 3.6 / r
            loss = float(model.idle_loss_w(w))
            check(row[col], loss)
            off = bool(model.can_switch_off(w))
            assert ("drag" in row[col]) == (off and loss > 0), row
            assert ("battery" in row[col]) == (not off), row


# --------------------------------------------------------------------------- paper experiments
@slow
def test_paper_scenario_1(paper_results):
    runs = paper_results["scenario1"]
    rows = pinned_table("paper-s1")[1:]
    assert [r[0] for r in rows] == list(runs)
    for row in rows:
        m = runs[row[0]][0]
        assert row[1] == result_text(m)
        check(row[2], m["motor_loss_kj"])
        check(row[3], PAPER["scenario1"][row[0]]["motor_loss_kj"])
        for cell, key in zip(row[4:], ("battery_energy_kj", "max_abs_yaw_rate_error", "max_abs_sideslip_deg",
                                       "max_slip_ratio", "max_lateral_deviation_m"), strict=True):
            check(cell, m[key])


@slow
def test_paper_scenario_2(paper_results):
    runs = paper_results["scenario2"]
    rows = pinned_table("paper-s2")[1:]
    assert [r[0] for r in rows] == list(runs)
    for row in rows:
        m = runs[row[0]][0]
        if m["completed"]:
            assert row[1].startswith("completed") and same(numbers(row[1])[0], m["duration_s"])
        else:
            assert row[1] == result_text(m)
        for cell, key in zip(row[2:7], ("max_abs_yaw_rate_error", "max_abs_sideslip_deg", "max_slip_ratio",
                                        "max_lateral_deviation_m", "motor_loss_kj"), strict=True):
            check(cell, m[key])
        check(row[7], m["battery_energy_kj"], m["battery_wh_per_km"])


@pytest.fixture(scope="module")
def idle_rows():
    return {r["idle_loss"]: r for r in idle_model_table()}


@slow
def test_paper_idle_models(idle_rows):
    rows = pinned_table("paper-idle")[1:]
    assert [r[0].split()[0] for r in rows] == list(idle_rows)
    for row in rows:
        res = idle_rows[row[0].split()[0]]
        u, s, ref = (res["runs"][p] for p in ("uniform", "stability_only", "reference"))
        check(row[1], u["motor_loss_kj"], u["battery_energy_kj"])
        check(row[2], s["motor_loss_kj"], s["battery_energy_kj"])
        check(row[3], ref["motor_loss_kj"], ref["idle_drag_kj"], ref["battery_energy_kj"])
        for cell, other in ((row[4], "uniform"), (row[5], "stability_only")):
            sv = res["saving"][other]
            check(cell, 100 * sv["motor_loss"], 100 * sv["battery"])


@slow
def test_paper_prose(paper_results, idle_rows):
    """The scenario-1 sentences quote the same numbers the tables hold."""
    text = page_text("paper-s1")
    s1 = {p: m for p, (m, _) in paper_results["scenario1"].items()}
    for other, label in (("uniform", "against uniform"), ("stability_only", "against stability-only")):
        saving = 100 * (1 - s1["reference"]["motor_loss_kj"] / s1[other]["motor_loss_kj"])
        match = re.search(r"\*\*(\d+\.\d) %\*\*(?: of motor loss)? " + label, text)
        assert match and same(match.group(1), saving), (label, saving)
    ideal = idle_rows["ideal-off"]["runs"]
    saved_loss = ideal["uniform"]["motor_loss_kj"] - ideal["reference"]["motor_loss_kj"]
    saved_batt = ideal["uniform"]["battery_energy_kj"] - ideal["reference"]["battery_energy_kj"]
    match = re.search(r"under `ideal-off` (\d+\.\d) kJ of motor loss saved\s+become (\d+\.\d) kJ", text)
    assert match and same(match.group(1), saved_loss) and same(match.group(2), saved_batt)


@slow
def test_paper_sweep():
    rows = pinned_table("paper-sweep")[1:]
    sweep = accel_sweep()
    assert len(rows) == len(sweep)
    for row, res in zip(rows, sweep, strict=True):
        assert same(numbers(row[0])[0], res["accel_mps2"])
        for cell, policy in zip(row[1:], ("no_control", "mpc_uniform", "reference"), strict=True):
            m = res[policy]
            assert cell.startswith(m["termination_reason"].replace("_", "-")), (cell, m)
            check(cell, m["max_slip_ratio"])


@slow
def test_paper_ablation():
    rows = pinned_table("paper-ablation")[1:]
    res = ablation()
    assert len(rows) == len(res)
    for row, r in zip(rows, res, strict=True):
        assert row[1] == r["termination_reason"].replace("_", "-")
        check(row[2], r["max_slip_ratio"])
        check(row[3], r["max_abs_sideslip_deg"])
        check(row[4], r["max_abs_yaw_rate_error"])


# --------------------------------------------------------------------------------- sim core
@slow
def test_sim_uniform_table():
    from baselines.uniform import uniform_torques
    from hubev_gym.config import load_scenario
    from hubev_gym.simulation import ClosedLoop

    for row in pinned_table("sim-uniform")[1:]:
        upper = "mpc" if row[1] == "MPC" else "none"
        m = ClosedLoop(load_scenario(row[0]), upper_layer=upper, record=False).run(uniform_torques)
        assert row[2].startswith(result_text(m) if not m["completed"] else "completed"), (row, m)
        check(row[2], m["duration_s"])
        for cell, key in zip(row[3:], ("motor_loss_kj", "battery_energy_kj", "max_abs_yaw_rate_error",
                                       "max_abs_sideslip_deg", "max_slip_ratio", "max_lateral_deviation_m"),
                             strict=True):
            check(cell, m[key])


@slow
def test_idle_assumption_table(rear_only):
    from baselines.uniform import uniform_torques
    from hubev_gym.config import load_scenario
    from hubev_gym.simulation import ClosedLoop

    for row in pinned_table("idle-assumption")[1:]:
        setup = load_scenario("dlc_high_mu", {"motor_idle_loss": row[0].split()[0]})
        even = ClosedLoop(setup, record=False).run(uniform_torques)
        rear = ClosedLoop(setup, record=False).run(rear_only)
        check(row[1], even["motor_loss_kj"], even["battery_energy_kj"])
        check(row[2], rear["motor_loss_kj"], rear["battery_energy_kj"])
        check(row[3], 100 * (1 - rear["motor_loss_kj"] / even["motor_loss_kj"]),
              100 * (1 - rear["battery_energy_kj"] / even["battery_energy_kj"]))


# -------------------------------------------------------------------------------- leaderboard
BOARD_ENVS = ("HubEV-DLC-HighMu-v0", "HubEV-DLC-LowMu-v0", "HubEV-Random-v0")
BOARD_MARKERS = {f"board-{e}" for e in BOARD_ENVS} | {"board-goal"}
PRETRAINED = pretrained_dir()
BOARD_POLICIES = ["reference", "stability_only", "uniform", "no_control", "exact_loss",
                  *(str(PRETRAINED / name) for name in ("bc_oracle_pattern", "td3_bc_pattern", "ppo_pattern",
                                                        "ppo_axle_split"))]


@pytest.fixture(scope="module")
def board():
    """The manual's leaderboard, recomputed: the paper scenarios are deterministic (every seed
    repeats one episode, the results page says so), so one episode stands for the twenty; the held-out
    set runs all twenty seeds."""
    pytest.importorskip("stable_baselines3")
    from hubev_gym.tools.leaderboard import leaderboard

    out = leaderboard(BOARD_POLICIES, list(BOARD_ENVS[:2]), episodes=1, jobs=2)
    out.update(leaderboard(BOARD_POLICIES, [BOARD_ENVS[2]], episodes=20, jobs=2))
    return out


def board_values(e: dict, key: str, cell: str) -> list[float]:
    """The numbers a board cell prints, in order: the mean (the oracle comparison's value); its
    95 % interval where printed, ``[lo, hi]`` for a rate (Wilson) or a non-negative metric
    (bootstrap) and ``± h`` for a signed one (Student t); ``(n=k)``, the samples, where they
    were too few for an interval; and a configuration's training-seed spread
    ``(seeds min to max)``."""
    from hubev_gym.tools.board_stats import REAL, VS_ORACLE
    from hubev_gym.tools.leaderboard import SUPPORT

    if key == VS_ORACLE:
        values = [e[VS_ORACLE]]
    else:
        values = [e[f"{key}_mean"]]
        if SUPPORT[key] == REAL:
            assert "[" not in cell, cell   # signed: Student t
            values += [e[f"{key}_ci95"]] if "±" in cell else []
        else:
            assert "±" not in cell, cell   # rates, non-negative metrics: never a symmetric interval
            values += [e[f"{key}_lo"], e[f"{key}_hi"]] if "[" in cell else []
        values += [e[f"{key}_n"]] if "(n=" in cell else []
    if "(seeds" in cell:
        values += [e[f"{key}_seed_min"], e[f"{key}_seed_max"]]
    return values


def cell_parts(cell: str) -> tuple[bool, ...]:
    """Which parts a board cell prints: an interval ``[lo, hi]`` or ``± h``, ``(n=k)``, the
    training-seed spread."""
    return ("[" in cell, "±" in cell, "(n=" in cell, "(seeds" in cell)


@slow
@pytest.mark.parametrize("env_id", BOARD_ENVS)
def test_leaderboard_tables(board, env_id):
    """Rank order and shared ranks, completion and within-bounds, energy, motor loss against the
    oracle (``—`` for a policy that failed an episode), stability and return columns of each
    board: every number a cell prints (:func:`board_values`), and the parts it prints
    (an interval, ``(n=k)``, the seed spread) are those the code prints, so no interval where the
    board has none (a policy on a deterministic scenario; too few samples); ``ctrl ms/step`` is
    wall time and not pinned."""
    from hubev_gym.tools.board_stats import VS_ORACLE
    from hubev_gym.tools.leaderboard import METRICS, VS_ORACLE_HEADER, _cell, _vs_oracle_cell, rank_text

    table = pinned_table(f"board-{env_id}")
    header, rows = table[0], table[1:]
    key_of = {m.header.replace("\\|", "|"): m.key for m in METRICS} | {VS_ORACLE_HEADER: VS_ORACLE}
    fmts = {m.key: m.fmt for m in METRICS}
    assert VS_ORACLE_HEADER in header   # the oracle is on the board
    entries = {e["policy"]: e for e in board[env_id]}
    assert [r[1] for r in rows] == [e["policy"] for e in board[env_id]]  # the ranking
    for row in rows:
        e = entries[row[1]]
        assert row[0] == rank_text(e)
        for col, cell in zip(header[2:-1], row[2:-1], strict=True):
            key = key_of[col]
            if key == "controller_ms_per_step":
                continue
            if key == VS_ORACLE and e[VS_ORACLE] is None:
                assert cell == "—", (row[1], cell)
                continue
            check(cell, *board_values(e, key, cell))
            code = _vs_oracle_cell(e) if key == VS_ORACLE else _cell(e, key, fmts[key])
            assert cell_parts(cell) == cell_parts(code), (row[1], col, cell, code)
        assert row[-1] == (", ".join(e["failures"]) or "—")


@slow
def test_readme_glance_table(board):
    """The README's results at a glance: its rows are the held-out board's (same order), every
    number is the board's mean, and ``vs oracle`` is ``—`` where the board has none."""
    from hubev_gym.tools.board_stats import VS_ORACLE

    table = pinned_table("glance")
    assert page_of("<!-- pinned: glance -->") == README
    entries = {e["policy"]: e for e in board[BOARD_ENVS[2]]}
    order = [e["policy"] for e in board[BOARD_ENVS[2]]]
    names = [re.sub(r" \((?!3 seeds\))[^)]*\)", "", r[0]) for r in table[1:]]
    assert names == [n for n in order if n in names], names
    keys = ("completed", "battery_wh_per_km", "motor_loss_kj", VS_ORACLE, "max_abs_yaw_rate_error")
    assert all(len(row) == len(keys) + 1 for row in table), "one column per key"
    for name, row in zip(names, table[1:], strict=True):
        e = entries[name]
        for cell, key in zip(row[1:], keys, strict=True):
            if key == VS_ORACLE and e[VS_ORACLE] is None:
                assert cell == "—", (name, cell)
            else:
                check(cell, e[key] if key == VS_ORACLE else e[f"{key}_mean"])


@slow
def test_readme_headline(idle_rows):
    """The README's scenario-1 sentence: the reference's motor-loss saving against the even split
    under ``ideal-off`` and its extra loss under ``pm`` (the paper-idle table's numbers)."""
    text = README.read_text(encoding="utf-8")
    saved = 100 * idle_rows["ideal-off"]["saving"]["uniform"]["motor_loss"]
    extra = -100 * idle_rows["pm"]["saving"]["uniform"]["motor_loss"]
    match = re.search(r"saves \*\*(\d+\.\d) %\*\* of motor loss against the even split", text)
    assert match and same(match.group(1), saved), saved
    match = re.search(r"it spends \*\*(\d+\.\d) %\*\* more", text)
    assert match and same(match.group(1), extra), extra


@slow
def test_goal_table(board):
    """The goal figure of each learned configuration (and stability_only), from the same
    recomputed boards: held-out completion, paper-scenario within-bounds shares, motor loss and
    battery against the reference (with the training-seed spread), the oracle gap closed."""
    from hubev_gym.tools.board_stats import goal_figures

    table = pinned_table("board-goal")
    assert len(table) == 5
    for name, completed, paper, loss, battery, gap in table[1:]:
        g = goal_figures(board, name, BOARD_ENVS[2], list(BOARD_ENVS[:2]))
        check(completed, g["completed_pct"])
        check(paper, *g["paper_within_bounds_pct"])
        for cell, key in ((loss, "motor_loss_vs_reference_pct"), (battery, "battery_vs_reference_pct")):
            spread = [g[f"{key}_seed_min"], g[f"{key}_seed_max"]] if "(" in cell else []
            assert bool(spread) == name.endswith("(3 seeds)"), (name, cell)
            check(cell, g[key], *spread)
        check(gap, g["oracle_gap_closed_pct"])


def test_markers_are_all_checked():
    """Every pinned table of README.md and docs/*.md has a test here (a new marker without one
    fails), and each marker stands once."""
    found = [n for p in PAGES
             for n in re.findall(r"<!-- pinned: ([\w-]+) -->", p.read_text(encoding="utf-8"))]
    assert len(found) == len(set(found)), sorted(found)
    names = set(found)
    tested = {"returns", "idle-models", "paper-s1", "paper-s2", "paper-idle", "paper-sweep",
              "paper-ablation", "sim-uniform", "idle-assumption", "near-limit", "esc", "split-mu",
              "faults", "suite-standard", "env-ids", "fuzz", "oracle", "glance", "heavy-faults",
              "cycles"} | BOARD_MARKERS
    assert names == tested, names ^ tested



# --------------------------------------------------------------------------- test families
@slow
def test_near_limit_table():
    from hubev_gym.families.near_limit import NEAR_LIMIT_DEMANDS, near_limit_env_id
    from hubev_gym.tools.evaluation import evaluate

    table = pinned_table("near-limit")
    assert [float(numbers(h)[0]) for h in table[0][1:]] == list(NEAR_LIMIT_DEMANDS)
    for row in table[1:]:
        for d, cell in zip(NEAR_LIMIT_DEMANDS, row[1:], strict=True):
            m = evaluate(near_limit_env_id(d), row[0], 1, 0, record=False)[0]["episodes"][0]
            result, dev = cell.rsplit(", ", 1)
            if m["near_limit_pass"]:
                assert result == "pass", (row[0], d)
            else:
                assert result == m["termination_reason"], (row[0], d, result)
            check(dev, m["max_lateral_deviation_m"])


@slow
def test_esc_table():
    import numpy as np

    from hubev_gym.config import load_scenario
    from hubev_gym.families.esc.sis import reference_angle_deg
    from hubev_gym.tools.evaluation import evaluate

    angle = reference_angle_deg(load_scenario("esc_sine_with_dwell"))
    assert f"**A = {angle:.1f}°**" in page_text("esc")
    table = pinned_table("esc")
    factors = [float(numbers(h)[0]) for h in table[0][1:]]
    for row in table[1:]:
        for f, cell in zip(factors, row[1:], strict=True):
            kw = {"scenario_overrides": {"steering": {"amplitude_factor": f, "direction": "left"}}}
            ep = evaluate("HubEV-ESC-SineWithDwell-v0", row[0], 1, 0, env_kwargs=kw)[1][0]
            m = ep.metrics
            parts = cell.split(", ")
            expected = "pass" if m["esc_pass"] else ("spin-out" if m["termination_reason"] == "spin_out"
                                                     else "fail")
            assert parts[0] == expected, (row[0], f, cell)
            check(parts[1], abs(m["esc_yaw_ratio_1s"]))
            check(parts[2], m["esc_lateral_displacement_m"])
            if len(parts) > 3:
                check(parts[3], float(np.nanmax(ep.history["kappa_c"])))


@slow
def test_split_mu_table():
    from hubev_gym.tools.evaluation import evaluate

    keys = ("split_mu_time_to_target_s", "split_mu_max_abs_lateral_deviation_m",
            "split_mu_peak_abs_yaw_rate_radps", "max_slip_ratio", "battery_energy_kj", "motor_loss_kj",
            "tire_slip_work_kj")
    for row in pinned_table("split-mu")[1:]:
        m = evaluate("HubEV-SplitMu-Launch-v0", row[0], 1, 0, record=False)[0]["episodes"][0]
        assert m["split_mu_pass"], row[0]
        for cell, key in zip(row[1:], keys, strict=True):
            check(cell, m[key])


FAULT_CASES = {
    "HighMu, rl open at 2.5 s": ("HubEV-Fault-HighMu-v0", {}),
    "LowMu, rl open at 5.5 s": ("HubEV-Fault-LowMu-v0", {}),
    "LowMu, rl open, announced +0.15 s": ("HubEV-Fault-LowMu-Delayed-v0", {}),
    "LowMu, rl stuck at 5.5 s": ("HubEV-Fault-LowMu-v0",
                                 {"scenario_overrides": {"fault": {"mode": "stuck"}}}),
    "LowMu, fl stuck at 6 s": ("HubEV-Fault-LowMu-v0", {"scenario_overrides": {
        "fault": {"mode": "stuck", "wheel": "fl", "time_s": 6.0}}}),
}


@slow
def test_fault_table():
    from hubev_gym.tools.evaluation import evaluate

    rows = pinned_table("faults")[1:]
    assert {r[0] for r in rows} == set(FAULT_CASES)
    keys = ("fault_max_abs_lateral_error_m", "fault_max_abs_yaw_rate_error_radps", "battery_energy_kj",
            "motor_loss_kj")
    for row in rows:
        env_id, kwargs = FAULT_CASES[row[0]]
        m = evaluate(env_id, row[1], 1, 0, env_kwargs=kwargs, record=False)[0]["episodes"][0]
        expected = "pass" if m["fault_pass"] else m["termination_reason"].replace("_", "-")
        assert row[2] == expected, row
        for cell, key in zip(row[3:], keys, strict=True):
            check(cell, m[key])


@slow
def test_heavy_fault_table():
    """Each heavy-fault cell: the graded score against the healthy twin and Δ max |e| (seed 0)."""
    from hubev_gym.families.motor_fault import evaluate_with_healthy_twin

    table = pinned_table("heavy-faults")
    policies = table[0][1:]
    assert len(table) == 7
    assert policies == ["reference", "stability_only", "uniform", "exact_loss", "no_control"]
    for row in table[1:]:
        for policy, cell in zip(policies, row[1:], strict=True):
            m = evaluate_with_healthy_twin(f"HubEV-Fault-Accel-{row[0]}-v0", policy, 1, 0,
                                           record=False, progress=False)[1][0].metrics
            check(cell, m["fault_score"], m["fault_delta_lateral_m"])


@slow
def test_drive_cycle_table():
    """Each drive cycle's row: a whole cycle of the policy (seed 0), every column its metric."""
    from hubev_gym.tools.evaluation import evaluate

    keys = ("cycle_wh_per_km", "cycle_kwh_per_100km", "cycle_regenerated_kj", "cycle_friction_brake_kj",
            "cycle_recuperation_share", "cycle_ohmic_loss_kj", "cycle_soc_end", "cycle_trace_violation_s")
    rows = pinned_table("cycles")[1:]
    assert {r[0] for r in rows} == {"WLTC", "UDDS", "HWFET", "US06"}
    for row in rows:
        m = evaluate(f"HubEV-Cycle-{row[0]}-v0", row[1], 1, 0, record=False, progress=False)[0]["episodes"][0]
        assert m["completed"], row[:2]
        for cell, key in zip(row[2:], keys, strict=True):
            check(cell, m[key])


@slow
def test_standard_suite_summary():
    """The manual's summary of the standard suite, recomputed (every entry, every policy)."""
    from hubev_gym.tools.leaderboard import run_entries, suite_summary
    from hubev_gym.tools.suites import load_suite

    rows = pinned_table("suite-standard")[1:]
    policies = list(dict.fromkeys(r[1] for r in rows))
    summary = suite_summary(run_entries(policies, list(load_suite("standard").entries), jobs=2))
    assert [(r[0], r[1]) for r in rows] == [(s["group"], s["policy"]) for s in summary]
    for row, s in zip(rows, summary, strict=True):
        assert (row[2], row[3], row[4]) == (str(s["episodes"]), s["completed"], s["passed"]), row
        check(row[5], s["battery_energy_kj"])
        check(row[6], s["motor_loss_kj"])
        assert numbers(row[7]) == numbers(s["family_summary"].replace("\\|", "|")), row


@slow
def test_env_id_table():
    """The manual's id table is the env-spec table's (:func:`hubev_gym.envs.specs.markdown_table`)
    and every row holds for the made env: its idle-loss model and episode step limit."""
    import gymnasium as gym

    from hubev_gym.envs import ENV_SCENARIOS
    from hubev_gym.envs.specs import markdown_table

    table = pinned_table("env-ids")
    code = markdown_table().splitlines()
    assert len(table) == len(code) - 1 and table[0] == [c.strip() for c in code[0].strip("|").split("|")]
    rows = pinned_table("env-ids")[1:]
    assert [r[0] for r in rows] == list(ENV_SCENARIOS)
    for env_id, _, family, idle, steps in rows:
        env = gym.make(env_id)
        assert env.unwrapped.setup.scenario.family == family, env_id
        assert env.unwrapped.setup.vehicle.motor.idle_loss == numbers_free(idle), env_id
        assert gym.spec(env_id).max_episode_steps == int(steps), env_id
        env.close()


def numbers_free(cell: str) -> str:
    """The idle model's name in a cell such as ``ideal-off (the paper's)``."""
    return cell.split(" ")[0]


@slow
def test_fuzz_campaign_table():
    """The manual's large fault campaign, rerun (deterministic for its seed; ~40 s on 2 cores):
    every category's tried / passed / failed counts."""
    from hubev_gym.tools import fuzz

    rows = pinned_table("fuzz")[1:]
    report = fuzz.run_campaign(steps=120_000, configs=2500, seed=0, determinism=50, config_steps=20,
                               timeout=120.0, workers=2)
    assert [r[0] for r in rows] == list(fuzz.CATEGORIES)
    for category, tried, passed, failed in rows:
        n_failed = report["failed"].get(category, 0)
        assert (int(tried), int(passed), int(failed)) == (
            report["tried"].get(category, 0), report["tried"].get(category, 0) - n_failed, n_failed), category


@slow
def test_oracle_table():
    from hubev_gym.tools.evaluation import evaluate

    for row in pinned_table("oracle")[1:]:
        env_id, n = row[0], int(row[1])
        seed = 100_000 if env_id == "HubEV-Random-v0" else 0
        m = {p: evaluate(env_id, p, n, seed, record=False)[0]["mean"]
             for p in ("reference", "exact_loss", "exact_loss_no_hysteresis")}
        ref, oracle = m["reference"], m["exact_loss"]
        check(row[2], ref["motor_loss_kj"])
        check(row[3], oracle["motor_loss_kj"], 100 * (oracle["motor_loss_kj"] / ref["motor_loss_kj"] - 1))
        check(row[4], m["exact_loss_no_hysteresis"]["motor_loss_kj"])
        check(row[5], ref["battery_energy_kj"])
        check(row[6], oracle["battery_energy_kj"])
        check(row[7], 100 * ref["completed"], 100 * oracle["completed"])


# ------------------------------------------------------------------- the pages' python examples
def python_blocks(page: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", page.read_text(encoding="utf-8"), flags=re.S)


def run_blocks(page: Path) -> dict:
    """Every ```python block of ``page``, in order, in one namespace."""
    namespace: dict = {}
    for block in python_blocks(page):
        exec(compile(block, str(page.relative_to(ROOT)), "exec"), namespace)  # noqa: S102 - our own docs
    return namespace


@slow
def test_readme_python_example_runs(tmp_path, monkeypatch):
    """The README's Gymnasium example runs one episode to its end (from a temporary directory)."""
    assert len(python_blocks(README)) == 1
    monkeypatch.chdir(tmp_path)
    namespace = run_blocks(README)
    assert namespace["info"]["termination_reason"] == "completed"
    assert namespace["env"].unwrapped.episode_metrics()["battery_energy_kj"] > 0


@slow
def test_docs_python_examples_run(tmp_path, monkeypatch):
    """Every ```python block of the manual runs, page by page, in order, in one namespace per page
    (from a temporary directory: the examples write files)."""
    from hubev_gym import policy_registry

    monkeypatch.chdir(tmp_path)
    pages = {p.name: p for p in PAGES[1:] if python_blocks(p)}
    assert {"environments.md", "policies.md"} <= set(pages)
    try:
        spaces = {name: run_blocks(page) for name, page in pages.items()}
    finally:  # the example's policy leaves the registry (the generated policy table lists it)
        if policy_registry.registered("rear_heavy") is not None:
            policy_registry.remove("rear_heavy")
    env_ns, pol_ns = spaces["environments.md"], spaces["policies.md"]
    assert env_ns["info"]["termination_reason"] == "completed"
    assert isinstance(pol_ns["policy"], pol_ns["RearHeavy"]) and pol_ns["policy"].rear_share == 0.7
    assert pol_ns["metrics"]["termination_reason"] in ("completed", "spin_out", "off_road")
    assert (tmp_path / "rear_only.csv").is_file()
