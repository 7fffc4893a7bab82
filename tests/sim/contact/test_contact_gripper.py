"""The ED7220C's gripper as a mechanism (``urdf/ed7220c_gripper.urdf``, ``sim/contact/gripper.py``)
and the pick-and-place task on it (``reference = "pick-place"``, ``sim/contact/pick_place.py``).

Checks: the mechanism's file is the generator's output from the same toml as the rigid arm's; it
keeps the rigid gripper's mass and centre of mass at every opening (so locking it is the paper's
model); its jaws travel 0 to 65 mm and the second mimics the first in the URDF, which Pinocchio
4.1's ABA refuses (hence two joints and one law); the law stays inside the motor's envelope.
Pick-and-place of a 50 g block 0.2 m across the table under FL + MPC on the physical plant
resolving contacts, 20 start poses with 5 mm of seeded position noise: placed within 5 mm in at
least 19, no slip during the carry, the block centred between equal jaw forces.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from armlaws import urdf
from armlaws.core.errors import ConfigError
from armlaws.ctrl import FeedbackLinearization, laws
from armlaws.lab.cli import main
from armlaws.sim.contact import gripper, pick_place
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.references.pick_place import PickPlace, PickPlaceSettings
from armlaws.sim.references.registry import REFERENCES, ReferenceSpec, make
from armlaws.urdf.generate import generate_string

POSES = 20  # seeded start poses of the pick-and-place test
NOISE = 0.005  # [m] the start's position noise (each horizontal axis)


def test_the_mechanisms_file_is_generated_from_the_arms_toml():
    committed = urdf.file(gripper.MECHANISM_URDF).read_text()
    assert generate_string(urdf.parameters("ed7220c"), jaws=True) == committed
    assert '<mimic joint="jaw_left" multiplier="1.0" offset="0.0"/>' in committed


def test_the_mechanism_keeps_the_rigid_grippers_mass_and_centre_of_mass(ed7220c):
    arm = gripper.mechanism(ed7220c)
    assert arm.joint_names == [*ed7220c.joint_names, *gripper.JAWS]
    lim = arm.limits
    np.testing.assert_array_equal(lim.lower[-2:], [0.0, 0.0])
    np.testing.assert_allclose(2 * lim.upper[-2:], 0.065)  # the 65 mm opening, two jaws
    q = np.array([0.3, -0.4, 0.9, -0.5])
    com = pin.centerOfMass(ed7220c.model, ed7220c.data, q)
    for opening in (0.0, 0.03, 0.065):
        qm = np.concatenate([q, [0.5 * opening] * 2])
        assert pin.computeTotalMass(arm.model) == pytest.approx(pin.computeTotalMass(ed7220c.model), abs=1e-12)
        np.testing.assert_allclose(pin.centerOfMass(arm.model, arm.data, qm), com, atol=1e-12)
    # the tool is where it was, and the jaws open about it
    np.testing.assert_allclose(arm.frame_placement(np.concatenate([q, [0.01, 0.01]])),
                               ed7220c.frame_placement(q), atol=1e-12)


def test_the_mechanism_carries_the_joints_motors_and_refuses_a_changed_model(ed7220c):
    geared = ed7220c.copy()
    geared.model.armature = np.array([0.4, 0.4, 0.1, 0.01])  # [kg m^2] as --actuators puts them in the plant
    arm = gripper.mechanism(geared)
    np.testing.assert_array_equal(arm.model.armature[:4], geared.model.armature)
    np.testing.assert_array_equal(arm.model.armature[4:], [1.44, 1.44])  # [kg] the jaws' geared rotor (toml)
    heavy = ed7220c.copy()
    heavy.model.inertias[4] = heavy.model.inertias[4] + pin.Inertia.FromSphere(0.5, 0.01)  # a payload
    with pytest.raises(ConfigError, match="the gripper's jaws need the ED7220C's own model"):
        gripper.mechanism(heavy)


def test_pinocchio_refuses_the_mimic_joint_in_the_dynamics_the_contact_step_needs():
    model = pin.buildModelFromXML(urdf.file(gripper.MECHANISM_URDF).read_text(), mimic=True)
    data = model.createData()
    with pytest.raises(Exception, match="does not support Joint Mimic"):
        pin.aba(model, data, pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv))


def test_the_jaw_law_stays_inside_the_motors_envelope():
    law = gripper.JawLaw([20.0, 20.0], [0.05, 0.05])
    np.testing.assert_allclose(law.force([0.0, 0.03], [0.03, 0.0], [0.0, 0.0]), [-20.0, 20.0])  # stall
    np.testing.assert_allclose(law.force([0.0, 0.0], [0.03, 0.03], [-0.05, -0.05]), [0.0, 0.0])  # no-load speed
    # inside the envelope: the position law itself, kp e - kd v
    np.testing.assert_allclose(law.force([0.011, 0.011], [0.01, 0.01], [0.0, 0.001]), [2.0, 2.0 - 0.075])


def test_an_opening_schedule_in_mm_and_its_errors():
    opening = gripper.Opening.from_mm([(0.0, 50.0), (1.0, 20.0)])
    assert (opening.at(0.0), opening.at(0.999), opening.at(1.0), opening.at(9.0)) == (0.05, 0.05, 0.02, 0.02)
    with pytest.raises(ConfigError, match=r"times increasing from 0"):
        gripper.Opening.from_mm([(0.5, 50.0)])


def test_the_pick_place_reference_is_registered_and_checks_its_keys(ed7220c):
    assert "pick-place" in REFERENCES
    ref = make(ReferenceSpec("pick-place", task={"goal": [0.3, 0.12, 0.015]}), ed7220c)
    assert isinstance(ref, PickPlace) and ref.task.goal == (0.3, 0.12, 0.015)
    tool = ed7220c.frame_placement(ref.sample(np.array([ref.phases["place"]]))[0])[:3, 3]
    np.testing.assert_allclose(tool, [0.3, 0.12, 0.015], atol=1e-9)  # the IK puts the tool on the goal
    with pytest.raises(ConfigError, match="unknown key 'task.colour'"):
        make(ReferenceSpec("pick-place", task={"colour": "red"}), ed7220c)
    with pytest.raises(ConfigError, match="settle=0.8 s must be less than dwell=0.7 s"):
        PickPlace(ed7220c, PickPlaceSettings(settle=0.8))


def _pick_and_place(robot, start):
    """One run from the block's start [m]; the reference is built from it (the block's pose as a
    camera would give it, as the published retrofit does)."""
    settings = replace(PickPlaceSettings(), start=tuple(start))
    ref = PickPlace(robot, settings)  # its block: 50 g, a 30 mm cube, friction 0.5 (the defaults)
    plant = pick_place.plant(robot, ref)
    run = simulate(plant, FeedbackLinearization(robot, laws.make("mpc")), ref, ref.phases["end"], LoopSettings(),
                   q0=ref.q_start)
    return ref, plant.contact, run.trajectory


@pytest.mark.slow
def test_pick_and_place_of_a_50_g_block_under_fl_mpc_in_19_of_20_start_poses(ed7220c):
    rng = np.random.default_rng(0)
    nominal = np.array(PickPlaceSettings().start)
    results, grips = [], []
    assert PickPlaceSettings().block_mass == 0.05  # [kg] the 50 g block
    for _ in range(POSES):
        start = nominal + np.append(rng.normal(0.0, NOISE, 2), 0.0)
        ref, contact, traj = _pick_and_place(ed7220c, start)
        m = pick_place.metrics(ed7220c, ref, contact, traj)
        assert np.linalg.norm(np.array(ref.task.goal) - np.array(ref.task.start)) == pytest.approx(0.2, abs=0.02)
        results.append(m)
        carry = (traj.t >= ref.phases["lift"]) & (traj.t <= ref.phases["place"])
        grips.append((np.array(contact.grip_forces)[carry], np.array(contact.openings)[carry]))
    errors = np.array([m["placement_error_m"] for m in results])
    slips = np.array([m["slip_m"] for m in results])
    placed = int(np.sum(errors <= pick_place.PLACE_TOLERANCE))
    assert placed >= 19, f"placed within 5 mm in {placed} of {POSES}; errors [mm] {np.round(errors * 1e3, 2)}"
    assert np.all(slips <= pick_place.SLIP_TOLERANCE), f"slip during the carry [mm] {np.round(slips * 1e3, 3)}"
    assert sum(m["success"] for m in results) >= 19
    for forces, openings in grips:
        # the block held between equal jaw forces (the mimic of one law): 20 mm commanded on a 30 mm
        # block, kp = 2000 N/m, so about 10 N a jaw, and the opening the block's width or more
        assert np.all(np.abs(forces[:, 0] - forces[:, 1]) < 0.05)
        assert np.all((forces < -9.0) & (forces > -12.0))
        assert np.all(openings > 0.0299)


def test_the_block_and_the_jaws_are_columns_of_the_log_with_units(ed7220c, tmp_path):
    ref = PickPlace(ed7220c)
    plant = pick_place.plant(ed7220c, ref)
    run = simulate(plant, FeedbackLinearization(ed7220c, laws.make("mpc")), ref, 0.3, LoopSettings(),
                   q0=ref.q_start)
    traj, contact = run.trajectory, plant.contact
    names = [f"contact_block_{k}" for k in ("x_m", "y_m", "z_m", "qx_1", "qy_1", "qz_1", "qw_1", "fx_n", "fy_n",
                                            "fz_n")]
    assert list(traj.contact) == [*names, "contact_arm_table_fx_n", "contact_arm_table_fy_n",
                                  "contact_arm_table_fz_n", "contact_arm_table_x_m", "contact_arm_table_y_m",
                                  "contact_arm_table_z_m", "contact_gripper_opening_m", "contact_jaw_left_force_n",
                                  "contact_jaw_right_force_n"]
    np.testing.assert_array_equal(traj.contact["contact_block_y_m"], np.array(contact.poses)[:, 0, 1])
    # the block rests on the table before the grasp: its weight, m g, from the table; the jaws open 50 mm
    np.testing.assert_allclose(traj.contact["contact_block_fz_n"][1:], 0.05 * 9.81, rtol=1e-3)
    np.testing.assert_allclose(traj.contact["contact_gripper_opening_m"], 0.05, atol=1e-9)
    back = type(traj).from_csv(traj.to_csv(tmp_path / "trajectory.csv"))
    assert list(back.contact) == list(traj.contact) and not back.events
    for name, column in traj.contact.items():
        np.testing.assert_allclose(back.contact[name], column, rtol=1e-15, atol=0.0)


def test_pick_place_from_the_command_line_and_without_resolve(tmp_path, capsys):
    assert main(["simulate", "--reference", "pick-place", "--law", "mpc", "--duration", "0.3"]
                + ["--out", str(tmp_path / "none")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "armlaws simulate: error: reference='pick-place' needs collisions='resolve' (the jaws hold the block by "
        "their contact forces)"]
    out = tmp_path / "run"
    assert main(["simulate", "--reference", "pick-place", "--law", "mpc", "--collisions", "resolve",
                 "--duration", "0.3", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())["pick_place"]
    assert set(metrics) >= {"success", "placement_error_m", "slip_m", "peak_contact_force_n", "time_s"}
    assert metrics["block_start_m"] == pytest.approx([0.3, -0.1, 0.015], abs=1e-9)  # at rest before the grasp
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert "contact_block_x_m" in header and "contact_gripper_opening_m" in header
