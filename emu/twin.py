"""The twin: a software ED7220C behind the wire protocol, on a pseudo-terminal, in real time.

The twin is a device as the runtime sees it: a process of its own that holds the master end of
a pseudo-terminal pair (``armlaws.emu.emulated_port``: the line's timing and the event
loop it shares with the ED-MK4 emulator) and speaks
``armlaws.hw.protocol`` on it, so the runtime reaches it through pyserial exactly as it
would a microcontroller bridge on ``/dev/ttyUSB0``. Behind the protocol runs the physical-arm
plant (``armlaws.sim.perturbations.build_plant``: joint stops, optional DC motors from the
robot's parameter file, every plant perturbation) integrated by semi-implicit Euler in real time
on the monotonic clock, in steps of at most ``physics_dt`` (an event, a request or a command
taking effect, or the position servo's reading, ends a step early, so a sample is the state at
the instant the request arrived and the servo reads on its own clock, as in ``simulate``);
positions leave it as encoder counts (``armlaws.hw.calibration``).

What a real line and a real bridge add is settable: a transport delay each way and a random
jitter on it, the line's baud rate (a frame takes 10 bits a byte on the wire, in each
direction), and a share of frames dropped or corrupted (one byte changed, so the receiver's CRC
rejects it), on the frames it sends and on those it receives. Randomness is seeded. A STATE
leaves the line's time after the REQUEST arrived (the twin's own computing, tens of
microseconds in Python, overlaps it, as a bridge's latching of its counters would).

The device side keeps the bridge's rules: while no COMMAND drives the joints (disabled, or
enabled before the first COMMAND acts) the outputs are off and the brake holds them (``brake``;
the ED7220C's gearboxes do not back-drive, estimate); a COMMAND acts from its arrival plus its
line time until the next (zero-order hold); with no valid COMMAND for
``protocol.WATCHDOG_PERIODS`` periods of the period ENABLE gave, the watchdog turns the outputs
off, and says so in the twin's log.

The plant keeps a run's time: an ENABLE, once answered, is its time 0 (its hooks start afresh,
their noise from the plant's seed, the run's first reading their first measurement), so what a
plant option does at a time (a disturbance's start, a delay's history, a servo's readings)
happens that long after the run's start, as in ``simulate``, however long the twin served before
it; the device's clock (the STATE's time) runs on from the twin's start.

A plant that resolves contacts (``--collisions resolve``: ``armlaws.sim.contact``) is stepped by
its own contact step (``ArmContact.step``, the one ``simulate`` steps: the table, the objects,
the arm's jaws) instead of the Euler step above, with the same torque hooks and stops, on
``simulate``'s physics grid: whole steps of ``physics_dt`` only, so that an event costs no
step of its own (the contact step costs its computing whatever the time it advances: steps
ended at every frame's arrival and every wake of the loop were two a millisecond, and the twin
fell behind real time). The plant then runs up to one step behind the line: a REQUEST is
answered at once with the state at the last step's end, stamped with that instant (no step is
taken before the reply), and a COMMAND or GRIP acts from the first step the twin takes after it
arrived (its delay, logged on the plant's clock, is whole steps). Serving its pty the twin takes
one step a turn of its loop and none while a reply is due within a step, so a reply waits on
no step; when a step costs more than the time it advances the plant falls behind the line and
catches up between replies (its stamps say where it is; the delays in its log grow by the lag). Its
gripper (``reference = "pick-place"``: the jaws of ``armlaws.sim.contact.gripper``) is the
protocol's GRIP channel (version 3): the jaws' law (``JawLaw``) drives them to the last opening
a GRIP set, from the first step after its arrival (plus its line time and any transport delay);
before the first, to the opening the plant was built with. The STATE reports the jaws' opening
as the gripper's encoder would, exactly (no sensor effect on it: the plant options act on the
arm's joints). While the outputs are off the
brake holds the arm and the whole scene stands still; once they go off (DISABLE, the watchdog, a
FAULT) the jaws hold the opening they have (their gears, like the arm's, do not back-drive:
estimate). Every STATE of the run also records the objects' poses and the contact forces
(``ArmContact.sample``) under the STATE's device time; ``record`` (a ``.npz`` file) gets them
when the outputs go off (or the twin is closed with a run on), for the host's log
(``armlaws.lab.device.contact_record``).

The twin's log (``log``) is one line per event, flushed as written: start, port, ENABLE,
DISABLE (with the run's delays from each sample to the COMMAND that followed it acting: what a
simulation of the run must delay its commands by), watchdog, refused commands, and a summary of
its counters when it ends.
"""

