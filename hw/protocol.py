"""The wire protocol between the runtime and a microcontroller bridge (or the twin): framed binary messages.

Every message is one frame; all multi-byte fields are little-endian::

    offset  size  field
    0       1     START    0xA5
    1       1     LEN      bytes from TYPE to the end of PAYLOAD: 3 + len(PAYLOAD) (3..255)
    2       1     TYPE     one of the frame types below
    3       2     SEQ      uint16, the sender's sequence number (wraps at 65536); a reply repeats
                           the SEQ of the frame it answers
    5       N     PAYLOAD  N = LEN - 3 bytes, by TYPE
    5+N     2     CRC      CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no
                           reflection, no final XOR) of bytes 1 .. 4+N (LEN through PAYLOAD):
                           Python's ``binascii.crc_hqx(data, 0xFFFF)``; check value of b"123456789": 0x29B1

Frame types and payloads:

- ``STATE`` (0x01, device -> host): ``device_time_us`` uint32 (microseconds since the device
  started, wraps after 71.6 min), ``status`` uint16 (bits below), ``n`` uint8 (joints), then
  ``counts`` int32 x n (encoder counts per joint). Sent in reply to REQUEST, ENABLE and DISABLE.
- ``COMMAND`` (0x02, host -> device): ``kind`` uint8 (1 torque [N m], 2 voltage [V],
  3 position set-point [counts]), ``n`` uint8, then ``values`` float32 x n. No reply. The
  device applies it until the next one (zero-order hold) while enabled.
- ``REQUEST`` (0x03, host -> device): empty; the device answers with a STATE sampled on receipt.
- ``ENABLE`` (0x04, host -> device): ``period_us`` uint32, the host's control period, which
  arms the device's watchdog, and optionally ``version`` uint8, the highest protocol version
  the host speaks (absent: 1); answered by STATE, in the version both speak.
- ``DISABLE`` (0x05, host -> device): empty; outputs off; answered by STATE.
- ``HOME`` (0x06, host -> device, version 2): ``mask`` uint8, the joints to home (bit j: joint
  j); each is driven slowly towards its limit switch and its count zeroed where the switch
  closes, status bit 6 ``HOMING`` set until every one has; answered by STATE. A device that
  is not enabled refuses it (BAD_FRAME). While it homes, a REQUEST feeds the watchdog as a
  COMMAND does; a COMMAND ends the homing.
- ``GRIP`` (0x07, host -> device, version 3): ``opening_um`` uint16, the gripper's opening
  set-point [um] (the distance between its jaws' inner faces; 0 closes it). No reply. A channel
  of its own beside COMMAND: the gripper is no joint of the arm's laws (eq. (10) drives the
  joints; the device closes the gripper's own position loop, as the ED-MK4 does its gripper
  motor), it takes a set-point whatever kind COMMAND carries, and the arm's frames stay as
  they are. The device acts on it from its arrival until the next (zero-order hold) while
  enabled; every way the outputs go off (DISABLE, the watchdog, a FAULT) stops the gripper's
  motor too. A GRIP does not feed the watchdog (a COMMAND does). A device without a gripper, or
  a set-point beyond its travel, refuses it: ``KIND_REFUSED``, ignored.

Version 2 (``PROTOCOL_VERSION``) extends STATE compatibly, to a host that declared it at
ENABLE: after the counts, ``version`` uint8 (2), ``switches`` uint8 (bit j: joint j's limit
switch closed), ``homed`` uint8 (bit j: joint j's count zeroed at its switch since the device
started). A version-1 STATE is the same frame without those three bytes; a host tells the two
apart by the payload's length.

Version 3 adds the gripper: ``GRIP``, and to a host that declared version 3 at ENABLE a device
with a gripper answers STATEs of version 3, version 2's frame with ``version`` 3 and, after
``homed``, ``opening_um`` uint16 (the gripper's measured opening [um]). A device without a
gripper answers in the highest version it speaks below 3 (the twin without objects: 1; the
bridge firmware: 2), so a host learns from the ENABLE's reply whether there is a gripper.

Status bits of STATE: bit 0 ``ENABLED``; bit 1 ``WATCHDOG`` (the watchdog turned the outputs
off: no valid COMMAND for ``WATCHDOG_PERIODS`` periods; cleared by the next ENABLE, as is bit 4); bit 2
``AT_LIMIT`` (a joint is at its stop); bit 3 ``BAD_FRAME`` (the device rejected a frame, bad CRC
or malformed, since its last STATE); bit 4 ``KIND_REFUSED`` (a COMMAND of a kind or joint
count the device does not take, or a GRIP it cannot act on, ignored); bit 5 ``FAULT`` (any
other device fault: an encoder count jump no motor can make, the motor supply cut, a homing
switch not found; the outputs are off); bit 6 ``HOMING`` (version 2: a HOME move is on).

A receiver scans for START, reads LEN, waits for the whole frame, and checks the CRC; on a bad
CRC or a LEN below 3 it drops the START byte only and scans again from the next byte (a
corrupted frame costs that frame, never the stream). While it waits for the rest of a frame, a
complete frame with a right CRC starting later in what it holds shows that the first START was
noise (a stray 0xA5, or a corrupted LEN announcing a long frame): it resumes there at once.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass

import numpy as np

START = 0xA5
CRC_INIT = 0xFFFF
HEADER = 5  # START, LEN, TYPE, SEQ
OVERHEAD = HEADER + 2  # + CRC
MAX_LEN = 255
WATCHDOG_PERIODS = 3  # [periods] without a valid COMMAND before the device turns its outputs off

STATE, COMMAND, REQUEST, ENABLE, DISABLE, HOME, GRIP = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07
TYPES = {STATE: "STATE", COMMAND: "COMMAND", REQUEST: "REQUEST", ENABLE: "ENABLE", DISABLE: "DISABLE",
         HOME: "HOME", GRIP: "GRIP"}
PROTOCOL_VERSION = 3  # the highest version this host speaks (module docstring)
GRIPPER_VERSION = 3  # the version that has the gripper (GRIP, the opening in STATE)
OPENING_RANGE = (0, 0xFFFF)  # [um] what GRIP's and STATE's uint16 carry


# status bits
ENABLED, WATCHDOG, AT_LIMIT, BAD_FRAME, KIND_REFUSED, FAULT, HOMING = (1 << b for b in range(7))
STATUS_NAMES = {ENABLED: "enabled", WATCHDOG: "watchdog", AT_LIMIT: "at_limit", BAD_FRAME: "bad_frame",
                KIND_REFUSED: "kind_refused", FAULT: "fault", HOMING: "homing"}

MAX_JOINTS = (MAX_LEN - 3 - 2) // 4  # 62: a COMMAND of float32 values fits LEN


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (module docstring)."""
    return binascii.crc_hqx(data, CRC_INIT)


