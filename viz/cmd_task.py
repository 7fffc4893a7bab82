"""``armlaws simulate`` options for task-space references, and the tool-path panel.

- ``--reference line|circle|waypoints|quintic`` with ``--config TASK.toml``
  (format in the README, "Task-space references"; without it the defaults of
  ``sim.cartesian.DEFAULTS``). When another extension defines ``--config``
  as an experiment file (``sim.config``), the same file serves: its
  ``[task]`` table (with ``[task.line]`` etc.) is the task;
- ``--feedforward``: ``u_c = r'' + r' + r`` plus the law on the error
  (``ctrl.feedforward``);
- ``--preview``: the MPC of eq. (9) with the future reference in R_s
  (``ctrl.mpc_preview``).

After a task-space run, response.png is redrawn with panel (c): the tool's
path against the reference in the plane of the motion.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from viz.cli import EXPERIMENT_FIELDS, PARSER_EXTENSIONS, SIMULATE_HOOKS


def extend(subparsers, parsers) -> None:
    p = parsers["simulate"]
    try:
        p.add_argument("--config", default=None, metavar="TASK.toml",
                       help="task file for --reference line, circle, waypoints or quintic "
                            "(default: the built-in ED7220C paths)")
    except argparse.ArgumentError:
        pass  # another extension defines --config (an experiment file); its [task] tables are read
    p.add_argument("--feedforward", action="store_true",
                   help="add the reference feedforward r'' + r' + r; the law acts on the error")
    p.add_argument("--preview", action="store_true",
                   help="--law mpc: fill eq. (9)'s R_s with the future reference")


def fields(args) -> dict:
    """Experiment fields of these options (a --config file is a task only for task references)."""
    from sim.references import TASK_REFERENCES

    task = getattr(args, "config", None) if args.reference in TASK_REFERENCES else None
    return {"task": task, "feedforward": bool(args.feedforward),
            "preview": bool(args.preview)}


def redraw(args, result) -> None:
    """response.png with the tool-path panel, for task-space references."""
    from sim.references import TASK_REFERENCES
    from viz.plots import save_response

    exp = result.experiment
    if result.tool_path is None or exp.reference not in TASK_REFERENCES:
        return
    save_response(result.trajectory, Path(args.out) / "response.png", f"{exp.law}, {exp.reference}",
                  tool_path=result.tool_path)


PARSER_EXTENSIONS.append(extend)
EXPERIMENT_FIELDS.append(fields)
SIMULATE_HOOKS.append(redraw)
