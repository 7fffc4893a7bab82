"""The arm as its controller sees it (issue 22): estimators, counts, delays, command interfaces.

Closed forms and exact identities: a backward difference of a sampled ramp, the Kalman gain of
the per-joint DARE against its Riccati recursion, pure delays as exact shifts, the inverse DC
motor model against the forward one, set-points reproduced by a perfect inner loop, and the
defaults reproducing today's runs bit for bit. Hostile settings: one line, exit status 2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from armlaws.core.errors import ConfigError
from armlaws.ctrl.commands.command import Torque
from armlaws.ctrl.computed_torque import FeedbackLinearization
from armlaws.ctrl.estimators.estimator import JointObserver
from armlaws.ctrl.estimators.registry import ESTIMATORS
from armlaws.ctrl.estimators.registry import make as make_estimator
from armlaws.ctrl.estimators.true_state import TrueState
from armlaws.ctrl.laws import make as make_law
from armlaws.ctrl.linear_joint import discretize
from armlaws.ctrl.stack import ControllerStack
from armlaws.lab.cli import main
from armlaws.lab.experiment import Experiment, build_reference, load_robot, run, start_of
from armlaws.sim.actuators.build import actuator
from armlaws.sim.actuators.voltage_drive import VoltageDrive, torque_for_voltage, voltage_for_torque
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.perturbations import PlantSettings, build_plant
from armlaws.sim.sensing.actuation_delay import ActuationDelay
from armlaws.sim.sensing.counts import Counts, robot_counts
from armlaws.sim.sensing.encoder_model import quantize
from armlaws.sim.sensing.measurement_delay import MeasurementDelay

IDEAL = {"joint_limits": "off", "collisions": "off"}


# -- estimators ------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(4,), (4, 3)])
def test_backward_difference_of_a_sampled_ramp_is_exact(shape):
    T = 2.0**-8  # [s] dyadic, so that t, q and their differences are exact in binary
    slope = np.arange(1, np.prod(shape) + 1, dtype=float).reshape(shape) * 0.5  # [rad/s]
    est = make_estimator("backward-difference", T, np.zeros(shape[0]))
    est.reset(np.zeros(shape))
    for k in range(40):
        t = k * T
        q_hat, v_hat = est.update(t, slope * t, np.zeros(shape))
        assert q_hat.shape == v_hat.shape == shape
        if k:
            assert np.array_equal(v_hat, slope)  # exactly, every sample after the first
        else:
            assert np.array_equal(v_hat, np.zeros(shape))


def test_kalman_gain_is_the_dare_solution_of_the_joint_model():
    T = 0.005
    quantum = np.array([1 / 2758.6, 1 / 2087.2, 1 / 1090.0])
    est = make_estimator("kalman", T, quantum, process_noise=5.0)
    A, B, _ = discretize(T)
    G = np.array([[T * T / 2], [T]])
    C = np.array([[1.0, 0.0]])
    for j, s in enumerate(quantum / math.sqrt(12.0)):
        # the Riccati recursion of the a-priori covariance, iterated to its fixed point
        P = np.eye(2)
        for _ in range(6000):
            S = (C @ P @ C.T)[0, 0] + s * s
            P = A @ P @ A.T - (A @ P @ C.T) @ (C @ P @ A.T) / S + 25.0 * (G @ G.T)
        K = (P @ C.T)[:, 0] / ((C @ P @ C.T)[0, 0] + s * s)
        np.testing.assert_allclose(est.gain[:, j], K, rtol=1e-9)
    # the gains differ per joint: a coarser quantum trusts the measurement less
    assert est.gain[0, 0] > est.gain[0, 1] > est.gain[0, 2]


def test_luenberger_places_the_error_eigenvalues():
    T, w = 0.005, 30.0
    est = make_estimator("luenberger", T, np.zeros(2), observer_bandwidth=w)
    for eig in est.error_eigenvalues():
        np.testing.assert_allclose(eig, [math.exp(-w * T)] * 2, atol=1e-6)  # a double root: sqrt(eps) spread


@pytest.mark.parametrize("name", ["kalman", "luenberger"])
def test_observers_track_the_linear_joint_from_its_samples(name):
    """On the exact model q'' + q' + q = u_c (ZOH), the observer's estimate converges to the state."""
    T = 0.005
    A, B, _ = discretize(T)
    est = make_estimator(name, T, np.full(2, 1e-4))
    x = np.zeros((2, 2))  # [q; v] for two joints, at rest
    est.reset(np.zeros(2))
    u, u_prev = np.array([1.0, -0.5]), np.zeros(2)
    for k in range(400):
        q_hat, v_hat = est.update(k * T, x[0], u_prev)  # the u_c held over the last period
        x = A @ x + B @ u[None, :]
        u_prev = u
    np.testing.assert_allclose(q_hat, (np.linalg.inv(A) @ (x - B @ u[None, :]))[0], atol=1e-9)
    np.testing.assert_allclose(v_hat, (np.linalg.inv(A) @ (x - B @ u[None, :]))[1], atol=1e-9)
    assert isinstance(est, JointObserver)


def test_filtered_difference_passes_a_ramp_and_refuses_a_cutoff_above_nyquist():
    T = 0.005
    est = make_estimator("filtered-difference", T, np.zeros(1), filter_order=3, cutoff=10.0)
    est.reset(np.zeros(1))
    for k in range(400):
        _, v = est.update(k * T, np.array([0.7 * k * T]), np.zeros(1))
    np.testing.assert_allclose(v, [0.7], rtol=1e-9)  # unit DC gain
    with pytest.raises(ConfigError, match="cutoff=150.0 Hz must be below 100 Hz"):
        make_estimator("filtered-difference", T, np.zeros(1), cutoff=150.0)


def test_true_estimator_needs_a_measured_velocity():
    est = TrueState(None, 0.005, np.zeros(2))
    with pytest.raises(ConfigError, match="reads the measured velocity"):
        est.update(0.0, np.zeros(2), np.zeros(2))
    assert set(ESTIMATORS.names()) == {"true", "backward-difference", "filtered-difference", "kalman", "luenberger"}


# -- counts -----------------------------------------------------------------------------


def test_counts_report_whole_counts_and_no_velocity(ed7220c):
    c = robot_counts(ed7220c)
    np.testing.assert_allclose(c, [2758.6, 2087.2, 2521.0, 1090.0])  # urdf/ed7220c.toml, wrist roll locked
    sensor = Counts(c, offset=np.array([0.0, 3.0, 0.0, 0.0]))
    sensor.reset(np.random.default_rng(0))
    q = np.array([0.1, -0.2, 0.3, 1.0])
    q_meas, v_meas = sensor.measure(0, 0.0, q, np.ones(4))
    n = q_meas * c
    np.testing.assert_allclose(n, np.round(c * q) + [0, 3, 0, 0], atol=1e-9)
    assert np.all(np.abs(q_meas - q - [0, 3 / c[1], 0, 0]) <= 0.5 / c + 1e-15)
    assert np.all(np.isnan(v_meas))


def test_missed_counts_accumulate_against_the_motion():
    sensor = Counts(np.array([1000.0]), missed=1.0)
    sensor.reset(np.random.default_rng(0))
    readings = [sensor.counts(np.array([k * 0.01]))[0] for k in range(11)]  # 10 counts per sample
    assert readings[-1] == 100.0 - 10.0  # one count lost per moving sample


# -- delays -----------------------------------------------------------------------------


@pytest.mark.parametrize("d", [0, 1, 3])
def test_measurement_delay_of_d_samples_shifts_by_exactly_d(d):
    T = 0.005
    hook = MeasurementDelay(d * T)
    hook.reset(np.random.default_rng(0))
    signal = np.random.default_rng(1).standard_normal((30, 2))
    out = np.array([hook.measure(k, k * T, signal[k], -signal[k])[0] for k in range(30)])
    assert np.array_equal(out[d:], signal[:30 - d])
    assert np.array_equal(out[:d], np.repeat(signal[:1], d, axis=0))


@pytest.mark.parametrize("d", [1, 2, 5])
def test_actuation_delay_of_d_steps_shifts_by_exactly_d(d):
    dt = 0.001
    hook = ActuationDelay(d * dt)
    hook.reset(np.random.default_rng(0))
    tau = np.random.default_rng(2).standard_normal((40, 3))
    out = np.array([hook.torque(i * dt, None, None, tau[i]) for i in range(40)])
    assert np.array_equal(out[d:], tau[:40 - d])
    assert np.array_equal(out[:d], np.repeat(tau[:1], d, axis=0))


def test_jitter_delays_within_its_window_and_is_seeded():
    dt = 0.001

    def outputs(seed):
        hook = ActuationDelay(2 * dt, 3 * dt)
        hook.reset(np.random.default_rng(seed))
        return np.array([hook.torque(i * dt, None, None, np.array([float(i)])) for i in range(200)])[:, 0]

    out = outputs(0)
    lag = np.arange(200) - out
    assert lag[10:].min() >= 2 and lag[10:].max() <= 5 and len(set(lag[10:])) > 1
    assert np.array_equal(out, outputs(0)) and not np.array_equal(out, outputs(1))


def _feedforward_run(delay_s):
    """PD with zero gains: u_c = q_ref, so the closed loop is open in u_c and a computation delay is a
    pure shift of the response."""
    exp = Experiment(law="pd", law_params={"kp": 0.0, "kd": 0.0}, duration=0.5, plant=IDEAL,
                     sensing={"computation_delay": delay_s})
    return run(exp).trajectory.q


@pytest.mark.parametrize("d", [1, 3])
def test_computation_delay_of_d_samples_shifts_the_response_by_d(d):
    base, delayed = _feedforward_run(0.0), _feedforward_run(d * 0.005)
    np.testing.assert_allclose(delayed[d:], base[:len(base) - d], rtol=0, atol=1e-12)
    np.testing.assert_allclose(delayed[:d + 1], np.repeat(base[:1], d + 1, axis=0), atol=1e-15)


# -- command interfaces -----------------------------------------------------------------


def test_inverse_motor_model_inverts_the_forward_one_and_saturates(ed7220c):
    motors = actuator("robot", ed7220c)
    rng = np.random.default_rng(3)
    inside = 0
    for _ in range(2000):
        v = rng.uniform(-1.0, 1.0, 4)
        lo, hi = motors.envelope(v)
        tau = rng.uniform(1.2 * lo, 1.2 * hi)  # some outside the envelope
        V = voltage_for_torque(motors, tau, v)
        back = torque_for_voltage(motors, V, v)
        within = (tau >= lo) & (tau <= hi)
        inside += int(within.sum())
        np.testing.assert_allclose(back[within], tau[within], rtol=1e-12, atol=1e-12 * motors.R.max())
        assert np.all(np.abs(V[~within]) == motors.V[~within])  # saturated at the supply
        np.testing.assert_allclose(back[~within], np.clip(tau, lo, hi)[~within], rtol=1e-12)  # the envelope
    assert 0 < inside < 8000


def test_a_perfect_inner_loop_reproduces_the_setpoints(ed7220c):
    """A joint that follows its set-point exactly reads back, through its counts, the set-points sent."""
    c = robot_counts(ed7220c)
    sensor = Counts(c)
    sensor.reset(np.random.default_rng(0))
    u = np.random.default_rng(4).uniform(-1.5, 1.5, (50, 4))
    for uk in u:
        sp = quantize(uk, c)
        q_read, _ = sensor.measure(0, 0.0, sp, np.zeros(4))  # the perfect loop: q = set-point
        np.testing.assert_allclose(q_read, sp, rtol=0, atol=1e-15)
        assert np.all(np.abs(sp - uk) <= 0.5 / c + 1e-15)


@pytest.mark.slow
def test_the_position_servo_brings_the_arm_to_its_setpoint():
    exp = Experiment(law="pd", law_params={"kp": 0.0, "kd": 0.0}, amplitude=0.3, duration=6.0,
                     plant={**IDEAL, "counts_per_rad": "robot"},
                     loop=LoopSettings(control_period=0.055, linearize_at="control"),
                     sensing={"estimator": "backward-difference", "interface": "position"})
    result = run(exp)
    assert result.error is None
    target = quantize(np.full(4, 0.3) + result.trajectory.q[0], robot_counts(load_robot()))
    np.testing.assert_allclose(result.trajectory.q[-1], target, atol=3e-3)  # a few counts


# -- defaults: today's runs, bit for bit -------------------------------------------------


@pytest.mark.parametrize("law", ["pd", "mpc"])
def test_defaults_reproduce_todays_runs_bit_for_bit(law):
    exp = Experiment(law=law, duration=0.5, plant=IDEAL)
    robot = load_robot()
    reference = build_reference(exp, robot)
    q0, _ = start_of(exp, robot, reference)
    # today's run, built without the sensing layer
    controller = FeedbackLinearization(robot.copy(), make_law(law, control_period=0.005))
    today = simulate(build_plant(robot, exp.plant, 0.001, q0), controller, reference, 0.5, exp.loop, q0=q0)
    ours = run(exp).trajectory
    for name in ("q", "v", "tau", "u_c"):
        assert np.array_equal(getattr(ours, name), getattr(today.trajectory, name)), name
    # the wrapper itself, with the true state, no delay and torque commands, changes nothing either
    controller = ControllerStack(FeedbackLinearization(robot.copy(), make_law(law, control_period=0.005)),
                                  TrueState(None, 0.005, np.zeros(robot.nv)), 0, Torque())
    wrapped = simulate(build_plant(robot, exp.plant, 0.001, q0), controller, reference, 0.5, exp.loop, q0=q0)
    for name in ("q", "v", "tau", "u_c"):
        assert np.array_equal(getattr(wrapped.trajectory, name), getattr(today.trajectory, name)), name


# -- hostile settings -------------------------------------------------------------------

QUIET = ["--joint-limits", "off", "--collisions", "off", "--duration", "0.2"]


@pytest.mark.parametrize("argv, message", [
    (["--counts-per-rad", "abc"], "--counts-per-rad 'abc': expected robot or counts per radian"),
    (["--counts-per-rad", "-5", "--estimator", "kalman", "--linearize-at", "control"],
     "counts_per_rad=-5.0 must be"),
    (["--counts-per-rad", "nan", "--estimator", "kalman", "--linearize-at", "control"], "counts_per_rad=nan"),
    (["--estimator", "filtered-difference", "--cutoff", "150", "--linearize-at", "control"],
     "cutoff=150.0 Hz must be below 100 Hz"),
    (["--cutoff", "nan"], "cutoff=nan"),
    (["--computation-delay", "5"], "sensing.computation_delay=5.0 s must be shorter than the run"),
    (["--actuation-delay", "1"], "plant.actuation_delay=1.0 s must be shorter than the run"),
    (["--measurement-delay", "-0.1"], "measurement_delay=-0.1 must be"),
    (["--delay-jitter", "inf"], "delay_jitter=inf"),
    (["--estimator", "magic"], "estimator='magic'; expected one of"),
    (["--command", "thoughts"], "interface='thoughts'; expected one of"),
    (["--command", "voltage"], "command 'voltage' needs the joints' motors"),
    (["--estimator", "kalman"], "use linearize_at = \"control\""),
    (["--counts-per-rad", "robot"], "estimator 'true' reads the measured velocity"),
    (["--filter-order", "0"], "filter_order=0 must be"),
    (["--missed-counts", "2"], "missed_counts=2.0 must be"),
])
def test_hostile_sensing_options_one_line_exit_2(capsys, tmp_path, argv, message):
    try:
        code = main(["simulate", *QUIET, "--out", str(tmp_path), *argv])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert message in err[0], err[0]


@pytest.mark.parametrize("table, message", [
    ({"sensing": {"estimator": 3}}, "estimator=3"),
    ({"sensing": {"process_noise": "loud"}}, "process_noise='loud'"),
    ({"sensing": {"computation_delay": [0.1]}}, "computation_delay=[0.1]"),
    ({"sensing": {"typo": 1}}, "unknown key 'sensing.typo'"),
    ({"plant": {"counts_per_rad": {"waist": 3}}}, "counts_per_rad="),
    ({"plant": {"measure_velocity": "yes"}}, "measure_velocity='yes'"),
])
def test_hostile_sensing_tables_one_line_exit_2(capsys, tmp_path, table, message):
    path = tmp_path / "exp.toml"
    path.write_text('duration = 0.2\n' + _toml({"plant": {"joint_limits": "off", "collisions": "off"}} | table
                                               if "plant" not in table else table))
    code = main(["simulate", "--config", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert message in err[0], err[0]


def _toml(table) -> str:
    lines = []
    for section, values in table.items():
        lines.append(f"[{section}]")
        for k, v in values.items():
            lines.append(f"{k} = {_value(v)}")
    return "\n".join(lines) + "\n"


def _value(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return repr(v)


# -- the linear loop with a delay (the study's linear analysis) ----------------------------


@pytest.mark.parametrize("law, d", [("mpc", 15), ("mpc", 16), ("hinf", 90), ("hinf", 100)])
def test_the_delayed_loop_is_pythoncontrols_loop_with_a_discrete_delay(law, d):
    """Whole-sample delays: the poles of the lifted loop are those of python-control's
    ``feedback(L z^-d)`` (L broken at the command), so both say the same about stability."""
    import control

    from armlaws.ctrl.delay_loop import delayed_loop, law_controller, loop_gain

    T = 0.005
    ctrl = law_controller(make_law(law))
    A, _, _ = delayed_loop(ctrl, T, d * T)
    delay = control.tf([1.0], [1.0] + [0.0] * d, T)
    closed = control.feedback(control.series(delay, loop_gain(ctrl, T)), 1)
    ours = np.sort(np.abs(np.linalg.eigvals(A)))[-3:]
    theirs = np.sort(np.abs(control.poles(closed)))[-3:]
    np.testing.assert_allclose(ours, theirs, rtol=1e-6)


@pytest.mark.parametrize("law", ["mpc", "hinf"])
def test_the_linear_delay_margin_is_the_phase_margin_over_the_crossover(law):
    """The lifted loop loses stability at PM / w_c (within the 1 ms grid and 2 %)."""
    from armlaws.ctrl.delay_loop import delay_margin, delayed_loop, law_controller

    T = 0.005
    ctrl = law_controller(make_law(law))
    tau = delay_margin(ctrl, T)["delay_margin_s"]
    rho = [max(abs(np.linalg.eigvals(delayed_loop(ctrl, T, x)[0]))) for x in (0.98 * tau - 1e-3, 1.02 * tau + 1e-3)]
    assert rho[0] < 1.0 < rho[1]


def test_a_voltage_command_reproduces_the_torque_command_inside_the_envelope():
    """With eq. (10) at every physics step, the inverse motor model then the forward one give back the
    torque: the voltage-commanded run is the torque-commanded one through the same motors."""
    common = dict(law="pd", amplitude=0.05, duration=0.3, plant=IDEAL, actuators="robot")
    torque = run(Experiment(**common))
    voltage = run(Experiment(**common, sensing={"interface": "voltage"}))
    assert torque.metrics["actuators"]["joints"]["shoulder"]["time_at_envelope_s"] == 0.0
    np.testing.assert_allclose(voltage.trajectory.q, torque.trajectory.q, rtol=0, atol=1e-12)


def test_a_delayed_voltage_meets_the_present_back_emf(ed7220c):
    """The actuation delay acts on the command, before the motors: the torque at step i is the
    forward motor model of the voltage of d steps ago at the present speed, as on a device (the
    old voltage holds until the new one arrives; the back-EMF is the speed's now). Before issue 29
    it delayed the motors' torque, the back-EMF of the speed of d steps ago with it."""
    dt, d = 1e-4, 16
    motors = actuator("robot", ed7220c, dt)
    plant = build_plant(ed7220c, PlantSettings(actuation_delay=d * dt, collisions="off"), dt,
                        actuator=VoltageDrive(motors))
    assert [type(h) for h in plant.perturbations] == [ActuationDelay, VoltageDrive]
    plant.reset()
    g = np.random.default_rng(29)
    volts = g.uniform(-12.0, 12.0, (60, ed7220c.nv))
    speeds = g.uniform(-2.0, 2.0, (60, ed7220c.nv))
    q = np.zeros(ed7220c.nq)
    for i in range(60):
        got = plant.applied_torque(i * dt, q, speeds[i], volts[i])
        assert np.array_equal(got, torque_for_voltage(motors, volts[max(i - d, 0)], speeds[i]))


def _voltage_step_overshoots(delay: float) -> np.ndarray:
    exp = Experiment(law="mpc", amplitude=0.3, duration=1.5, actuators="robot",
                     plant=PlantSettings(joint_limits="enforce", collisions="off"),
                     loop=LoopSettings(control_period=0.005, physics_dt=1e-4, linearize_at="control"),
                     sensing={"interface": "voltage", "computation_delay": delay})
    return np.array([m["overshoot_pct"] for m in run(exp).metrics["joints"].values()])


def test_a_delayed_voltage_command_overshoots_more_on_every_joint():
    """A command delay costs the MPC's loop phase margin (``ctrl.delay_loop``): the voltage step
    overshoots more at 2.5 ms of delay than at none, on every joint (measured: 8.53 / 8.48 / 8.04
    / 8.95 % against 9.23 / 9.11 / 8.16 / 10.04 %). The delayed motors' torque of before issue 29
    (the back-EMF's damping delayed, not the voltage) gave 8.41 / 8.37 / 7.99 / 9.25 %,
    three joints overshooting less."""
    assert np.all(_voltage_step_overshoots(0.0025) > _voltage_step_overshoots(0.0))


@pytest.mark.parametrize("tau", [0.0, 0.0123, 0.05])
def test_the_coupled_loop_of_uncoupled_joints_is_the_single_joint_loop(tau):
    """A diagonal gravity stiffness decouples the joints: the coupled loop's poles are those of the
    single-joint loops together."""
    from armlaws.ctrl.delay_loop import coupled_loop, delayed_loop, law_controller

    ctrl = law_controller(make_law("mpc"))
    kappas = (33.0, 0.0, -20.0)
    A, _, C = coupled_loop(ctrl, 0.005, tau, np.diag(kappas))
    single = np.concatenate([np.linalg.eigvals(delayed_loop(ctrl, 0.005, tau, k)[0]) for k in kappas])
    np.testing.assert_allclose(np.sort(np.abs(np.linalg.eigvals(A))), np.sort(np.abs(single)), atol=1e-7)
    assert C.shape[0] == 3


# -- the study's judgements -------------------------------------------------------------


def test_the_settling_criterion_tells_a_decaying_swing_from_a_sustained_one():
    from armlaws.lab.studies.sensing import unstable

    t = np.arange(1601) * 0.005
    decaying = 1.0 - np.exp(-0.8 * t) * np.cos(6.0 * t)
    sustained = 1.0 + 0.01 * np.sin(6.0 * t)
    growing = 1.0 + 1e-3 * np.exp(0.2 * t) * np.sin(6.0 * t)
    creep = 0.995 + 0.004 * (1.0 - np.exp(-t / 20.0))  # H-infinity's slow approach: not a swing
    assert not unstable(decaying, 1.0) and unstable(sustained, 1.0) and unstable(growing, 1.0)
    assert not unstable(creep, 1.0)
    assert unstable(np.array([0.0, np.nan]), 1.0)
    # a large swing decaying by 18 % a quarter, 0.27 rad in the last one: it keeps less than 0.9 of
    # its swing, but it is far outside the 5 % band, so it does not settle within the run
    slow = 1.0 + 0.5 * np.exp(-0.1 * t) * np.sin(6.0 * t)
    assert unstable(slow, 1.0)
    # a creep inside the band settles whatever its pace; the same creep 10 % off target does not
    assert not unstable(1.0 - 0.04 * np.exp(-t / 100.0), 1.0) and unstable(1.1 - 0.04 * np.exp(-t / 100.0), 1.0)
    # the band and the floor scale with the step: the small step's sustained swing is not settled
    assert unstable(0.05 + 0.002 * np.sin(6.0 * t), 0.05, 0.05) and not unstable(0.05 + 0.0 * t, 0.05, 0.05)


def test_the_scan_reports_the_first_failing_delay_and_stops_once_all_have_failed():
    from armlaws.lab.studies import sensing

    grid = sensing.scan_steps(sensing.DELAY_MAX["mpc"])
    assert grid[:3] == [0, 1, 2] and grid[64:66] == [64, 66] and grid[-1] == 256
    steps = np.diff(grid)
    assert steps.max() == 4 and np.all(steps[1:] >= steps[:-1])  # finer near 0, 1 ms to 64 ms
    asked = []

    def batch(law, chunk, variant, criteria):  # fails from 5 ms, passes again at 9 ms, fails from 70 ms
        asked.append(list(chunk))
        return [{None: (0.0 if step < 70 else 30.0, 5 <= step < 9 or step >= 70)} for step in chunk]

    first = sensing.first_failures(batch, "mpc", (None,), "arm")
    assert first[("stable", None)] == pytest.approx(0.005)  # the first failure, not one after a pass
    assert first[("overshoot", None)] == pytest.approx(0.005)  # not settled fails the overshoot criterion too
    assert asked == [grid[:sensing.SCAN_BATCH]]  # both failed in the first batch: the scan stops
    first = sensing.first_failures(lambda law, chunk, v, c: [{None: (0.0, False)} for _ in chunk], "mpc",
                                   (None,), "arm")
    assert first == {("overshoot", None): math.inf, ("stable", None): math.inf}  # none up to DELAY_MAX


def test_agreement_is_within_ten_percent_or_the_grid():
    from armlaws.lab.studies.sensing import _agreement

    assert _agreement(0.046, 0.045).startswith("agree (+2 %")
    assert _agreement(0.001, 0.002) == "agree within the 1 ms grid"
    assert _agreement(0.046, 0.079).startswith("differ (-42 %")
    assert _agreement(math.inf, 0.079) == "differ"


def test_the_kalman_target_reads_every_figure():
    from armlaws.lab.studies.sensing import FIGURES, within_target

    row = {f"d_{k}": 1.0 for k in FIGURES}
    row["d_overshoot_pct"] = 0.4
    assert within_target(row)
    assert not within_target({**row, "d_overshoot_pct": 0.6})
    assert not within_target({**row, "d_peak_time_s": -5.5})
    assert not within_target({**row, "d_rise_time_0_100_s": None})


def test_a_stacked_actuation_delay_gives_each_column_its_own_hooks_torque():
    dt = 0.001
    hooks = [ActuationDelay(3 * dt), None, ActuationDelay(dt, 4 * dt), ActuationDelay(0.0)]
    alone = [ActuationDelay(3 * dt), ActuationDelay(dt, 4 * dt), ActuationDelay(0.0)]
    for h, a in zip([h for h in hooks if h is not None], alone, strict=True):
        h.reset(np.random.default_rng(5))
        a.reset(np.random.default_rng(5))  # the same stream: column and hook alone draw alike
    stacked = ActuationDelay.stack(hooks, 2, 10, 1.0)
    tau = np.random.default_rng(3).standard_normal((120, 2, 4))
    for i in range(120):
        both = stacked.torque(i * dt, None, None, tau[i])
        for c, a in zip((0, 2, 3), alone, strict=True):
            np.testing.assert_array_equal(both[:, c], a.torque(i * dt, None, None, tau[i][:, c]))
        np.testing.assert_array_equal(both[:, 1], tau[i][:, 1])  # no hook in column 1: the identity


def test_a_stacked_delay_longer_than_the_commands_first_kept_shifts_each_column_by_its_steps():
    """Delays of more physics steps than the hook first keeps commands for (``KEPT_ROWS``): the kept
    rows are moved up and their buffers grown as the run goes, and every column still gets the
    command of exactly d steps before, as its own hook gives it, the jittered one too."""
    from armlaws.sim.sensing.actuation_delay import KEPT_ROWS

    dt, n = 0.001, 700
    steps = [0, KEPT_ROWS + 7, 3 * KEPT_ROWS + 11, 5]  # [physics steps]
    hooks = [ActuationDelay(d * dt) for d in steps[:3]] + [ActuationDelay(steps[3] * dt, 4 * dt)]
    alone = [ActuationDelay(d * dt) for d in steps[:3]] + [ActuationDelay(steps[3] * dt, 4 * dt)]
    for h, a in zip(hooks, alone, strict=True):
        h.reset(np.random.default_rng(8))
        a.reset(np.random.default_rng(8))
    stacked = ActuationDelay.stack(hooks, 2, n, n * dt)
    tau = np.random.default_rng(4).standard_normal((n, 2, len(steps)))
    out = np.array([stacked.torque(i * dt, None, None, tau[i]) for i in range(n)])  # (n, nv, N)
    for c, (d, a) in enumerate(zip(steps, alone, strict=True)):
        np.testing.assert_array_equal(out[:, :, c], [a.torque(i * dt, None, None, tau[i][:, c]) for i in range(n)])
        if c < 3:  # no jitter: exactly d steps late, the first command until then
            assert np.array_equal(out[d:, :, c], tau[:n - d, :, c]) and np.array_equal(out[:d, :, c],
                                                                                       np.repeat(tau[:1, :, c], d, 0))
    assert len(stacked._due) > KEPT_ROWS  # the buffers did grow


def test_the_scans_batch_is_each_delays_single_run():
    from armlaws.lab.studies import sensing
    from armlaws.sim.plant_choice import plant_settings

    steps = [0, 20, 90]  # 90 ms diverges: its column is cut where its single run is
    for (traj, joints, error), step in zip(sensing._delay_batch("mpc", steps), steps, strict=True):
        alone = run(Experiment(law="mpc", reference="step", amplitude=1.0, duration=sensing.LAWS["mpc"],
                               plant=plant_settings("paper", actuation_delay=step * sensing.DELAY_GRID),
                               loop=sensing.HELD))
        assert np.array_equal(traj.q, alone.trajectory.q) and np.array_equal(traj.tau, alone.trajectory.tau)
        assert (error is None) == (alone.error is None) and joints == alone.metrics["joints"]