def encode(kind: int, seq: int, payload: bytes = b"") -> bytes:
    """One frame of type ``kind`` with sequence number ``seq`` (taken modulo 65536)."""
    length = 3 + len(payload)
    if length > MAX_LEN:
        raise ValueError(f"payload of {len(payload)} bytes does not fit a frame (at most {MAX_LEN - 3})")
    body = struct.pack("<BBH", length, kind, seq & 0xFFFF) + payload
    return bytes((START,)) + body + struct.pack("<H", crc16(body))


@dataclass(frozen=True)
class Frame:
    """A received frame whose CRC was right."""

    kind: int
    seq: int
    payload: bytes


@dataclass(frozen=True)
class State:
    """The payload of a STATE frame."""

    device_time_us: int
    status: int
    counts: tuple  # int per joint
    version: int = 1  # the protocol version of the frame
    switches: int = 0  # version 2: bit j, joint j's limit switch closed
    homed: int = 0  # version 2: bit j, joint j's count zeroed at its switch
    opening_um: int | None = None  # version 3: the gripper's measured opening [um]


COUNT_RANGE = (-(2**31), 2**31 - 1)  # [counts] what a STATE's int32 carries
FLOAT32_MAX = float(np.finfo(np.float32).max)  # what a COMMAND's float32 carries


