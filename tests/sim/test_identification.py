"""Identification (armlaws.ident): the regressor against RNEA, exact recovery from
exact data, a pendulum's closed form, the parameter file, and every refusal in one line."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armlaws.core.errors import ConfigError
from armlaws.ident import filtering, parameters_file
from armlaws.ident.base import base_parameters, random_states
from armlaws.ident.errors import FitDiverged, NotIdentifiable
from armlaws.ident.filtering import FilterSettings
from armlaws.ident.fit import FitSettings, consistent, fit
from armlaws.ident.regressor import stacked, standard_parameters
from armlaws.ident.workflow import identify
from armlaws.lab.cli.app import main
from armlaws.sim.model.catalogue import BUNDLED
from armlaws.sim.model.resolve import resolve
from armlaws.sim.model.robot import Robot

V_S = 0.05  # [rad/s] the Coulomb smoothing of the plant's friction


def fourier(t, nv, seed=0, harmonics=5, f0=0.1, scale=0.3):
    """An exact trajectory: q, q', q'' of a finite Fourier series per joint, shape (n, nv) each."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * f0
    q, v, a = (np.zeros((len(t), nv)) for _ in range(3))
    for j in range(nv):
        for k in range(1, harmonics + 1):
            s, c = rng.normal(0.0, scale, 2) / k
            q[:, j] += s * np.sin(k * w * t) + c * np.cos(k * w * t)
            v[:, j] += k * w * (s * np.cos(k * w * t) - c * np.sin(k * w * t))
            a[:, j] -= (k * w) ** 2 * (s * np.sin(k * w * t) + c * np.cos(k * w * t))
    return q, v, a


def perturbed(robot, seed=1):
    """A copy of ``robot`` with masses, centres of mass and inertias off by up to 30 %, an armature."""
    rng = np.random.default_rng(seed)
    out = robot.copy()
    m = out.model
    for j in range(1, m.njoints):
        inertia = m.inertias[j]
        m.inertias[j] = pin.Inertia(inertia.mass * rng.uniform(0.7, 1.3), inertia.lever * rng.uniform(0.8, 1.2),
                                    inertia.inertia * rng.uniform(0.7, 1.3))
    m.armature = rng.uniform(0.001, 0.1, m.nv)
    return out


def bundled_and_peers():
    """Every bundled arm with all its joints and with its default locks, and two arms of
    example-robot-data (``armlaws robots``)."""
    robots = [Robot.from_urdf(None, locked=()) if n == "ed7220c" else resolve(n, lock=()).robot
              for n in BUNDLED.names()]
    return robots + [resolve(n).robot for n in (*BUNDLED.names(), "ur5", "panda")]


@pytest.mark.parametrize("robot", bundled_and_peers(), ids=lambda r: f"{r.name}-{r.nv}dof")
def test_regressor_times_parameters_is_rnea(robot):
    """Y(q, v, a) phi == RNEA + armature + friction, to 1e-10, on seeded random states of every bundled arm."""
    true = perturbed(robot)
    rng = np.random.default_rng(3)
    fv, fc = rng.uniform(0, 0.1, robot.nv), rng.uniform(0, 0.2, robot.nv)
    phi = standard_parameters(true.model, fv, fc)
    q, v, a = random_states(true.model, 20, seed=5)
    W = stacked(true.model, q, v, a, V_S)
    data = true.model.createData()
    for k in range(len(q)):
        tau = pin.rnea(true.model, data, q[k], v[k], a[k]) + fv * v[k] + fc * np.clip(v[k] / V_S, -1, 1)
        np.testing.assert_allclose(W[k * robot.nv:(k + 1) * robot.nv] @ phi, tau, rtol=0, atol=1e-10)


