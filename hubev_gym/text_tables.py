"""Text for the terminal: Markdown tables as plain columns, and the commands' ``--help`` formatter."""

from __future__ import annotations

import argparse
import re
import textwrap

_CELL_BORDER = re.compile(r"(?<!\\)\|")  # a "|" that is not escaped
_MD_ESCAPE = re.compile(r"\\([\\`*_{}\[\]()#+\-.!|<>~])")
_RULE = re.compile(r"^:?-{3,}:?$")
_NUM = r"[-+]?\d[\d.,]*"
_NUMBER = re.compile(rf"^{_NUM}=?( ± {_NUM})?( \[{_NUM}, {_NUM}\])?( \(seeds {_NUM} to {_NUM}\))?$|^—$|^nan$")
"""A numeric cell (right-aligned): ``5``, ``5=`` (shared rank), ``1.5 ± 0.2``, ``90 [70, 97]``,
with a training-seed spread ``(seeds 1.2 to 1.8)``, ``—``."""


def plain_text(md: str) -> str:
    """Markdown as terminal text: tables as aligned columns (numbers right-aligned) whose cells
    have no Markdown escapes (``\\|`` → ``|``), headings without their ``#`` and underlined, code
    spans and bold without their markers."""
    out: list[str] = []
    table: list[str] = []
    for line in md.splitlines():
        if line.lstrip().startswith("|"):
            table.append(line)
            continue
        if table:
            out += _text_table(table)
            table = []
        out += _text_line(line)
    if table:
        out += _text_table(table)
    return "\n".join(out)


def _unescape(text: str) -> str:
    return _MD_ESCAPE.sub(r"\1", text.replace("**", "").replace("`", ""))


def _text_line(line: str) -> list[str]:
    heading = re.match(r"^(#+)\s+(.*)$", line)
    if heading is None:
        return [_unescape(line)]
    title = _unescape(heading.group(2))
    return [title, ("=" if len(heading.group(1)) == 1 else "-") * len(title)]


def _text_table(rows: list[str]) -> list[str]:
    cells = [[_unescape(c.strip()) for c in _CELL_BORDER.split(r.strip().strip("|"))] for r in rows]
    cells = [r for r in cells if not all(_RULE.match(c) for c in r)]
    n = max(len(r) for r in cells)
    cells = [r + [""] * (n - len(r)) for r in cells]
    widths = [max(len(r[k]) for r in cells) for k in range(n)]
    numeric = [all(_NUMBER.match(r[k]) for r in cells[1:]) and len(cells) > 1 for k in range(n)]

    def line(r: list[str]) -> str:
        return "  ".join(c.rjust(w) if num else c.ljust(w)
                         for c, w, num in zip(r, widths, numeric, strict=True)).rstrip()

    return [line(cells[0]), "  ".join("-" * w for w in widths)] + [line(r) for r in cells[1:]]


class HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter without breaking lines at hyphens (env ids such as
    ``HubEV-Random-v0`` stay whole in ``--help``)."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        return textwrap.wrap(self._whitespace_matcher.sub(" ", text).strip(), width,
                             break_on_hyphens=False)

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return textwrap.fill(self._whitespace_matcher.sub(" ", text).strip(), width,
                             initial_indent=indent, subsequent_indent=indent, break_on_hyphens=False)
