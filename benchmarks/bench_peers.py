"""armlaws against MuJoCo and Drake on the same closed loop: agreement, then speed.

The job: the ED7220C (wrist roll locked) under the paper's MPC (eq. 7-9, 11) and feedback
linearization (eq. 10), a 1 rad step on every joint from q = 0, 8 s; the MPC at 5 ms, the
plant and eq. (10) at 1 ms, each engine's own M and bias at every physics step and each
engine's semi-implicit Euler. The paper's idealized plant: no joint limits, no contacts.

- armlaws: ``armlaws.sim.loop.simulate`` on ``Plant(robot)``, its hot path compiled
  (``armlaws.sim.compiled``; the line under the versions says whether it is), and the same
  with ``ARMLAWS_COMPILED_STEP=off`` (its Python stepper).
- a bare Pinocchio loop: ``rnea``, ``aba`` and numpy updates, written as a user would.
- MuJoCo: the URDF with the locked joint fixed, 1 ms timestep, joint limits and contact off,
  a Python loop around ``mj_step1`` / ``mj_step2``: eq. (10) as ``mj_mulM(u_c - v - q) +
  qfrc_bias`` into ``qfrc_applied`` (its URDF import clamps ``ctrlrange`` otherwise).
- Drake: the same URDF, base welded, one actuator per joint with unbounded effort (the URDF
  has no transmissions), infinite joint limits (the discrete plant enforces them), a discrete
  plant at 1 ms under ``Simulator.AdvanceTo``, eq. (10) by ``InverseDynamicsController``
  (kp = kd = 1, ki = 0, desired state 0, desired acceleration u_c: exactly eq. 10), the MPC a
  discrete system fired 0.5 ms before each sample (the discrete plant updates first, so it
  then reads the state of the sample).

Agreement: M, g, V and forward dynamics at random states, and the whole closed-loop
trajectory, against Pinocchio (``armlaws.sim.model.robot.Robot``). Speed: all contenders
interleaved within every repeat, so that ratios to armlaws are computed within a repeat;
medians and min-max over repeats. Every wall time covers the same work: from a reset law to
the full log of q, v, tau and u_c (Drake's diagram is built outside its timing). Also printed:
the per-call cost of ``Robot``'s methods against raw Pinocchio, and the real-time factor of the
loop on the physical plant (joint stops enforced, collisions checked at every sample).

Run: pip install ".[peers]"; python benchmarks/bench_peers.py [--repeats 21] [--states 200]
"""

from __future__ import annotations

import argparse
import math
import os
import re
import statistics
import sys
import time
import timeit
from importlib import metadata

import numpy as np
import pinocchio as pin
from argtypes import count

from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.laws import make
from armlaws.sim import compiled
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.model.robot import Robot
from armlaws.sim.perturbations import PlantSettings, build_plant
from armlaws.sim.plant import Plant
from armlaws.sim.references.joint import Step

DURATION = 8.0  # [s]
CONTROL_PERIOD = 0.005  # [s]
PHYSICS_DT = 0.001  # [s]
MPC_LEAD = 0.0005  # [s] Drake: the MPC fires this long before each sample


def fixed_urdf(robot) -> str:
    """The URDF text with the robot's locked joints made fixed (MuJoCo and Drake read this)."""
    xml = robot.source_xml()
    for name in robot.locked:
        xml, count = re.subn(rf'(<joint\s+name="{re.escape(name)}"\s+type=")(revolute|continuous|prismatic)(")',
                             r"\1fixed\3", xml)
        if count != 1:
            raise SystemExit(f"cannot fix locked joint {name!r} in {robot.urdf_path}")
    return xml


# -- the contenders ------------------------------------------------------------------------

class Job:
    """What every contender runs: the robot, the MPC, the reference at the samples."""

    def __init__(self):
        self.robot = Robot.from_urdf()
        self.nv = self.robot.nv
        self.n = int(round(DURATION / CONTROL_PERIOD)) + 1
        self.sub = int(round(CONTROL_PERIOD / PHYSICS_DT))
        self.q0 = np.zeros(self.nv)
        self.reference = Step(1.0)
        self.t = np.arange(self.n) * CONTROL_PERIOD
        self.q_ref = self.reference.sample(self.t, self.q0)

    def law(self):
        return make("mpc", control_period=CONTROL_PERIOD)

    def logs(self):
        return tuple(np.empty((self.n, self.nv)) for _ in range(4))


