"""The log of a closed-loop run, at the control period.

Arrays have shape (n_steps,) for time and (n_steps, nv) per joint quantity,
one row per control sample, the state measured at the sample and the command
computed from it.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armlaws.core.io.csv_table import write_csv

QUANTITIES = ("q_ref", "q", "v", "tau", "u_c")
UNITS = {"t": "s", "q_ref": "rad", "q": "rad", "v": "rad/s", "tau": "N m", "u_c": "rad"}
CONTACT_PREFIX = "contact_"  # the contact columns' names start so (their unit ends them)


@dataclass
class Trajectory:
    """Logged samples of a run.

    Attributes
    ----------
    joint_names : list of str
    t : numpy.ndarray
        Sample times [s], shape (n_steps,).
    q_ref, q, v, tau, u_c : numpy.ndarray
        Reference [rad], position [rad], velocity [rad/s], applied torque
        [N m] (eq. (10)'s torque as the actuators deliver it: clipped at the effort limits or
        the motors' envelope where the plant has them) and auxiliary signal u_c (eq. 10) at
        each sample, shape (n_steps, nv).
    events : dict of str to numpy.ndarray
        Extra per-sample columns (e.g. ``qp_failure``), shape (n_steps,).
    contact : dict of str to numpy.ndarray
        Under ``--collisions resolve``: the objects' poses, the contact forces and the gripper's
        jaws per sample, each column named ``contact_<what>_<unit>``
        (``armlaws.sim.contact.arm_contact.ArmContact.columns``), shape (n_steps,).
    """

    joint_names: list
    t: np.ndarray
    q_ref: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    u_c: np.ndarray
    events: dict = field(default_factory=dict)
    contact: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)

    def truncated(self, n: int) -> Trajectory:
        """The first n samples."""
        return Trajectory(
            list(self.joint_names), self.t[:n], *(getattr(self, k)[:n] for k in QUANTITIES),
            events={k: c[:n] for k, c in self.events.items()},
            contact={k: c[:n] for k, c in self.contact.items()},
        )

    def columns(self) -> list:
        """CSV header: t, then per joint q_ref_<j>, q_<j>, v_<j>, tau_<j>, u_c_<j>, then events,
        then the contact columns."""
        cols = ["t"]
        for j in self.joint_names:
            cols += [f"{k}_{j}" for k in QUANTITIES]
        return cols + list(self.events) + list(self.contact)

    def to_csv(self, path) -> Path:
        """Write the log as CSV (see ``columns``); returns the path."""
        path = Path(path)
        n, nv = len(self.t), len(self.joint_names)
        table = np.empty((n, 1 + len(QUANTITIES) * nv + len(self.events) + len(self.contact)))
        table[:, 0] = self.t
        for i in range(nv):
            for k, name in enumerate(QUANTITIES):
                table[:, 1 + len(QUANTITIES) * i + k] = getattr(self, name)[:, i]
        for k, col in enumerate([*self.events.values(), *self.contact.values()]):
            table[:, 1 + len(QUANTITIES) * nv + k] = col
        return write_csv(path, self.columns(), table.tolist())

    @classmethod
    def from_csv(cls, path) -> Trajectory:
        """Read a log written by ``to_csv``."""
        with open(path, newline="") as f:
            header = next(csv.reader(f))
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        joints = [h[len("q_ref_"):] for h in header if h.startswith("q_ref_")]
        col = {h: i for i, h in enumerate(header)}
        arrays = {k: data[:, [col[f"{k}_{j}"] for j in joints]] for k in QUANTITIES}
        known = {"t"} | {f"{k}_{j}" for k in QUANTITIES for j in joints}
        events = {h: data[:, i] for h, i in col.items() if h not in known and not h.startswith(CONTACT_PREFIX)}
        contact = {h: data[:, i] for h, i in col.items() if h.startswith(CONTACT_PREFIX)}
        return cls(joints, data[:, 0], **arrays, events=events, contact=contact)
