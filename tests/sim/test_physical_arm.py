"""The physical arm (issue 11): joint stops, collisions, actuators and the default start.

Physics checks: a joint driven into its stop ends exactly at it and never beyond, with the
energy the stop removes accounted for; the watched and the idealized plant keep today's
trajectory bit for bit; a contact built by hand is found and the first-contact time equals a
brute-force check of every logged sample; the motor envelope equals its closed form; the
armature is M's diagonal plus N^2 J_m; a controller that knows the armature restores
q'' + q' + q = u_c exactly.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from armlaws.core.errors import ConfigError, RunStopped
from armlaws.core.io import strict_json
from armlaws.ctrl import FeedbackLinearization
from armlaws.lab.cli import main
from armlaws.lab.experiment import Experiment, run
from armlaws.sim.actuators.build import actuator
from armlaws.sim.actuators.dc_motor import DCMotors, DCMotorSettings
from armlaws.sim.collision_monitor import CollisionMonitor
from armlaws.sim.joint_stops import JointStops
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.model.collision import CollisionModel
from armlaws.sim.perturbations import PlantSettings
from armlaws.sim.plant import Plant
from armlaws.sim.references import Step


class Torque:
    """A controller applying a fixed torque [N m] (no feedback): the plant's own behaviour."""

    def __init__(self, tau):
        self.tau = np.asarray(tau, float)

    def reset(self, q0, v0):
        pass

    def update(self, t, q, v, q_ref):
        return np.zeros_like(q)

    def torque_for(self, q, v, u):
        return self.tau


def _energy(robot, q, v) -> float:
    return robot.kinetic_energy(q, v) + robot.potential_energy(q)


# -- joint stops ---------------------------------------------------------------------


def test_a_falling_arm_stops_exactly_at_its_limit_and_the_energy_balances(ed7220c, monkeypatch):
    """No torque: the arm falls under gravity, the shoulder (positive lowers it) into its +35 deg
    stop. It ends every step at or inside the limit, sits exactly at it after the impact, and
    E_start = E_end + the energy the stop removed, to the integrator's own error."""
    stops = JointStops(ed7220c, "enforce", dt=0.0005)
    seen = []
    apply = JointStops.apply

    def watched(self, t, q, v, active=None):  # apply works in place, on the loop's (nv, 1) column
        apply(self, t, q, v, active)
        seen.append(q[:, 0].copy())

    monkeypatch.setattr(JointStops, "apply", watched)  # the loop stacks the plant's stops: the class's method
    plant = Plant(ed7220c, stops=stops)
    settings = LoopSettings(control_period=0.005, physics_dt=0.0005)
    q0 = np.zeros(4)
    out = simulate(plant, Torque(np.zeros(4)), Step(0.0), 1.5, settings, q0=q0)
    q = np.array(seen)
    upper, lower = ed7220c.limits.upper, ed7220c.limits.lower
    assert np.all(q <= upper) and np.all(q >= lower)
    shoulder = q[:, 1]
    assert shoulder.max() == upper[1]  # exactly at the stop, never beyond
    summary = stops.summary()
    assert summary["first_event"]["joint"] == "shoulder" and summary["first_event"]["side"] == "upper"
    assert summary["joints"]["shoulder"]["time_at_stop_s"] > 0.5
    e0 = _energy(ed7220c, q0, np.zeros(4))
    traj = out.trajectory
    e1 = _energy(ed7220c, traj.q[-1], traj.v[-1])
    removed = summary["energy_removed_J"]
    assert removed > 0.1  # the impact takes a visible share of the fall
    # semi-implicit Euler's energy error at 0.5 ms over this swing is well under 1 %
    assert abs(e0 - (e1 + removed)) < 0.01 * abs(e0 - e1)


def test_the_stop_impulse_acts_through_the_inertia():
    """Closed form of the impulse: v_J ends at -e v_J, the rest move by M^-1 e_J lambda."""
    from armlaws.sim.model.robot import Robot

    robot = Robot.from_urdf()
    stops = JointStops(robot, "enforce", restitution=0.3)
    q = robot.limits.upper * np.array([0.0, 1.0, 0.0, 0.0]) + np.array([0.1, 0.01, 0.2, -0.1])
    v = np.array([0.2, 1.5, -0.4, 0.3])
    q_new, v_new = q.copy(), v.copy()
    stops.apply(0.001, q_new, v_new)  # in place
    assert q_new[1] == robot.limits.upper[1]
    assert v_new[1] == pytest.approx(-0.3 * v[1])
    Minv = pin.computeMinverse(robot.model, robot.model.createData(), q_new)
    lam = (v_new[1] - v[1]) / Minv[1, 1]
    np.testing.assert_allclose(v_new, v + Minv[:, 1] * lam, atol=1e-12)
    M = np.linalg.inv(Minv)
    lost = 0.5 * (v @ M @ v - v_new @ M @ v_new)
    assert stops.energy_removed == pytest.approx(lost, rel=1e-9)