def armlaws_runner(job):
    controller = FeedbackLinearization(job.robot.copy(), job.law())
    plant = Plant(job.robot)

    def run():
        return simulate(plant, controller, job.reference, DURATION, LoopSettings(), q0=job.q0).trajectory.q
    return run


def python_stepper_runner(job):
    """armlaws simulate with its Python stepper (ARMLAWS_COMPILED_STEP=off during the run)."""
    run = armlaws_runner(job)

    def off():
        before = os.environ.get(compiled.VARIABLE)
        os.environ[compiled.VARIABLE] = "off"
        try:
            return run()
        finally:
            if before is None:
                del os.environ[compiled.VARIABLE]
            else:
                os.environ[compiled.VARIABLE] = before
    return off


def physical_runner(job):
    """armlaws on the physical plant: joint stops enforced, collisions checked (warn) every sample."""
    controller = FeedbackLinearization(job.robot.copy(), job.law())
    plant = build_plant(job.robot, PlantSettings(), PHYSICS_DT, job.q0)

    def run():
        return simulate(plant, controller, job.reference, DURATION, LoopSettings(), q0=job.q0).trajectory.q
    return run


def bare_runner(job):
    """rnea, aba and numpy updates, as a user would write the loop around Pinocchio."""
    cm, pm = job.robot.copy().model, job.robot.copy().model
    cd, pd = cm.createData(), pm.createData()
    law, n, sub, dt, q_ref = job.law(), job.n, job.sub, PHYSICS_DT, job.q_ref
    rnea, aba = pin.rnea, pin.aba

    def run():
        log_q, log_v, log_tau, log_u = job.logs()
        q, v = job.q0.copy(), np.zeros(job.nv)
        law.reset(q, v)
        for k in range(n):
            log_q[k], log_v[k] = q, v
            u = law.update(k * CONTROL_PERIOD, q, v, q_ref[k])
            log_u[k] = u
            for i in range(sub):
                tau = rnea(cm, cd, q, v, u - v - q)  # eq. (10)
                if i == 0:
                    log_tau[k] = tau
                    if k == n - 1:
                        break
                v = v + dt * aba(pm, pd, q, v, tau)
                q = q + dt * v
        return log_q
    return run


def mujoco_model(job):
    import mujoco  # the peers extra

    model = mujoco.MjModel.from_xml_string(fixed_urdf(job.robot))
    model.opt.timestep = PHYSICS_DT
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER  # semi-implicit Euler
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
    model.jnt_limited[:] = 0
    names = [model.joint(i).name for i in range(model.njnt)]
    if names != job.robot.joint_names:
        raise SystemExit(f"MuJoCo's joints {names} are not armlaws' {job.robot.joint_names}")
    return model, mujoco.MjData(model)


def mujoco_runner(job):
    import mujoco  # the peers extra

    m, d = mujoco_model(job)
    law, n, sub, q_ref = job.law(), job.n, job.sub, job.q_ref
    step1, step2, mulM = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_mulM
    qpos, qvel, bias, applied = d.qpos, d.qvel, d.qfrc_bias, d.qfrc_applied
    a, Ma = np.empty(job.nv), np.empty(job.nv)
    sub_, add = np.subtract, np.add

    def run():
        log_q, log_v, log_tau, log_u = job.logs()
        mujoco.mj_resetData(m, d)
        qpos[:] = job.q0
        law.reset(job.q0, np.zeros(job.nv))
        for k in range(n):
            log_q[k], log_v[k] = qpos, qvel
            u = law.update(k * CONTROL_PERIOD, qpos.copy(), qvel.copy(), q_ref[k])
            log_u[k] = u
            for i in range(sub):
                step1(m, d)  # positions and velocities: M, bias
                sub_(u, qvel, out=a)
                sub_(a, qpos, out=a)
                mulM(m, d, Ma, a)
                add(Ma, bias, out=applied)  # eq. (10)
                if i == 0:
                    log_tau[k] = applied
                    if k == n - 1:
                        break
                step2(m, d)  # acceleration, semi-implicit Euler
        return log_q
    return run


def drake_plant(job, time_step):
    from pydrake.multibody.parsing import Parser  # the peers extra
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(time_step)
    Parser(plant).AddModelsFromString(fixed_urdf(job.robot), "urdf")
    root = job.robot.model.frames[1].name  # the URDF's root link
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(root))
    for name in job.robot.joint_names:
        joint = plant.GetJointByName(name)
        joint.set_position_limits([-np.inf], [np.inf])
        joint.set_velocity_limits([-np.inf], [np.inf])
        plant.AddJointActuator(f"{name}_actuator", joint, np.inf)
    plant.Finalize()
    return plant


