"""Every console command's ``--help`` renders through argparse without escaping artefacts, and
every option has a help text."""

from __future__ import annotations

import argparse
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# argparse prints "%%" literally outside help strings; "%(" is an unexpanded format; the rest
# is reStructuredText or Python escaping that belongs in docstrings, not in a terminal
ARTEFACTS = ("%%", "%(", "``", ":class:", ":func:", ":data:", ":mod:", "\\n", "\\\\")


def console_scripts() -> dict[str, str]:
    """``[project.scripts]`` of pyproject.toml: command → ``module:function``."""
    section = (ROOT / "pyproject.toml").read_text().split("[project.scripts]", 1)[1].split("\n[", 1)[0]
    return dict(re.findall(r'^([\w-]+)\s*=\s*"([\w.]+:\w+)"', section, re.MULTILINE))


def test_the_console_scripts_are_found():
    assert {"hubev-train", "hubev-eval", "hubev-leaderboard", "hubev-report", "hubev-paper", "hubev-sim",
            "hubev-bench", "hubev-bench-train"} <= set(console_scripts())


@pytest.mark.parametrize("command", sorted(console_scripts()))
def test_help_renders_cleanly(command, capsys, monkeypatch):
    parsers: list[argparse.ArgumentParser] = []
    parse_args = argparse.ArgumentParser.parse_args

    def spy(self, *args, **kwargs):
        parsers.append(self)
        return parse_args(self, *args, **kwargs)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", spy)
    monkeypatch.setenv("COLUMNS", "100")
    module, func = console_scripts()[command].split(":")
    with pytest.raises(SystemExit) as exit_:
        getattr(importlib.import_module(module), func)(["--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: {command} ")
    for artefact in ARTEFACTS:
        assert artefact not in text, f"{command} --help shows {artefact!r}"
    undocumented = [a.option_strings[-1] for a in parsers[0]._actions if a.option_strings and not a.help]
    assert not undocumented, f"{command}: options without help: {undocumented}"
