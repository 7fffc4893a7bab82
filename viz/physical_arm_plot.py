"""The paper's step on the physical arm: shoulder and elbow angles under each model of the arm."""

from __future__ import annotations

from pathlib import Path

from armlaws.viz.plots import pyplot, save_figure, tight_layout

JOINTS = ("shoulder", "elbow")


def save_physical_arm(results: dict, events: dict, path, titles=None) -> Path:
    """One panel per (law, joint): the angle [rad] against time under each configuration.

    Parameters
    ----------
    results : dict
        (law, configuration) -> a finished ``armlaws.lab.experiment.Result``.
    events : dict
        (law, configuration) -> its first event (with ``.time`` [s]) or None, marked on the line.
    """
    plt = pyplot()
    laws = list(dict.fromkeys(law for law, _ in results))
    configs = list(dict.fromkeys(c for _, c in results))
    fig, axes = plt.subplots(len(laws), len(JOINTS), figsize=(11, 3.6 * len(laws)), squeeze=False)
    for i, law in enumerate(laws):
        for k, joint in enumerate(JOINTS):
            ax = axes[i][k]
            for config in configs:
                result = results[(law, config)]
                tr = result.trajectory
                j = tr.joint_names.index(joint)
                (line,) = ax.plot(tr.t, tr.q[:, j], label=config, lw=1.2 if config == "paper" else 1.0)
                event = events.get((law, config))
                if event is not None:
                    n = min(int(round(event.time / (tr.t[1] - tr.t[0]))), len(tr) - 1)
                    ax.plot(tr.t[n], tr.q[n, j], "o", color=line.get_color(), ms=4)
            first = results[(law, configs[0])].trajectory
            ax.plot(first.t, first.q_ref[:, first.joint_names.index(joint)], "k--", lw=0.8, label="reference")
            ax.set_title(f"{(titles or {}).get(law, law)}: {joint}")
            ax.set_xlabel("t [s]")
            ax.set_ylabel("angle [rad]")
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize="small", ncol=2)
    fig.suptitle("Table III's step on the physical arm (dots: each run's first event)")
    tight_layout(fig)
    save_figure(fig, path, dpi=100)
    plt.close(fig)
    return Path(path)
