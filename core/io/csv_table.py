"""The one CSV writer (and its reader): a header and rows, None as an empty cell, written atomically."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from armlaws.core.io.atomic import write_text


def write_csv(path, header, rows) -> Path:
    """Write a table: ``header`` (column names), then ``rows`` (sequences of cells).

    A cell None becomes empty; numbers are written as Python prints them (floats round-trip).
    """
    buf = io.StringIO(newline="")
    writer = csv.writer(buf)
    writer.writerow(list(header))
    for row in rows:
        writer.writerow(["" if cell is None else cell for cell in row])
    return write_text(path, buf.getvalue())


def write_dict_rows(path, columns, rows) -> Path:
    """Write ``rows`` (dicts) over ``columns``; a missing key is an empty cell."""
    return write_csv(path, columns, ([row.get(c) for c in columns] for row in rows))


def read_table(path) -> tuple:
    """(columns, rows) of a CSV file, each row a dict of text cells."""
    with Path(path).open(newline="") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or []), list(reader)
