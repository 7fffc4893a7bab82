"""The wire protocol, the calibration, the velocity stand-in and the supervisor: no process, no port."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armlaws.core.errors import ConfigError
from armlaws.ctrl.commands.command import Torque
from armlaws.ctrl.computed_torque import FeedbackLinearization
from armlaws.ctrl.laws import make
from armlaws.hw import protocol
from armlaws.hw.calibration import DEFAULT_COUNTS_PER_RAD, Calibration
from armlaws.hw.supervisor import LimitViolation, Supervisor, SupervisorSettings
from armlaws.sim.sensing.counts import counts_per_rad_of


def test_crc_is_ccitt_false():
    # the catalogued check value of CRC-16/CCITT-FALSE (reveng's CRC catalogue: check=0x29b1)
    assert protocol.crc16(b"123456789") == 0x29B1


def test_frame_layout_byte_by_byte():
    frame = protocol.encode(protocol.REQUEST, 0x1234)
    assert frame[:5] == bytes([0xA5, 3, protocol.REQUEST, 0x34, 0x12])
    assert struct.unpack("<H", frame[5:])[0] == protocol.crc16(frame[1:5])


def test_state_and_command_round_trip_however_the_stream_is_cut():
    counts = [1, -2, 2**31 - 1, -(2**31)]
    state = protocol.encode(protocol.STATE, 65535, protocol.state_payload(123456, protocol.ENABLED, counts))
    torque = [0.5, -1.25, 3.0, 0.0]
    command = protocol.encode(protocol.COMMAND, 7, protocol.command_payload(Torque.wire_code, torque))
    stream = b"\x00\xa5" + state + command  # noise before, a stray START
    for cut in range(len(stream) + 1):
        reader = protocol.FrameReader()
        frames = reader.feed(stream[:cut]) + reader.feed(stream[cut:])
        assert [f.kind for f in frames] == [protocol.STATE, protocol.COMMAND]
        s = protocol.parse_state(frames[0].payload)
        assert (s.device_time_us, s.status, s.counts) == (123456, protocol.ENABLED, (1, -2, 2**31 - 1, -(2**31)))
        kind, values = protocol.parse_command(frames[1].payload)
        assert kind == Torque.wire_code and values.tolist() == [0.5, -1.25, 3.0, 0.0]  # exact in float32
        assert frames[0].seq == 65535 and frames[1].seq == 7


def test_every_single_bit_flip_is_rejected_and_the_next_frame_survives():
    good = protocol.encode(protocol.STATE, 1, protocol.state_payload(10, 0, [5, 6, 7, 8]))
    after = protocol.encode(protocol.STATE, 2, protocol.state_payload(20, 0, [9, 9, 9, 9]))
    for i in range(1, len(good)):  # START intact: a frame whose START is hit is not a frame at all
        for bit in range(8):
            bad = bytearray(good)
            bad[i] ^= 1 << bit
            reader = protocol.FrameReader()
            frames = reader.feed(bytes(bad) + after + after)
            assert all(f.seq == 2 for f in frames), (i, bit)  # the corrupted frame never comes out
            assert len(frames) >= 1 and reader.rejected >= 1, (i, bit)


def test_malformed_payloads_are_refused():
    with pytest.raises(ValueError, match="expected 23"):
        protocol.parse_state(protocol.state_payload(0, 0, [1, 2, 3, 4])[:-1])
    with pytest.raises(ValueError, match="expected"):
        protocol.parse_command(b"\x01\x04\x00")
    with pytest.raises(ValueError, match="expected 4"):
        protocol.parse_enable(b"\x00")


JOINTS = ["waist", "shoulder", "elbow", "wrist_pitch"]


def test_calibration_round_trip_within_half_a_count(rng):
    cal = Calibration(JOINTS)
    q = rng.uniform(-2.0, 2.0, 4)
    counts = cal.to_counts(q)
    assert np.all(counts == np.rint(counts))
    assert np.all(np.abs(cal.to_q(counts) - q) <= 0.5 * cal.resolution() + 1e-15)
    assert np.all(cal.resolution() == 1.0 / DEFAULT_COUNTS_PER_RAD)


def test_calibration_of_the_ed7220c_is_its_parameter_files_encoders(ed7220c):
    cal = Calibration.of_robot(ed7220c)
    # the base: +-135 deg = +-6500 counts (urdf/ed7220c.toml [encoders], rounded to 0.1 count/rad there)
    assert cal.resolution()[0] == pytest.approx(np.radians(270.0) / 13000, rel=1e-4)
    assert np.all(1.0 / cal.resolution() == counts_per_rad_of(ed7220c, "robot"))


def test_calibration_file_zero_and_direction(tmp_path):
    path = tmp_path / "cal.toml"
    path.write_text("[joints.shoulder]\nzero = 100\ndirection = -1\n")
    cal = Calibration.from_file(path, JOINTS)
    k = DEFAULT_COUNTS_PER_RAD
    assert cal.to_counts([0.0, 0.5, 0.0, 0.0])[1] == np.rint(100 - 0.5 * k)
    assert cal.to_q([0, 100, 0, 0])[1] == 0.0


@pytest.mark.parametrize("text, match", [
    ("[joints.knee]\nzero = 1\n", "unknown joint 'knee'"),
    ("[joints.waist]\ndirection = 0\n", "direction=0"),
    ("[joints.waist]\nzero = 'a'\n", "zero"),
    ("[joints.waist]\ncounts_per_rad = -5.0\n", "counts_per_rad"),
    ("[joints.waist]\ncounts_per_rad = nan\n", "counts_per_rad"),
    ("[other]\n", "unknown key 'other'"),
    ("joints = 3\n", "must be a table"),
    ("not toml [", "not valid TOML"),
])
def test_bad_calibration_files_one_line(tmp_path, text, match):
    path = tmp_path / "cal.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as info:
        Calibration.from_file(path, JOINTS)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("path, match", [(".", "is a folder"), ("/dev/zero", "not a regular file"),
                                         ("/nonexistent.toml", "does not exist")])
def test_calibration_file_that_is_no_file(path, match):
    with pytest.raises(ConfigError, match=match):
        Calibration.from_file(path, JOINTS)


# -- the supervisor: no command outside the limits, whatever the law and reference ---------------------

LAWS = {"pd": {}, "mpc": {}}


@pytest.fixture(scope="module")
def controllers(ed7220c):
    return {law: FeedbackLinearization(ed7220c.copy(), make(law, 0.005, model=ed7220c)) for law in LAWS}


@settings(max_examples=60, deadline=None)
@given(law=st.sampled_from(sorted(LAWS)),
       q=st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4),
       v=st.lists(st.floats(-50.0, 50.0), min_size=4, max_size=4),
       ref=st.lists(st.floats(-1e3, 1e3), min_size=4, max_size=4),
       kind=st.sampled_from(["torque", "position"]))
def test_no_command_outside_the_limits_leaves_the_supervisor(ed7220c, controllers, law, q, v, ref, kind):
    cal = Calibration.of_robot(ed7220c)
    sup = Supervisor(ed7220c, kind, 0.005, SupervisorSettings(), calibration=cal)
    ctrl = controllers[law]
    q, v, ref = np.array(q), np.array(v), np.array(ref)
    ctrl.reset(q, v)
    u = ctrl.update(0.0, q, v, ref)
    values = ctrl.torque_for(q, v, u) if kind == "torque" else u
    try:
        command = sup.command(0.0, values)
    except LimitViolation:
        assert not np.all(np.isfinite(values))  # only a non-finite command is refused outright
        return
    lim = ed7220c.limits
    if kind == "torque":
        assert np.all(np.abs(command.values) <= np.asarray(lim.effort))
    else:
        back = cal.to_q(command.values)  # counts: inside the limits, to half a count
        assert np.all(back >= np.asarray(lim.lower) + 0.02 - 0.5 * cal.resolution())
        assert np.all(back <= np.asarray(lim.upper) - 0.02 + 0.5 * cal.resolution())


def test_supervisor_stops_on_state_outside_the_margin_and_on_a_jump(ed7220c):
    sup = Supervisor(ed7220c, "torque", 0.005)
    sup.state(0.0, np.zeros(4), np.zeros(4))
    with pytest.raises(LimitViolation, match="jumped"):
        sup.state(0.005, np.array([0.1, 0, 0, 0]), np.zeros(4))  # 0.1 rad in 5 ms: 20 rad/s
    with pytest.raises(LimitViolation, match="shoulder at 0.6"):
        Supervisor(ed7220c, "torque", 0.005).state(0.0, np.array([0, 0.6, 0, 0]), np.zeros(4))  # 35 deg - 0.02
    with pytest.raises(LimitViolation, match="rad/s"):
        Supervisor(ed7220c, "torque", 0.005).state(0.0, np.zeros(4), np.array([0, 0, 3.5, 0]))
    with pytest.raises(LimitViolation, match="non-finite"):
        Supervisor(ed7220c, "torque", 0.005).command(0.0, np.array([0, np.nan, 0, 0]))


def test_the_twin_refuses_a_non_finite_command_as_malformed():
    from armlaws.emu.twin import TwinSettings
    from armlaws.lab.device.twin_of import twin_for
    from armlaws.lab.experiment import Experiment

    twin = twin_for(Experiment(duration=1.0), TwinSettings(priority=0))
    try:
        enable = protocol.Frame(protocol.ENABLE, 1, protocol.enable_payload(0.005))
        twin.handle(enable, 0.0, 0.001)
        bad = protocol.command_payload(Torque.wire_code, [0.0, np.nan, 0.0, 0.0], checked=False)
        twin.handle(protocol.Frame(protocol.COMMAND, 2, bad), 0.0, 0.002)
        assert twin.pending == [] and twin.counters["rejected_in"] == 1 and twin.status & protocol.BAD_FRAME
        good = protocol.command_payload(Torque.wire_code, [0.0, 1.0, 0.0, 0.0])
        twin.handle(protocol.Frame(protocol.COMMAND, 3, good), 0.0, 0.003)
        assert len(twin.pending) == 1 and twin.counters["commands"] == 1
    finally:
        twin.close()
