"""A pseudo-terminal pair standing for a serial cable, for the twin and the ED-MK4 emulator.

``open_pair()`` makes the pair with ``os.openpty``: the emulated device keeps the master end
and hands out the slave's path (``/dev/pts/N``), which pyserial opens as it would a USB serial
adapter. Both ends are put in raw mode (no echo, no line editing, 8 bits) before anyone opens
the path, so no byte is ever echoed back or translated. The device also keeps the slave open
itself: then the master never reads end-of-file while the host closes and reopens the port
(a host that died is found by the watchdog, as on a real bridge).
"""

from __future__ import annotations

import os
import tty


def open_pair() -> tuple:
    """(master fd, slave fd, slave path) of a new raw pseudo-terminal pair."""
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)