def test_noise_free_data_recover_the_base_parameters():
    """Exact q, q', q'' and torques of a perturbed ED7220C (masses and inertias +-30 %, armature,
    friction): the base parameters to 1e-6 relative, and a consistent phi that meets them."""
    nominal = Robot.from_urdf()
    true = perturbed(nominal)
    fv, fc = np.array([0.05, 0.06, 0.04, 0.03]), np.array([0.1, 0.12, 0.08, 0.05])
    phi = standard_parameters(true.model, fv, fc)
    t = np.arange(0.0, 10.0, 0.02)
    q, v, a = fourier(t, nominal.nv)
    tau = (stacked(true.model, q, v, a, V_S) @ phi).reshape(q.shape)
    result = fit(nominal.model, nominal.joint_names, q, v, a, tau, coulomb_speed=V_S)
    truth = result.base.of(phi)
    scale = np.linalg.norm(truth)
    assert np.all(np.abs(result.values - truth) <= 1e-6 * np.maximum(np.abs(truth), 1e-3 * scale))
    assert result.realizable
    np.testing.assert_allclose(result.consistent_values, truth, rtol=0, atol=1e-8 * scale)
    assert np.all(result.nrmse < 1e-8)
    assert np.all(result.standard[np.arange(nominal.nv) * 10] > 0)  # masses
    unconstrained = fit(nominal.model, nominal.joint_names, q, v, a, tau, FitSettings(consistent=False),
                        coulomb_speed=V_S)
    np.testing.assert_allclose(unconstrained.base.of(unconstrained.standard), truth, rtol=0, atol=1e-8 * scale)


def pendulum(axis_length=0.4, mass=1.5):
    """A rod of ``mass`` [kg] and ``axis_length`` [m] hanging from a revolute joint about x."""
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]))
    j = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "hinge")
    rod = pin.Inertia(mass, np.array([0.0, 0.0, -axis_length / 2]),
                      np.diag([mass * axis_length ** 2 / 12, mass * axis_length ** 2 / 12, 1e-6]))
    model.appendBodyToJoint(j, rod, pin.SE3.Identity())
    model.lowerPositionLimit[:] = -np.pi
    model.upperPositionLimit[:] = np.pi
    return model


def test_pendulum_closed_form():
    """tau = I a + m g l sin q + f_v v + f_c sat(v / v_s) computed by hand (I = m L^2 / 3, l = L / 2):
    the fit gives m l, I about the axis and the friction exactly."""
    L, m, fv, fc = 0.4, 1.5, 0.02, 0.05
    model = pendulum(L, m)
    t = np.arange(0.0, 10.0, 0.01)
    q, v, a = fourier(t, 1, seed=2, scale=1.0)
    I_axis, ml = m * L ** 2 / 3, m * L / 2
    tau = I_axis * a + ml * 9.81 * np.sin(q) + fv * v + fc * np.clip(v / V_S, -1, 1)
    result = fit(model, ["hinge"], q, v, a, tau, coulomb_speed=V_S)
    values = dict(zip(result.base.base_names(), result.values, strict=True))
    # the axis inertia and the armature share one column: their sum is the base parameter
    assert values["Ixx_hinge*"] == pytest.approx(I_axis, rel=1e-9)
    assert values["mz_hinge"] == pytest.approx(-ml, rel=1e-9)  # the first moment along the rod, -z
    assert values["fv_hinge"] == pytest.approx(fv, rel=1e-9)
    assert values["fc_hinge"] == pytest.approx(fc, rel=1e-9)
    assert values["my_hinge"] == pytest.approx(0.0, abs=1e-12)  # the rod has no first moment across it
    assert result.base.size == 5  # I, the two first moments gravity acts on, and the two frictions


def test_parameter_file_round_trip(tmp_path):
    """phi -> file -> a copy of the model whose standard parameters are phi again."""
    robot = Robot.from_urdf()
    true = perturbed(robot)
    fv, fc = np.array([0.05, 0.06, 0.04, 0.03]), np.array([0.1, 0.12, 0.08, 0.05])
    phi = standard_parameters(true.model, fv, fc)
    path = parameters_file.write(parameters_file.from_standard(phi, robot.joint_names, robot.name, "test", V_S),
                                 tmp_path / "p.toml")
    read = parameters_file.read(path)
    model = read.applied_to(robot)
    assert read.friction(robot.joint_names)[0].tolist() == fv.tolist()
    np.testing.assert_allclose(standard_parameters(model.model, *read.friction(robot.joint_names)), phi,
                               rtol=1e-12, atol=1e-15)
    assert robot.model.inertias[2].mass != model.model.inertias[2].mass  # a copy: the robot is unchanged


