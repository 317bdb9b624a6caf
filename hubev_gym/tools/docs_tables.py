"""The manual's tables that describe code, generated from the code.

A page (``README.md`` or ``docs/*.md``) holds each table between two markers::

    <!-- generated: NAME -->
    ...
    <!-- end generated -->

and :data:`BLOCKS` maps ``NAME`` to the function that returns its Markdown. Every block comes
from a registry or a module's own table: the env-spec table (:mod:`hubev_gym.envs.specs`), the
observation features (:mod:`hubev_gym.envs.observations`), the action modes
(:mod:`hubev_gym.actions.registry`), the step info (:mod:`hubev_gym.envs.step_info`), the
termination reasons (:mod:`hubev_gym.status`), the episode metrics (:mod:`hubev_gym.metrics`) and
the families' criteria (:mod:`hubev_gym.criteria`), the policy registry
(:mod:`hubev_gym.registry`) and the console commands (``pyproject.toml``'s scripts and their
modules' docstrings).

    python -m hubev_gym.tools.docs_tables --check   # exit 1 naming every stale block
    python -m hubev_gym.tools.docs_tables --write   # rewrite the blocks in place

``tests/test_docs_generated.py`` regenerates each block and compares. :func:`on_page_markdown` is
also the MkDocs hook (``mkdocs.yml``) that puts ``CHANGELOG.md`` on the manual's changelog page.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import re
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BEGIN = re.compile(r"<!-- generated: ([\w-]+) -->\n")
END = "<!-- end generated -->"


def _table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _docstring_rows(doc: str) -> list[tuple[str, ...]]:
    """The rows (one string per column) of the first reStructuredText simple table in ``doc``; a
    row whose first column is empty continues the previous one."""
    lines = doc.splitlines()
    rules = [i for i, line in enumerate(lines) if re.fullmatch(r"=+( +=+)+", line.strip())]
    if len(rules) < 3:
        raise ValueError("no simple table in the docstring")
    spans = [m.span() for m in re.finditer(r"=+", lines[rules[0]])]
    spans[-1] = (spans[-1][0], 10_000)
    rows: list[tuple[str, ...]] = []
    for line in lines[rules[1] + 1 : rules[2]]:
        cells = tuple(" ".join(line[a:b].split()) for a, b in spans)
        if cells[0] or not rows:
            rows.append(cells)
        else:
            rows[-1] = tuple(" ".join(filter(None, (p, c))) for p, c in zip(rows[-1], cells, strict=True))
    return rows


def _rst_to_md(text: str) -> str:
    """``code`` and :role:`name` of reStructuredText as Markdown code."""
    text = re.sub(r":\w+:`~?([^`]+)`", r"`\1`", text)
    return text.replace("``", "`")


# ------------------------------------------------------------------------------------ envs
def env_ids() -> str:
    """Every registered id: its scenario, family, idle model and step limit."""
    from hubev_gym.envs.specs import markdown_table

    return markdown_table()


def env_scenarios() -> str:
    """Each id's scenario file and its options besides the scenario."""
    from hubev_gym.envs.specs import ENV_SPECS

    rows = [
        (
            f"`{s.id}`",
            f"`configs/scenarios/{s.scenario}.yaml`",
            ", ".join(f"`{k}={v!r}`" for k, v in s.options.items()) or "—",
        )
        for s in ENV_SPECS
    ]
    return _table(("id", "scenario file", "options besides the scenario"), rows)


def observation() -> str:
    """The observation entries: index, name, unit and scale (default vehicle and controller)."""
    from hubev_gym.config import load_scenario
    from hubev_gym.envs.observations import (
        FAULT_FEATURES,
        SCALAR_FEATURES,
        WHEEL_FEATURES,
        observation_names,
        observation_scales,
    )

    names = observation_names(True)
    scales = observation_scales(load_scenario("dlc_high_mu"), True)
    rows, i = [], 0
    for name, unit, _ in SCALAR_FEATURES:
        assert names[i] == name
        rows.append((str(i), f"`{name}`", unit, f"{scales[i]:g}"))
        i += 1
    for group, note in ((WHEEL_FEATURES, ""), (FAULT_FEATURES, " (fault ids only)")):
        for name, unit, _ in group:
            assert names[i] == f"{name}_fl"
            rows.append((f"{i}-{i + 3}", f"`{name}_<wheel>`{note}", unit, f"{scales[i]:g}"))
            i += 4
    assert i == len(names)
    return _table(("index", "name", "unit", "scale"), rows)


