"""Check that a report parses as Markdown with the tables it means to have.

Two checks, the second only where `markdown-it-py` is installed (the test extra should carry it):

- a small GFM-table reader: every block of lines starting with `|` must be a table — a header row,
  a delimiter row with as many cells, and body rows with as many cells (cells split on `|` not
  escaped by a backslash, as GFM does);
- markdown-it-py's CommonMark parser with its GFM table rule: as many tables as the reader found,
  each with the header's number of columns in every row. An unescaped `|` in a header makes the
  header wider than the delimiter row and GFM then sees no table at all; one in a body cell shifts
  the row (GFM drops the excess cells silently).
"""
from __future__ import annotations

import re

_SPLIT = re.compile(r"(?<!\\)\|")
_DELIMITER_CELL = re.compile(r"^\s*:?-{3,}:?\s*$")


def split_row(line: str) -> list[str]:
    """Cells of a GFM table row (outer pipes optional, `\\|` is not a separator)."""
    text = line.strip()
    if text.startswith("|"):
        text = text[1:]
    if text.endswith("|") and not text.endswith("\\|"):
        text = text[:-1]
    return [c.strip() for c in _SPLIT.split(text)]


def _blocks(text: str):
    """Consecutive lines starting with '|' outside fenced code, with the line number of the first."""
    block, start, fenced = [], 0, False
    for number, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
        if not fenced and line.lstrip().startswith("|"):
            if not block:
                start = number
            block.append(line)
            continue
        if block:
            yield start, block
            block = []
    if block:
        yield start, block


def gfm_tables(text: str) -> list[dict]:
    """Every table of the text as {line, header, rows}; AssertionError naming the line if a block
    of '|' lines is not a well-formed table."""
    tables = []
    for start, block in _blocks(text):
        assert len(block) >= 2, f"line {start}: a lone '|' line is not a table: {block[0]!r}"
        header, delimiter = split_row(block[0]), split_row(block[1])
        assert all(_DELIMITER_CELL.match(c) for c in delimiter), \
            f"line {start + 1}: second row of a table must be its delimiter row: {block[1]!r}"
        assert len(delimiter) == len(header), \
            f"line {start}: header has {len(header)} cells, delimiter row {len(delimiter)}: {block[0]!r}"
        rows = [split_row(line) for line in block[2:]]
        for offset, row in enumerate(rows, 2):
            assert len(row) == len(header), \
                f"line {start + offset}: {len(row)} cells, header {len(header)}: {block[offset]!r}"
        tables.append({"line": start, "header": header, "rows": rows})
    return tables


def markdown_it_tables(text: str) -> list[dict] | None:
    """Tables as markdown-it-py parses them ({header: n cells, rows: [n cells, …]}), None if it is
    not installed."""
    try:
        from markdown_it import MarkdownIt
    except ImportError:
        return None
    tokens = MarkdownIt("commonmark").enable("table").parse(text)
    tables, current, row = [], None, None
    for token in tokens:
        if token.type == "table_open":
            current = {"header": 0, "rows": []}
        elif token.type == "tr_open":
            row = 0
        elif token.type in ("th_open", "td_open"):
            row += 1
        elif token.type == "tr_close":
            if current["header"] == 0 and not current["rows"]:
                current["header"] = row
            else:
                current["rows"].append(row)
        elif token.type == "table_close":
            tables.append(current)
    return tables


def check_report(text: str) -> int:
    """Assert the report's tables are well formed (both checks); returns how many there are."""
    tables = gfm_tables(text)
    parsed = markdown_it_tables(text)
    if parsed is not None:
        assert len(parsed) == len(tables), f"markdown-it finds {len(parsed)} tables, the text has {len(tables)} blocks"
        for mine, theirs in zip(tables, parsed):
            assert theirs["header"] == len(mine["header"]), (mine["line"], mine["header"])
            assert len(theirs["rows"]) == len(mine["rows"]), mine["line"]
    return len(tables)