def drake_runner(job):
    from pydrake.systems.analysis import Simulator  # the peers extra
    from pydrake.systems.controllers import InverseDynamicsController
    from pydrake.systems.framework import DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import ConstantVectorSource

    nv, law, q_ref = job.nv, job.law(), job.q_ref

    class MPCSystem(LeafSystem):
        """u_c as discrete state, updated by the law 0.5 ms before each sample."""

        def __init__(self, u0):
            super().__init__()
            self.k, self.log = 0, None
            self.x = self.DeclareVectorInputPort("x", 2 * nv)
            state = self.DeclareDiscreteState(u0)
            self.DeclarePeriodicDiscreteUpdateEvent(CONTROL_PERIOD, CONTROL_PERIOD - MPC_LEAD, self.fire)
            self.DeclareStateOutputPort("u_c", state)

        def fire(self, context, discrete_state):
            self.k += 1
            x = self.x.Eval(context)
            q, v = x[:nv].copy(), x[nv:].copy()
            self.log[self.k] = q
            discrete_state.set_value(law.update(self.k * CONTROL_PERIOD, q, v, q_ref[self.k]))

    def build():
        law.reset(job.q0, np.zeros(nv))
        builder = DiagramBuilder()
        plant = builder.AddSystem(drake_plant(job, PHYSICS_DT))
        control = builder.AddSystem(InverseDynamicsController(drake_plant(job, 0.0), np.ones(nv), np.zeros(nv),
                                                              np.ones(nv), True))
        mpc = builder.AddSystem(MPCSystem(law.update(0.0, job.q0, np.zeros(nv), q_ref[0])))
        mpc.log = np.empty((job.n, nv))
        mpc.log[0] = job.q0
        desired = builder.AddSystem(ConstantVectorSource(np.zeros(2 * nv)))  # eq. (10): kp q_d = kd v_d = 0
        builder.Connect(plant.get_state_output_port(), control.get_input_port_estimated_state())
        builder.Connect(desired.get_output_port(), control.get_input_port_desired_state())
        builder.Connect(mpc.get_output_port(), control.get_input_port_desired_acceleration())
        builder.Connect(control.get_output_port_control(), plant.get_actuation_input_port())
        builder.Connect(plant.get_state_output_port(), mpc.x)
        context_plant = plant  # the plant's initial state: q0, at rest
        simulator = Simulator(builder.Build())
        context_plant.SetPositions(context_plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), job.q0)
        simulator.Initialize()
        return simulator, mpc

    def run(prepared):
        simulator, mpc = prepared
        simulator.AdvanceTo(DURATION)
        return mpc.log
    run.prepare = build
    return run


# -- agreement -----------------------------------------------------------------------------

def agreement(job, states: int, drake: bool = True):
    """Max |peer - Pinocchio| of M, g, V and forward dynamics at random states (Drake's if ``drake``)."""
    import mujoco  # the peers extra

    robot, rng = job.robot, np.random.default_rng(0)
    m, d = mujoco_model(job)
    plant = drake_plant(job, 0.0) if drake else None
    context = plant.CreateDefaultContext() if drake else None
    M = np.empty((job.nv, job.nv))
    worst = {peer: dict.fromkeys(("M", "g", "V", "a"), 0.0 if drake or peer == "MuJoCo" else math.nan)
             for peer in ("MuJoCo", "Drake")}
    scale = dict.fromkeys(("M", "g", "V", "a"), 0.0)
    lim = robot.limits
    for _ in range(states):
        q = rng.uniform(lim.lower, lim.upper)
        v, tau = rng.uniform(-3.0, 3.0, job.nv), rng.uniform(-1.0, 1.0, job.nv) * lim.effort
        ours = {"M": robot.mass_matrix(q), "g": robot.gravity(q), "V": robot.coriolis(q, v),
                "a": robot.forward_dynamics(q, v, tau)}
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, 0.0, 0.0
        mujoco.mj_forward(m, d)
        g_mj = d.qfrc_bias.copy()
        d.qvel[:], d.qfrc_applied[:] = v, tau
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        peers = {"MuJoCo": {"M": M, "g": g_mj, "V": d.qfrc_bias - g_mj, "a": d.qacc}}
        if not drake:
            for key, x in peers["MuJoCo"].items():
                worst["MuJoCo"][key] = max(worst["MuJoCo"][key], float(np.max(np.abs(x - ours[key]))))
            for key, x in ours.items():
                scale[key] = max(scale[key], float(np.max(np.abs(x))))
            continue
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        plant.get_actuation_input_port().FixValue(context, tau)
        peers["Drake"] = {"M": plant.CalcMassMatrix(context), "g": -plant.CalcGravityGeneralizedForces(context),
                          "V": plant.CalcBiasTerm(context),
                          "a": plant.EvalTimeDerivatives(context).get_vector().CopyToVector()[job.nv:]}
        for peer, values in peers.items():
            for key, x in values.items():
                worst[peer][key] = max(worst[peer][key], float(np.max(np.abs(x - ours[key]))))
        for key, x in ours.items():
            scale[key] = max(scale[key], float(np.max(np.abs(x))))
    return worst, scale


