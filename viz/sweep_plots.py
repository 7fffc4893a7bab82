"""Summary plots of a sweep: each summary metric against each axis."""

from __future__ import annotations

import json
from pathlib import Path

from armlaws.core.io.atomic import make_folder
from armlaws.core.io.csv_table import read_table
from armlaws.viz.plots import pyplot, save_figure, tight_layout


def _value(text):
    """A table cell as a number when it is one, else its text (None for empty)."""
    if text in ("", None):
        return None
    try:
        return float(text)
    except ValueError:
        return text


def save_summary_plots(table_csv, axes, metrics, out_dir) -> list:
    """One PNG per (metric, axis): the metric of every finished point against the axis.

    Numeric axes are scatter plots; other axes (law names, lists) are categories.
    Returns the files written.
    """
    plt = pyplot()

    _, rows = read_table(table_csv)
    out_dir = Path(out_dir)
    make_folder(out_dir)
    written = []
    for axis in axes:
        xs_all = [_value(r.get(axis)) for r in rows]
        numeric = all(isinstance(x, float) for x in xs_all if x is not None)
        categories = sorted({str(x) for x in xs_all if x is not None})
        for metric in metrics:
            pts = [(x, _value(r.get(metric))) for x, r in zip(xs_all, rows, strict=True)]
            pts = [(x, y) for x, y in pts if x is not None and isinstance(y, float)]
            if not pts:
                continue
            fig, ax = plt.subplots(figsize=(5, 3.5))
            if numeric:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o", alpha=0.7)
            else:
                pos = {c: i for i, c in enumerate(categories)}
                ax.plot([pos[str(p[0])] for p in pts], [p[1] for p in pts], "o", alpha=0.7)
                ax.set_xticks(range(len(categories)))
                ax.set_xticklabels([c if len(c) < 16 else json.dumps(c)[:14] + "…"
                                    for c in categories], rotation=30, ha="right")
            ax.set_xlabel(axis)
            ax.set_ylabel(metric)
            ax.grid(True, alpha=0.3)
            tight_layout(fig)
            path = out_dir / f"{metric.replace('.', '_')}__vs__{axis.replace('.', '_')}.png"
            save_figure(fig, path, dpi=90)
            plt.close(fig)
            written.append(path)
    return written