@pytest.mark.parametrize("text, match", [
    ('[joints.waist]\nmass = "1"\ncom = [0, 0, 0]\ninertia = [1, 0, 1, 0, 0, 1]', "mass='1' must be a number"),
    ("[joints.waist]\nmass = nan\ncom = [0, 0, 0]\ninertia = [1, 0, 1, 0, 0, 1]", "mass=nan"),
    ("[joints.waist]\nmass = -1.0\ncom = [0, 0, 0]\ninertia = [1, 0, 1, 0, 0, 1]", "mass=-1.0 must be"),
    ("[joints.waist]\nmass = 1.0\ncom = [0, 0]\ninertia = [1, 0, 1, 0, 0, 1]", "com="),
    ("[joints.waist]\nmass = 1.0\ncom = [0, 0, 0]\ninertia = [1, 0, 1, 0, 0, 3]", "not physically consistent"),
    ("[joints.waist]\nmass = 1.0\ncom = [0, 0, 0]\ninertia = [1, 0, 1, 0, 0, 1]\nviscous = -1", "viscous=-1"),
    ("[joints.waist]\nmass = 1.0\ncom = [0, 0, 0]\ninertia = [1, 0, 1, 0, 0, 1]\ncolour = 1", "unknown key"),
    ("robot = 3", "robot=3 must be a string"),
    ("x = 1", r"no \[joints"),
])
def test_parameter_file_refuses_bad_values(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        parameters_file.read(path)


def test_parameter_file_of_other_joints_is_refused(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[joints.knee]\nmass = 1.0\ncom = [0, 0, 0]\ninertia = [1, 0, 1, 0, 0, 1]")
    with pytest.raises(ConfigError, match="do not match the model's waist"):
        parameters_file.read(path).applied_to(Robot.from_urdf())


def test_savgol_differentiates_a_cubic_exactly():
    t = np.arange(0.0, 2.0, 0.005)
    q = 0.3 * t ** 3 - t ** 2 + 0.5 * t
    qf, v, a = filtering.differentiate(t, q, FilterSettings(method="savgol", window=0.1, degree=3))
    np.testing.assert_allclose(v, 0.9 * t ** 2 - 2 * t + 0.5, atol=1e-9)
    np.testing.assert_allclose(a, 1.8 * t - 2, atol=1e-7)


def test_butterworth_keeps_the_phase():
    """A 0.5 Hz sine through the 4 Hz forward-backward filter: its derivative has no lag."""
    t = np.arange(0.0, 10.0, 0.005)
    w = 2 * np.pi * 0.5
    _, v, a = filtering.differentiate(t, np.sin(w * t), FilterSettings(cutoff=4.0))
    inner = (t > 1) & (t < 9)
    np.testing.assert_allclose(v[inner], w * np.cos(w * t[inner]), atol=1e-3 * w)
    np.testing.assert_allclose(a[inner], -w * w * np.sin(w * t[inner]), atol=2e-3 * w * w)


def test_cutoff_above_nyquist_is_refused():
    t = np.arange(0.0, 2.0, 0.005)
    with pytest.raises(ConfigError, match="cutoff=150 Hz must be below the Nyquist frequency 100 Hz"):
        filtering.differentiate(t, np.sin(t), FilterSettings(cutoff=150.0))


def test_a_joint_that_never_moved_is_named():
    robot = Robot.from_urdf()
    t = np.arange(0.0, 10.0, 0.005)
    q, v, a = fourier(t, robot.nv)
    q[:, 2] = 0.1
    with pytest.raises(NotIdentifiable, match="joint 'elbow' never moved"):
        identify(robot, t, q, np.zeros_like(q))


def test_a_short_log_is_refused():
    robot = Robot.from_urdf()
    t = np.arange(0.0, 2.0, 0.005)
    q, v, a = fourier(t, robot.nv, scale=1.0)
    with pytest.raises(NotIdentifiable, match="the log is too short"):
        fit(robot.model, robot.joint_names, q[:50], v[:50], a[:50], np.zeros((50, robot.nv)))


def test_an_unreachable_consistency_diverges():
    """A margin no body can meet: FitDiverged, never a parameter set."""
    robot = Robot.from_urdf()
    t = np.arange(0.0, 10.0, 0.02)
    q, v, a = fourier(t, robot.nv)
    tau = (stacked(robot.model, q, v, a, V_S) @ standard_parameters(robot.model)).reshape(q.shape)
    base = base_parameters(robot.model, robot.joint_names, V_S)
    values = base.of(standard_parameters(robot.model))
    with pytest.raises(FitDiverged):
        consistent(base, values, standard_parameters(robot.model), robot.nv, FitSettings(inertia_margin=1e3))
    assert np.all(np.isfinite(tau))


def write_log(path, t, q, tau, names, drop=None):
    cols = ["t"] + [f"{k}_{j}" for j in names for k in ("q", "tau")]
    cols = [c for c in cols if c != drop]
    table = [t] + [x[:, i] for i in range(len(names)) for x in (q, tau)]
    rows = np.column_stack([c for c, name in zip(table, ["t"] + [f"{k}_{j}" for j in names for k in ("q", "tau")],
                                                 strict=True) if name != drop])
    path.write_text(",".join(cols) + "\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in rows) + "\n")
    return path


@pytest.fixture
def exact_log(tmp_path):
    robot = Robot.from_urdf()
    t = np.arange(0.0, 12.0, 0.005)  # more than one 10 s period of the series, after trimming
    q, v, a = fourier(t, robot.nv)
    tau = (stacked(robot.model, q, v, a, V_S) @ standard_parameters(robot.model, 0.05, 0.1)).reshape(q.shape)
    return robot, t, q, tau


@pytest.mark.slow
def test_cli_identifies_an_exact_log(tmp_path, exact_log, capsys):
    robot, t, q, tau = exact_log
    log = write_log(tmp_path / "trajectory.csv", t, q, tau, robot.joint_names)
    assert main(["identify", str(tmp_path), "--out", str(tmp_path / "id")]) == 0
    params = parameters_file.read(tmp_path / "id" / "parameters.toml")
    np.testing.assert_allclose(params.friction(robot.joint_names)[1], 0.1, rtol=1e-3)
    assert "torque NRMSE per joint" in capsys.readouterr().out
    assert log.exists()


@pytest.mark.parametrize("case, match", [
    ("missing", "column 'tau_elbow' is missing"),
    ("text", "is not a number"),
    ("still", "joint 'shoulder' never moved"),
    ("short", "too short"),
    ("folder", "no trajectory.csv in this folder"),
    ("dev", "not a regular file"),
])
def test_cli_refuses_in_one_line(tmp_path, exact_log, capsys, case, match):
    robot, t, q, tau = exact_log
    log = tmp_path / "trajectory.csv"
    if case == "missing":
        write_log(log, t, q, tau, robot.joint_names, drop="tau_elbow")
    elif case == "text":
        write_log(log, t, q, tau, robot.joint_names)
        log.write_text(log.read_text().replace("\n0.01,", "\nten,", 1))
    elif case == "still":
        q = q.copy()
        q[:, 1] = 0.0
        write_log(log, t, q, tau, robot.joint_names)
    elif case == "short":
        write_log(log, t[:200], q[:200], tau[:200], robot.joint_names)
    target = {"folder": str(tmp_path / "empty"), "dev": "/dev/zero"}.get(case, str(log))
    (tmp_path / "empty").mkdir()
    assert main(["identify", target, "--out", str(tmp_path / "id")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and match in err, err
    assert not (tmp_path / "id" / "parameters.toml").exists()


def test_a_diverging_fit_writes_no_file(tmp_path, exact_log, monkeypatch, capsys):
    robot, t, q, tau = exact_log
    write_log(tmp_path / "trajectory.csv", t, q, tau, robot.joint_names)

    def diverging(*args, **kwargs):
        raise FitDiverged("physical consistency not reached after 60 rounds of cuts")

    monkeypatch.setattr("armlaws.lab.cli.identify.identify", diverging)
    assert main(["identify", str(tmp_path), "--out", str(tmp_path / "id")]) == 2
    assert "physical consistency not reached" in capsys.readouterr().err
    assert not (tmp_path / "id" / "parameters.toml").exists()


# -- excitation, the model file in a run, and the study ------------------------------------------

def shipped_excitation(name="ed7220c_excitation.toml"):
    from armlaws import urdf
    from armlaws.core.io.toml_file import read_toml
    from armlaws.sim.references.excitation import FourierExcitation

    return FourierExcitation.from_table(read_toml(urdf.file(name))["excitation"])


def test_excitation_starts_at_rest_and_its_rates_are_its_derivatives():
    ref = shipped_excitation()
    q, v, a = ref.sample_derivatives(np.array([0.0, ref.period]))
    np.testing.assert_allclose(q, [ref.q_start, ref.q_start], atol=1e-12)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    np.testing.assert_allclose(a, 0.0, atol=1e-12)
    h, t = 1e-5, np.linspace(0.3, 9.7, 17)
    q_plus, q_minus = ref.sample(t + h), ref.sample(t - h)
    _, v, a = ref.sample_derivatives(t)
    np.testing.assert_allclose((q_plus - q_minus) / (2 * h), v, atol=1e-8)
    np.testing.assert_allclose((q_plus - 2 * ref.sample(t) + q_minus) / h ** 2, a, atol=1e-3)


@pytest.mark.parametrize("name", ["ed7220c_excitation.toml", "ed7220c_validation.toml"])
def test_shipped_excitations_keep_the_limits_and_touch_nothing(name):
    from armlaws.ident.excitation import ExcitationSettings, constraint_values
    from armlaws.lab.studies.identification import true_arm
    from armlaws.sim.model.collision import CollisionModel

    estimated = true_arm()[0]
    ref = shipped_excitation(name)
    t = np.linspace(0.0, ref.period, 1001)
    assert constraint_values(estimated, ref, ExcitationSettings(), t).min() >= -1e-9
    contacts = CollisionModel(estimated, ref.q_start, "base")
    assert not any(contacts.touching(q) for q in ref.sample(t))


def test_excitation_design_improves_the_condition_inside_the_limits():
    from armlaws.ident.excitation import ExcitationSettings, constraint_values, design

    robot = Robot.from_urdf()
    settings = ExcitationSettings(iterations=3, samples=30, collision_samples=50)
    d = design(robot, settings)
    assert d.condition_number <= d.start_condition_number
    t = np.linspace(0.0, d.reference.period, 30, endpoint=False)
    assert constraint_values(robot, d.reference, settings, t).min() >= -1e-9


def test_a_model_file_of_the_robot_itself_changes_nothing(tmp_path):
    from armlaws.lab.experiment import Experiment, run

    robot = Robot.from_urdf()
    path = parameters_file.write(parameters_file.from_standard(standard_parameters(robot.model), robot.joint_names,
                                                               robot.name, "itself", V_S), tmp_path / "self.toml")
    plain = run(Experiment(law="pd", duration=1.0))
    loaded = run(Experiment(law="pd", duration=1.0, model=str(path)))
    np.testing.assert_allclose(loaded.trajectory.q, plain.trajectory.q, rtol=0, atol=1e-9)


def test_compensated_friction_gives_back_the_linear_joints(tmp_path):
    """Plant friction equal to the model file's: with eq. (10) compensating it, the run is the
    frictionless one (every joint obeys q'' + q' + q = u_c again)."""
    from armlaws.lab.experiment import Experiment, run
    from armlaws.sim.perturbations import PlantSettings

    robot = Robot.from_urdf()
    fv, fc = 0.05, 0.1
    path = parameters_file.write(parameters_file.from_standard(standard_parameters(robot.model, fv, fc),
                                                               robot.joint_names, robot.name, "friction", V_S),
                                 tmp_path / "f.toml")
    idealized = PlantSettings.idealized()
    plain = run(Experiment(law="pd", duration=2.0, plant=idealized))
    rough = run(Experiment(law="pd", duration=2.0, plant=PlantSettings.idealized(viscous=fv, coulomb=fc)))
    compensated = run(Experiment(law="pd", duration=2.0, plant=PlantSettings.idealized(viscous=fv, coulomb=fc),
                                 model=str(path)))
    assert np.abs(rough.trajectory.q - plain.trajectory.q).max() > 1e-3
    np.testing.assert_allclose(compensated.trajectory.q, plain.trajectory.q, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_the_study_meets_the_targets(tmp_path):
    """The ED7220C at its encoders' resolution and noise: validation NRMSE <= 5 % per joint and the
    step on the identified model within 10 % of the true model's figures (lab/studies/identification.py)."""
    from armlaws.lab.studies.identification import TARGET_NRMSE, TARGET_STEP, step_differences, study

    result = study(tmp_path)
    assert np.all(result.nrmse_identified <= TARGET_NRMSE), result.nrmse_identified
    assert np.all(result.nrmse_identified < result.nrmse_estimated)
    worst = max(abs(d) for row in step_differences(result).values() for d in row.values() if d is not None)
    assert worst <= TARGET_STEP, worst
    assert (tmp_path / "identified.toml").exists()


def test_voltage_log_recovers_the_motor_gains():
    """u = tau / K + k_e N q' (a drive without current loop): with the waist's K known, the other
    joints' K and the base parameters (viscous: friction plus back-EMF damping) from exact data."""
    from armlaws.ident.voltage import fit_voltage
    from armlaws.sim.actuators.build import actuator

    robot = Robot.from_urdf()
    motors = actuator("robot", robot, 0.001).motors
    K = np.array([m.gear_ratio * m.efficiency * m.torque_constant / m.resistance for m in motors])
    keN = np.array([m.back_emf * m.gear_ratio for m in motors])
    fv, fc = np.array([0.05, 0.06, 0.04, 0.03]), np.array([0.1, 0.12, 0.08, 0.05])
    true = perturbed(robot)
    t = np.arange(0.0, 10.0, 0.02)
    q, v, a = fourier(t, robot.nv)
    tau = (stacked(true.model, q, v, a, V_S) @ standard_parameters(true.model, fv, fc)).reshape(q.shape)
    u = tau / K + keN * v
    result = fit_voltage(robot.model, robot.joint_names, q, v, a, u, gain_reference=K[0], coulomb_speed=V_S)
    np.testing.assert_allclose(result.gains, K, rtol=1e-6)
    truth = result.torque.base.of(standard_parameters(true.model, fv + K * keN, fc))
    scale = np.linalg.norm(truth)
    assert np.all(np.abs(result.torque.values - truth) <= 1e-6 * np.maximum(np.abs(truth), 1e-3 * scale))


@pytest.mark.slow
def test_cli_identifies_a_voltage_log(tmp_path, exact_log):
    import json

    from armlaws.sim.actuators.build import actuator

    robot, t, q, tau = exact_log
    motors = actuator("robot", robot, 0.001).motors
    K = np.array([m.gear_ratio * m.efficiency * m.torque_constant / m.resistance for m in motors])
    u = tau / K  # exact data at rest-free speeds: the back-EMF term is part of the fitted damping
    log = write_log(tmp_path / "trajectory.csv", t, q, u, robot.joint_names)
    log.write_text(log.read_text().replace("tau_", "voltage_"))
    assert main(["identify", str(log), "--out", str(tmp_path / "id")]) == 0
    gains = json.loads((tmp_path / "id" / "identification.json").read_text())["motors"]["gain_N_m_per_V"]
    # through the 4 Hz filter and central differences: 1e-3 relative (exact data: the test above, 1e-6)
    np.testing.assert_allclose(gains, K, rtol=5e-3)


def test_a_log_in_encoder_counts(tmp_path, exact_log):
    from armlaws.ident.log import read_log

    robot, t, q, tau = exact_log
    cpr = np.array([2759.0, 2087.0, 2521.0, 1090.0])  # [counts/rad]
    log = write_log(tmp_path / "trajectory.csv", t, np.round(q * cpr), tau, robot.joint_names)
    log.write_text(log.read_text().replace("q_", "counts_"))
    read = read_log(tmp_path, robot.joint_names, cpr)
    assert read.from_counts and read.kind == "torque"
    np.testing.assert_allclose(read.q, np.round(q * cpr) / cpr, rtol=0, atol=1e-15)
    assert np.max(np.abs(read.q - q)) <= 0.5 / cpr.min() + 1e-12  # half a count
    with pytest.raises(NotIdentifiable, match="joint 'waist' is logged in counts; give its counts per radian"):
        read_log(tmp_path, robot.joint_names)


def test_an_excitation_task_that_is_a_device_is_refused(tmp_path, capsys):
    config = tmp_path / "e.toml"
    config.write_text('reference = "excitation"\ntask = "/dev/zero"\n')
    assert main(["simulate", "--config", str(config), "--out", str(tmp_path / "out")]) == 2
    assert "task file '/dev/zero' is a character device, not a regular file" in capsys.readouterr().err
