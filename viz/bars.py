"""Table III as a bar chart: the paper's step-response figures beside ours."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armlaws.sim.errors import ConfigError
from armlaws.viz.plots import _pyplot, save_figure

SERIES = (  # key, label, colour, hatch
    ("paper_hinf", "H-inf, paper", "#9ecae1", "//"),
    ("ours_hinf", "H-inf, ours", "#3182bd", ""),
    ("paper_mpc", "MPC, paper", "#fdae6b", "//"),
    ("ours_mpc", "MPC, ours", "#e6550d", ""),
)


def _value(row, key):
    value = row.get(key)
    if value is None:
        return np.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"Table III row {row.get('parameter')!r}: {key}={value!r} "
                          "is not a number") from None


def table3_figure(rows):
    """Grouped bars of Table III, one panel per parameter (units differ).

    Parameters
    ----------
    rows : list of dict
        Each ``{"parameter": str, "paper_hinf", "ours_hinf", "paper_mpc",
        "ours_mpc": float or None}``, optionally ``"unit": str``; e.g.
        ``{"parameter": "rise time", "unit": "s", "paper_hinf": 4.305, ...}``.
        None draws no bar and writes "n/a".

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not rows:
        raise ConfigError("table3_figure needs at least one row")
    for row in rows:
        if "parameter" not in row:
            raise ConfigError(f"Table III row {row!r} has no 'parameter'")
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(rows), figsize=(2.6 * len(rows) + 1.0, 3.6), squeeze=False)
    x = np.arange(len(SERIES))
    for ax, row in zip(axes[0], rows, strict=True):
        values = np.array([_value(row, key) for key, *_ in SERIES])
        top = np.nanmax(np.abs(values)) if np.any(np.isfinite(values)) else 1.0
        for i, (_, label, colour, hatch) in enumerate(SERIES):
            v = values[i]
            if np.isfinite(v):
                ax.bar(x[i], v, color=colour, hatch=hatch, edgecolor="#333333", linewidth=0.6,
                       label=label)
                ax.annotate(f"{v:.3g}", (x[i], v), ha="center", va="bottom", fontsize=8,
                            xytext=(0, 2), textcoords="offset points")
            else:
                ax.bar(x[i], 0.0, color=colour, label=label)
                ax.annotate("n/a", (x[i], 0.0), ha="center", va="bottom", fontsize=8,
                            xytext=(0, 2), textcoords="offset points")
        unit = row.get("unit")
        ax.set_title(row["parameter"] + (f" [{unit}]" if unit else ""), fontsize=10)
        ax.set_xticks(x, ["H-inf\npaper", "H-inf\nours", "MPC\npaper", "MPC\nours"], fontsize=8)
        ax.set_ylim(min(0.0, np.nanmin(values) * 1.15 if np.any(np.isfinite(values)) else 0.0),
                    top * 1.18 if top > 0 else 1.0)
        ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(SERIES), fontsize=8, frameon=False)
    fig.suptitle("Table III: step response, paper vs. this reproduction", fontsize=11)
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    return fig


def table3_bar_chart(rows, path) -> Path:
    """Write ``table3_figure(rows)`` as a PNG; returns the path."""
    plt = _pyplot()
    fig = table3_figure(rows)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
