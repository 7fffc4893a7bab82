"""The sensing study's figure: the step as the controller sees the arm (``armlaws.lab.studies.sensing``)."""

from __future__ import annotations

from pathlib import Path

from armlaws.viz.plots import pyplot, save_figure


def save_sensing(study: dict, path, titles: dict, joint: str) -> Path:
    """Three panels of ``joint``'s step [rad] against time [s]: each law under each sensing row,
    and the MK4 route's outer laws."""
    plt = pyplot()
    laws = list(dict.fromkeys(r["law"] for r in study["sensing"]))
    fig, axes = plt.subplots(1, len(laws) + 1, figsize=(5.0 * (len(laws) + 1), 4.0))
    for ax, law in zip(axes, laws, strict=False):
        for r in (r for r in study["sensing"] if r["law"] == law):
            traj = r["result"].trajectory
            ax.plot(traj.t, traj.q[:, traj.joint_names.index(joint)], label=r["title"], lw=1.0)
        ax.set_title(f"{titles[law]}, {joint} step")
    for r in study["mk4"]:
        traj = r["result"].trajectory
        axes[-1].plot(traj.t, traj.q[:, traj.joint_names.index(joint)], label=r["outer_law"], lw=1.0)
    axes[-1].set_title("MK4 route: set-points at 55 ms")
    for ax in axes:
        ax.set_xlabel("t [s]")
        ax.set_ylabel("q [rad]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small")
    return save_figure(fig, path)
