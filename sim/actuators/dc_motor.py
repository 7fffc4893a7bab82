"""Geared permanent-magnet DC motors, one per joint, behind a voltage-limited drive.

Per joint: gear ratio N, rotor inertia J_m [kg m^2], torque constant k_t [N m/A], back-EMF
constant k_e [V s/rad], winding resistance R [ohm], supply voltage V_max [V], gear efficiency
eta, and optionally a drive current limit I_max [A]. With the motor's speed ``w = N q'`` the
drive applies a voltage in [-V_max, V_max], the current is ``i = (V - k_e w) / R``, and the joint
torque ``tau = N eta k_t i``. So the joint can receive, at speed q',

    N eta k_t (-V_max - k_e N q') / R  <=  tau  <=  N eta k_t (V_max - k_e N q') / R

(in the motoring quadrant, ``|tau| <= N eta k_t (V_max - k_e N |q'|) / R``: the envelope of the
issue; braking, against the motion, allows more), and within ``N eta k_t I_max`` when I_max is
set (at rest the voltage bound is the stall limit ``N eta k_t V_max / R``). The hook clips the
commanded torque into that interval and records, per joint, the time the clip was active, and
the peak |voltage| and |current| the commanded torque needed (``V = R i + k_e w``,
``i = tau / (N eta k_t)``) and the peak delivered. The efficiency is taken to act in both
directions (an estimate: back-driving a spur gearbox loses about as much).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armlaws.core.errors import NotBatchable
from armlaws.core.fields import Number, Optional, Settings, setting
from armlaws.sim.actuators.actuator import Actuator
from armlaws.sim.compiled import MOTORS

POSITIVE = Number(lo=0.0, lo_open=True)


@dataclass(frozen=True)
class DCMotorSettings(Settings):
    """One joint's motor and gearbox."""

    label = "actuator"
    gear_ratio: float = setting(100.0, unit="1", check=POSITIVE, help="N, motor turns per joint turn")
    rotor_inertia: float = setting(2e-6, unit="kg m^2", check=Number(lo=0.0), help="J_m, the rotor's inertia")
    torque_constant: float = setting(0.02, unit="N m/A", check=POSITIVE, help="k_t")
    back_emf: float = setting(0.02, unit="V s/rad", check=POSITIVE, help="k_e")
    resistance: float = setting(2.5, unit="ohm", check=POSITIVE, help="R, winding resistance")
    voltage: float = setting(12.0, unit="V", check=POSITIVE, help="V_max, the supply")
    efficiency: float = setting(0.7, unit="1", check=Number(lo=0.0, hi=1.0, lo_open=True), help="eta, gear efficiency")
    current_limit: float | None = setting(None, unit="A", check=Optional(POSITIVE),
                                          help="I_max of the drive; None: none beyond V_max / R")

    def stall_torque(self) -> float:
        """[N m] at the joint, at rest: N eta k_t min(V_max / R, I_max)."""
        i = self.voltage / self.resistance
        if self.current_limit is not None:
            i = min(i, self.current_limit)
        return self.gear_ratio * self.efficiency * self.torque_constant * i

    def no_load_speed(self) -> float:
        """[rad/s] at the joint: V_max / (k_e N)."""
        return self.voltage / (self.back_emf * self.gear_ratio)


