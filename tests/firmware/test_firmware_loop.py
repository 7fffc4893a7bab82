"""The firmware in the loop (``armlaws.emu.firmware``): bridge.elf on an emulated ATmega2560, its
pins read and driven by the twin's plant, in emulated time (each test runs seconds of the arm in
a fraction of that)."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.emu.firmware import PWM_STEPS, Avr
from armlaws.hw import protocol
from armlaws.hw.calibration import Calibration

PERIOD = 0.005


def enable(host, at=0.01, period=PERIOD):
    state = host.send(protocol.ENABLE, protocol.enable_payload(period), at)
    assert state is not None and state.status & protocol.ENABLED
    return state


def off_events(fw):
    """The device times [s] at which the firmware wrote its outputs off (the drivers asleep, every
    duty 0), from its own marks."""
    return [t for t, awake in fw.power_log if not awake]


def test_voltage_sets_duty_and_direction_from_the_supply(firmware_twin):
    fw, host = firmware_twin()
    enable(host)
    host.command("voltage", [6.0, -3.0, 12.0, -0.05])
    duty = fw.avr.duty()[:4]
    # duty = V / supply in 1/640 steps (the supply as ADC0 reads it: 28 mV a step, so a step of
    # duty either way), the sign on the direction pin; at once, not at the next tick
    assert np.allclose(duty * PWM_STEPS, [320, -160, 640, -3], atol=1.0), duty * PWM_STEPS
    assert fw.avr.awake()


def test_watchdog_turns_every_output_off_within_three_periods(firmware_twin):
    fw, host = firmware_twin()
    enable(host)
    host.command("voltage", [3.0, 3.0, 3.0, 3.0], at=0.02)
    sent = fw.last_command_t
    assert np.all(fw.avr.duty()[:4] > 0)
    fw.advance(sent + 3 * PERIOD - 0.0005)
    assert np.all(fw.avr.duty()[:4] > 0), "outputs off before 3 periods"
    fw.advance(sent + 3 * PERIOD + 0.0005)
    assert not np.any(fw.avr.duty()) and not fw.avr.awake()
    (off,) = off_events(fw)
    # from the last COMMAND's receipt: within 3 periods (its compare interrupt acts 8 us before them)
    assert 3 * PERIOD - 5e-5 < off - sent <= 3 * PERIOD, (off - sent)
    state = host.send(protocol.REQUEST)
    assert state.status & protocol.WATCHDOG and not state.status & protocol.ENABLED
    assert fw.summary().startswith("the firmware's watchdog turned the outputs off"), fw.summary()


def test_disable_turns_the_outputs_off_at_once(firmware_twin):
    fw, host = firmware_twin()
    enable(host)
    host.command("voltage", [-4.0, 4.0, -4.0, 4.0], at=0.02)
    at = fw.t + 0.001
    state = host.send(protocol.DISABLE, at=at)
    assert not state.status & protocol.ENABLED
    assert not np.any(fw.avr.duty()) and not fw.avr.awake()
    (off,) = off_events(fw)
    # the frame's 7 bytes take 77 us on simavr's line, the reader's CRC and the pins' write about
    # 120 us more: before its STATE is built
    assert off - at < 2.5e-4, off - at
    # the end line says how the run ended, from the firmware's status (not the twin's own protocol code)
    assert fw.summary().startswith("the host ended its run with DISABLE"), fw.summary()


def test_torque_is_refused_and_bad_values_leave_the_outputs_off(firmware_twin):
    fw, host = firmware_twin()
    enable(host)
    host.command("torque", [1.0, 1.0, 1.0, 1.0])
    assert host.send(protocol.REQUEST).status & protocol.KIND_REFUSED
    assert not np.any(fw.avr.duty())
    host.command("voltage", [2.0, 2.0, 2.0, 2.0])
    assert np.all(fw.avr.duty()[:4] > 0)
    for bad in ([float("nan"), 0, 0, 0], [0, float("inf"), 0, 0], [0, 0, 12.5, 0], [0, 0, 0, -13.0]):
        host.command("voltage", [2.0, 2.0, 2.0, 2.0])
        host.command("voltage", bad)  # refused as malformed, and the outputs made safe
        assert not np.any(fw.avr.duty()), bad
        assert host.send(protocol.REQUEST).status & protocol.BAD_FRAME, bad
    host.command("voltage", [2.0, 2.0, 2.0, 2.0])
    host.command("voltage", [5.0, 5.0, 5.0])  # three joints: refused and ignored, as the twin does
    assert host.send(protocol.REQUEST).status & protocol.KIND_REFUSED
    assert np.allclose(fw.avr.duty()[:4], 2.0 / 12.0, atol=2 / PWM_STEPS)
    host.command("position", [1e9, 0, 0, 0])
    assert not np.any(fw.avr.duty())


@pytest.mark.parametrize("quad", [4, 2, 1])
def test_the_position_route_holds_a_step_to_two_counts(firmware_twin, quad):
    """At each decoding (``make QUAD=...``): x2 and x1 read the same encoders at a half and a quarter
    of x4's counts, and the on-board PID (its gains per count) holds the step to two of them."""
    fw, host = firmware_twin(quad)
    start = np.array(enable(host).counts)
    target = start + np.rint(0.3 * fw.calibration.scale)
    errors = []
    t = 0.01
    for _ in range(int(2.0 / PERIOD)):  # set-points streamed at 5 ms, as a host would
        t += PERIOD
        errors.append(np.array(host.send(protocol.REQUEST, at=t).counts) - target)
        host.command("position", target, at=t + 0.0005)
    errors = np.abs(np.array(errors))
    assert np.all(errors[0] >= np.rint(0.3 * np.abs(fw.calibration.scale)) - 2)  # the whole step, at the start
    held = errors[int(1.5 / PERIOD):]  # the last 0.5 s
    assert held.max() <= 2, held.max(axis=0)