def test_two_stops_at_once_take_the_impulse_of_their_block_of_the_inverse_inertia():
    """Two joints into their stops in one step (shoulder up, elbow down): lambda = -(1 + e) A^-1 v_J
    with A = (M^-1)_JJ, the others move by (M^-1)_:J lambda; the step computes it from M (CRBA and
    a solve with the free joints' block), this from M^-1."""
    from armlaws.sim.model.robot import Robot

    robot = Robot.from_urdf()
    stops = JointStops(robot, "enforce", restitution=0.2)
    lo, hi = robot.limits.lower, robot.limits.upper
    q = np.array([0.1, hi[1] + 0.01, lo[2] - 0.02, -0.1])
    v = np.array([0.2, 1.5, -0.8, 0.3])
    q_new, v_new = q.copy(), v.copy()
    stops.apply(0.001, q_new, v_new)
    assert (q_new[1], q_new[2]) == (hi[1], lo[2])
    Minv = pin.computeMinverse(robot.model, robot.model.createData(), q_new)
    J = [1, 2]
    lam = -(1.0 + 0.2) * np.linalg.solve(Minv[np.ix_(J, J)], v[J])
    np.testing.assert_allclose(v_new, v + Minv[:, J] @ lam, rtol=1e-12, atol=1e-12)
    assert v_new[J] == pytest.approx(-0.2 * v[J], rel=1e-12)
    M = np.linalg.inv(Minv)
    lost = 0.5 * (v @ M @ v - v_new @ M @ v_new)
    assert stops.energy_removed[0] == pytest.approx(lost, rel=1e-9)
    assert stops.impact_speed[0, 1:3].tolist() == [1.5, 0.8]


def test_watched_and_idealized_plants_keep_the_ideal_trajectory(ed7220c):
    """--joint-limits warn and off, --collisions warn and off: the trajectory is the paper's
    plant's, bit for bit (the 1 rad step passes the shoulder's limit)."""
    def one(plant_settings):
        return run(Experiment(law="mpc", duration=2.0, plant=plant_settings)).trajectory

    ideal = simulate(Plant(ed7220c), FeedbackLinearization(ed7220c.copy(), _mpc()), Step(1.0), 2.0).trajectory
    for settings in (PlantSettings.idealized(), PlantSettings(joint_limits="warn", collisions="warn")):
        t = one(settings)
        np.testing.assert_array_equal(t.q, ideal.q)
        np.testing.assert_array_equal(t.tau, ideal.tau)
    warned = run(Experiment(law="mpc", duration=2.0, plant=PlantSettings(joint_limits="warn")))
    js = warned.metrics["joint_limits"]["joints"]["shoulder"]
    assert js["worst_excess_rad"] > 0.4  # the shoulder passes +35 deg by about 0.47 rad
    assert js["first_time_s"] == pytest.approx(0.4, abs=0.01)


def _mpc():
    from armlaws.ctrl.mpc import MPC

    return MPC()


def test_the_papers_step_reports_the_stop_and_the_first_contact(tmp_path, capsys):
    out = tmp_path / "mpc"
    assert main(["simulate", "--law", "mpc", "--out", str(out)]) == 0
    m = strict_json.loads((out / "metrics.json").read_text())
    first = m["joint_limits"]["first_event"]
    assert first["joint"] == "shoulder" and first["side"] == "upper"
    traj = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    shoulder = traj[:, header.index("q_shoulder")]
    assert shoulder.max() <= m["joint_limits"]["joints"]["shoulder"]["upper_rad"]
    contact = m["collisions"]["first_contact"]
    assert contact["links"] == ["base_link", "gripper"] and 0.3 < contact["time_s"] < 0.4
    err = capsys.readouterr().err.splitlines()
    assert any(line.startswith("armlaws simulate: shoulder reached its upper limit") for line in err)
    assert any(line.startswith("armlaws simulate: first contact at t=") for line in err)