# -- timing --------------------------------------------------------------------------------

def per_call(job):
    """us per call of Robot's dynamics against the raw Pinocchio call on the same data."""
    robot, rng = job.robot, np.random.default_rng(1)
    q, v, tau = rng.uniform(-1.0, 1.0, (3, job.nv))
    model, data = robot.model, robot.model.createData()
    M = pin.crba(model, data, q)
    rows = [
        ("M(q), CRBA", lambda: robot.mass_matrix(q), lambda: pin.crba(model, data, q)),
        ("V(q, v)", lambda: robot.coriolis(q, v), lambda: pin.nonLinearEffects(model, data, q, v)),
        ("g(q)", lambda: robot.gravity(q), lambda: pin.computeGeneralizedGravity(model, data, q)),
        ("inverse dynamics, RNEA", lambda: robot.inverse_dynamics(q, v, tau), lambda: pin.rnea(model, data, q, v, tau)),
        ("forward dynamics, ABA", lambda: robot.forward_dynamics(q, v, tau), lambda: pin.aba(model, data, q, v, tau)),
    ]

    def us(fn):
        return min(timeit.repeat(fn, number=20_000, repeat=7)) / 20_000 * 1e6

    out = [(name, us(wrapped), us(raw)) for name, wrapped, raw in rows]
    return out, us(M.copy)


GOAL_VS_MUJOCO = 0.50  # [1] armlaws' 8 s loop at most this share of MuJoCo's Python loop's wall time
GOAL_PHYSICAL = 1.3  # [1] the physical plant's loop at most this many times the idealized one's


def cell(x: float) -> str:
    """A difference for the agreement table: "not run" for NaN (Drake not installed)."""
    return "not run" if math.isnan(x) else f"{x:.1e}"


def verdict(ratio: float, goal: float) -> str:
    """"met" or by how much ``ratio`` misses the ``goal`` (both wall-time ratios: lower is better)."""
    return "met" if ratio <= goal else f"not met, by {ratio - goal:.2f}"