def action_modes() -> str:
    """The action modes of the registry: shape, the torques they give, each entry's name and unit."""
    from hubev_gym.actions.registry import action_mode, action_mode_names

    rows = []
    for name in action_mode_names():
        m = action_mode(name)
        rows.append(
            (
                f"`{name}`",
                f"Box(−1, 1, {m.shape})",
                _rst_to_md(m.doc),
                "; ".join(f"`{n}` [{u}]" for n, u in zip(m.names, m.units, strict=True)),
                "yes" if m.reports_demand_reachable else "no",
            )
        )
    return _table(("`action_mode`", "space", "wheel torques", "entries (`action_names` [what a = ±1 means])",
                   '`info["demand_reachable"]`'), rows)


def info_keys() -> str:
    """The keys of a step's info (the :mod:`hubev_gym.envs.step_info` table, checked against
    :class:`~hubev_gym.envs.step_info.StepInfo`'s keys)."""
    from hubev_gym.envs import step_info
    from hubev_gym.envs.reward import COST_NAMES, TERM_NAMES

    rows = _docstring_rows(step_info.__doc__ or "")
    keys = [k for row in rows for k in re.findall(r"``(\w+)``", row[0])]
    code = step_info.StepInfo(True, True, True, scenario_draw=True).keys
    if sorted(keys) != sorted(code):
        raise ValueError(f"hubev_gym.envs.step_info's table lists {keys}, StepInfo has {code}")
    table = _table(("key", "one env", "vector env (N copies)"), [tuple(map(_rst_to_md, r)) for r in rows])
    return (
        f"{table}\n\n`reward_terms`: {', '.join(f'`{t}`' for t in TERM_NAMES)}; `costs`: "
        f"{', '.join(f'`{c}`' for c in COST_NAMES)}. The episode's summary is "
        "`env.unwrapped.episode_metrics()`, not an info key."
    )


def termination_reasons() -> str:
    """:class:`~hubev_gym.status.TerminationReason`: value, how the env reports it, meaning."""
    from hubev_gym.status import TerminationReason

    source = inspect.getsource(TerminationReason)
    comments = dict(re.findall(r'^\s+[A-Z_]+ = "(\w+)"\s+# (.*)$', source, re.M))
    rows = []
    for r in TerminationReason:
        flag = "terminated" if r.failed else ("truncated" if r.truncated else "— (episode goes on)")
        rows.append((f"`{r.value}`", flag, comments.get(r.value, "")))
    return _table(("`termination_reason`", "step flag", "when"), rows)


def metrics() -> str:
    """The episode metrics (the :mod:`hubev_gym.metrics` table) and the families' criteria."""
    from hubev_gym import metrics as m
    from hubev_gym.criteria import families

    rows = [
        (", ".join(f"`{n.strip()}`" for n in name.split(",")), _rst_to_md(what))
        for name, what in _docstring_rows(m.__doc__ or "")
    ]
    crit = [
        (f"`{f.name}`", " ".join(f"`{n}`" for n in f.criteria.names))
        for f in families()
        if f.criteria is not None
    ]
    return (
        _table(("metric", "meaning"), rows) + "\n\nAdded by a scenario family "
        '(`episode_metrics()` of its ids):\n\n' + _table(("family", "criteria metrics"), crit)
    )


def families_table() -> str:
    """Every registered scenario family: what it tests, its module, prefix and ids."""
    from hubev_gym.criteria import families
    from hubev_gym.envs.specs import env_ids as ids_of

    rows = [
        (
            f"`{f.name}`",
            f.doc,
            f"`{f.module}`",
            f"`{f.prefix}`" if f.prefix else "—",
            ", ".join(f"`{i}`" for i in ids_of(f.name)) or "—",
        )
        for f in families()
    ]
    return _table(("family", "what it tests", "module", "metric prefix", "ids"), rows)


def _range(meta) -> str:
    lo = (
        f"≥ {meta['ge']:g}"
        if meta.get("ge") is not None
        else (f"> {meta['gt']:g}" if meta.get("gt") is not None else "")
    )
    hi = (
        f"≤ {meta['le']:g}"
        if meta.get("le") is not None
        else (f"< {meta['lt']:g}" if meta.get("lt") is not None else "")
    )
    return ", ".join(p for p in (lo, hi) if p) or "any"


def config_fields() -> str:
    """Every numeric env option and config field ``gym.make`` takes, with its allowed range (the
    loader's bounds, :func:`hubev_gym.config.fields.bounded`)."""
    from hubev_gym.tools.fuzz.bounds import swept_fields

    rows = []
    for path, tp, meta in swept_fields():
        kind = tp.__name__ if isinstance(tp, type) else "tuple of float"
        rows.append((f"`{path}`", kind, _range(meta)))
    return _table(("option or field (as `gym.make` takes it)", "type", "allowed range"), rows)