class DCMotors(Actuator):
    """One ``DCMotorSettings`` per joint (module docstring).

    Parameters
    ----------
    motors : sequence of DCMotorSettings
        In the order of the joints.
    joint_names : list of str
    dt : float
        [s] the physics step (time at the envelope is counted in calls, one per physics step).
    """

    name = "dc-motor"
    columns = True

    def __init__(self, motors, joint_names, dt: float = 0.001):
        self.motors = tuple(motors)
        self.names = list(joint_names)
        self.dt = float(dt)
        self.N = np.array([m.gear_ratio for m in self.motors])
        self.Jm = np.array([m.rotor_inertia for m in self.motors])
        self.kt = np.array([m.torque_constant for m in self.motors])
        self.ke = np.array([m.back_emf for m in self.motors])
        self.R = np.array([m.resistance for m in self.motors])
        self.V = np.array([m.voltage for m in self.motors])
        self.eta = np.array([m.efficiency for m in self.motors])
        self.I_max = np.array([np.inf if m.current_limit is None else m.current_limit for m in self.motors])
        self._gain = self.N * self.eta * self.kt  # joint torque per ampere [N m/A]
        self.members = None  # stacked: the hooks whose columns these are
        self.reset(None)

    @classmethod
    def stack(cls, hooks, nv, samples, duration):
        """Each column's motors, parameters and records (nv, N); every column must have motors
        (runs with and without them have different models and never share a batch)."""
        if any(h is None for h in hooks):
            raise NotBatchable("runs with and without actuator models cannot share a batch")
        out = object.__new__(cls)
        out.motors, out.names, out.dt, out.members = hooks[0].motors, hooks[0].names, hooks[0].dt, list(hooks)
        for name in ("N", "Jm", "kt", "ke", "R", "V", "eta", "I_max", "_gain"):
            setattr(out, name, np.stack([getattr(h, name) for h in hooks], axis=-1))
        out.reset(None)
        return out

    def reset(self, rng) -> None:
        shape = self.N.shape
        self.steps_at_envelope = np.zeros(shape, dtype=np.int64)
        self.peak_voltage = np.zeros(shape)  # [V] the commanded torque needed
        self.peak_current = np.zeros(shape)  # [A]
        self.peak_delivered = np.zeros(shape)  # [N m]
        self.first_event = None  # (time [s], joint index)
        self._first = np.full((2, *shape[1:]), np.nan)  # stacked: per column, time [s] and joint

    def armature(self) -> np.ndarray:
        return self.N**2 * self.Jm

    def envelope(self, v) -> tuple:
        """(lowest, highest) joint torque [N m] the motors can give at joint speeds v [rad/s]."""
        w = self.N * np.asarray(v, float)  # motor speed [rad/s]
        i_hi = np.minimum((self.V - self.ke * w) / self.R, self.I_max)
        i_lo = np.maximum((-self.V - self.ke * w) / self.R, -self.I_max)
        return self._gain * i_lo, self._gain * i_hi

    def limited(self, t, q, v, tau) -> np.ndarray:
        """The torque [N m] the motors deliver for the commanded ``tau`` at joint speeds ``v``,
        without recording (what the loop logs, ``PlantColumns.delivered``)."""
        lo, hi = self.envelope(v)
        return np.minimum(np.maximum(tau, lo), hi)

    def torque(self, t, q, v, tau):
        current = tau / self._gain
        voltage = self.R * current + self.ke * self.N * v
        np.maximum(self.peak_voltage, np.abs(voltage), out=self.peak_voltage)
        np.maximum(self.peak_current, np.abs(current), out=self.peak_current)
        out = self.limited(t, q, v, tau)
        clipped = out != tau
        if clipped.any():
            self.steps_at_envelope += clipped
            if clipped.ndim == 1:
                if self.first_event is None:
                    self.first_event = (float(t), int(np.flatnonzero(clipped)[0]))
            else:
                new = np.flatnonzero(clipped.any(axis=0) & np.isnan(self._first[0]))
                self._first[0, new] = t
                self._first[1, new] = np.argmax(clipped[:, new], axis=0)
        np.maximum(self.peak_delivered, np.abs(out), out=self.peak_delivered)
        return out

    def compiled_hook(self) -> tuple | None:
        """This hook in a compiled call (``armlaws.sim.compiled``), stacked: ``(MOTORS, gain N eta k_t
        [N m/A], R [ohm], k_e [V s/rad], N, V_max [V], I_max [A], then the records steps, peak
        voltage [V], current [A] and delivered torque [N m], each (nv, N), and the first event (2,
        N))``, the records written in place. The compiled twin (``drive`` and ``envelope`` in
        ``sim/_advance.cpp``, written out as the RNEA, ABA and stops are) computes ``torque`` and
        ``limited`` by the same operations in the same order, numpy's NaN rules of ``maximum`` and
        ``minimum`` kept; a hook of one run (not stacked) has no compiled form."""
        if self.members is None:
            return None
        return (MOTORS, self._gain, self.R, self.ke, self.N, self.V, self.I_max, self.steps_at_envelope,
                self.peak_voltage, self.peak_current, self.peak_delivered, self._first)

    def scatter(self, columns) -> None:
        for c in columns:
            member = self.members[c]
            for name in ("steps_at_envelope", "peak_voltage", "peak_current", "peak_delivered"):
                setattr(member, name, getattr(self, name)[:, c].copy())
            t, j = self._first[:, c]
            member.first_event = None if np.isnan(t) else (float(t), int(j))

    def summary(self) -> dict:
        joints = {}
        for j, name in enumerate(self.names):
            m = self.motors[j]
            joints[name] = {
                "gear_ratio": m.gear_ratio, "armature_kg_m2": float(self.armature()[j]),
                "stall_torque_Nm": m.stall_torque(), "no_load_speed_rad_s": m.no_load_speed(),
                "time_at_envelope_s": float(self.steps_at_envelope[j] * self.dt),
                "peak_voltage_needed_V": float(self.peak_voltage[j]),
                "peak_current_needed_A": float(self.peak_current[j]),
                "peak_torque_delivered_Nm": float(self.peak_delivered[j]),
            }
        first = None
        if self.first_event is not None:
            t, j = self.first_event
            first = {"time_s": t, "joint": self.names[j]}
        return {"model": self.name, "first_event": first, "joints": joints}

    def first_event_line(self) -> str | None:
        if self.first_event is None:
            return None
        t, j = self.first_event
        s = self.summary()["joints"][self.names[j]]
        return (f"{self.names[j]}'s motor could not deliver the commanded torque at t={t:.3f} s (at its "
                f"envelope for {s['time_at_envelope_s']:.3g} s; it needed up to {s['peak_voltage_needed_V']:.3g} V "
                f"of {self.V[j]:g} V, {s['peak_current_needed_A']:.3g} A)")