def test_encoder_counts_equal_the_edges_after_ten_seconds_at_the_velocity_limits(avr_build):
    avr = Avr(avr_build / "libfwsim.so", avr_build / "bridge.elf")
    reader = protocol.FrameReader()
    try:
        counts_per_rad = np.array([2758.6, 2087.2, 2521.0, 1090.0])  # urdf/ed7220c.toml [encoders]
        speed = 3.0  # [rad/s] every joint's velocity limit
        position = np.zeros(4)
        for k in range(10_000):  # 1 ms steps; forward for 6 s, back for 4 s
            position += (1 if k < 6000 else -1) * speed * counts_per_rad * 1e-3
            for m in range(4):
                avr.set_position(m, int(round(position[m])))
            avr.run(16_000)
        avr.write(protocol.encode(protocol.REQUEST, 1))
        avr.run(16_000)
        (frame,) = reader.feed(avr.read())
        state = protocol.parse_state(frame.payload)
        edges = [avr.position(m) for m in range(4)]
        assert edges == [int(round(p)) for p in position]
        assert list(state.counts) == edges, (state.counts, edges)
        assert not state.status & protocol.FAULT
    finally:
        avr.close()


def decoded(states, quad: int) -> int:
    """The count a decoder at ``quad`` (2 or 1) makes of the quadrature states ``states`` passes, one
    state at a time (AB = 00, 10, 11, 01 forward, state index mod 4: A leads B): x2 counts every
    edge of A, +1 where A and B then differ (forward), -1 where they agree; x1 the edges of A with
    B low, +1 rising (forward), -1 falling (backward): a count per four states, at one place."""
    ab = [(0, 0), (1, 0), (1, 1), (0, 1)]
    count, (a0, _) = 0, ab[states[0] % 4]
    for s in states[1:]:
        a, b = ab[s % 4]
        if a != a0 and quad == 2:
            count += 1 if a != b else -1
        elif a != a0 and not b:
            count += 1 if a else -1
        a0 = a
    return count


@pytest.mark.parametrize("quad", [2, 1])
def test_x2_and_x1_count_the_edges_as_their_decoding_defines(avr_builds, quad):
    """2 s at the velocity limits with three reversals: the firmware built with ``QUAD=2`` or
    ``QUAD=1`` counts what its decoding makes of every state the pins passed, a half or a quarter
    of the states to a count (the firmware's x1 counted A's rising edges either way, at two
    places a count apart, and gained a count where a joint went out and came back across A's rising
    edge: the waist read 2 at its start after two excursions)."""
    build = avr_builds(quad)
    avr = Avr(build / "libfwsim.so", build / "bridge.elf")
    reader = protocol.FrameReader()
    try:
        states_per_rad = np.array([2758.6, 2087.2, 2521.0, 1090.0])  # the x4 figures: a state each
        position, paths = np.zeros(4), [[0] for _ in range(4)]
        for k in range(2000):  # 1 ms steps at 3 rad/s: forward, back, forward, back
            position += (1 if k < 700 or 1200 <= k < 1500 else -1) * 3.0 * states_per_rad * 1e-3
            for m in range(4):
                target, last = int(round(position[m])), paths[m][-1]
                way = 1 if target > last else -1
                paths[m] += list(range(last + way, target + way, way))
                avr.set_position(m, target)
            avr.run(16_000)
        avr.write(protocol.encode(protocol.REQUEST, 1))
        avr.run(16_000)
        (frame,) = reader.feed(avr.read())
        state = protocol.parse_state(frame.payload)
        assert [avr.position(m) for m in range(4)] == [p[-1] for p in paths]
        assert list(state.counts) == [decoded(p, quad) for p in paths], state.counts
        assert np.all(np.abs(np.array(state.counts) - position * quad / 4) <= 1)
        assert not state.status & protocol.FAULT
    finally:
        avr.close()


