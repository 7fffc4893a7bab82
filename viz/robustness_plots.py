"""Plots of the robustness study: RMS error per scenario and law, and one figure per scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armlaws.viz.plots import pyplot, save_figure, tight_layout


def save_plots(rows, results, cases, laws, out: Path) -> None:
    plt = pyplot()

    colors = dict(zip(laws, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    fig, ax = plt.subplots(figsize=(10, 4))
    width = 0.8 / max(1, len(laws))
    for i, law in enumerate(laws):
        values = [next(r["rms_error_rad"] for r in rows if r["scenario"] == c.name and r["law"] == law)
                  for c in cases]
        x = np.arange(len(cases)) + i * width
        ax.bar(x, [np.nan if v is None else v for v in values], width, label=law, color=colors[law])
        for xi, v, c in zip(x, values, cases, strict=True):
            status = next(r["status"] for r in rows if r["scenario"] == c.name and r["law"] == law)
            if status != "tracks":
                ax.text(xi, 0 if v is None else v, "x" if status.startswith("failed") else "o",
                        ha="center", va="bottom", fontsize=8)
    ax.set_xticks(np.arange(len(cases)) + 0.4 - width / 2, [c.name for c in cases])
    ax.set_ylabel("RMS tracking error [rad]")
    ax.set_title("RMS error per scenario (o: offset at the end, x: failed)")
    ax.legend(ncol=len(laws))
    tight_layout(fig)
    save_figure(fig, out / "summary.png", dpi=110)
    plt.close(fig)

    for case in cases:
        runs = {law: results.get((case.name, law)) for law in laws}
        any_run = next((r for r in runs.values() if r is not None), None)
        if any_run is None:
            continue
        names = any_run.trajectory.joint_names
        fig, axes = plt.subplots(len(names) + 1, 1, figsize=(8, 2.0 * (len(names) + 1)), sharex=True)
        for j, name in enumerate(names):
            axes[j].plot(any_run.trajectory.t, any_run.trajectory.q_ref[:, j], "k--", lw=1, label="q_ref")
            for law, res in runs.items():
                if res is not None and len(res.trajectory):
                    axes[j].plot(res.trajectory.t, res.trajectory.q[:, j], color=colors[law], label=law)
            axes[j].set_ylabel(f"{name} [rad]")
        for law, res in runs.items():
            if res is not None and len(res.trajectory):
                ratio = np.max(np.abs(res.trajectory.tau) / res.robot.limits.effort, axis=1)
                axes[-1].plot(res.trajectory.t, ratio, color=colors[law])
        axes[-1].axhline(1.0, color="r", lw=0.8)
        axes[-1].set_ylabel("max |tau| / limit")
        axes[-1].set_xlabel("t [s]")
        axes[0].legend(ncol=len(laws) + 1, fontsize=7)
        axes[0].set_title(f"{case.name}: {case.description}")
        tight_layout(fig)
        save_figure(fig, out / f"{case.name}.png", dpi=90)
        plt.close(fig)