def test_a_start_outside_the_limits_is_refused_in_one_line(tmp_path, capsys):
    """Panda's joint 4 range is [-3.07, -0.07] rad: q = 0 is outside it (the default start is the
    SRDF's 'default' configuration, inside)."""
    assert main(["simulate", "--robot", "panda", "--q0", "0", "--duration", "0.1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == ("armlaws simulate: error: the start configuration puts panda_joint4 at 0 rad, outside its "
                       "range [-3.072, -0.0698] rad (joint limits enforced; set q0, or joint_limits warn or off)")
    assert main(["simulate", "--robot", "panda", "--amplitude", "0.05", "--duration", "0.1", "--out",
                 str(tmp_path / "ok")]) == 0
    m = strict_json.loads((tmp_path / "ok" / "metrics.json").read_text())
    assert m["start"]["source"] == "the SRDF reference configuration 'default' of panda.srdf"
    assert m["start"]["q0_rad"][3] == pytest.approx(-2.35619)


# -- collisions ------------------------------------------------------------------------


def test_a_contact_built_by_hand_is_found_and_a_free_pose_is_not(ed7220c):
    model = CollisionModel(ed7220c, np.zeros(4))
    assert model.contacts(np.zeros(4)) == []
    assert model.contacts(np.array([0.3, -0.4, 0.6, -0.2])) == []
    # shoulder down 1.5 rad: the forearm comes down through the base and the table
    down = dict(model.contacts(np.array([0.0, 1.5, 0.0, 0.0])))
    assert ("base_link", "forearm") in down and down[("base_link", "forearm")] > 0.05
    assert any("table" in pair for pair in down)
    assert model.table_z == pytest.approx(0.0)  # the base plate's bottom


def test_excluded_pairs_are_listed(ed7220c_full):
    """With the wrist roll free the estimated forearm and hand boxes overlap at q = 0."""
    model = CollisionModel(ed7220c_full, np.zeros(5))
    assert ("forearm", "hand") in model.excluded["in contact at the reference"]
    assert ("forearm", "wrist") in model.excluded["adjacent"]
    assert ("forearm", "hand") not in model.pairs


def test_first_contacts_equal_a_brute_force_check_of_every_sample(ed7220c):
    result = run(Experiment(law="mpc", duration=1.0, plant=PlantSettings(joint_limits="off")))
    recorded = {tuple(c["links"]): c["first_time_s"] for c in result.metrics["collisions"]["contacts"]}
    brute = {}
    model = CollisionModel(ed7220c, np.zeros(4))
    for t, q in zip(result.trajectory.t, result.trajectory.q, strict=True):
        for pair, _ in model.contacts(q):
            brute.setdefault(pair, float(t))
    assert recorded == brute and len(recorded) >= 3
    assert result.metrics["collisions"]["checks"] == len(result.trajectory.t)  # every logged sample (stride 1)


def test_a_mesh_meets_the_table_through_its_hull_where_and_as_deep_as_its_vertices_do():
    """UR5's links are meshes: each is checked against the table through its convex hull, which
    touches the half-space exactly when the mesh's lowest vertex is at or below the top, at that
    vertex's depth (coal's half-space against the mesh itself gave the first triangle's depth:
    1.5 mm where the deepest vertex was 7.2 mm, in a UR5 run at amplitude 1)."""
    from armlaws.sim.model.resolve import resolve

    robot = resolve("ur5").robot
    model = CollisionModel(robot, np.array([0.0, -1.57, 0.0, -1.57, 0.0, 0.0]))  # arm up: no link on the table
    assert model.excluded["in contact at the reference"] == []
    links = dict(model.link_objects())
    objects = model.geom.geometryObjects
    table_pairs = [(k, p) for k, p in enumerate(model.geom.collisionPairs) if objects[p.second].name == "table"]
    # one pair per moving link, reported as the link's pair with the table, as before the hulls
    moving = [g for g in links.values() if g.parentJoint != 0]
    assert [model.pairs[k] for k, _ in table_pairs] == [(model.model.frames[g.parentFrame].name, "table")
                                                         for g in moving]
    meshes = {objects[p.first].name: (k, p.first) for k, p in table_pairs if p.first not in links}
    assert sorted(meshes) == sorted(g.name + ":hull" for g in moving if type(g.geometry).__name__.startswith("BVH"))
    assert len(meshes) >= 5
    rng = np.random.default_rng(0)
    touched = free = 0
    for _ in range(60):
        q = rng.uniform(-np.pi, np.pi, robot.nq)
        found = dict(model.contacts(q))
        for mesh in moving:
            if mesh.name + ":hull" not in meshes:
                continue
            k, hull = meshes[mesh.name + ":hull"]
            M = model.geom_data.oMg[hull]
            lowest = float(np.min(np.asarray(mesh.geometry.vertices()) @ M.rotation[2] + M.translation[2]))
            depth = model.table_z - lowest
            if depth >= 0.0:
                touched += 1
                assert found[model.pairs[k]] == pytest.approx(depth, abs=1e-12)
            else:
                free += 1
                assert model.pairs[k] not in found
    assert touched >= 20 and free >= 20, (touched, free)


def test_a_mesh_too_flat_for_qhull_keeps_its_triangles_against_the_table():
    """qhull ends the process on a flat point set: such a mesh is not given a hull, nor one with a
    vertex that is not a number."""
    import coal

    from armlaws.sim.model.collision import hull_of

    flat = coal.BVHModelOBBRSS()
    flat.beginModel(2, 4)
    flat.addVertices(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 1e-9]]))
    flat.addTriangles(np.array([[0, 1, 2], [1, 3, 2]]))
    flat.endModel()
    assert hull_of(flat) is None
    broken = coal.BVHModelOBBRSS()
    broken.beginModel(2, 4)
    broken.addVertices(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, np.nan]]))
    broken.addTriangles(np.array([[0, 1, 2], [1, 3, 2]]))
    broken.endModel()
    assert hull_of(broken) is None  # (numpy's SVD raises on a NaN; the mesh keeps its triangles)
    assert hull_of(coal.Box(0.1, 0.2, 0.3)) is None  # not a mesh: coal's own half-space test is exact


