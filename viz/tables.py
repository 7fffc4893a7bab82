"""Tables of results as Markdown and CSV."""

from __future__ import annotations

from pathlib import Path

from armlaws.core.io.csv_table import write_dict_rows


def fmt(value, digits: int = 4) -> str:
    """A cell: numbers to ``digits`` significant figures, None as an em dash."""
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def markdown(rows, columns, headers=None, digits: int = 4) -> str:
    """A Markdown table of ``rows`` (dicts) over ``columns`` (keys), numbers to ``digits``
    significant figures."""
    headers = headers or columns
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(fmt(row.get(c), digits) for c in columns) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_csv(rows, columns, path) -> Path:
    """Write ``rows`` (dicts) as CSV with the given columns; None becomes an empty cell
    (``armlaws.core.io.csv_table``, the one CSV writer)."""
    return write_dict_rows(path, columns, rows)