def interleaved(contenders: dict, repeats: int) -> dict:
    """Wall time [s] of every contender in every repeat, contenders in turn within a repeat."""
    walls = {name: [] for name in contenders}
    for _ in range(repeats):
        for name, run in contenders.items():
            prepared = run.prepare() if hasattr(run, "prepare") else None
            start = time.perf_counter()
            run(prepared) if prepared is not None else run()
            walls[name].append(time.perf_counter() - start)
    return walls


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} CPUs"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=count(1, 1000), default=21, help="interleaved repeats (default 21)")
    parser.add_argument("--states", type=count(1, 100_000), default=200,
                        help="random states for the agreement (default 200)")
    args = parser.parse_args(argv)
    try:
        import mujoco
    except ImportError as exc:
        print(f"bench_peers needs the peers extra ({exc.name} is missing): pip install '.[peers]'")
        return 0
    try:
        import pydrake  # noqa: F401
    except ImportError:
        drake = None
        print("Drake is not installed (the peers extra has it): its columns are not run")
    else:
        drake = metadata.version("drake")

    job = Job()
    print(f"ED7220C (nv={job.nv}), 8 s MPC step, 5 ms control / 1 ms physics; Pinocchio {pin.__version__}, "
          f"MuJoCo {mujoco.__version__}, Drake {drake or 'not installed'}, numpy {np.__version__}")
    print(f"armlaws' hot path: {compiled.status()}")
    print(f"before: {load()}\n")

    worst, scale = agreement(job, args.states, drake is not None)
    runners = {"armlaws simulate": armlaws_runner(job),
               "armlaws simulate, Python stepper": python_stepper_runner(job),
               "bare Pinocchio loop": bare_runner(job),
               "MuJoCo, Python loop around mj_step1/mj_step2": mujoco_runner(job)}
    if drake is not None:
        runners["Drake, Simulator + InverseDynamicsController"] = drake_runner(job)
    trajectories = {name: (run(run.prepare()) if hasattr(run, "prepare") else run()) for name, run in runners.items()}
    q_ours = trajectories["armlaws simulate"]
    print(f"Agreement with Pinocchio: max |peer - armlaws| at {args.states} random states, and over the "
          "closed-loop run\n")
    print("| quantity | largest value | MuJoCo | Drake |\n|---|---|---|---|")
    names = {"M": "M(q) [kg m^2]", "g": "g(q) [N m]", "V": "V(q, v) [N m]", "a": "forward dynamics [rad/s^2]"}
    for key, label in names.items():
        print(f"| {label} | {scale[key]:.3g} | {cell(worst['MuJoCo'][key])} | {cell(worst['Drake'][key])} |")
    gaps = {name: float(np.max(np.abs(q - q_ours))) for name, q in trajectories.items()}
    print(f"| q over the 8 s loop [rad] | {np.max(np.abs(q_ours)):.3g} | "
          f"{cell(gaps['MuJoCo, Python loop around mj_step1/mj_step2'])} | "
          f"{cell(gaps.get('Drake, Simulator + InverseDynamicsController', math.nan))} |")
    print(f"\n(armlaws' Python stepper: {gaps['armlaws simulate, Python stepper']:.1e} rad; "
          f"the bare Pinocchio loop: {gaps['bare Pinocchio loop']:.1e} rad)\n")

    walls = interleaved(runners, args.repeats)
    ours = walls["armlaws simulate"]
    mj = walls["MuJoCo, Python loop around mj_step1/mj_step2"]
    print(f"Speed: {args.repeats} interleaved repeats; ratios within each repeat, medians (min-max)\n")
    print("| 8 s loop | wall [ms] | wall / armlaws | wall / MuJoCo |\n|---|---|---|---|")
    for name, w in walls.items():
        r_ours = [a / b for a, b in zip(w, ours, strict=True)]
        r_mj = [a / b for a, b in zip(w, mj, strict=True)]
        print(f"| {name} | {statistics.median(w) * 1e3:.1f} ({min(w) * 1e3:.1f}-{max(w) * 1e3:.1f}) | "
              f"{statistics.median(r_ours):.2f} ({min(r_ours):.2f}-{max(r_ours):.2f}) | "
              f"{statistics.median(r_mj):.2f} ({min(r_mj):.2f}-{max(r_mj):.2f}) |")
    ratio = statistics.median(a / b for a, b in zip(ours, mj, strict=True))
    gap = gaps["armlaws simulate, Python stepper"]
    print(f"\narmlaws / MuJoCo: {ratio:.2f} (goal at most {GOAL_VS_MUJOCO:.2f}: {verdict(ratio, GOAL_VS_MUJOCO)}); "
          f"the Python stepper equal to it to {gap:.1f} rad (goal 0.0 rad: {'met' if gap == 0.0 else 'not met'})")

    # the physical plant beside the idealized loop, interleaved: the ratio within each repeat
    physical = interleaved({"idealized": armlaws_runner(job), "physical": physical_runner(job)},
                           max(3, args.repeats // 3))
    wall = statistics.median(physical["physical"])
    over = statistics.median(a / b for a, b in zip(physical["physical"], physical["idealized"], strict=True))
    print(f"armlaws on the physical plant (joint stops enforced, collisions checked every 5 ms): "
          f"{wall * 1e3:.1f} ms, {DURATION / wall:.0f}x real time, {over:.2f}x the idealized loop "
          f"(goal at most {GOAL_PHYSICAL:.1f}x: {verdict(over, GOAL_PHYSICAL)})")

    rows, copy_us = per_call(job)
    print("\n| Robot method | per call [us] | raw Pinocchio [us] | ratio |\n|---|---|---|---|")
    for name, wrapped, raw in rows:
        print(f"| {name} | {wrapped:.2f} | {raw:.2f} | {wrapped / raw:.2f} |")
    print(f"\nM is returned full and symmetric as a new array: Pinocchio's binding mirrors the upper "
          f"triangle and copies data.M out; a copy of a {job.nv} x {job.nv} matrix costs {copy_us:.2f} us. "
          "V is one call (the non-linear effects of a gravity-free copy of the model); the raw "
          "column is the non-linear effects with gravity.")
    print(f"\nafter: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
