"""The bridge firmware in the loop: its ELF on an emulated ATmega2560 (simavr, through the shim
``firmware/sim/fwsim.c``) behind a pseudo-terminal, driving the twin's physical-arm plant.

The harness is the twin (``Twin``) with the firmware in place of the twin's protocol code: bytes
from the host go to the emulated UART, what the UART sends goes back on the pty; each physics
step the plant (the twin's ``_integrate``: the same plant, stepped the same way) moves under the
motor voltages the firmware's PWM and direction pins set, and its joint angles become encoder
edges on the firmware's input pins (spread evenly over the step). The encoder the pins stand for
has ``4 / quad`` quadrature states a count of the calibration, for a firmware built with ``make
QUAD=quad``: at x4 a count is a state; at x2 and x1 the pins pass through every state between
counts, and the firmware's decoding (A's edges; A's edges with B low) makes its counts of them.
Emulated time follows the wall clock: each turn of the twin's loop runs the AVR up to now, and
after a frame arrives it runs ahead until the answer can have left, which is released when its
last byte leaves the emulated line.
The twin's log gets its lines (ENABLE, DISABLE and watchdog with the run's delays from a sample
to the COMMAND after it acting on the plant), from the firmware's own marks.
"""

from __future__ import annotations

import ctypes
import os
from collections import deque
from pathlib import Path

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.emu.twin import MAX_DELAYS, Twin, TwinSettings
from armlaws.hw import protocol
from armlaws.sim.sensing.encoder_model import EncoderModel

FREQUENCY = 16_000_000  # [Hz] the Mega 2560's crystal
EM_AVR = 83  # the ELF header's e_machine of an AVR image
SHIM = "libfwsim.so"  # the emulator shim make -C firmware builds beside bridge.elf
PHYSICS_DT = 2.5e-4  # [s] the step at which the plant and the pins meet: a quarter of the firmware's tick
PWM_STEPS = 640  # firmware/src/config.h: a duty is 0..640 (TOP + 1 at 25 kHz)
MOTORS = 6
SUPPLY = 12.0  # [V] the motor supply the plant's motors are rated for
DIVIDER = 10.0 / 57.0  # the supply sense's 47k / 10k divider to ADC0
QUAD = 4  # the firmware's default build (make QUAD=4): a count is a quadrature state
DECODINGS = (4, 2, 1)  # make QUAD=...: every edge of A and B, every edge of A, A's edges with B low
MARK_COMMAND, MARK_OUTPUTS, MARK_SAMPLED, MARK_STATUS = 5, 6, 7, 8
SWITCH_INSIDE = 0.05  # [rad] a limit switch closes this far inside the joint's lower stop (default)
LOOP_WAKE = 1e-3  # [s] the loop's turn when nothing arrives (the twin's physics step)
LOOKAHEAD_BYTES = 11.0  # [us] a byte on simavr's 1 Mbit/s line (it counts 11 bits)
LOOKAHEAD_HANDLING = 5e-4  # [s] the firmware's handling of a frame and a step's rounding, at most (measured: 0.3 ms)


