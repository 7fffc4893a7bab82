"""The joints' DC motors on the compiled step (``DCMotors.compiled_hook``) against the Python stepper.

The compiled twin clips the commanded torque into the motors' envelope at the present joint
speeds and records the voltage, current and torque peaks and the steps at the envelope by the
Python hook's operations in its order: the physical-arm study's runs (joint stops, motors, eq. (10)
aware of their armature, collision checks after the run), single and batched, are the Python
stepper's bit for bit (``==``), their metrics (the motors' records among them) equal. Drives in
front of the motors (a voltage command, a position servo) have no compiled form: such a run steps
in Python.
"""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.lab.batch import run_experiments
from armlaws.lab.experiment import Experiment, run
from armlaws.lab.sensing import SensingSettings
from armlaws.lab.studies import physical_arm
from armlaws.sim import compiled
from armlaws.sim.loop import LoopSettings
from armlaws.sim.perturbations import PlantSettings

needs_extension = pytest.mark.skipif(compiled._advance is None, reason=f"compiled step {compiled._MISSING}")
FIELDS = ("q", "v", "tau", "u_c", "q_ref")
TIMING = ("wall_time_s", "real_time_factor", "provenance")  # provenance: names the stepper that ran


def _same(a, b):
    """The same trajectory bit for bit, the same metrics but the timing."""
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a.trajectory, name), getattr(b.trajectory, name), err_msg=name)
    assert {k: v for k, v in a.metrics.items() if k not in TIMING} == \
        {k: v for k, v in b.metrics.items() if k not in TIMING}
    assert (a.error is None) == (b.error is None)


def _both(exp, monkeypatch):
    """``exp`` run on the Python stepper, then compiled."""
    out = []
    for choice in ("off", "require"):
        monkeypatch.setenv(compiled.VARIABLE, choice)
        out.append(run(exp))
    return out


@needs_extension
@pytest.mark.parametrize("amplitude", [1.0, 0.3])
@pytest.mark.parametrize("law", ["mpc", "hinf"])
def test_the_physical_arm_with_motors_on_the_compiled_step_is_the_python_steppers(monkeypatch, calls, law,
                                                                                 amplitude):
    """The physical-arm study's ``all`` run (stops, collisions, motors; 2 s of it): compiled
    samples give the Python stepper's trajectory and metrics; the paper's 1 rad step meets an
    event (the MPC's motor at its envelope at 0.117 s, H-infinity's gripper on the base at
    1.815 s), a 0.3 rad one none."""
    exp = physical_arm.experiment(law, "all", amplitude)
    python, ours = _both(Experiment(**{**exp.__dict__, "duration": 2.0}), monkeypatch)
    assert calls["samples"] >= 1
    _same(ours, python)
    motors = ours.metrics["actuators"]
    event = physical_arm.first_event(ours.metrics)
    assert (event is not None) == (amplitude == 1.0)
    assert (motors["first_event"] is not None) == (amplitude == 1.0 and law == "mpc")
    assert all(row["peak_voltage_needed_V"] > 0 for row in motors["joints"].values())


@needs_extension
def test_a_stiff_law_at_the_motors_envelope_on_the_compiled_step(monkeypatch, calls):
    """A stiff PD commands far more than the motors give at every joint: the envelope clips, the
    log shows the delivered torque, the records (time at the envelope, peaks) are the Python
    stepper's, at physics-rate eq. (10) and with the torque held over the period."""
    for linearize_at in ("physics", "control"):
        exp = Experiment(law="pd", law_params={"kp": 400.0, "kd": 40.0}, duration=0.5, actuators="robot",
                         armature_in_controller=True, plant=PlantSettings(collisions="off"),
                         loop=LoopSettings(linearize_at=linearize_at))
        python, ours = _both(exp, monkeypatch)
        _same(ours, python)
        joints = ours.metrics["actuators"]["joints"].values()
        assert all(row["time_at_envelope_s"] > 0 for row in joints)
        stall = np.array([row["stall_torque_Nm"] for row in joints])
        assert np.all(np.abs(ours.trajectory.tau) <= stall + 1e-9)  # the log: within the envelope
    assert calls["samples"] == 2


@needs_extension
@pytest.mark.parametrize("threads", [1, 2])
def test_a_batch_with_motors_on_the_compiled_step_is_each_runs_python_run(monkeypatch, calls, threads):
    """Runs with motors of two laws and three steps in batches, compiled on one or two threads:
    each is its single run on the Python stepper."""
    group = [Experiment(**{**physical_arm.experiment(law, "all", a).__dict__, "duration": 1.0})
             for law, a in (("mpc", 1.0), ("mpc", 0.5), ("hinf", 1.0), ("mpc", -0.7))]
    monkeypatch.setenv(compiled.VARIABLE, "require")
    outcomes, plan = run_experiments(group, threads=threads)
    assert sum(len(b) for b in plan.batches) == len(group) and calls["samples"] >= 1
    monkeypatch.setenv(compiled.VARIABLE, "off")
    for exp, batched in zip(group, outcomes, strict=True):
        _same(batched, run(exp))


@needs_extension
def test_a_voltage_drive_in_front_of_the_motors_steps_in_python(monkeypatch, calls):
    """The voltage interface (``VoltageDrive``) has no compiled form: no compiled samples call,
    the same result as the Python stepper's."""
    exp = Experiment(law="mpc", duration=0.3, actuators="robot", armature_in_controller=True,
                     plant=PlantSettings(collisions="off"), sensing=SensingSettings(interface="voltage"))
    python, ours = _both(exp, monkeypatch)
    assert calls["samples"] == 0
    _same(ours, python)


@needs_extension
@pytest.mark.parametrize("delay", [0.0015, 0.08])
def test_a_delayed_torque_meets_the_motors_envelope_at_the_present_speed_on_the_compiled_step(monkeypatch, calls,
                                                                                           delay):
    """The actuation delay acts before the motors (the ``command`` stage): both compiled, in that
    order, the motors' envelope at the joints' present speed; the Python stepper's run, ``==``."""
    exp = Experiment(law="mpc", duration=1.0, actuators="robot", armature_in_controller=True,
                     plant=PlantSettings(collisions="off", actuation_delay=delay))
    python, ours = _both(exp, monkeypatch)
    assert calls["samples"] >= 1
    _same(ours, python)
    assert ours.metrics["actuators"]["first_event"] is not None
