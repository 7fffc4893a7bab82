"""Flat figures of finished runs (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import io
from pathlib import Path

from armlaws.core.io.atomic import write_bytes
from armlaws.sim.kinematics.tool import metrics, motion_plane


def save_figure(fig, path, dpi: int = 110) -> Path:
    """Write ``fig`` as a PNG atomically (``armlaws.core.io.atomic``): a failed write leaves no
    truncated file and says which file in one line."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return write_bytes(path, buffer.getvalue())


def tight_layout(fig, **kwargs) -> None:
    """``fig.tight_layout(**kwargs)``'s layout, leaving the figure no layout engine.

    ``Figure.tight_layout`` leaves a placeholder engine behind, and ``savefig`` draws a figure that has
    an engine once before its real draw (for the engine, which here has nothing left to do): a
    quarter of a response figure's save. The PNG's bytes are the same either way.
    """
    from matplotlib.layout_engine import TightLayoutEngine  # matplotlib only when a figure is drawn

    TightLayoutEngine(**kwargs).execute(fig)


def pyplot():
    try:
        import matplotlib  # matplotlib only when a figure is drawn
    except ModuleNotFoundError:
        raise ModuleNotFoundError("plots need matplotlib: pip install matplotlib") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # matplotlib only when a figure is drawn

    return plt


# [joints] a legend of more names than this fills panel (a) (a 100-joint chain's covered the figure
# and made matplotlib warn that the layout could not be applied); the CSV names every joint.
MAX_LEGEND = 12


def response_figure(trajectory, title: str = "", tool_path=None):
    """Each joint's angle against its reference (a), and its torque (b), as the paper's figures;
    with ``tool_path``, the tool's path against its reference in the plane of the motion (c).

    Parameters
    ----------
    trajectory : armlaws.sim.trajectory.Trajectory
    title : str
    tool_path : dict, optional
        ``armlaws.sim.kinematics.tool.track`` of the run.
    """
    plt = pyplot()
    if tool_path is None:
        fig, (ax_q, ax_tau) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    else:
        fig = plt.figure(figsize=(8, 11))
        ax_q = fig.add_subplot(3, 1, 1)
        ax_tau = fig.add_subplot(3, 1, 2, sharex=ax_q)
        _tool_path_panel(fig.add_subplot(3, 1, 3), tool_path)
    for j, name in enumerate(trajectory.joint_names):
        (line,) = ax_q.plot(trajectory.t, trajectory.q[:, j], label=name)
        ax_q.plot(trajectory.t, trajectory.q_ref[:, j], "--", color=line.get_color(), lw=0.9)
        ax_tau.plot(trajectory.t, trajectory.tau[:, j], color=line.get_color(), label=name)
    ax_q.set_ylabel("joint angle [rad] (dashed: reference)")
    ax_q.set_title(f"(a) Trajectory tracking{': ' + title if title else ''}")
    if len(trajectory.joint_names) <= MAX_LEGEND:
        ax_q.legend(loc="best", fontsize="small")
    ax_q.grid(alpha=0.3)
    ax_tau.set_ylabel("torque [N m]")
    ax_tau.set_xlabel("time [s]")
    ax_tau.set_title("(b) Corresponding torques")
    ax_tau.grid(alpha=0.3)
    tight_layout(fig)
    return fig



def _tool_path_panel(ax, tool_path) -> None:
    """(c): reference and actual tool path [mm] in the plane of the motion."""
    origin, basis, labels = motion_plane(tool_path)
    ref = (tool_path["reference"] - origin) @ basis.T * 1e3
    act = (tool_path["actual"] - origin) @ basis.T * 1e3
    ax.plot(ref[:, 0], ref[:, 1], "--", color="0.3", lw=1.2, label="reference")
    ax.plot(act[:, 0], act[:, 1], color="tab:red", lw=1.0, label="tool")
    ax.plot(*ref[0], "o", color="0.3", ms=4)
    m = metrics(tool_path)
    ax.set_title(f"(c) Tool path of frame {tool_path['frame']!r}: RMS error "
                 f"{m['rms_error_mm']:.3g} mm, max {m['max_error_mm']:.3g} mm")
    ax.set_xlabel(f"{labels[0]} [mm] from the path's centre")
    ax.set_ylabel(f"{labels[1]} [mm]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize="small")
    ax.grid(alpha=0.3)


def save_response(trajectory, path, title: str = "", tool_path=None) -> Path:
    """Write ``response_figure`` as a PNG; returns the path."""
    plt = pyplot()
    fig = response_figure(trajectory, title, tool_path)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)


def save_lines(x, series: dict, path, xlabel: str, ylabel: str, title: str = "",
               logx: bool = False, marker: str = "o") -> Path:
    """Plot several y(x) series (name -> list, None for missing points) into a PNG."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for name, ys in series.items():
        pts = [(a, b) for a, b in zip(x, ys, strict=True) if b is not None]
        if pts:
            ax.plot(*zip(*pts, strict=True), marker=marker, label=name)
    if logx:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    if len(series) > 1:
        ax.legend(fontsize="small")
    tight_layout(fig)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)


def save_curves(curves: dict, path, xlabel: str, ylabel: str, title: str = "", points=None,
                xlim=None, ylim=None) -> Path:
    """Plot curves with their own x (label -> (x, y) arrays) and marked points
    (label -> (x, y)) into a PNG; returns the path."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for name, (xs, ys) in curves.items():
        if len(xs):
            ax.plot(xs, ys, lw=1.4, label=name)
    for name, (px, py) in (points or {}).items():
        ax.plot([px], [py], "k*", ms=12, label=name)
    if xlim is not None:
        ax.set_xlim(*xlim)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    tight_layout(fig)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)