def state_payload(device_time_us: int, status: int, counts, switches: int | None = None, homed: int = 0,
                  opening_um: int | None = None) -> bytes:
    """A STATE payload: version 1, version 2 when ``switches`` is given, version 3 when
    ``opening_um`` is too. ValueError for a count outside int32 (``COUNT_RANGE``: a device reports
    FAULT rather than wrap it) or an opening outside uint16 (``OPENING_RANGE``)."""
    counts = [int(c) for c in counts]
    if any(not COUNT_RANGE[0] <= c <= COUNT_RANGE[1] for c in counts):
        raise ValueError(f"counts {counts} outside the STATE frame's int32 range")
    payload = struct.pack(f"<IHB{len(counts)}i", int(device_time_us) & 0xFFFFFFFF, status & 0xFFFF, len(counts),
                          *counts)
    if switches is not None:
        version = 2 if opening_um is None else GRIPPER_VERSION
        payload += struct.pack("<BBB", version, switches & 0xFF, homed & 0xFF)
        if opening_um is not None:
            if not OPENING_RANGE[0] <= int(opening_um) <= OPENING_RANGE[1]:
                raise ValueError(f"opening {opening_um} um outside the STATE frame's uint16 range")
            payload += struct.pack("<H", int(opening_um))
    return payload


def parse_state(payload: bytes) -> State:
    """A STATE payload, version 1, 2 or 3; ValueError if malformed."""
    if len(payload) < 7:
        raise ValueError(f"STATE payload of {len(payload)} bytes; expected at least 7")
    time_us, status, n = struct.unpack_from("<IHB", payload)
    size = 7 + 4 * n
    counts = struct.unpack_from(f"<{n}i", payload, 7) if len(payload) >= size else None
    if len(payload) == size:
        return State(time_us, status, counts)
    if len(payload) == size + 3 and payload[size] == 2:
        return State(time_us, status, counts, 2, payload[size + 1], payload[size + 2])
    if len(payload) == size + 5 and payload[size] == GRIPPER_VERSION:
        return State(time_us, status, counts, GRIPPER_VERSION, payload[size + 1], payload[size + 2],
                     struct.unpack_from("<H", payload, size + 3)[0])
    raise ValueError(f"STATE payload of {len(payload)} bytes for {n} joints; expected {size} (version 1), "
                     f"{size + 3} (version 2) or {size + 5} (version 3)")


def command_payload(kind: int, values, checked: bool = True) -> bytes:
    """A COMMAND payload; ValueError for a value that float32 does not carry (non-finite, or beyond
    ``FLOAT32_MAX``): never packed into an infinity. ``checked=False`` packs it as it is (a test
    of a device's receiver, which must refuse it)."""
    values = np.asarray(values, dtype=float)
    if checked and (not np.all(np.isfinite(values)) or np.any(np.abs(values) > FLOAT32_MAX)):
        raise ValueError(f"COMMAND values {values.tolist()} are not finite float32 numbers")
    values = values.astype("<f4")
    return struct.pack("<BB", kind, values.size) + values.tobytes()


def parse_command(payload: bytes) -> tuple:
    """(kind, values as float64 array) of a COMMAND payload; ValueError if malformed."""
    if len(payload) < 2:
        raise ValueError(f"COMMAND payload of {len(payload)} bytes; expected at least 2")
    kind, n = payload[0], payload[1]
    if len(payload) != 2 + 4 * n:
        raise ValueError(f"COMMAND payload of {len(payload)} bytes for {n} joints; expected {2 + 4 * n}")
    return kind, np.frombuffer(payload, dtype="<f4", count=n, offset=2).astype(float)


