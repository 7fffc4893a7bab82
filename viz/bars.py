"""Table III as a bar chart: the paper's step-response figures beside ours (one or more MPC readings)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.io.atomic import make_folder
from armlaws.viz.plots import pyplot, save_figure, tight_layout

SERIES = (  # key, label, colour, hatch, tick label
    ("paper_hinf", "H-inf, paper", "#9ecae1", "//", "H-inf\npaper"),
    ("ours_hinf", "H-inf, ours", "#3182bd", "", "H-inf\nours"),
    ("paper_mpc", "MPC, paper", "#fdae6b", "//", "MPC\npaper"),
    ("ours_mpc", "MPC, ours", "#e6550d", "", "MPC\nours"),
)
# colours of further "ours" series (MPC readings beyond the first), in order
READING_COLOURS = ("#e6550d", "#31a354", "#756bb1", "#636363", "#d6616b")


def mpc_reading_series(readings) -> list:
    """Bands for ``table3_figure``: H-infinity (paper, ours), then the paper's MPC and readings.

    Parameters
    ----------
    readings : list of (key, label, tick)
        Row key of each reading's value (e.g. ``"ours_mpc_positional"``), its legend
        label and its short tick label, in the order drawn.
    """
    mpc = (SERIES[2],) + tuple((key, label, READING_COLOURS[i % len(READING_COLOURS)], "", tick)
                               for i, (key, label, tick) in enumerate(readings))
    return [SERIES[:2], mpc]


def _value(row, key):
    value = row.get(key)
    if value is None:
        return np.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"Table III row {row.get('parameter')!r}: {key}={value!r} "
                          "is not a number") from None


def table3_figure(rows, series=SERIES, title="Table III: step response, paper vs. this reproduction",
                  bands=None):
    """Grouped bars of Table III, one panel per parameter (units differ).

    Parameters
    ----------
    rows : list of dict
        Each ``{"parameter": str, "paper_hinf", "ours_hinf", "paper_mpc",
        "ours_mpc": float or None}``, optionally ``"unit": str``; e.g.
        ``{"parameter": "rise time", "unit": "s", "paper_hinf": 4.305, ...}``.
        None draws no bar and writes "n/a".
    series : tuple of (key, label, colour, hatch, tick)
        The bars of each panel, in order (default ``SERIES``).
    title : str
    bands : list of series, optional
        One row of panels per entry, each with its own bars and scale (e.g. H-infinity
        above, the MPC readings of ``mpc_reading_series`` below); replaces ``series``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not rows:
        raise ConfigError("table3_figure needs at least one row")
    for row in rows:
        if "parameter" not in row:
            raise ConfigError(f"Table III row {row!r} has no 'parameter'")
    bands = [series] if bands is None else list(bands)
    plt = pyplot()
    width = 0.65 * max(len(b) for b in bands)  # [in] per panel: 2.6 for the four default bars
    fig, axes = plt.subplots(len(bands), len(rows), figsize=(max(width, 2.6) * len(rows) + 1.0,
                                                            3.2 * len(bands) + 0.4), squeeze=False)
    legend = {}
    for band, band_axes in zip(bands, axes, strict=True):
        for ax, row in zip(band_axes, rows, strict=True):
            _panel(ax, row, band)
        for handle, label in zip(*band_axes[0].get_legend_handles_labels(), strict=True):
            legend.setdefault(label, handle)
    n_series = len(legend)
    ncol = min(n_series, 4)
    fig.legend(list(legend.values()), list(legend), loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=11)
    rows_of_legend = -(-n_series // ncol)
    tight_layout(fig, rect=(0, (0.05 + 0.045 * rows_of_legend) / len(bands), 1, 1 - 0.05 / len(bands)))
    return fig


def _panel(ax, row, series) -> None:
    """One parameter's bars."""
    x = np.arange(len(series))
    values = np.array([_value(row, key) for key, *_ in series])
    top = np.nanmax(np.abs(values)) if np.any(np.isfinite(values)) else 1.0
    for i, (_, label, colour, hatch, _tick) in enumerate(series):
        v = values[i]
        if np.isfinite(v):
            ax.bar(x[i], v, color=colour, hatch=hatch, edgecolor="#333333", linewidth=0.6, label=label)
            ax.annotate(f"{v:.3g}", (x[i], v), ha="center", va="bottom", fontsize=8,
                        xytext=(0, 2), textcoords="offset points")
        else:
            ax.bar(x[i], 0.0, color=colour, label=label)
            ax.annotate("n/a", (x[i], 0.0), ha="center", va="bottom", fontsize=8,
                        xytext=(0, 2), textcoords="offset points")
    unit = row.get("unit")
    ax.set_title(row["parameter"] + (f" [{unit}]" if unit else ""), fontsize=10)
    ax.set_xticks(x, [tick for *_, tick in series], fontsize=8)
    ax.set_ylim(min(0.0, np.nanmin(values) * 1.15 if np.any(np.isfinite(values)) else 0.0),
                top * 1.18 if top > 0 else 1.0)
    ax.grid(axis="y", alpha=0.3)


def table3_bar_chart(rows, path, series=SERIES, **kwargs) -> Path:
    """Write ``table3_figure(rows, series, **kwargs)`` as a PNG; returns the path."""
    plt = pyplot()
    fig = table3_figure(rows, series, **kwargs)
    path = Path(path)
    make_folder(path.parent)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
