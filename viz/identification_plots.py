"""The identification study's figure: base parameters, validation torques, and the step on three models."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armlaws.viz.plots import pyplot, save_figure, tight_layout


def save_identification(result, path) -> Path:
    """Draw ``armlaws.lab.studies.identification.StudyResult``: (top) each base parameter's
    identified and estimated value relative to the true one, (middle) the validation torques per
    joint, measured and predicted, (bottom) the paper's step per joint on the three models."""
    plt = pyplot()
    nv = len(result.joint_names)
    fig = plt.figure(figsize=(3.2 * nv, 9.5))
    grid = fig.add_gridspec(3, nv)
    ax = fig.add_subplot(grid[0, :])
    scale = np.max(np.abs(result.base_true))
    big = np.abs(result.base_true) > 1e-3 * scale  # ratios of near-zero parameters say nothing
    k = np.flatnonzero(big)
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.plot(k, result.base_estimated[big] / result.base_true[big], "s", color="tab:orange", label="estimates")
    ax.plot(k, result.base_identified[big] / result.base_true[big], "o", color="tab:blue", label="identified")
    ax.set_xticks(k, [result.base_names[i] for i in k], rotation=70, fontsize=7)
    ax.set_ylabel("value / true value")
    ax.set_title("Base parameters (those above 1e-3 of the largest)")
    ax.legend(fontsize=8)
    val = result.validation
    for j, name in enumerate(result.joint_names):
        ax = fig.add_subplot(grid[1, j])
        ax.plot(val["t"], val["measured"][:, j], color="k", lw=1.0, label="measured")
        ax.plot(val["t"], val["predicted"][:, j], color="tab:blue", lw=0.8, ls="--",
                label=f"identified ({100 * result.nrmse_identified[j]:.1f} %)")
        ax.plot(val["t"], val["estimated"][:, j], color="tab:orange", lw=0.8, ls=":",
                label=f"estimates ({100 * result.nrmse_estimated[j]:.1f} %)")
        ax.set_title(f"{name}: validation torque", fontsize=9)
        ax.set_xlabel("t [s]")
        if j == 0:
            ax.set_ylabel("tau [N m]")
        ax.legend(fontsize=6)
        ax = fig.add_subplot(grid[2, j])
        for model, color in (("estimates", "tab:orange"), ("identified", "tab:blue"), ("true", "k")):
            t, q = result.responses[model]
            ax.plot(t, q[:, j] - q[0, j], color=color, lw=1.0 if model == "true" else 0.9,
                    ls="-" if model == "true" else "--", label=model)
        ax.set_title(f"{name}: step, eq. (10) on each model", fontsize=9)
        ax.set_xlabel("t [s]")
        if j == 0:
            ax.set_ylabel("q - q0 [rad]")
        ax.legend(fontsize=6)
    tight_layout(fig)
    save_figure(fig, Path(path), dpi=110)
    plt.close(fig)
    return Path(path)
