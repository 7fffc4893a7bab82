"""A run's log as identification reads it: time, joint positions, and the command.

The log is ``trajectory.csv`` as ``armlaws simulate --out`` writes it (``armlaws.sim.trajectory``:
``t``, then per joint ``q_ref_<j>``, ``q_<j>``, ``v_<j>``, ``tau_<j>``, ``u_c_<j>``), or any CSV
with a header holding, per joint of the model,

- the position: ``q_<j>`` [rad], or ``counts_<j>`` [counts] with counts per radian given;
- the command: ``tau_<j>`` [N m] (a torque command or a measured joint torque), or
  ``voltage_<j>`` [V] (a voltage/duty command, identified in voltage space).

The logged velocity is not used: an encoder gives none, so q' and q'' come from q
(``armlaws.ident.filtering``). Every defect is one line (``NotIdentifiable``): a
folder without ``trajectory.csv``, a column missing or not a number, a non-finite value.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armlaws.core.caps import ENVIRONMENT, limit
from armlaws.core.io.input_file import check_name, read_input, shown
from armlaws.ident.errors import NotIdentifiable
from armlaws.sim.sensing.encoder_model import EncoderModel


@dataclass(frozen=True)
class Log:
    """Samples of a run, shape (n,) for t and (n, nv) per joint quantity."""

    path: Path
    joint_names: list
    t: np.ndarray  # [s]
    q: np.ndarray  # [rad]
    command: np.ndarray  # [N m] or [V]
    kind: str  # the command's columns: "torque" (tau_<joint>) or "voltage" (voltage_<joint>), ``COLUMNS``
    from_counts: bool

    @property
    def in_volts(self) -> bool:
        """The command is the motors' voltage (identified with the motor constants)."""
        return COLUMNS[self.kind][1] == "V"


# the command columns a log may carry: kind -> (column prefix, unit)
COLUMNS = {"torque": ("tau_", "N m"), "voltage": ("voltage_", "V")}


def log_file(path) -> Path:
    """The CSV of a run: ``path`` itself, or ``path/trajectory.csv`` for a run folder (its name
    checked as every input's is: ``armlaws.core.io.input_file``)."""
    path = check_name(path, "log")
    if path.is_dir():
        path = path / "trajectory.csv"
        if not path.is_file():
            raise NotIdentifiable(f"{shown(path.parent)}: no trajectory.csv in this folder (a run folder of armlaws "
                                  "simulate --out, or the CSV itself)")
    return path


def read_log(path, joint_names, counts_per_rad=None) -> Log:
    """The log at ``path`` (module docstring) for a model with ``joint_names``.

    Parameters
    ----------
    path : str or Path
        A run folder or its CSV.
    joint_names : list of str
    counts_per_rad : float or array (nv,), optional
        [counts/rad] to read ``counts_<j>`` columns (used only where ``q_<j>`` is absent).
    """
    path = log_file(path)
    data = read_input(path, "log")  # a regular file within ARMLAWS_MAX_INPUT_BYTES, or one line
    try:
        reader = csv.reader(io.StringIO(data.decode("utf-8"), newline=""))
        header = next(reader, None)
        rows = []
        cap = limit("max_samples")
        for row in reader:
            rows.append(row)
            if len(rows) > cap:
                raise NotIdentifiable(f"{shown(path)}: more than {cap:,} rows, the limit "
                                      f"({ENVIRONMENT['max_samples']} raises it)")
    except (UnicodeDecodeError, csv.Error) as exc:
        raise NotIdentifiable(f"{shown(path)}: cannot be read as CSV: {exc}") from None
    if not header:
        raise NotIdentifiable(f"{shown(path)}: empty (no header)")
    if not rows:
        raise NotIdentifiable(f"{shown(path)}: a header and no samples")
    col = {h.strip(): i for i, h in enumerate(header)}
    expected = (f"expected t, q_<joint> (or counts_<joint>) and tau_<joint> (or voltage_<joint>) for each of "
                f"{', '.join(joint_names)}")
    if "t" not in col:
        raise NotIdentifiable(f"{shown(path)}: no column 't'; {expected}")
    kind = next((k for k, (prefix, _) in COLUMNS.items() if all(prefix + j in col for j in joint_names)), None)
    if kind is None:
        missing = [f"tau_{j}" for j in joint_names if f"tau_{j}" not in col]
        raise NotIdentifiable(f"{shown(path)}: column {missing[0]!r} is missing; {expected}")
    counts = [j for j in joint_names if f"q_{j}" not in col]
    for j in counts:
        if f"counts_{j}" not in col:
            raise NotIdentifiable(f"{shown(path)}: column 'q_{j}' (or 'counts_{j}') is missing; {expected}")
    if counts and counts_per_rad is None:
        raise NotIdentifiable(f"{shown(path)}: joint {counts[0]!r} is logged in counts; give its counts per radian "
                              "(--counts-per-rad)")
    table = _numbers(path, header, rows)
    nv = len(joint_names)
    cpr = None if counts_per_rad is None else np.broadcast_to(np.asarray(counts_per_rad, float), (nv,))
    if cpr is not None and not np.all(np.isfinite(cpr) & (cpr > 0)):
        raise NotIdentifiable(f"counts per radian {', '.join(f'{x:g}' for x in cpr)} must be finite and positive "
                              "[counts/rad]")
    q = np.empty((len(table), nv))
    for i, j in enumerate(joint_names):
        if j in counts:
            q[:, i] = EncoderModel(cpr[i]).to_q(table[:, col[f"counts_{j}"]])
        else:
            q[:, i] = table[:, col[f"q_{j}"]]
    prefix = COLUMNS[kind][0]
    command = table[:, [col[prefix + j] for j in joint_names]]
    return Log(path, list(joint_names), table[:, col["t"]], q, command, kind, bool(counts))


def _numbers(path, header, rows) -> np.ndarray:
    width = len(header)
    table = np.empty((len(rows), width))
    for k, row in enumerate(rows):
        if len(row) != width:
            raise NotIdentifiable(f"{shown(path)}: row {k + 2} has {len(row)} values; the header has {width}")
        for i, cell in enumerate(row):
            try:
                x = float(cell)
            except ValueError:
                raise NotIdentifiable(f"{shown(path)}: row {k + 2}, column {header[i]!r}: {cell[:40]!r} is not a "
                                      "number") from None
            if not np.isfinite(x):
                raise NotIdentifiable(f"{shown(path)}: row {k + 2}, column {header[i]!r}: {cell!r} is not finite")
            table[k, i] = x
    return table
