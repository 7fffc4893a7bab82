"""Plant-side perturbations change the plant as specified and leave the controller's model alone."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armlaws.core.errors import ConfigError, JointNotFound
from armlaws.lab.experiment import Experiment, run
from armlaws.sim.perturbations import (
    Disturbances,
    Encoder,
    Friction,
    PlantSettings,
    Saturation,
    TorqueDisturbance,
    add_payload,
    build_plant,
    scale_effort,
    scale_links,
)

G = 9.81  # [m/s^2], Pinocchio's default gravity
L2, L3, L4 = 0.220, 0.220, 0.155  # [m] urdf/ed7220c.toml


def test_payload_changes_gravity_torque_by_m_g_r(ed7220c):
    m = 1.0
    loaded = add_payload(ed7220c, m, "tool")
    q0 = np.zeros(4)  # arm stretched horizontally, tool pointing down below the wrist axis
    dg = loaded.gravity(q0) - ed7220c.gravity(q0)
    np.testing.assert_allclose(np.abs(dg), [0.0, m * G * (L2 + L3), m * G * L3, 0.0], atol=1e-9)
    # the payload pulls like the arm's own weight (same sign as the nominal gravity torque)
    assert np.all(np.sign(dg[1:3]) == np.sign(ed7220c.gravity(q0)[1:3]))
    # wrist pitched by -+90 deg: the tool sticks out horizontally, forwards or back,
    # lever l4 at the wrist and l2 + l3 +- l4 at the shoulder
    for pitch, lever in ((-np.pi / 2, L2 + L3 + L4), (np.pi / 2, L2 + L3 - L4)):
        q1 = np.array([0.3, 0.0, 0.0, pitch])
        dg1 = loaded.gravity(q1) - ed7220c.gravity(q1)
        assert abs(dg1[3]) == pytest.approx(m * G * L4, rel=1e-9)
        assert abs(dg1[1]) == pytest.approx(m * G * lever, rel=1e-9)


@pytest.mark.parametrize("q", [np.array([0.4, -0.7, 1.1, -0.5]), np.array([-1.0, 0.3, -0.4, 1.2])])
def test_payload_gravity_matches_the_lever_arm_geometry(ed7220c, q):
    """Cross-check against m g r from the joint axes and the tool point (forward kinematics)."""
    m = 0.7
    dg = add_payload(ed7220c, m).gravity(q) - ed7220c.gravity(q)
    model, data = ed7220c.model, ed7220c.model.createData()
    pin.forwardKinematics(model, data, q)
    p = ed7220c.frame_placement(q, "tool")[:3, 3]
    for j in range(1, model.njoints):
        axis = data.oMi[j].rotation[:, 2]  # DH joints turn about their frame's z
        lever = p - data.oMi[j].translation
        expected = -axis @ np.cross(lever, np.array([0.0, 0.0, -m * G]))  # holding torque
        assert dg[j - 1] == pytest.approx(expected, abs=1e-9)


def test_link_scaling_scales_gravity_and_inertia_of_the_plant_only(ed7220c):
    heavy = scale_links(ed7220c, 1.3)
    q = np.array([0.2, -0.4, 0.8, 0.3])
    np.testing.assert_allclose(heavy.gravity(q), 1.3 * ed7220c.gravity(q), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(heavy.mass_matrix(q), 1.3 * ed7220c.mass_matrix(q), rtol=1e-12)
    per_joint = scale_links(ed7220c, [1.0, 1.0, 1.0, 0.7])
    assert per_joint.model.inertias[4].mass == pytest.approx(0.7 * ed7220c.model.inertias[4].mass)
    assert per_joint.model.inertias[2].mass == pytest.approx(ed7220c.model.inertias[2].mass)


def test_build_plant_leaves_the_controllers_model_untouched(ed7220c):
    q = np.array([0.1, -0.3, 0.5, 0.2])
    g_before = ed7220c.gravity(q)
    M_before = ed7220c.mass_matrix(q)
    plant = build_plant(ed7220c, PlantSettings(payload=1.0, link_mass_scale=1.3))
    assert not np.allclose(plant.robot.gravity(q), g_before)
    np.testing.assert_array_equal(ed7220c.gravity(q), g_before)
    np.testing.assert_array_equal(ed7220c.mass_matrix(q), M_before)
    # through an experiment: the controller keeps the nominal model
    result = run(Experiment(law="pd", duration=0.05, plant=PlantSettings(payload=1.0)))
    np.testing.assert_allclose(result.controller.model.gravity(q), g_before)


def test_friction_dissipates_energy(ed7220c):
    friction = Friction(viscous=np.full(4, 0.05), coulomb=np.full(4, 0.05))
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = rng.uniform(-2.0, 2.0, 4)
        power = v @ friction.friction_torque(v)
        assert power < 0.0
    assert np.all(friction.friction_torque(np.zeros(4)) == 0.0)

    def energy_after(plant, duration=0.3, dt=1e-4):
        """Kinetic energy [J] after coasting under gravity compensation from v = 1 rad/s."""
        q, v = np.array([0.0, -0.3, 0.4, 0.0]), np.ones(4)
        for i in range(int(round(duration / dt))):
            tau = ed7220c.gravity(q)
            v = v + dt * plant.acceleration(i * dt, q, v, tau)
            q = q + dt * v
        return ed7220c.kinetic_energy(q, v)

    e0 = ed7220c.kinetic_energy(np.array([0.0, -0.3, 0.4, 0.0]), np.ones(4))
    free = energy_after(build_plant(ed7220c))
    damped = energy_after(build_plant(ed7220c, PlantSettings(viscous=0.05, coulomb=0.05)))
    assert free == pytest.approx(e0, rel=0.02)  # gravity-compensated coasting keeps its energy
    assert damped < 0.9 * free


def test_saturation_clips_at_the_scaled_limits(ed7220c):
    weak = scale_effort(ed7220c, 0.5)
    sat = Saturation(weak.limits.effort)
    tau = np.array([40.0, -20.0, 5.0, -3.0])
    np.testing.assert_allclose(sat.torque(0.0, None, None, tau), [15.0, -15.0, 5.0, -2.0])
    np.testing.assert_allclose(ed7220c.limits.effort, [30.0, 30.0, 15.0, 4.0])


def test_step_and_pulse_disturbances_act_on_the_chosen_joints_and_times(ed7220c):
    d = Disturbances([TorqueDisturbance("step", ("elbow",), start=1.0, magnitude=2.0),
                      TorqueDisturbance("pulse", ("shoulder", "waist"), start=0.5, duration=0.1,
                                        magnitude=-3.0)], ed7220c.joint_names)
    d.reset(np.random.default_rng(0))
    np.testing.assert_array_equal(d.disturbance(0.49), 0.0)
    np.testing.assert_array_equal(d.disturbance(0.55), [-3.0, -3.0, 0.0, 0.0])
    np.testing.assert_array_equal(d.disturbance(0.6), 0.0)
    np.testing.assert_array_equal(d.disturbance(1.0), [0.0, 0.0, 2.0, 0.0])
    np.testing.assert_array_equal(d.torque(5.0, None, None, np.ones(4)), [1.0, 1.0, 3.0, 1.0])


def test_noise_disturbance_is_band_limited_and_seeded(ed7220c):
    spec = TorqueDisturbance("noise", ("wrist_pitch",), start=0.0, duration=np.inf,
                             magnitude=0.5, bandwidth=5.0)

    def sample(seed):
        d = Disturbances([spec], ed7220c.joint_names)
        d.reset(np.random.default_rng(seed))
        t = np.arange(0.0, 40.0, 0.001)
        return np.array([d.disturbance(ti) for ti in t])

    a, b, c = sample(1), sample(1), sample(2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    np.testing.assert_array_equal(a[:, :3], 0.0)
    w = a[:, 3]
    assert np.std(w) == pytest.approx(0.5, rel=0.1)
    spectrum = np.abs(np.fft.rfft(w)) ** 2
    f = np.fft.rfftfreq(w.size, 0.001)
    assert spectrum[f > 25.0].sum() < 0.01 * spectrum.sum()  # 5x the cut-off: < 1 % of power


def test_encoder_quantizes_and_adds_seeded_noise():
    enc = Encoder(q_resolution=0.01, v_resolution=0.1)
    enc.reset(np.random.default_rng(0))
    q, v = enc.measure(0, 0.0, np.array([0.123, -0.456]), np.array([1.26, -0.04]))
    np.testing.assert_allclose(q, [0.12, -0.46])
    np.testing.assert_allclose(v, [1.3, -0.0])
    noisy = Encoder(q_noise=1e-3)
    noisy.reset(np.random.default_rng(3))
    samples = np.array([noisy.measure(k, 0.0, np.zeros(4), np.zeros(4))[0] for k in range(4000)])
    assert np.std(samples) == pytest.approx(1e-3, rel=0.05)


def test_same_seed_same_trajectory():
    plant = dict(q_noise=2e-4, v_noise=2e-3, q_resolution=1e-4,
                 disturbances=({"kind": "noise", "joints": ("shoulder",), "start": 0.0,
                                "duration": 1.0, "magnitude": 0.5, "bandwidth": 5.0},))

    def traj(seed):
        return run(Experiment(law="pd", duration=0.5, plant=PlantSettings(seed=seed, **plant))).trajectory

    a, b, c = traj(7), traj(7), traj(8)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert not np.allclose(a.tau, c.tau)


def test_perturbations_are_off_by_default_but_the_physical_torque_limits(ed7220c):
    """The physical plant (the default) clips each joint at its URDF effort limit; the paper's
    plant has ideal torque sources and no perturbation at all."""
    assert PlantSettings().active() == ["saturation"]
    hooks = build_plant(ed7220c).perturbations
    assert [h.name for h in hooks] == ["saturation"]
    np.testing.assert_array_equal(hooks[0].limit, ed7220c.limits.effort)
    assert PlantSettings.idealized().active() == []
    assert build_plant(ed7220c, PlantSettings.idealized()).perturbations == ()


@pytest.mark.parametrize("kwargs, error, match", [
    ({"payload": -1.0}, ConfigError, "payload=-1.0 must be finite and >= 0"),
    ({"viscous": [0.1, 0.2]}, ConfigError, "viscous=.*one per joint"),
    ({"coulomb": -0.1}, ConfigError, r"coulomb=-0.1 must be finite and >= 0 \[N m\]"),
    ({"link_mass_scale": 0.0}, ConfigError, "link_mass_scale=0.0 must be finite and positive"),
    ({"payload": 1.0, "payload_frame": "nowhere"}, JointNotFound, "unknown frame 'nowhere'"),
    ({"disturbances": ({"kind": "kick"},)}, ConfigError, "disturbance kind='kick'"),
    ({"disturbances": ({"joints": ("knee",)},)}, JointNotFound, "unknown joint 'knee'"),
    ({"seed": -1}, ConfigError, "seed=-1 must be an integer >= 0"),
])
def test_bad_perturbations_are_refused(ed7220c, kwargs, error, match):
    with pytest.raises(error, match=match):
        build_plant(ed7220c, PlantSettings(**kwargs))