class Avr:
    """The shim's handle (``firmware/sim/fwsim.c``): an ATmega2560 running ``elf``."""

    def __init__(self, library, elf, frequency: int = FREQUENCY):
        for path, what in ((library, "the emulator shim"), (elf, "the firmware")):
            if not Path(path).is_file():
                raise ConfigError(f"{what} {str(path)!r} does not exist (make -C firmware)")
        with open(elf, "rb") as f:
            head = f.read(20)
        # simavr reads any ELF into the AVR's flash (an x86 one crashes it): check e_machine first
        if len(head) < 20 or head[:4] != b"\x7fELF" or int.from_bytes(head[18:20], "little") != EM_AVR:
            raise ConfigError(f"{str(elf)!r} is not an AVR ELF (make -C firmware builds firmware/build/bridge.elf)")
        lib = ctypes.CDLL(str(library))
        c = ctypes
        lib.fw_open.restype, lib.fw_open.argtypes = c.c_void_p, [c.c_char_p, c.c_uint32]
        for name, res, args in (
                ("fw_close", None, []), ("fw_set_position", None, [c.c_int, c.c_int64]),
                ("fw_position", c.c_int64, [c.c_int]), ("fw_set_switch", None, [c.c_int, c.c_int]),
                ("fw_set_supply", None, [c.c_uint32]), ("fw_write", c.c_int, [c.c_char_p, c.c_int]),
                ("fw_read", c.c_int, [c.c_char_p, c.c_int]), ("fw_cycle", c.c_uint64, []),
                ("fw_run", c.c_int, [c.c_uint64]), ("fw_outputs", c.c_int, [c.POINTER(c.c_int32)]),
                ("fw_marks", None, [c.POINTER(c.c_uint64)]), ("fw_reset_marks", None, []),
                ("fw_tx_last_cycle", c.c_uint64, []), ("fw_cycles_per_byte", c.c_uint32, []),
                ("fw_events", c.c_int, [c.POINTER(c.c_uint64), c.c_char_p, c.c_char_p, c.c_int])):
            f = getattr(lib, name)
            f.restype, f.argtypes = res, [c.c_void_p, *args]
        self.lib, self.frequency = lib, int(frequency)
        self.handle = lib.fw_open(str(elf).encode(), self.frequency)
        if not self.handle:
            raise ConfigError(f"simavr cannot load {str(elf)!r} as an ATmega2560 ELF")
        self._buf = ctypes.create_string_buffer(8192)
        self._duty = (ctypes.c_int32 * MOTORS)()
        self._marks = (ctypes.c_uint64 * 7)()
        self._ev_cycle = (ctypes.c_uint64 * 256)()
        self._ev_kind = ctypes.create_string_buffer(256)
        self._ev_value = ctypes.create_string_buffer(256)

    def run(self, cycles: int) -> None:
        if self.lib.fw_run(self.handle, int(cycles)) != 0:
            raise RuntimeError("the emulated ATmega2560 crashed")

    def cycle(self) -> int:
        return self.lib.fw_cycle(self.handle)

    def write(self, data: bytes) -> None:
        self.lib.fw_write(self.handle, data, len(data))

    def sent_until(self) -> int:
        """The cycle the UART's last byte so far ends on the line."""
        return self.lib.fw_tx_last_cycle(self.handle) + self.lib.fw_cycles_per_byte(self.handle)

    def read(self) -> bytes:
        n = self.lib.fw_read(self.handle, self._buf, len(self._buf))
        return self._buf.raw[:n]

    def duty(self) -> np.ndarray:
        """Signed duty per motor, -1..1 (the sign: the direction pin); 0 while the drivers sleep."""
        self.lib.fw_outputs(self.handle, self._duty)
        return np.frombuffer(self._duty, dtype=np.int32) / PWM_STEPS

    def awake(self) -> bool:
        """The drivers' SLP pin high."""
        return bool(self.lib.fw_outputs(self.handle, self._duty) & 0x40)

    def set_position(self, motor: int, states: int) -> None:
        self.lib.fw_set_position(self.handle, motor, int(states))

    def position(self, motor: int) -> int:
        return self.lib.fw_position(self.handle, motor)

    def set_switch(self, motor: int, closed: bool) -> None:
        self.lib.fw_set_switch(self.handle, motor, int(bool(closed)))

    def set_supply(self, volts: float) -> None:
        """The motor supply on ADC0 behind the divider. simavr converts a pin's millivolts with 1023
        steps to the reference where the datasheet has 1024: the pin's value is scaled so the
        firmware reads what a real board would (12 V: 11.996 V, not 11.968)."""
        self.lib.fw_set_supply(self.handle, int(np.ceil(volts * DIVIDER * 1000 * 1024 / 1023)))

    def marks(self) -> dict:
        """The firmware's work in cycles: its 1 ms ticks and its frame handling (count, max, mean)."""
        self.lib.fw_marks(self.handle, self._marks)
        m = list(self._marks)
        return {"ticks": m[0], "tick_max": m[1], "tick_mean": m[2] / max(m[0], 1),
                "frames": m[3], "frame_max": m[4], "frame_mean": m[5] / max(m[3], 1)}

    def reset_marks(self) -> None:
        self.lib.fw_reset_marks(self.handle)

    def events(self) -> list:
        """(cycle, kind, value) since the last call: 5 a COMMAND taken (at its receipt), 6 the outputs
        written (value: the drivers awake), 7 a STATE sent (at its sample), 8 the status changed."""
        n = self.lib.fw_events(self.handle, self._ev_cycle, self._ev_kind, self._ev_value, 256)
        return [(self._ev_cycle[i], self._ev_kind.raw[i], self._ev_value.raw[i]) for i in range(n)]

    def close(self) -> None:
        if self.handle:
            self.lib.fw_close(self.handle)
            self.handle = None


