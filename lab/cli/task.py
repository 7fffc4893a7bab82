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

After a task-space run, response.png has panel (c), the tool's path against
the reference in the plane of the motion (``viz.cli.write_run``).
"""

from __future__ import annotations

import argparse

from armlaws.lab.cli.core import EXPERIMENT_FIELDS, PARSER_EXTENSIONS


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
    from armlaws.sim.references.joint import TASK_REFERENCES

    task = getattr(args, "config", None) if args.reference in TASK_REFERENCES else None
    return {"task": task, "feedforward": bool(args.feedforward),
            "preview": bool(args.preview)}


PARSER_EXTENSIONS.append(extend)
EXPERIMENT_FIELDS.append(fields)
