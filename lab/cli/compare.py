"""``armlaws compare RUN_DIR...``: the step figures of several runs side by side.

Each RUN_DIR is a folder ``armlaws simulate`` (or ``run``) wrote: its ``metrics.json`` is read
and, per joint, Table III's figures (rise time 10-90 %, peak time, settling time 5 %, overshoot),
the steady-state error, the largest torque and the time at the torque limit are printed in one
column per run, with the run's law and plant above. A figure a run does not have is a dash; one
line under the table says why where ``metrics.json`` lets it be told (the joint stopped at its
limit, it never reached the reference). A folder without ``metrics.json``, or one that is not
JSON, is refused in one line.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from armlaws.core.errors import ConfigError
from armlaws.core.io import strict_json

# (metrics.json key, row label with its unit): the step figures compared
FIGURES = (
    ("rise_time_10_90_s", "rise 10-90 % [s]"),
    ("peak_time_s", "peak time [s]"),
    ("settling_time_5pct_s", "settling 5 % [s]"),
    ("overshoot_pct", "overshoot [%]"),
    ("steady_state_error_rad", "steady-state error [rad]"),
    ("max_abs_torque_Nm", "max |tau| [N m]"),
)


def read_metrics(folder) -> dict:
    """The ``metrics.json`` of a run's folder; ConfigError in one line naming the folder."""
    path = Path(folder) / "metrics.json"
    if not Path(folder).is_dir():
        raise ConfigError(f"{folder}: no such run folder (expected a folder armlaws simulate wrote)")
    if not path.is_file():
        raise ConfigError(f"{folder}: no metrics.json in it (expected a folder armlaws simulate wrote)")
    try:
        metrics = strict_json.loads(path.read_text())
    except (ValueError, OSError) as exc:
        raise ConfigError(f"{path}: not readable as metrics.json ({exc})") from None
    if not isinstance(metrics, dict) or not isinstance(metrics.get("joints"), dict):
        raise ConfigError(f"{path}: has no per-joint metrics (\"joints\"); expected a run's metrics.json")
    return metrics


LIMITED = "at torque limit [s]"  # the row of the physical plant's torque limits (a dash: none on that plant)


def _at_limit(metrics: dict, joint: str):
    """[s] how long the joint's torque was at its effort limit, or None on a plant without them."""
    return ((metrics.get("torque_limits") or {}).get("joints", {}).get(joint) or {}).get("time_at_limit_s")


def _cell(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _why_missing(metrics: dict, joint: str) -> str | None:
    """Why a joint's step figures are missing, from what metrics.json records, or None."""
    row = metrics["joints"].get(joint, {})
    if row.get("rise_time_0_100_s") is not None or row.get("steady_state_error_rad") is None:
        return None
    stops = (metrics.get("joint_limits") or {}).get("joints", {}).get(joint, {})
    if stops.get("time_at_stop_s", 0.0) > 0.0:
        return "stopped at its limit, never reached the reference"
    return "never reached the reference"


def table(folders) -> str:
    """The side-by-side table of the runs in ``folders`` (module docstring), as text."""
    runs = [(str(f), read_metrics(f)) for f in folders]
    joints = []
    for _, m in runs:
        joints += [j for j in m["joints"] if j not in joints]
    heads = [f"{name} ({m.get('law', '?')}, {m.get('plant', '?')})" for name, m in runs]
    rows = [["joint", "figure", *heads]]
    notes = []
    for joint in joints:
        for key, label in FIGURES:
            rows.append([joint, label, *(_cell(m["joints"].get(joint, {}).get(key)) for _, m in runs)])
        rows.append([joint, LIMITED, *(_cell(_at_limit(m, joint)) for _, m in runs)])
        for name, m in runs:
            why = _why_missing(m, joint)
            if why:
                notes.append(f"{name}: {joint} {why}")
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) if i < 2 else cell.rjust(w) for i, (cell, w) in enumerate(zip(r, widths,
                                                                                                 strict=True)))
             .rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines + notes)


def run(args) -> int:
    text = table(args.runs)
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:  # `armlaws compare ... | head`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
    return 0


def add_arguments(p) -> None:
    p.add_argument("runs", nargs="+", metavar="RUN_DIR",
                   help="folders written by armlaws simulate (each with its metrics.json)")