class FirmwareTwin(Twin):
    """The twin with the firmware ``elf`` in place of its protocol (module docstring).

    Parameters as ``Twin``, plus ``elf`` (the firmware's ``bridge.elf``), ``library`` (the
    shim, ``libfwsim.so``), ``switches`` ([rad] per joint: its limit switch is closed while
    the joint is at or below that angle, where the firmware's homing drives it; default: 0.05 rad
    inside the plant's lower stop, none without stops) and ``quad`` (the firmware's decoding, its
    build's ``QUAD``: 4, 2 or 1; ``calibration`` gives the firmware's counts, so the encoder on
    the pins has ``4 / quad`` quadrature states a count: module docstring). The plant must take motor voltages
    (``[sensing] interface = "voltage"`` with ``--actuators robot``). ``settings.physics_dt``
    is the step at which the plant and the pins meet (0.25 ms suits: the firmware's 1 ms tick).
    """

    def __init__(self, plant, q0, calibration, settings: TwinSettings, elf, library, log=None, switches=None,
                 quad: int = QUAD):
        if quad not in DECODINGS:
            raise ConfigError(f"quad={quad!r}: expected the firmware build's decoding, 4, 2 or 1 (make QUAD=...)")
        super().__init__(plant, q0, calibration, settings, log, kind="voltage")
        self.quad = quad
        states = 4 // quad  # quadrature states a count
        enc = calibration.encoder
        self.states = EncoderModel(enc.counts_per_rad * states, enc.zero * states, np.sign(enc.scale))
        # a short busy-wait before a release: the loop's select wakes late by tens of microseconds,
        # and a SCHED_FIFO process spinning most of its time is throttled by the kernel (50 ms a second)
        self.spin = 1e-4
        self.avr = Avr(library, elf)
        self.avr.set_supply(SUPPLY)
        self.elf = str(elf)
        self.cycle0 = self.avr.cycle()  # the emulated clock at device time 0
        self.sample_t = 0.0  # [s] device time of the last STATE's sample
        self.last_command_t = None  # [s] device time the firmware took its last COMMAND
        self.status_log = deque(maxlen=1000)  # (device time [s], status' low byte) at each change
        self.power_log = deque(maxlen=1000)  # (device time [s], drivers awake) when the outputs' power changed
        self._awake = False
        self.fw_status = 0
        if switches is None and self.lower is not None:
            switches = self.lower + SWITCH_INSIDE
        self.switches = None if switches is None else np.asarray(switches, dtype=float)
        self._closed = np.zeros(self.nv, dtype=bool)
        self._set_encoders()

    def _set_encoders(self) -> None:
        states = self.states.to_counts(self.q).astype(np.int64)
        for m in range(self.nv):
            self.avr.set_position(m, int(states[m]))
        if self.switches is not None:
            closed = self.q <= self.switches
            for m in np.flatnonzero(closed != self._closed):
                self.avr.set_switch(int(m), bool(closed[m]))
            self._closed = closed

    # -- the loop: the plant and the AVR up to now ----------------------------------------------

    def advance(self, t_end: float) -> None:
        dt = self.settings.physics_dt
        while t_end - self.t > 1e-9:
            h = min(dt, t_end - self.t)
            self._integrate(self.t + h)  # the twin's plant under the voltages held over the step
            self._set_encoders()
            # to the cycle of the step's end on the emulated clock: no drift from the last
            # instruction of a run overshooting its end by a few cycles
            # (a step shorter than an instruction may end behind the AVR: it then runs nothing)
            self.avr.run(max(0, self.cycle0 + round(self.t * self.avr.frequency) - self.avr.cycle()))
            self._events()
            duty = self.avr.duty()  # every duty is 0 while the drivers sleep
            self.driving = self._awake
            self.tau = SUPPLY * duty[:self.nv]
            out = self.avr.read()
            if out:
                self._forward(out, (self.avr.sent_until() - self.cycle0) / self.avr.frequency)

    def _events(self) -> None:
        for cycle, kind, value in self.avr.events():
            at = (cycle - self.cycle0) / self.avr.frequency
            if kind == MARK_SAMPLED:
                self.sample_t = at
                self.counters["requests"] += 1
            elif kind == MARK_COMMAND:
                self.counters["commands"] += 1
                self.last_command_t = at
                if self.enabled and len(self.delays) < MAX_DELAYS:
                    self.delays.append(self.t - self.sample_t)  # it acts on the plant from the step's end
            elif kind == MARK_OUTPUTS:
                if bool(value) != self._awake:
                    self._awake = bool(value)
                    self.power_log.append((at, self._awake))
            elif kind == MARK_STATUS:
                self._status(value, at)

    def _status(self, status: int, at: float) -> None:
        was, self.fw_status = self.fw_status, status
        self.status_log.append((at, status))
        if status & protocol.ENABLED and not was & protocol.ENABLED:
            self.enabled = True
            del self.delays[:]
            self.log("ENABLE (firmware)")
        elif was & protocol.ENABLED and not status & protocol.ENABLED:
            self.enabled = False
            if status & protocol.WATCHDOG:
                self.counters["watchdog"] += 1
                self.ending = "the firmware's watchdog turned the outputs off (the host stopped commanding)"
                self.log(f"watchdog (firmware): outputs off at {at * 1e3:.3f} ms; " + self.delay_text())
            elif status & protocol.FAULT:
                self.ending = "a FAULT in the firmware turned the outputs off"
                self.log("FAULT (firmware): outputs off; " + self.delay_text())
            else:
                self.ending = "the host ended its run with DISABLE (outputs off)"
                self.log("DISABLE (firmware): outputs off; " + self.delay_text())
        if status & protocol.KIND_REFUSED and not was & protocol.KIND_REFUSED:
            self.counters["refused"] += 1
            self.log("the firmware refused a COMMAND (KIND_REFUSED)")

    def _forward(self, data: bytes, done: float) -> None:
        """What the UART sent, onto the pty at device time ``done`` [s], when its last byte has
        left the emulated line (the loop's flush releases it)."""
        data = self._faults(data, "out", 1)
        if data is not None:
            self.outbox.append((done, data))
            self.line_out = max(self.line_out, done)

    def receive(self, data: bytes, arrived: float) -> None:
        """Bytes from the host into the UART at ``arrived``; then the emulation runs ahead until an
        answer can have left (the frame's bytes in, the firmware's handling, a STATE out), so the
        answer leaves when due rather than at the loop's next turn."""
        self.advance(arrived)
        data = self._faults(data, "in", 0)
        if data is None:
            return
        self.avr.write(data)
        self.advance(arrived + LOOKAHEAD_BYTES * (len(data) + 2 * protocol.OVERHEAD + 4 * self.nv + 3) / 1e6
                     + LOOKAHEAD_HANDLING)

    def tick(self, now: float) -> None:
        self.advance(now)

    def next_wake(self, now: float) -> float:
        return now + LOOP_WAKE

    def idle(self) -> bool:
        return not self.enabled

    def watchdog(self, now: float) -> None:
        """The firmware's own (its status, in ``_status``)."""

    def banner(self) -> str:
        return (f"firmware twin (pid {os.getpid()}) on {self.port}: {self.elf} on an emulated ATmega2560 at "
                f"{self.avr.frequency / 1e6:g} MHz, {self.nv} joints, "
                f"physics step {self.settings.physics_dt * 1e3:g} ms")

    def summary(self) -> str:
        marks = self.avr.marks()
        return (super().summary() + f", ticks={marks['ticks']}, tick_max={marks['tick_max']} cycles, "
                f"frames={marks['frames']}, frame_max={marks['frame_max']} cycles")

    def close(self) -> None:
        super().close()
        self.avr.close()
