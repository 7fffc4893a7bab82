"""The exit statuses of every ``armlaws`` command: one table, read by the CLI, the runtime, the
errors that carry a status and the docs' tables (docs/limits.md, docs/hardware.md).

Signals give 128 + the signal's number, as a shell reports them.
"""

from __future__ import annotations

import signal

DONE = 0
BAD_INPUT = 2
COLLISION = 3
LIMIT = 4
DEVICE = 5
DEADLINE = 6
SWEEP_FAILED = 7
HANGUP = 128 + signal.SIGHUP
INTERRUPTED = 128 + signal.SIGINT
TERMINATED = 128 + signal.SIGTERM

MEANINGS = {
    DONE: "the run completed",
    BAD_INPUT: "bad input (an option, a file, a law the device cannot serve): nothing was commanded",
    COLLISION: "a run ended by --collisions stop at its first contact (its files written)",
    LIMIT: "the supervisor stopped the run: a joint-limit margin, velocity, estimator or command limit",
    DEVICE: "the device failed: its port closed, it stopped answering, or it reported a watchdog or fault",
    DEADLINE: "the supervisor stopped the run: too many missed deadlines",
    SWEEP_FAILED: "a sweep ended with points failed or lost (its last line counts them; its records and table "
                  "are written)",
    HANGUP: "SIGHUP",
    INTERRUPTED: "Ctrl-C (SIGINT)",
    TERMINATED: "SIGTERM",
}


def signal_status(signum: int) -> int:
    """128 + ``signum``: the status of a command a signal stopped."""
    return 128 + int(signum)
