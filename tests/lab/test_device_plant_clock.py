"""The twin's plant keeps the run's time: an ENABLE is its time 0, however long the twin served before
(``armlaws.emu.twin``), so a disturbance at 0.1 s acts 0.1 s into the run, as in simulate."""

from __future__ import annotations

import numpy as np

from armlaws.emu.loopback import LoopbackDevice
from armlaws.emu.twin import TwinSettings
from armlaws.hw import protocol, runtime
from armlaws.hw.calibration import Calibration
from armlaws.hw.realtime import VirtualClock
from armlaws.hw.supervisor import Supervisor
from armlaws.lab.device.twin_of import twin_for
from armlaws.lab.experiment import Experiment, build_reference, controller_stack, load_robot
from armlaws.sim.perturbations import PlantSettings

PERIOD = 0.005  # [s]
PUSH = {"kind": "step", "joints": ["waist"], "start": 0.1, "duration": 0.1, "magnitude": 1.0}  # [s, s, N m]


class ServedBefore(LoopbackDevice):
    """The loopback twin, which served ``before`` [s] (answering requests, at rest) before the run connects."""

    def __init__(self, twin, clock, before: float):
        super().__init__(twin, clock)
        super().connect()
        for k in range(1, 11):
            clock.sleep_until(before * k / 10)
            self.read()

    def connect(self) -> None:  # the run's connect: the line is open, the twin's clock runs on
        self._last = self._send(protocol.REQUEST)


def _run(before: float | None, disturbed: bool = True):
    plant = PlantSettings(collisions="off", disturbances=(PUSH,) if disturbed else ())
    exp = Experiment(law="pd", amplitude=0.0, duration=0.4, plant=plant)
    robot = load_robot()
    cal = Calibration.of_robot(robot)
    reference = build_reference(exp, robot)
    clock = VirtualClock()
    twin = twin_for(exp, TwinSettings(priority=0), cal)
    device = LoopbackDevice(twin, clock) if before is None else ServedBefore(twin, clock, before)
    stack = controller_stack(exp, robot, reference, None, sensor=(1.0 / cal.resolution(), "backward-difference"))
    result = runtime.run(device, stack, reference, exp.duration, PERIOD, Supervisor(robot, "torque", PERIOD), cal,
                         clock=clock)
    assert result.status == runtime.EXIT_DONE, result.reason
    return result.trajectory, cal.resolution()


def test_a_disturbance_acts_at_its_time_in_the_run_however_long_the_twin_served():
    fresh, count = _run(None)
    served, _ = _run(0.7)  # before the run the push was due at 0.1-0.2 s of the twin's own clock
    calm, _ = _run(None, disturbed=False)
    moved = np.max(np.abs(fresh.q - calm.q) / count)
    assert moved > 20  # [counts] the push moves the waist
    before = fresh.t < 0.1 + PERIOD
    assert np.array_equal(fresh.q[before], calm.q[before])  # and not before its start
    # the same run, whenever the twin started (its steps fall at other instants of its clock: a count)
    assert np.max(np.abs(served.q - fresh.q) / count) <= 1.0 + 1e-9
