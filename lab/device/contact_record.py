"""The twin's contact record in a device run's log: the objects' poses and the contact forces.

A twin whose plant resolves contacts (``armlaws.emu.twin``) records the scene at every STATE of
the run (``ArmContact.sample``: each object's pose, the contact forces, the gripper's opening and
its jaws' forces) under the STATE's device time [us], and writes the record (``twin_contact.npz``)
when its outputs go off. ``ContactRecord.of_run`` picks, for each period of the host's run, the
record of the STATE that period read (its device time: ``DeviceRun.device_time``; a period
without a fresh reading takes the last one before it), so ``trajectory.csv`` gets the columns
``simulate`` logs (``Trajectory.contact``), and ``pick_place.metrics`` measures the task from them
as it does a simulated run (``ContactRecord`` has what it reads of an ``ArmContact``), on the
arm's true positions at those STATEs (``true_q``: what ``simulate``'s log holds; the host's own
log holds what its encoders read). The host's
own view of the gripper, the opening its STATEs reported, is the column
``contact_gripper_measured_m``.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armlaws.core.errors import ConfigError

POSE = ("x_m", "y_m", "z_m", "qx_1", "qy_1", "qz_1", "qw_1")  # an object's pose columns (ArmContact.columns)
MEASURED = "contact_gripper_measured_m"  # [m] the opening the device's STATEs reported, per period


@dataclass(frozen=True)
class _Object:
    name: str


@dataclass(frozen=True)
class _Scene:
    objects: tuple


class ContactRecord:
    """The twin's record at the host's periods (module docstring).

    Attributes
    ----------
    columns : dict of str to numpy.ndarray
        ``Trajectory.contact``'s columns, shape (n,) each.
    scene : object
        ``scene.objects``: the objects, each with its ``name``.
    poses : list of numpy.ndarray
        Per period, (n_objects, 7): position [m], quaternion (x, y, z, w).
    peak_object_force : float
        [N] the largest force on an object from one body over the twin's samples.
    true_q : numpy.ndarray
        [rad] the arm's true positions at the periods' STATEs, shape (n, nv).
    """

    def __init__(self, columns: dict, names, peak: float, true_q):
        self.columns = columns
        self.true_q = np.asarray(true_q, dtype=float)
        self.scene = _Scene(tuple(_Object(str(n)) for n in names))
        n = len(next(iter(columns.values()))) if columns else 0
        self.poses = [np.array([[columns[f"contact_{o.name}_{p}"][k] for p in POSE] for o in self.scene.objects])
                      .reshape(-1, 7) for k in range(n)]
        self.peak_object_force = float(peak)

    @classmethod
    def of_run(cls, path, run) -> ContactRecord:
        """The record in ``path`` (the twin's ``.npz``) at the periods of ``run`` (a
        ``hw.runtime.DeviceRun``); ConfigError if it is unreadable or holds no STATE of the run."""
        try:
            with np.load(Path(path)) as data:
                stored = {k: data[k] for k in data.files}
            times = stored.pop("time_us")
            names, peak, true_q = stored.pop("objects"), stored.pop("peak_object_force_n"), stored.pop("q_rad")
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
            raise ConfigError(f"the twin's contact record {str(path)!r} cannot be read: {exc}") from None
        wanted = np.round(np.mod(np.asarray(run.device_time, dtype=float), 2.0**32 * 1e-6) * 1e6)
        order = np.argsort(times, kind="stable")
        rows = np.searchsorted(times[order], wanted, side="right") - 1  # the last record at or before
        if len(wanted) and (np.any(~np.isfinite(wanted)) or np.any(rows < 0)):
            raise ConfigError(f"the twin's contact record {str(path)!r} has no STATE of the run's periods")
        rows = order[rows]
        columns = {k: np.asarray(v, dtype=float)[rows] for k, v in stored.items()}
        if run.opening is not None:
            columns[MEASURED] = np.asarray(run.opening, dtype=float)
        return cls(columns, names, float(peak), true_q[rows])