from __future__ import annotations

import io
import os
import re
import select
import time
from array import array
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armlaws.core import stops
from armlaws.core.errors import ConfigError
from armlaws.core.fields import Boolean, Integer, Number, Settings, setting
from armlaws.core.io.atomic import write_bytes
from armlaws.ctrl.commands.registry import kind as command_kind
from armlaws.emu.emulated_port import EmulatedPort
from armlaws.hw import protocol
from armlaws.hw.calibration import Calibration
from armlaws.hw.realtime import wire_time

RECORD = "twin_contact.npz"  # the twin's contact record beside its log (module docstring)

SHARE = Number(lo=0.0, hi=1.0)
STEPS = ("physics: {} steps of the contact step, each p50 {:.0f} us, p99 {:.0f} us, max {:.0f} us of computing; "
         "{} took longer than the plant time they advanced (the twin fell behind real time)")
DELAYS = "{} COMMANDs acted, from the sample before each: p50 {:.0f} us, p99 {:.0f} us, max {:.0f} us"
_DELAYS = re.compile(r"(\d+) COMMANDs acted, from the sample before each: p50 (\d+) us, p99 (\d+) us, max (\d+) us")
MAX_DELAYS = 1 << 22  # delays kept per run for the log's percentiles (32 MiB; 70 min at 1 kHz)


@dataclass(frozen=True)
class TwinSettings(Settings):
    """The twin's line and its faults (module docstring)."""

    physics_dt: float = setting(0.001, unit="s", check=Number(lo=1e-5, hi=0.01),
                                help="longest physics step of the twin's plant")
    baud: int = setting(1_000_000, unit="bit/s", check=Integer(lo=1200, hi=100_000_000), flag="--baud",
                        help="line speed the twin emulates (default 1000000)")
    delay: float = setting(0.0, unit="s", check=Number(lo=0.0, hi=1.0), flag="--twin-delay",
                           help="twin: transport delay each way (default 0)")
    jitter: float = setting(0.0, unit="s", check=Number(lo=0.0, hi=1.0), flag="--twin-jitter",
                            help="twin: random extra delay, uniform in [0, jitter] (default 0)")
    drop: float = setting(0.0, unit="1", check=SHARE, flag="--twin-drop",
                          help="twin: share of frames lost, each way (default 0)")
    corrupt: float = setting(0.0, unit="1", check=SHARE, flag="--twin-corrupt",
                             help="twin: share of frames with a corrupted byte, each way (default 0)")
    seed: int = setting(0, unit="1", check=Integer(lo=0), flag="--twin-seed",
                        help="twin: seed of its delays and faults (default 0)")
    priority: int = setting(10, unit="1", check=Integer(lo=0, hi=99),
                            help="SCHED_FIFO priority of the twin's process, if granted (0: normal)")
    brake: bool = setting(True, check=Boolean(),
                          help="while disabled, hold the joints at rest (non-back-drivable gears)")