# -------------------------------------------------------------------------------- policies
def policies() -> str:
    """The policy registry's shipped policies (entry points in hubev_gym, baselines or agents; a
    file loader last, wherever its import put it): name, what it is, entry point, keyword arguments."""
    from hubev_gym.registry import policy_registry

    shipped = ("hubev_gym.", "baselines.", "agents.")
    specs = [policy_registry[name] for name in policy_registry]
    specs = [s for s in specs if not isinstance(s.entry_point, str) or s.entry_point.startswith(shipped)]
    specs.sort(key=lambda s: s.file_pattern is not None)  # file loaders last, whenever imported
    rows = []
    for s in specs:
        name = s.name
        label = f"`{name}`" + (f" (files `{s.file_pattern}`)" if s.file_pattern else "")
        entry = s.entry_point if isinstance(s.entry_point, str) else s.entry_point.__qualname__
        kwargs = ", ".join(f"`{k}={v!r}`" for k, v in s.kwargs.items() if k != "name") or "—"
        rows.append((label, s.description, f"`{entry}`", kwargs))
    return _table(("name", "what it is", "entry point", "keyword arguments"), rows)


# -------------------------------------------------------------------------------- commands
def commands() -> str:
    """The console commands of ``pyproject.toml``, one line each from their modules' docstrings."""
    section = (ROOT / "pyproject.toml").read_text().split("[project.scripts]\n", 1)[1].split("\n[", 1)[0]
    rows = []
    for name, target in re.findall(r'^([\w-]+) = "([\w.:]+)"', section, re.M):
        module = target.split(":")[0]
        source = (ROOT / Path(*module.split("."))).with_suffix(".py").read_text()
        doc = " ".join((ast.get_docstring(ast.parse(source)) or "").split("\n\n", 1)[0].split())
        line = re.sub(r"^``[\w-]+``:\s*", "", doc)
        line = re.sub(r"\s*\(:mod:`[^`]+`\)\.?$", "", line)
        rows.append((f"`{name}`", line, f"`{module}`"))
    return _table(("command", "what it does", "module"), rows)


BLOCKS: dict[str, Callable[[], str]] = {
    "env-ids": env_ids,
    "env-scenarios": env_scenarios,
    "observation": observation,
    "action-modes": action_modes,
    "info-keys": info_keys,
    "termination-reasons": termination_reasons,
    "metrics": metrics,
    "families": families_table,
    "policies": policies,
    "commands": commands,
    "config-fields": config_fields,
}
"""Block name → the function that returns its Markdown."""


def pages() -> list[Path]:
    """The pages that may hold blocks: README.md and every docs/*.md."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def blocks_in(text: str) -> list[tuple[str, str]]:
    """(name, content) of every block of ``text``, in order."""
    found = []
    for match in BEGIN.finditer(text):
        end = text.find(END, match.end())
        if end < 0:
            raise ValueError(f"block {match.group(1)!r} has no {END!r}")
        found.append((match.group(1), text[match.end() : end].rstrip("\n")))
    return found


def regenerate(text: str, made: dict[str, str] | None = None) -> str:
    """``text`` with every block's content replaced by its generator's (``made`` caches them)."""
    made = {} if made is None else made

    def fill(match: re.Match) -> str:
        name = match.group(1)
        if name not in BLOCKS:
            raise ValueError(f"unknown generated block {name!r} (known: {', '.join(BLOCKS)})")
        if name not in made:
            made[name] = BLOCKS[name]()
        return f"<!-- generated: {name} -->\n{made[name]}\n{END}"

    return re.sub(r"<!-- generated: ([\w-]+) -->\n.*?" + re.escape(END), fill, text, flags=re.S)


def stale_pages() -> list[str]:
    """``page: block`` of every block whose content is not its generator's."""
    made: dict[str, str] = {}
    stale = []
    for page in pages():
        text = page.read_text(encoding="utf-8")
        new = dict(blocks_in(regenerate(text, made)))
        stale += [f"{page.relative_to(ROOT)}: {n}" for n, c in blocks_in(text) if c != new[n]]
    return stale


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ARG001 - MkDocs hook
    """MkDocs hook: the changelog page gets ``CHANGELOG.md`` (its title dropped)."""
    if page.file.src_uri != "changelog.md":
        return markdown
    body = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8").split("\n", 1)[1]
    return markdown.rstrip("\n") + "\n" + body


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m hubev_gym.tools.docs_tables",
        description="Check or rewrite the manual's generated tables.",
    )
    ap.add_argument("--write", action="store_true", help="rewrite the stale blocks in place")
    ap.add_argument("--check", action="store_true", help="exit 1 if a block is stale (the default)")
    args = ap.parse_args(argv)
    if args.write:
        made: dict[str, str] = {}
        for page in pages():
            text = page.read_text(encoding="utf-8")
            new = regenerate(text, made)
            if new != text:
                page.write_text(new, encoding="utf-8")
                print(f"wrote {page.relative_to(ROOT)}")
        return 0
    stale = stale_pages()
    for line in stale:
        print(f"stale: {line}", file=sys.stderr)
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
