"""The ED-MK4 route: its command set on the emulator, and a position-set-point step through it."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.core.errors import ConfigError
from armlaws.emu.mk4_emulator import MK4Emulator
from armlaws.emu.process import DeviceProcess
from armlaws.hw import runtime
from armlaws.hw.calibration import Calibration
from armlaws.hw.mk4 import MK4Device, motors_of, period_needed
from armlaws.hw.realtime import wire_time
from armlaws.hw.supervisor import Supervisor
from armlaws.lab.experiment import Experiment, build_reference, controller_stack
from armlaws.lab.sensing import SensingSettings
from armlaws.sim.loop import LoopSettings


def test_emulator_command_set():
    emu = MK4Emulator(speed=1000.0)
    try:
        assert emu.execute("pa,F") == "0"
        assert emu.execute("pd,F,500") is None and emu.execute("pr,E,-200") is None
        assert emu.execute("ss") == "0"  # targets set, nothing moves before mc
        emu.execute("mc")
        assert emu.execute("ss") == "128"  # bit 7: a motor is moving
        emu.advance(0.3)  # 1000 counts/s: 300 counts
        assert emu.execute("pa,F") == "300" and emu.execute("pa,E") == "-200"
        emu.advance(1.0)
        assert emu.execute("pa,F") == "500" and emu.execute("ss") == "0"
        emu.execute("hh")
        emu.advance(2.0)
        assert emu.execute("pa,F") == "0" and emu.execute("pa,E") == "0"
        assert emu.execute("pd,Z,1") is None and emu.execute("xx") is None  # ignored, logged
    finally:
        emu.close()


def test_mk4_refuses_torque_and_short_periods(ed7220c):
    mk4 = MK4Device("/dev/null", 4, motors_of(ed7220c.joint_names))
    assert mk4.motors == ["F", "E", "D", "C"]
    with pytest.raises(ConfigError, match="position set-points only"):
        mk4.check_serves("torque", 0.2)
    with pytest.raises(ConfigError, match="voltage"):
        mk4.check_serves("voltage", 0.2)
    # 4 x (pa,F + its answer + pd,F,-12345) + mc: 99 characters at 9600 bit/s, 103 ms
    assert period_needed(4) == pytest.approx(10 * (4 * (5 + 7 + 12) + 3) / 9600)
    with pytest.raises(ConfigError, match="shorter than"):
        mk4.check_serves("position", 0.005)
    with pytest.raises(ConfigError, match="not knee"):
        motors_of(["waist", "knee"])


@pytest.mark.slow
def test_a_position_step_through_the_mk4_at_the_rate_it_sustains(tmp_path, ed7220c):
    period = 0.12  # [s] above the 103 ms the line needs
    # the outer law u_c = r (PD with no gains): the reference itself as the set-point
    exp = Experiment(law="pd", law_params={"kp": 0.0, "kd": 0.0}, reference="step", amplitude=0.3, duration=1.2,
                     sensing=SensingSettings(interface="position"),
                     loop=LoopSettings(control_period=period, linearize_at="control"))
    emu = DeviceProcess(lambda: MK4Emulator(log=tmp_path / "mk4.log"))
    cal = Calibration.of_robot(ed7220c)
    try:
        reference = build_reference(exp, ed7220c)
        stack = controller_stack(exp, ed7220c, reference, None, sensor=(1.0 / cal.resolution(), "backward-difference"))
        supervisor = Supervisor(ed7220c, "position", period, calibration=cal)
        result = runtime.run(MK4Device(emu.port, 4), stack, reference, exp.duration, period, supervisor, cal,
                             kind="position", joint_names=ed7220c.joint_names)
    finally:
        emu.stop()
    assert result.status == runtime.EXIT_DONE, result.reason
    t = result.timing
    assert t["achieved_rate_hz"] == pytest.approx(1.0 / period, rel=0.02)
    # reading 4 joints is 4 questions and answers at 9600 bit/s: at least their line time
    assert t["read_us"]["p50"] * 1e-6 >= 4 * wire_time(5 + 4, 9600)
    # the set-points, in counts, were reached: the last reading is the step to within a count
    final = result.trajectory.q[-1] - result.q0
    assert np.all(np.abs(final - 0.3) <= cal.resolution() + 1e-12)
    assert "ignored" not in (tmp_path / "mk4.log").read_text()  # every line the driver sent was understood
