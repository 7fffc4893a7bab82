"""Flat figures of finished runs (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path


def _pyplot():
    try:
        import matplotlib
    except ModuleNotFoundError:
        raise ModuleNotFoundError("plots need matplotlib: pip install matplotlib") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def response_figure(trajectory, title: str = ""):
    """Each joint's angle against its reference (a), and its torque (b), as the paper's figures.

    Parameters
    ----------
    trajectory : sim.trajectory.Trajectory
    title : str
    """
    plt = _pyplot()
    fig, (ax_q, ax_tau) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for j, name in enumerate(trajectory.joint_names):
        (line,) = ax_q.plot(trajectory.t, trajectory.q[:, j], label=name)
        ax_q.plot(trajectory.t, trajectory.q_ref[:, j], "--", color=line.get_color(), lw=0.9)
        ax_tau.plot(trajectory.t, trajectory.tau[:, j], color=line.get_color(), label=name)
    ax_q.set_ylabel("joint angle [rad] (dashed: reference)")
    ax_q.set_title(f"(a) Trajectory tracking{': ' + title if title else ''}")
    ax_q.legend(loc="best", fontsize="small")
    ax_q.grid(alpha=0.3)
    ax_tau.set_ylabel("torque [N m]")
    ax_tau.set_xlabel("time [s]")
    ax_tau.set_title("(b) Corresponding torques")
    ax_tau.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def save_response(trajectory, path, title: str = "") -> Path:
    """Write ``response_figure`` as a PNG; returns the path."""
    plt = _pyplot()
    fig = response_figure(trajectory, title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def save_lines(x, series: dict, path, xlabel: str, ylabel: str, title: str = "",
               logx: bool = False, marker: str = "o") -> Path:
    """Plot several y(x) series (name -> list, None for missing points) into a PNG."""
    plt = _pyplot()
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