def test_collisions_stop_ends_the_run_writes_the_log_and_exits_3(tmp_path, capsys):
    out = tmp_path / "stop"
    assert main(["simulate", "--law", "mpc", "--collisions", "stop", "--out", str(out)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("armlaws simulate: error: run stopped at t=0.3450 s: first contact: "
                              "base_link and gripper (depth")
    m = strict_json.loads((out / "metrics.json").read_text())
    assert m["stopped"].startswith("run stopped at t=0.3450 s")
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 1 + int(round(0.345 / 0.005)) + 1  # up to and including the contact sample


def test_run_stopped_carries_the_log(ed7220c):
    model = CollisionModel(ed7220c, np.zeros(4))
    plant = Plant(ed7220c, monitors=[CollisionMonitor(model, "stop")])
    with pytest.raises(RunStopped) as info:
        simulate(plant, FeedbackLinearization(ed7220c.copy(), _mpc()), Step(1.0), 2.0)
    assert info.value.time == pytest.approx(0.345) and info.value.exit_status == 3
    assert len(info.value.trajectory) == 70


# -- actuators -------------------------------------------------------------------------


def _motors(**changes):
    m = DCMotorSettings(**changes)
    return DCMotors([m] * 4, ["waist", "shoulder", "elbow", "wrist_pitch"])


def test_the_motor_envelope_against_its_closed_form():
    motors = _motors(gear_ratio=100.0, torque_constant=0.02, back_emf=0.03, resistance=2.0, voltage=12.0,
                     efficiency=0.8)
    v = np.array([0.0, 1.0, -2.0, 5.0])
    lo, hi = motors.envelope(v)
    w = 100.0 * v
    np.testing.assert_allclose(hi, 100 * 0.8 * 0.02 * (12.0 - 0.03 * w) / 2.0)
    np.testing.assert_allclose(lo, 100 * 0.8 * 0.02 * (-12.0 - 0.03 * w) / 2.0)
    # |tau| <= N eta k_t (V - k_e N |q'|) / R in the motoring quadrant
    assert hi[1] == pytest.approx(100 * 0.8 * 0.02 * (12.0 - 0.03 * 100 * 1.0) / 2.0)
    assert lo[2] == pytest.approx(-100 * 0.8 * 0.02 * (12.0 - 0.03 * 100 * 2.0) / 2.0)
    assert motors.motors[0].stall_torque() == pytest.approx(hi[0])
    limited = _motors(current_limit=1.0)
    lo, hi = limited.envelope(np.zeros(4))
    np.testing.assert_allclose(hi, 100 * 0.7 * 0.02 * 1.0)
    tau = limited.torque(0.0, np.zeros(4), np.zeros(4), np.array([5.0, -5.0, 0.5, 0.0]))
    np.testing.assert_allclose(tau, [1.4, -1.4, 0.5, 0.0])
    assert limited.first_event == (0.0, 0)


def test_the_armature_is_n2_jm_on_the_diagonal(ed7220c):
    motors = actuator("robot", ed7220c)
    plant = PlantSettings()
    from armlaws.sim.perturbations import build_plant

    built = build_plant(ed7220c, plant, actuator=motors)
    q = np.array([0.2, -0.3, 0.5, 0.1])
    M = ed7220c.mass_matrix(q)
    np.testing.assert_allclose(built.robot.mass_matrix(q), M + np.diag(motors.N**2 * motors.Jm), atol=1e-14)
    np.testing.assert_allclose(np.diag(built.robot.mass_matrix(q) - M), [0.397832, 0.397832, 0.099458, 0.0072])


@pytest.mark.parametrize("aware", [True, False])
def test_a_controller_that_knows_the_armature_restores_the_linear_joint(aware):
    """A 0.1 rad PD step on motors with a supply high enough never to bind: with the armature in
    eq. (10) every joint follows q'' + q' + q = u_c as on the ideal arm (to round-off); without,
    it does not."""
    strong = {"voltage": 1e4}
    block = {"model": "dc-motor", "joints": {j: strong for j in ("waist", "shoulder", "elbow", "wrist_pitch")}}
    common = dict(law="pd", amplitude=0.1, duration=2.0, plant=PlantSettings.idealized())
    ideal = run(Experiment(**common)).trajectory
    geared = run(Experiment(**common, actuators=block, armature_in_controller=aware))
    assert geared.metrics["actuators"]["first_event"] is None
    error = np.max(np.abs(geared.trajectory.q - ideal.q))
    if aware:
        assert error < 1e-12
    else:
        assert error > 1e-3


@pytest.mark.parametrize("block, message", [
    ({"model": "dc-motor", "joints": {"waist": {"gear_ratio": -3.0}}},
     "[actuators.joints.waist] actuator gear_ratio=-3.0 must be positive"),
    ({"model": "dc-motor", "joints": {"waist": {"voltage": 0.0}}},
     "[actuators.joints.waist] actuator voltage=0.0 must be positive [V]"),
    ({"model": "dc-motor", "joints": {"knee": {}}}, "unknown joint 'knee'; expected one of waist"),
    ({"model": "dc-motor", "joints": {"waist": {}}}, "has no table for shoulder, elbow, wrist_pitch"),
    ({"model": "servo", "joints": {}}, "actuator model='servo'; expected one of dc-motor"),
    ({"model": "dc-motor", "joints": {"waist": {"gear_ratio": "high"}}}, "gear_ratio='high' must be a number"),
])
def test_bad_actuator_blocks_are_one_line(tmp_path, capsys, block, message):
    complete = {j: {} for j in ("waist", "shoulder", "elbow", "wrist_pitch")}
    if "knee" not in block["joints"] and block["joints"] and "has no table" not in message:
        block = {**block, "joints": {**complete, **block["joints"]}}
    exp = tmp_path / "exp.toml"
    text = "duration = 0.1\n[actuators]\n" + f'model = "{block["model"]}"\n' + "".join(
        f"[actuators.joints.{j}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in t.items())
        for j, t in block["joints"].items())
    exp.write_text(text)
    assert main(["simulate", "--config", str(exp), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_q0_of_the_wrong_length_is_one_line(tmp_path, capsys):
    assert main(["simulate", "--q0", "0.1,0.2", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == ("armlaws simulate: error: q0 has 2 values; expected 1 or 4 "
                                       "(waist, shoulder, elbow, wrist_pitch) [rad]\n")


def test_q0_with_a_task_reference_is_refused():
    with pytest.raises(ConfigError, match="q0 does not apply to reference='line'"):
        Experiment(reference="line", q0=0.1)


def test_the_robot_block_describes_every_joint(ed7220c_full):
    motors = actuator("robot", ed7220c_full)
    assert motors.names == ["waist", "shoulder", "elbow", "wrist_pitch", "wrist_roll"]
    stall = [m.stall_torque() for m in motors.motors]
    np.testing.assert_allclose(stall, ed7220c_full.limits.effort, rtol=0.01)  # the rule that sized them
    assert motors.motors[1].no_load_speed() == pytest.approx(12.0 / (0.02 * 446.0))


def test_pd_on_the_default_plant_equals_pd_inside_the_limits(ed7220c):
    """A step inside every limit and away from the base: the physical arm changes nothing."""
    step = [0.3, -0.3, 0.3, 0.3]
    a = run(Experiment(law="pd", amplitude=step, duration=2.0))
    b = run(Experiment(law="pd", amplitude=step, duration=2.0, plant=PlantSettings.idealized()))
    np.testing.assert_array_equal(a.trajectory.q, b.trajectory.q)
    assert a.metrics["joint_limits"]["first_event"] is None
    assert a.metrics["collisions"]["first_contact"] is None
    assert a.events == []