def test_a_count_jump_no_motor_can_make_is_a_fault(firmware_twin):
    fw, host = firmware_twin()
    enable(host)
    host.command("voltage", [1.0, 1.0, 1.0, 1.0])
    fw.avr.set_position(1, fw.avr.position(1) + 200)  # 200 counts within one 0.25 ms step
    fw.avr.run(4000)
    fw.advance(fw.t + 0.002)
    state = host.send(protocol.REQUEST)
    assert state.status & protocol.FAULT and not state.status & protocol.ENABLED
    assert not np.any(fw.avr.duty())


def home_every_joint(host):
    """ENABLE at version 2, HOME every joint, poll until it ends: the last STATE."""
    state = host.send(protocol.ENABLE, protocol.enable_payload(PERIOD, protocol.PROTOCOL_VERSION), 0.01)
    assert state.version == 2 and state.homed == 0
    t = 0.02
    state = host.send(protocol.HOME, protocol.home_payload(0b1111), t)
    assert state.status & protocol.HOMING
    while state.status & protocol.HOMING and t < 3.0:  # the host polls; its REQUESTs feed the watchdog
        t += PERIOD
        state = host.send(protocol.REQUEST, at=t)
    assert not state.status & (protocol.HOMING | protocol.FAULT | protocol.WATCHDOG), state
    return state


def test_homing_zeroes_each_count_at_its_switch(firmware_twin):
    fw, host = firmware_twin()
    fw.switches = fw.q - 0.05  # each switch 0.05 rad below the start, the way homing drives
    switch_counts = fw.calibration.to_counts(fw.switches)
    state = home_every_joint(host)
    assert state.status & protocol.ENABLED and state.homed == 0b1111
    assert state.switches == 0b1111 and state.status & protocol.AT_LIMIT
    # the count is zero where the switch closed: the encoder's reading there, less one count or two
    # for the joint's coasting after it (the brake holds it once the outputs are off)
    raw = fw.calibration.to_counts(fw.q)
    assert np.all(np.abs(np.array(state.counts) - (raw - switch_counts)) <= 1), (state.counts, raw - switch_counts)
    assert np.all(np.abs(state.counts) <= 20), state.counts
    assert not np.any(fw.avr.duty())


def test_after_homing_the_calibration_files_switch_angles_give_the_joints_angles(firmware_twin, tmp_path):
    """The calibration file gives each joint's switch angle (``switch`` [rad]); after HOME each
    count is 0 at its switch, and ``Calibration.homed`` (what ``armlaws run --home`` reads counts
    with) maps the counts to the joints' true angles, to the count and a half of homing's coasting
    and rounding; the file's own zero (0) would be off by the switch angle."""
    fw, host = firmware_twin()
    fw.switches = fw.q - np.array([0.05, 0.08, 0.06, 0.1])  # where the harness closes each switch
    counts = fw.calibration.encoder.counts_per_rad
    path = tmp_path / "calibration.toml"
    path.write_text("".join(f"[joints.{name}]\nswitch = {float(x)!r}\n"
                            for name, x in zip(fw.calibration.joint_names, fw.switches, strict=True)))
    calibration = Calibration.from_file(path, fw.calibration.joint_names, counts)
    assert calibration.joints[1].switch == float(fw.switches[1]) and calibration.joints[1].zero == 0
    state = home_every_joint(host)
    assert state.homed == 0b1111
    q = calibration.homed().to_q(state.counts)
    assert np.all(np.abs(q - fw.q) <= 1.5 / counts), (q - fw.q) * counts
    assert np.all(np.abs(calibration.to_q(state.counts) - fw.q) > 0.04)


def test_a_version_one_host_gets_version_one_states_and_home_needs_enable(firmware_twin):
    fw, host = firmware_twin()
    state = enable(host)  # a 4-byte ENABLE: the host speaks version 1
    assert state.version == 1 and host.send(protocol.REQUEST).version == 1
    host.send(protocol.DISABLE)
    host.send(protocol.HOME, protocol.home_payload(1))  # refused while disabled: no answer
    state = host.send(protocol.REQUEST)
    assert state.status & protocol.BAD_FRAME and not state.status & protocol.HOMING
    assert not np.any(fw.avr.duty())
