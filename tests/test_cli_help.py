"""Every console command's ``--help`` renders through argparse without escaping artefacts, and
every option has a help text."""

from __future__ import annotations

import argparse
import importlib
import os
import re
import subprocess
import sys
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


CONSOLE_SCRIPT = """
import os, signal, sys
AT = sys.argv.pop()
WRAPPED = sys.argv.pop() == "wrapped"
def interrupt(event, args):   # Ctrl-C at one import of the start
    if event == "import" and args[0] == AT:
        if not WRAPPED:
            os.kill(os.getpid(), signal.SIGINT)
        try:   # as Python 3.11 reports Ctrl-C inside a dataclass field's __set_name__
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise RuntimeError("Error calling __set_name__ on 'Field' instance 'options'") from exc
sys.addaudithook(interrupt)
from {module} import {func}   # what pip's console script does, then sys.exit(main())
sys.exit({func}())
"""


@pytest.mark.parametrize(("at", "how"), [("gymnasium", "signal"), ("hubev_gym.envs.specs", "signal"),
                                         ("hubev_gym.registry", "signal"), ("numba", "signal"),
                                         ("hubev_gym.envs.specs", "wrapped")])
def test_ctrl_c_while_a_command_starts_is_one_line_and_exit_130(tmp_path, at, how):
    """``import hubev_gym`` (gymnasium, the env registrations), the command's own imports (the
    registry, numba's cached kernels), also when Python wraps the interrupt in another error: one
    line, exit 130, not an import traceback."""
    module, func = console_scripts()["hubev-leaderboard"].split(":")
    script = tmp_path / "hubev-leaderboard"
    script.write_text(CONSOLE_SCRIPT.format(module=module, func=func))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    run = subprocess.run([sys.executable, str(script), "--help", how, at], env=env, capture_output=True,
                         text=True, timeout=300)
    assert (run.stderr, run.returncode) == ("hubev-leaderboard: interrupted\n", 130)
    assert run.stdout == ""


def test_an_error_raised_while_handling_ctrl_c_is_an_interrupt(capsys):
    from hubev_gym.cli import cli

    @cli("hubev-x")
    def main(argv=None):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:   # a lazy import inside main, interrupted
            raise RuntimeError("Error calling __set_name__ on 'Field' instance 'options'") from exc

    assert main([]) == 130
    assert capsys.readouterr().err == "hubev-x: interrupted\n"

    @cli("hubev-x")
    def bug(argv=None):
        raise RuntimeError("a bug keeps its traceback")

    with pytest.raises(RuntimeError, match="a bug"):
        bug([])