class Twin(EmulatedPort):
    """The device side (module docstring): a plant, its encoders, a pty and the protocol.

    Parameters
    ----------
    plant : armlaws.sim.plant.Plant
        The simulated arm (``build_plant``).
    q0 : array, shape (nv,)
        [rad] where it starts, at rest.
    calibration : Calibration
        Its encoders: angles to counts.
    settings : TwinSettings
    log : str or Path, optional
        The twin's log file (default: none).
    kind : str
        The COMMAND kind it takes (``COMMAND_KINDS``: its wire code), what its plant's input is: ``torque``
        (torque sources or the motors' torque envelope), ``voltage`` (the motors driven by a
        voltage: ``armlaws.sim.actuators.voltage_drive``), ``position`` (set-points in counts to
        the arm's own servo: ``armlaws.sim.actuators.position_servo``).
    record : str or Path, optional
        Where the contact record goes (a plant resolving contacts; module docstring); None: not kept.
    """

    label = "twin"

    def __init__(self, plant, q0, calibration: Calibration, settings: TwinSettings = TwinSettings(), log=None,
                 kind: str = "torque", record=None):
        super().__init__(settings.baud, log, priority=settings.priority)
        self.plant, self.settings, self.calibration = plant, settings, calibration
        self.kind, self._kind = kind, command_kind(kind)
        self.kind_code = self._kind.wire_code
        self.q = np.array(q0, dtype=float)
        self.v = np.zeros_like(self.q)
        self.nv = self.q.size
        self.tau = np.zeros(self.nv)  # the plant's input: torque [N m], voltage [V] or set-point [rad]
        self.rng = np.random.default_rng(settings.seed)
        self.reader = protocol.FrameReader()
        self.enabled, self.status, self.period = False, 0, None
        self.driving = False  # a COMMAND acts on the joints (else the brake holds them, if ``brake``)
        self.last_command = None  # [s] device time of the last valid COMMAND (or the ENABLE)
        self.pending = []  # (device time it acts [s], torque, device time of the sample before it [s])
        self.sampled = 0.0  # [s] device time of the last STATE's sample
        self.delays = array("d")  # [s] per COMMAND of this run: from the sample before it to its action
        self.ending = "no run: the host never enabled the outputs"  # how the last run ended, for the end line
        self.counters = dict(requests=0, commands=0, rejected_in=0, dropped_in=0, corrupted_in=0, sent=0,
                             dropped_out=0, corrupted_out=0, refused=0, watchdog=0)
        self.t = 0.0
        self.plant_t0 = 0.0  # [s] the device time of the plant's time 0: the run's ENABLE (module docstring)
        plant.reset()
        # the plant's hooks that sample on a clock of their own (the position servo): a step ends at their instants
        self._samplers = [p for p in plant.perturbations if hasattr(p, "next_sample")]
        if plant.stops is not None:
            plant.stops.check_start(self.q)
        self.lower = plant.stops.lower if plant.stops is not None and plant.stops.enforce else None
        self.upper = plant.stops.upper if self.lower is not None else None
        limits = plant.robot.limits
        motors = next((p.motors for p in plant.perturbations if getattr(p, "motors", None) is not None), None)
        limit = self._kind.command_limit(motors) if motors is not None else None
        self.input_low, self.input_high = self._kind.bounds(limits.lower, limits.upper,
                                                            limits.effort if limit is None else limit)
        self.contact = plant.contact  # its contact step (module docstring), or None
        self.gripper = getattr(self.contact, "gripper", None)
        self.host_version = 1  # the version the host declared at its last ENABLE
        self.grips = []  # (device time it acts [s], opening [m]) of the GRIPs on the line
        if self.gripper is not None:
            self.opening = HeldOpening(self.gripper.opening.at(0.0))
            self.gripper.opening = self.opening  # the jaws follow GRIP from now on
            self.travel = float(np.sum(self.gripper.upper))  # [m] the widest opening: both jaws' travel
            self.counters["grips"] = 0
        self.record_path = None if record is None else Path(record)
        self.paced = False  # serving its pty in real time (``serve``), not stepped by a caller
        self.record_due = False  # the outputs went off after a run: its record is to be written
        self.record_times = []  # the STATEs' device times [us] of the run's contact records
        self.record_q = []  # the arm's true positions [rad] at those STATEs
        self.step_costs = array("d")  # [s] computing per contact step of this run (its real-time budget)
        self.overruns = 0  # contact steps of this run that took longer than the plant time they advanced
    # -- physics ---------------------------------------------------------------------------

    def _integrate(self, t_end: float) -> None:
        dt = self.settings.physics_dt
        plant, q, v = self.plant, self.q, self.v
        held = (not self.driving and self.settings.brake) or bool(self.status & protocol.FAULT)
        grid = self.contact is not None  # a contact plant steps on its physics grid (module docstring)
        while t_end - self.t > 1e-9:  # a step shorter than 1 ns is none (and could not advance t)
            h = min(dt, t_end - self.t)
            if grid and h < dt - 1e-9:
                break
            for sampler in self._samplers:  # its reading lands at a step's start, on time as in simulate
                due = sampler.next_sample()
                if due is not None:
                    due += self.plant_t0  # the plant's clock on the device's
                if due is not None and self.t + 1e-9 < due < self.t + h:
                    h = due - self.t
            if held:
                v[:] = 0.0
            else:
                q_was = q.copy()
                if self.contact is not None:  # the contact step, as simulate's (module docstring)
                    began = time.perf_counter()
                    tau = plant.applied_torque(self.t - self.plant_t0, q, v, self.tau) if plant.perturbations \
                        else self.tau
                    q[:], v[:] = self.contact.step(q, v, tau, h)
                    cost = time.perf_counter() - began
                    self.overruns += cost > h
                    if len(self.step_costs) < MAX_DELAYS:
                        self.step_costs.append(cost)
                else:
                    a = plant.acceleration(self.t - self.plant_t0, q, v, self.tau)
                    v += h * a  # semi-implicit Euler, elementwise
                    q += h * v
                if plant.stops is not None:
                    plant.stops.apply(self.t + h - self.plant_t0, q, v)
                if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                    self._diverged(q_was)
                    held = True
            self.t += h

    def advance(self, t_end: float) -> None:
        """The plant up to device time ``t_end`` [s], commands (and GRIPs) taking effect on the way."""
        while True:
            command_at = self.pending[0][0] if self.pending else np.inf
            grip_at = self.grips[0][0] if self.grips else np.inf
            if min(command_at, grip_at) > t_end:
                break
            if grip_at < command_at:
                at, opening = self.grips.pop(0)
                self._integrate(at)
                if self.enabled:
                    self.opening.value = opening
                continue
            at, tau, sampled = self.pending.pop(0)
            self._integrate(at)
            if self.enabled:
                self.tau, self.driving = tau, True
                if len(self.delays) < MAX_DELAYS:  # on the plant's clock: where it acts, less its sample
                    self.delays.append((self.t if self.contact is not None else at) - sampled)
        self._integrate(t_end)

    # -- the line ----------------------------------------------------------------------------

    def _delay(self) -> float:
        s = self.settings
        return s.delay + (s.jitter * self.rng.random() if s.jitter > 0 else 0.0)

    def _faults(self, data: bytes, way: str, first: int):
        """``data`` through the line's faults one way (``"in"``/``"out"``): None if dropped, else with
        one bit of a byte from ``first`` on flipped if corrupted, each counted."""
        s, c = self.settings, self.counters
        if s.drop > 0 and self.rng.random() < s.drop:
            c[f"dropped_{way}"] += 1
            return None
        if s.corrupt > 0 and self.rng.random() < s.corrupt:
            data = bytearray(data)
            i = int(self.rng.integers(first, len(data)))
            data[i] ^= 1 << int(self.rng.integers(0, 8))
            data = bytes(data)
            c[f"corrupted_{way}"] += 1
        return data

    def send(self, frame: bytes, at: float) -> None:
        """``frame`` onto the line from device time ``at`` [s], after the transport delay and its faults
        (a corrupted frame keeps its START byte)."""
        frame = self._faults(frame, "out", 1)
        if frame is not None:
            self.queue(frame, at + self._delay())

    def flush(self) -> int:
        sent = super().flush()
        self.counters["sent"] += sent
        return sent

    def receive(self, data: bytes, arrived: float) -> None:
        s, c = self.settings, self.counters
        data = self._faults(data, "in", 0)
        if data is None:
            return
        before = self.reader.rejected
        frames = self.reader.feed(data)
        if self.reader.rejected != before:
            c["rejected_in"] += self.reader.rejected - before
            self.status |= protocol.BAD_FRAME
        for frame in frames:
            self.handle(frame, wire_time(len(frame.payload) + protocol.OVERHEAD, s.baud), arrived)

    def handle(self, frame, wire: float, now: float) -> None:
        """One good frame that arrived at device time ``now`` [s] and took ``wire`` [s] on the line."""
        kind = frame.kind
        restart = False
        try:
            if kind == protocol.COMMAND:
                code, values = protocol.parse_command(frame.payload)
                if code != self.kind_code or values.size != self.nv:
                    self.counters["refused"] += 1
                    self.status |= protocol.KIND_REFUSED
                    if self.counters["refused"] == 1:
                        self.log(f"refused a COMMAND of kind {code} for {values.size} joints (takes {self.kind}, "
                                 f"kind {self.kind_code}, {self.nv} joints)")
                    return
                if not np.all(np.isfinite(values)):  # a host that sends NaN gets it refused, as malformed
                    raise ValueError("non-finite values")
                values = self._kind.from_wire(values, self.calibration)  # e.g. counts -> a set-point [rad]
                # what the arm can take (its effort limits, its motors' supply, its joints' range): a
                # finite command beyond them (3.4e38 N m) saturates there instead of driving the plant to NaN
                values = np.minimum(np.maximum(values, self.input_low), self.input_high)
                self.counters["commands"] += 1
                if self.enabled:
                    self.last_command = now
                    self.pending.append((now + self._delay() + wire, values, self.sampled))
                return
            if kind == protocol.GRIP:
                self._grip(protocol.parse_grip(frame.payload), wire, now)
                return
            if kind == protocol.ENABLE:
                self.period = protocol.parse_enable(frame.payload)
                if not self.period > 0:
                    raise ValueError("ENABLE with a zero period")
                self.host_version = frame.payload[4] if len(frame.payload) == 5 else 1
                self.advance(now)
                restart = True
                self.enabled, self.last_command = True, now
                del self.delays[:]
                del self.step_costs[:]
                self.overruns = 0
                self.status = (self.status | protocol.ENABLED) & ~(protocol.WATCHDOG | protocol.KIND_REFUSED)
                self.log(f"ENABLE: period {self.period * 1e3:g} ms, watchdog after "
                         f"{protocol.WATCHDOG_PERIODS} periods")
            elif kind == protocol.DISABLE:
                self.advance(now)
                self.outputs_off()
                self.ending = "the host ended its run with DISABLE (outputs off)"
                self.log("DISABLE: outputs off; " + self.delay_text())
            elif kind == protocol.REQUEST:
                self.counters["requests"] += 1
            else:
                return
        except ValueError as exc:
            self.status |= protocol.BAD_FRAME
            self.counters["rejected_in"] += 1
            self.log(f"malformed {protocol.TYPES.get(kind, kind)} frame: {exc}")
            return
        if self.contact is None:  # a contact plant answers at once with its last step's state (module docstring)
            self.advance(now)
        elif kind == protocol.REQUEST and self.t <= self.sampled < now - self.settings.physics_dt:
            # no step since the last STATE (the plant lags the line by a period): one first, so that
            # every STATE is a new sample (a host takes two with one time stamp for a dead clock)
            self.advance(self.t + self.settings.physics_dt)
        # the sample's instant: the request's arrival, or a contact plant's last step
        stamp = self.t if self.contact is not None else now
        self.sampled = stamp
        # the reply leaves from the instant the request arrived: the twin's own computing time is not the line's
        self.send(protocol.encode(protocol.STATE, frame.seq, self.state_payload(stamp)), now)
        if restart:
            # the run's time 0, once ENABLE is answered: its plant starts afresh (noise streams,
            # delays, disturbances' times) as simulate's run does at t = 0, however long the twin
            # served before, and the run's first reading is the plant's first measurement, as there
            self.plant.reset()
            self.plant_t0 = self.t
            if self.contact is not None:  # the reset recorded the scene at the run's time 0
                self.record_times, self.record_q = [int(stamp * 1e6) & 0xFFFFFFFF], [self.q.copy()]
        elif kind == protocol.REQUEST and self.enabled and self.contact is not None:
            self.contact.sample()  # the scene at this STATE's instant, for the run's log
            self.record_times.append(int(stamp * 1e6) & 0xFFFFFFFF)
            self.record_q.append(self.q.copy())

    def _grip(self, opening_um: int, wire: float, now: float) -> None:
        """A GRIP of ``opening_um`` [um] that arrived at ``now`` [s]: acted on from its line time on,
        or refused (no gripper, a host of a version without one, beyond the jaws' travel)."""
        refused = None
        if self.gripper is None:
            refused = "the twin's plant has no gripper"
        elif self.host_version < protocol.GRIPPER_VERSION:
            refused = f"the host declared protocol version {self.host_version} (GRIP is version 3's)"
        elif opening_um * 1e-6 > self.travel + 1e-9:
            refused = f"{opening_um} um is beyond the jaws' travel, {self.travel * 1e6:.0f} um"
        if refused is not None:
            self.counters["refused"] += 1
            self.status |= protocol.KIND_REFUSED
            self.log(f"refused a GRIP: {refused}")
            return
        self.counters["grips"] += 1
        if self.enabled:
            self.grips.append((now + self._delay() + wire, opening_um * 1e-6))
    def delay_text(self) -> str:
        """The run's delays from a sample to the COMMAND that followed it acting (the log's words),
        and with a contact step its computing per step and its overruns."""
        if not self.delays:
            text = "no COMMAND acted"
        else:
            d = np.percentile(np.frombuffer(self.delays), [50.0, 99.0, 100.0]) * 1e6
            text = DELAYS.format(len(self.delays), *d)
        if self.contact is not None and self.step_costs:
            c = np.percentile(np.frombuffer(self.step_costs), [50.0, 99.0, 100.0]) * 1e6
            text += "; " + STEPS.format(len(self.step_costs), *c, self.overruns)
        return text

    def state_payload(self, now: float) -> bytes:
        """The STATE of the plant as it is, stamped ``now`` [s] (the device's clock)."""
        status = self.status
        if self.lower is not None and np.any((self.q <= self.lower) | (self.q >= self.upper)):
            status |= protocol.AT_LIMIT
        self.status &= ~protocol.BAD_FRAME  # reported once
        q = self.q
        if self.plant.perturbations:  # the plant's sensor effects (encoder noise, resolution), then counts
            q, _ = self.plant.measure(self.counters["requests"], self.t - self.plant_t0, self.q.copy(), self.v.copy())
        counts = self.calibration.to_counts(q)
        opening = None
        if self.gripper is not None and self.host_version >= protocol.GRIPPER_VERSION:
            measured = float(np.sum(self.contact.q[self.gripper.q_index]))  # [m] the jaws' inner faces apart
            opening = int(np.clip(round(measured * 1e6), *protocol.OPENING_RANGE))
        low, high = protocol.COUNT_RANGE
        if np.any((counts < low) | (counts > high)):  # a counter that would wrap: a fault, outputs off
            if not self.status & protocol.FAULT:
                self.log(f"FAULT: counts {counts.tolist()} outside the STATE frame's int32: outputs off")
                self.ending = "a FAULT turned the outputs off (counts outside the STATE frame's int32)"
            self.outputs_off()
            self.status |= protocol.FAULT
            status = self.status
            counts = np.clip(counts, low, high)
        if opening is not None:  # version 3: the gripper's opening (module docstring)
            return protocol.state_payload(int(now * 1e6), status, counts, switches=0, opening_um=opening)
        return protocol.state_payload(int(now * 1e6), status, counts)

    def _diverged(self, q_was) -> None:
        """The plant's state went non-finite (a plant option beyond what it integrates: a disturbance of
        1e308 N m): a FAULT, outputs off, the joints held where they last were, as a bridge whose
        encoders or drives fail would report; the twin serves on."""
        self.q[:], self.v[:] = q_was, 0.0
        if not self.status & protocol.FAULT:
            self.log(f"FAULT: the plant's state went non-finite at t={self.t - self.plant_t0:.4f} s of the run "
                     "(its integration diverged): outputs off")
            self.ending = "a FAULT turned the outputs off (the plant's state went non-finite)"
        self.outputs_off()
        self.status |= protocol.FAULT

    def outputs_off(self) -> None:
        was = self.enabled
        self.enabled = self.driving = False
        self.tau = np.zeros(self.nv)  # (the brake holds the joints, so a zero set-point moves nothing)
        self.pending.clear()
        self.grips.clear()
        self.status &= ~protocol.ENABLED
        if self.gripper is not None:  # the jaws hold where they are (module docstring)
            self.opening.value = float(np.sum(self.contact.q[self.gripper.q_index]))
        if was and self.contact is not None:
            self.record_due = True  # written by the next tick, once this event is logged and answered

    def write_record(self) -> None:
        """The run's contact record (module docstring) into ``record``: the STATEs' device times
        [us], the arm's true positions [rad] there, the objects' names, the peak force on an
        object [N] and ``ArmContact.columns``."""
        self.record_due = False
        if self.record_path is None or not self.record_times:
            return
        n = min(len(self.record_times), len(self.contact.poses))
        columns = self.contact.columns(n)
        data = io.BytesIO()
        np.savez(data, time_us=np.array(self.record_times[:n], dtype=np.int64),
                 q_rad=np.array(self.record_q[:n], dtype=float).reshape(n, self.nv),
                 objects=np.array([o.name for o in self.contact.scene.objects], dtype=str),
                 peak_object_force_n=np.array(self.contact.peak_object_force), **columns)
        try:
            # whole or not at all, a stop signal (the host ending the twin) acted on once it is written
            with stops.held():
                write_bytes(self.record_path, data.getvalue())
        except OSError as exc:  # the log says so; the twin's safety never waits on a file
            self.log(f"could not write the contact record {self.record_path}: {exc.strerror or exc}")
    def watchdog(self, now: float) -> None:
        if self.enabled and now - self.last_command > protocol.WATCHDOG_PERIODS * self.period:
            if self.paced and select.select([self.master], [], [], 0.0)[0]:
                return  # frames wait unread while the twin computed (or was not scheduled): read them first
            self.advance(now)
            silent = now - self.last_command
            self.outputs_off()
            self.status |= protocol.WATCHDOG
            self.counters["watchdog"] += 1
            self.ending = "the watchdog turned the outputs off (the host stopped commanding)"
            self.log(f"watchdog: no valid COMMAND for {silent * 1e3:.1f} ms ({protocol.WATCHDOG_PERIODS} periods of "
                     f"{self.period * 1e3:g} ms): outputs off; " + self.delay_text())

    # -- the loop (EmulatedPort.serve) -------------------------------------------------------

    def serve(self, duration: float | None = None, stop=None) -> None:
        self.paced = True  # on its line in real time: a contact plant's steps yield to the line (``tick``)
        super().serve(duration, stop)

    def tick(self, now: float) -> None:
        if self.record_due:
            self.write_record()
        if self.paced and self.contact is not None:
            # one step a turn of the loop, and none while a reply is due: a reply then waits on no
            # step, and the plant catches up between replies (module docstring)
            dt = self.settings.physics_dt
            if not self.outbox or self.outbox[0][0] - now > dt:  # (a reply due within a step goes first)
                self.advance(min(now, self.t + dt))
        else:
            self.advance(now)
        if self.enabled:
            self.watchdog(now)

    def next_wake(self, now: float) -> float:
        # a contact plant's next step is due once its grid's next point has passed
        wake = now + self.settings.physics_dt if self.contact is None else self.t + self.settings.physics_dt
        if self.enabled:
            wake = min(wake, self.last_command + protocol.WATCHDOG_PERIODS * self.period + 1e-6)
        return wake

    def idle(self) -> bool:
        return not self.enabled

    def banner(self) -> str:
        return (f"twin (pid {os.getpid()}) on {self.port} at {self.settings.baud} bit/s, {self.nv} joints, "
                f"{self.kind} commands, physics step {self.settings.physics_dt * 1e3:g} ms")

    def close(self) -> None:
        """As ``EmulatedPort.close``, the contact record written first when a run was still on (its
        host stopped it with the outputs on)."""
        if self.record_due or (self.enabled and self.contact is not None):
            self.write_record()
        super().close()

    def summary(self) -> str:
        """The end line: how the last run ended, as the twin saw it, then its counters."""
        ending = "the outputs were on when the twin stopped: the host's run did not end with DISABLE" \
            if self.enabled else self.ending
        return f"{ending}; " + ", ".join(f"{k}={v}" for k, v in self.counters.items())


class HeldOpening:
    """The gripper's opening [m] as the last GRIP set it: what ``Gripper`` reads (``at(t)``)."""

    def __init__(self, value: float):
        self.value = float(value)

    def at(self, t: float) -> float:
        return self.value


def delays_of_log(path) -> dict:
    """The last run's delays [us] from a sample to the COMMAND after it acting, from a twin's log:
    ``{"commands", "p50", "p99", "max"}`` (``Twin.delay_text``); ConfigError if it has none."""
    text = Path(path).read_text(errors="replace")
    found = _DELAYS.findall(text)
    if not found:
        raise ConfigError(f"twin log {str(path)!r} records no run's delays (no DISABLE or watchdog line)")
    n, p50, p99, top = found[-1]
    return {"commands": int(n), "p50": float(p50), "p99": float(p99), "max": float(top)}
