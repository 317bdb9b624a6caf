"""hubev-report: the paper-style figure set for any env and policies."""

from __future__ import annotations

import json

from hubev_gym.cli.report import main
from hubev_gym.tools.figures import FIGURE_FILES

PNG = b"\x89PNG\r\n\x1a\n"


def test_report_writes_the_figure_set(tmp_path):
    out = tmp_path / "report"
    args = ["--env", "HubEV-DLC-HighMu-v0", "--policies", "reference", "uniform", "--out", str(out)]
    assert main(args) == 0
    for name in FIGURE_FILES:
        data = (out / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000, name   # a drawn figure, not an empty canvas
    metrics = json.loads((out / "metrics.json").read_text())["metrics"]
    assert set(metrics) == {"reference", "uniform"}
    assert metrics["reference"]["motor_loss_kj"] < metrics["uniform"]["motor_loss_kj"]
    assert (out / "history_reference.csv").is_file() and (out / "history_uniform.csv").is_file()


def test_report_rejects_bad_input(tmp_path, capsys):
    assert main(["--env", "HubEV-DLC-HighMu-v0", "--policies", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown policy" in capsys.readouterr().err
    assert main(["--env", "HubEV-Nope-v0", "--policies", "uniform", "--out", str(tmp_path)]) == 2