def enable_payload(period_s: float, version: int | None = None) -> bytes:
    """An ENABLE payload; with ``version``, the protocol version the host speaks (version 2's form)."""
    payload = struct.pack("<I", int(round(period_s * 1e6)))
    return payload if version is None else payload + bytes((version,))


def parse_enable(payload: bytes) -> float:
    """The period [s] of an ENABLE payload (either form); ValueError if malformed."""
    if len(payload) not in (4, 5):
        raise ValueError(f"ENABLE payload of {len(payload)} bytes; expected 4 (or 5 with the host's version)")
    return struct.unpack_from("<I", payload)[0] * 1e-6


def grip_payload(opening_um: int) -> bytes:
    """A GRIP payload: the opening set-point [um]; ValueError outside uint16 (``OPENING_RANGE``)."""
    opening_um = int(opening_um)
    if not OPENING_RANGE[0] <= opening_um <= OPENING_RANGE[1]:
        raise ValueError(f"GRIP opening {opening_um} um outside the frame's uint16 range")
    return struct.pack("<H", opening_um)


def parse_grip(payload: bytes) -> int:
    """The opening set-point [um] of a GRIP payload; ValueError if malformed."""
    if len(payload) != 2:
        raise ValueError(f"GRIP payload of {len(payload)} bytes; expected 2")
    return struct.unpack("<H", payload)[0]


def home_payload(mask: int) -> bytes:
    """A HOME payload: bit j homes joint j."""
    return bytes((mask & 0xFF,))


def status_text(status: int) -> str:
    names = [name for bit, name in STATUS_NAMES.items() if status & bit]
    return ",".join(names) if names else "none"


class FrameReader:
    """Frames out of a byte stream, however it is cut (module docstring: resynchronisation).

    ``feed(data)`` returns the complete frames with a right CRC, in order; ``rejected``
    counts the frames dropped: for a bad CRC or a bad LEN, or as bytes where a frame should start
    (a frame whose START byte was hit), each bad stretch between good frames once.
    """

    def __init__(self):
        self._buffer = bytearray()
        self.rejected = 0
        self._resyncing = False  # a rejection was counted since the last good frame

    def _reject(self) -> None:
        if not self._resyncing:
            self.rejected += 1
        self._resyncing = True

    def feed(self, data: bytes) -> list:
        buf = self._buffer
        buf += data
        frames = []
        while True:
            start = buf.find(START)
            if start < 0:
                if buf:
                    self._reject()
                buf.clear()
                return frames
            if start:
                self._reject()
                del buf[:start]
            if len(buf) < 2:
                return frames
            length = buf[1]
            if length < 3:
                self._reject()
                del buf[:1]
                continue
            end = 1 + 1 + length + 2
            if len(buf) < end:
                later = self._valid_after(buf)
                if later is None:
                    return frames  # wait for the rest
                self._reject()  # a complete good frame starts inside this one: this START was noise
                del buf[:later]
                continue
            if not _valid(buf, 0):
                self._reject()
                del buf[:1]
                continue
            body = bytes(buf[1:end - 2])
            frames.append(Frame(body[1], struct.unpack_from("<H", body, 2)[0], body[4:]))
            del buf[:end]
            self._resyncing = False

    @staticmethod
    def _valid_after(buf) -> int | None:
        """The offset of the first complete frame with a right CRC after offset 0, or None."""
        i = buf.find(START, 1)
        while i >= 0:
            if _valid(buf, i):
                return i
            i = buf.find(START, i + 1)
        return None


def _valid(buf, i: int) -> bool:
    """Whether a complete frame with a right CRC starts at ``buf[i]``."""
    if len(buf) < i + 2 or buf[i + 1] < 3:
        return False
    end = i + 1 + 1 + buf[i + 1] + 2
    if len(buf) < end:
        return False
    return struct.unpack_from("<H", buf, end - 2)[0] == crc16(bytes(buf[i + 1:end - 2]))
