"""The closed loop: feedback linearization, zero-order hold, divergence handling."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.core.errors import ConfigError, SimulationDiverged
from armlaws.ctrl import PD, FeedbackLinearization
from armlaws.ctrl.pd import PDSettings
from armlaws.lab.experiment import Experiment, joint_metrics, run
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.metrics import second_order_step
from armlaws.sim.references.joint import Step


def _pd_run(robot, linearize_at, duration=8.0, settings=None):
    controller = FeedbackLinearization(robot.copy(), PD(settings or PDSettings()))
    return simulate(robot, controller, Step(1.0), duration, LoopSettings(linearize_at=linearize_at), plant="paper")


def test_pd_settles_every_joint_both_modes(ed7220c):
    for mode in ("physics", "control"):
        traj = _pd_run(ed7220c, mode).trajectory
        np.testing.assert_allclose(traj.q[-1], 1.0, atol=1e-4)
        np.testing.assert_allclose(traj.v[-1], 0.0, atol=1e-3)


def test_physics_linearization_gives_identical_joints(ed7220c):
    """Exact linearization between samples: every joint obeys q'' + q' + q = u_c, so equal
    steps give equal responses, as the paper reports."""
    traj = _pd_run(ed7220c, "physics").trajectory
    assert np.max(np.abs(traj.q - traj.q[:, :1])) < 1e-9


def test_held_torque_couples_the_joints(ed7220c):
    """Torque held over the period: inertia and gravity change within it, so joints differ."""
    traj = _pd_run(ed7220c, "control").trajectory
    assert np.max(np.abs(traj.q - traj.q[:, :1])) > 1e-3
    rows = joint_metrics(traj, Step(1.0), ed7220c.limits.effort)
    rise = [rows[j]["rise_time_0_100_s"] for j in ed7220c.joint_names]
    assert max(rise) - min(rise) > 0.05  # [s]


def test_pd_matches_closed_form_second_order(ed7220c):
    settings = PDSettings()
    traj = _pd_run(ed7220c, "physics").trajectory
    exact = second_order_step(float(settings.damping()), float(settings.natural_frequency()))
    m = joint_metrics(traj, Step(1.0), ed7220c.limits.effort)["shoulder"]
    # The 5 ms hold of u_c delays the response by about half a period.
    assert m["rise_time_0_100_s"] == pytest.approx(exact["rise_time_0_100_s"], abs=0.006)
    assert m["peak_time_s"] == pytest.approx(exact["peak_time_s"], abs=0.006)
    assert m["overshoot_pct"] == pytest.approx(exact["overshoot_pct"], abs=0.1)


def test_rk4_and_semi_implicit_agree(ed7220c):
    """The loop's semi-implicit physics against the RK4 reference, same control."""
    c1 = FeedbackLinearization(ed7220c.copy(), PD())
    c2 = FeedbackLinearization(ed7220c.copy(), PD())
    a = simulate(ed7220c, c1, Step(1.0), 2.0, LoopSettings(), plant="paper").trajectory
    b = simulate(ed7220c, c2, Step(1.0), 2.0, LoopSettings(integrator="rk4"), plant="paper").trajectory
    assert np.max(np.abs(a.q - b.q)) < 2e-3


def test_divergence_stops_with_time_and_keeps_log(ed7220c):
    wild = PDSettings(kp=4e5, kd=0.0)  # far beyond what a 5 ms sampled loop can hold
    with pytest.raises(SimulationDiverged, match=r"diverged at t=\d+\.\d+ s") as info:
        _pd_run(ed7220c, "physics", duration=5.0, settings=wild)
    traj = info.value.trajectory
    assert 0 < len(traj) < 1001
    assert traj.t[-1] < info.value.time
    assert np.all(np.isfinite(traj.q))


def test_experiment_keeps_diverged_log(ed7220c):
    # the paper's plant: ideal torque sources (the physical plant's torque limits keep this gain bounded)
    result = run(Experiment(law="pd", law_params={"kp": 4e5, "kd": 0.0}, duration=5.0, plant="paper"))
    assert result.error is not None
    assert result.metrics["diverged"].startswith("simulation diverged at t=")
    assert len(result.trajectory) > 0


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"physics_dt": 0.003}, r"physics_dt=0.003 s must divide control_period=0.005 s"),
    ({"control_period": 0.0}, r"control_period=0.0 must be positive"),
    ({"physics_dt": -1e-3}, r"physics_dt=-0.001 must be positive"),
    ({"linearize_at": "sample"}, r"linearize_at='sample'; expected one of physics, control"),
    ({"integrator": "euler"}, r"integrator='euler'"),
])
def test_bad_loop_settings(kwargs, pattern):
    with pytest.raises(ConfigError, match=pattern):
        LoopSettings(**kwargs)


def test_log_shape_and_zero_order_hold(ed7220c):
    r = _pd_run(ed7220c, "control", duration=1.0)
    traj = r.trajectory
    assert traj.q.shape == (201, 4) and traj.t[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(np.diff(traj.t), 0.005)
    assert r.real_time_factor > 0


def test_a_law_keeping_the_arrays_it_is_given_sees_the_logged_samples(ed7220c):
    """The loop advances its state in place; what the law is handed never changes afterwards."""
    from armlaws.ctrl.auxiliary import AuxiliaryLaw

    class Keeper(AuxiliaryLaw):
        def reset(self, q0, v0):
            self.seen = []

        def update(self, t, q, v, q_ref):
            self.seen.append((q, v))  # no copy
            return q_ref

    law = Keeper()
    traj = simulate(ed7220c, FeedbackLinearization(ed7220c.copy(), law), Step(0.5), 0.2, plant="paper").trajectory
    np.testing.assert_array_equal(np.array([q for q, _ in law.seen]), traj.q)
    np.testing.assert_array_equal(np.array([v for _, v in law.seen]), traj.v)


def test_the_inline_path_with_stops_and_hooks_equals_the_registered_stepper(ed7220c):
    """Joint stops (in place) and torque hooks on the written-out path, against the registry's
    stepper: the same trajectory and stop records bit for bit."""
    from armlaws.sim import integrators
    from armlaws.sim.perturbations import PlantSettings, build_plant

    entry = integrators.INTEGRATORS.entry("semi-implicit")
    integrators.INTEGRATORS.add("semi-implicit-generic", entry.target, help="test only")
    settings = PlantSettings(viscous=0.05, coulomb=0.1, saturation=True, restitution=0.3, collisions="off")
    try:
        runs, stops = [], []
        for name in ("semi-implicit", "semi-implicit-generic"):
            plant = build_plant(ed7220c, settings)
            runs.append(simulate(plant, FeedbackLinearization(ed7220c.copy(), PD()), Step(1.0), 1.5,
                                 LoopSettings(integrator=name)).trajectory)
            stops.append(plant.stops.summary())
    finally:
        integrators.INTEGRATORS.remove("semi-implicit-generic")
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
    np.testing.assert_array_equal(runs[0].tau, runs[1].tau)
    assert stops[0] == stops[1] and stops[0]["first_event"]["joint"] == "shoulder"
