"""Text for the terminal: Markdown tables as plain columns, and the commands' ``--help`` formatter."""

from __future__ import annotations

import argparse
import re
import shutil
import textwrap
from collections.abc import Mapping

_CELL_BORDER = re.compile(r"(?<!\\)\|")  # a "|" that is not escaped
_MD_ESCAPE = re.compile(r"\\([\\`*_{}\[\]()#+\-.!|<>~])")
_NBSP = "\u00a0"  # textwrap does not break there
_RULE = re.compile(r"^:?-{3,}:?$")
_NUM = r"[-+]?\d[\d.,]*"
_NUMBER = re.compile(rf"^{_NUM}=?( ± {_NUM})?( \[{_NUM}, {_NUM}\])?( \(seeds {_NUM} to {_NUM}\))?$|^—$|^nan$")
"""A numeric cell (right-aligned): ``5``, ``5=`` (shared rank), ``1.5 ± 0.2``, ``90 [70, 97]``,
with a training-seed spread ``(seeds 1.2 to 1.8)``, ``—``."""


ARROWS = {1: "↑", -1: "↓"}
"""The mark a header gets by its column's direction: 1 = higher is better, −1 = lower is better."""
LEGEND = "↑ higher is better, ↓ lower is better"
"""The line printed under a table whose headers carry an arrow."""


def plain_text(md: str, better: Mapping[str, int] | None = None) -> str:
    """Markdown as terminal text: tables as aligned columns (numbers right-aligned) whose cells
    have no Markdown escapes (``\\|`` → ``|``), fitting the terminal's width (headers wrapped,
    then blocks of columns: :func:`_text_table`), headings without their ``#`` and underlined,
    code spans and bold without their markers. ``better`` maps a header (as printed: no escapes)
    to its direction (:data:`ARROWS`): the printed header gets the arrow, the Markdown keeps its
    own; a table with an arrowed header is followed by :data:`LEGEND`."""
    out: list[str] = []
    table: list[str] = []
    for line in md.splitlines():
        if line.lstrip().startswith("|"):
            table.append(line)
            continue
        if table:
            out += _text_table(table, better=better)
            table = []
        out += _text_line(line)
    if table:
        out += _text_table(table, better=better)
    return "\n".join(out)


def _unescape(text: str) -> str:
    return _MD_ESCAPE.sub(r"\1", text.replace("**", "").replace("`", ""))


def _text_line(line: str) -> list[str]:
    heading = re.match(r"^(#+)\s+(.*)$", line)
    if heading is None:
        return [_unescape(line)]
    title = _unescape(heading.group(2))
    return [title, ("=" if len(heading.group(1)) == 1 else "-") * len(title)]


def table_width() -> int:
    """Columns a terminal table may use: ``$COLUMNS`` or the terminal's width (80 when neither
    is known, e.g. output to a file), at least 40."""
    return max(shutil.get_terminal_size((80, 24)).columns, 40)


def _text_table(rows: list[str], width: int | None = None,
                better: Mapping[str, int] | None = None) -> list[str]:
    """A Markdown table as aligned columns fitting ``width`` (:func:`table_width`): headers wrap
    onto several lines to the width of their column's values, and a table still too wide is cut
    into blocks of columns, each repeating the first (the row's name). Headers named in
    ``better`` get their arrow (:data:`ARROWS`); any arrowed header adds :data:`LEGEND` below."""
    cells = [[_unescape(c.strip()) for c in _CELL_BORDER.split(r.strip().strip("|"))] for r in rows]
    cells = [r for r in cells if not all(_RULE.match(c) for c in r)]
    n = max(len(r) for r in cells)
    cells = [r + [""] * (n - len(r)) for r in cells]
    cells[0] = [_arrowed(h, (better or {}).get(h, 0)) for h in cells[0]]
    width = table_width() if width is None else width
    body = cells[1:]
    numeric = [all(_NUMBER.match(r[k]) for r in body) and len(cells) > 1 for k in range(n)]
    need = [max([len(r[k]) for r in body] + [_longest_word(cells[0][k])]) for k in range(n)]
    full = [max(len(r[k]) for r in cells) for k in range(n)]
    widths = full if sum(full) + 2 * (n - 1) <= width else need
    out: list[str] = []
    for group in _column_groups(widths, width):
        if out:
            out.append("")
        out += _block(cells, group, widths, numeric)
    if any(h.endswith(tuple(ARROWS.values())) for h in cells[0]):
        out.append(LEGEND)
    return out


def _arrowed(header: str, direction: int) -> str:
    """``header`` with the arrow of ``direction`` (none for 0 or when it already ends with one),
    bound to the last word by a no-break space so that wrapping never leaves it alone on a line."""
    if header.endswith(tuple(ARROWS.values())):
        return header[:-1].rstrip() + _NBSP + header[-1]
    return header if direction == 0 else f"{header}{_NBSP}{ARROWS[direction]}"


def _longest_word(text: str) -> int:
    return max((len(w) for w in text.split(" ")), default=0)


def _column_groups(widths: list[int], width: int) -> list[list[int]]:
    """Column indices per block: the first column, then as many of the others as fit ``width``."""
    groups: list[list[int]] = []
    current, used = [0], widths[0]
    for k in range(1, len(widths)):
        if used + 2 + widths[k] > width and len(current) > 1:
            groups.append(current)
            current, used = [0], widths[0]
        current.append(k)
        used += 2 + widths[k]
    groups.append(current)
    return groups


def _block(cells: list[list[str]], cols: list[int], widths: list[int], numeric: list[bool]) -> list[str]:
    """The columns ``cols`` of the table: the header wrapped to each column's width, a rule, the rows."""
    head = [[w.replace(_NBSP, " ") for w in textwrap.wrap(cells[0][k], widths[k], break_on_hyphens=False)]
            or [""] for k in cols]
    depth = max(len(h) for h in head)
    head = [[""] * (depth - len(h)) + h for h in head]  # headers end on the line above the rule

    def line(r: list[str]) -> str:
        return "  ".join(c.rjust(widths[k]) if numeric[k] else c.ljust(widths[k])
                         for c, k in zip(r, cols, strict=True)).rstrip()

    return ([line([h[i] for h in head]) for i in range(depth)] + ["  ".join("-" * widths[k] for k in cols)]
            + [line([r[k] for k in cols]) for r in cells[1:]])


class HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter without breaking lines at hyphens (env ids such as
    ``HubEV-Random-v0`` stay whole in ``--help``)."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        return textwrap.wrap(self._whitespace_matcher.sub(" ", text).strip(), width,
                             break_on_hyphens=False)

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return textwrap.fill(self._whitespace_matcher.sub(" ", text).strip(), width,
                             initial_indent=indent, subsequent_indent=indent, break_on_hyphens=False)
