"""An ED-MK4 on a pseudo-terminal, for tests: the command set of ``armlaws.hw.mk4``.

Each motor moves at a constant speed (``speed`` [counts/s]) towards its target once ``mc``
starts the move (a new ``mc`` retargets a moving motor); ``pa`` answers its position rounded to
a count, ``ss`` 128 while a motor moves and 0 otherwise, ``hh`` sends every motor to 0. The
line's 9600 bit/s are kept in both directions: a command acts once its last character would
have arrived, an answer leaves when the line is free and takes its characters' time. Anything
else is logged and ignored.
"""

from __future__ import annotations

import numpy as np

from armlaws.emu.emulated_port import EmulatedPort
from armlaws.hw.mk4 import BAUD
from armlaws.hw.realtime import wire_time

MOTOR_LETTERS = "BCDEF"


class MK4Emulator(EmulatedPort):
    """The emulated controller (module docstring).

    Parameters
    ----------
    start : dict of str to int, optional
        Counts of each motor at start (default 0).
    speed : float
        [counts/s] of every motor while moving (default 2000: about 0.7 rad/s on the base).
    log : str or Path, optional
    """

    label = "ED-MK4 emulator"

    def __init__(self, start=None, speed: float = 2000.0, baud: int = BAUD, log=None):
        self.position = {m: float((start or {}).get(m, 0)) for m in MOTOR_LETTERS}
        self.target = dict(self.position)
        self.goal = dict(self.position)  # where mc sends each motor
        super().__init__(baud, log)
        self.speed = float(speed)
        self.t = 0.0
        self.line_in = 0.0
        self.inbox, self.buffer = [], b""  # (time its last character arrived [s], command line)
        self.commands = 0

    def banner(self) -> str:
        return f"ED-MK4 emulator on {self.port} at {self.baud} bit/s"

    def advance(self, t: float) -> None:
        h = t - self.t
        if h <= 0:
            return
        step = self.speed * h
        for m in MOTOR_LETTERS:
            d = self.goal[m] - self.position[m]
            self.position[m] += float(np.clip(d, -step, step))
        self.t = t

    def moving(self) -> bool:
        return any(abs(self.goal[m] - self.position[m]) > 0.5 for m in MOTOR_LETTERS)

    def execute(self, line: str) -> str | None:
        """The answer to one command line (without its ``\\r``), or None."""
        self.commands += 1
        parts = line.strip().split(",")
        op = parts[0].lower()
        try:
            if op == "pa" and len(parts) == 2 and parts[1] in MOTOR_LETTERS:
                return str(int(round(self.position[parts[1]])))
            if op == "ss" and len(parts) == 1:
                return "128" if self.moving() else "0"
            if op in ("pd", "pr") and len(parts) == 3 and parts[1] in MOTOR_LETTERS:
                value = int(parts[2])
                self.target[parts[1]] = value if op == "pd" else self.target[parts[1]] + value
                return None
            if op == "mc" and len(parts) == 1:
                self.goal = dict(self.target)
                return None
            if op == "hh" and len(parts) == 1:
                self.target = dict.fromkeys(MOTOR_LETTERS, 0.0)
                self.goal = dict(self.target)
                return None
        except ValueError:
            pass
        self.log(f"ignored {line!r}")
        return None

    # -- the loop (EmulatedPort.serve) -------------------------------------------------------

    def tick(self, now: float) -> None:
        while self.inbox and self.inbox[0][0] <= now:
            at, line = self.inbox.pop(0)
            self.advance(at)
            answer = self.execute(line)
            if answer is not None:
                self.queue((answer + "\r").encode("ascii"), at)
        self.advance(now)

    def next_wake(self, now: float) -> float:
        return min(now + self.idle_wake, self.inbox[0][0]) if self.inbox else now + self.idle_wake

    def receive(self, data: bytes, arrived: float) -> None:
        for byte in data:
            self.line_in = max(arrived, self.line_in) + wire_time(1, self.baud)
            if byte == 0x0D:
                self.inbox.append((self.line_in, self.buffer.decode("ascii", "replace")))
                self.buffer = b""
            else:
                self.buffer += bytes((byte,))

    def summary(self) -> str:
        return f"{self.commands} commands"
