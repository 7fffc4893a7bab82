"""armlaws (Pinocchio) against the Robotics Toolbox for Python, side by side in one run.

1. The ED7220C in both: ours from urdf/ed7220c.urdf; the Toolbox's built here
   from the paper's modified-DH Table I (``DHRobot`` of ``RevoluteMDH`` links,
   lengths from urdf/ed7220c.toml) with the URDF's inertial parameters, read
   from the URDF XML and merged per moving body by this script's own code
   (the URDF's link frames are the MDH frames; the Toolbox's ``r`` is the
   centre of mass in the link frame and ``I`` the inertia about it). M, V
   (``coriolis(q, qd) @ qd``), g and forward dynamics must agree to 1e-8 at
   random states: an independent check of the URDF and of our dynamics.
2. Per-call times of M, V, g and forward dynamics in both.
3. The same 8 s computed-torque closed loop in both (PD auxiliary law, 5 ms
   control, 1 ms semi-implicit physics, eq. (10) evaluated at every physics
   step): real-time factors and their ratio, from one run.
4. Cost of one 5 ms control step against the number of joints (ED7220C 4 and
   5, UR5 6, Panda 7, a 12-joint chain), and MPC design and per-step cost
   against Np and Nc.

The script prints the tables and writes them to benchmarks/results_rtb.md.
The Toolbox is a benchmark-only dependency::

    pip install ".[bench]"            # roboticstoolbox-python
    python benchmarks/bench_rtb.py    # [--quick] [--out FILE]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np
from argtypes import count, output_file

from armlaws.core.io.atomic import write_text

HERE = Path(__file__).resolve().parent
TOLERANCE = 1e-8  # agreement of M, V, g, forward dynamics [SI units]
DURATION = 8.0  # [s] closed loop
CONTROL_PERIOD = 0.005  # [s]
PHYSICS_DT = 0.001  # [s]


# -- the Toolbox's ED7220C -------------------------------------------------------


def _rpy(r, p, y):
    """URDF rpy: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _origin(el):
    """(R, p) of an <origin> element (identity when absent)."""
    if el is None:
        return np.eye(3), np.zeros(3)
    xyz = [float(x) for x in el.get("xyz", "0 0 0").split()]
    rpy = [float(x) for x in el.get("rpy", "0 0 0").split()]
    return _rpy(*rpy), np.array(xyz)


def merged_inertials(urdf_path, kept):
    """Mass [kg], centre of mass [m] and inertia about it [kg m^2] of each moving body.

    A body is the child link of a kept joint plus every link attached to it by
    fixed or locked joints (held at 0), expressed in that child link's frame.
    Read from the URDF XML, with no Pinocchio: the cross-check's other half.
    """
    from lxml import etree

    root = etree.parse(str(urdf_path)).getroot()
    inertial = {}
    for link in root.findall("link"):
        el = link.find("inertial")
        if el is None:
            continue
        R, c = _origin(el.find("origin"))
        i = el.find("inertia")
        a = {k: float(i.get(k, 0.0)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        I_local = np.array([[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]],
                            [a["ixz"], a["iyz"], a["izz"]]])
        inertial[link.get("name")] = (float(el.find("mass").get("value")), c, R @ I_local @ R.T)
    joints = {j.find("child").get("link"): j for j in root.findall("joint")}
    bodies = []
    for name in kept:
        joint = next(j for j in joints.values() if j.get("name") == name)
        body_link = joint.find("child").get("link")
        parts = []  # (mass, com in body frame, inertia about com in body frame)
        stack = [(body_link, np.eye(3), np.zeros(3))]
        while stack:
            link, R, p = stack.pop()
            if link in inertial:
                m, c, I_c = inertial[link]
                parts.append((m, R @ c + p, R @ I_c @ R.T))
            for child, j in joints.items():
                if j.find("parent").get("link") == link and j.get("name") not in kept:
                    Rj, pj = _origin(j.find("origin"))
                    stack.append((child, R @ Rj, R @ pj + p))
        m = sum(x[0] for x in parts)
        com = sum(x[0] * x[1] for x in parts) / m
        inertia = np.zeros((3, 3))
        for mi, ci, Ii in parts:
            d = ci - com
            inertia += Ii + mi * (d @ d * np.eye(3) - np.outer(d, d))
        bodies.append((m, com, inertia))
    return bodies


def rtb_ed7220c(n_joints: int = 4):
    """The Toolbox's ED7220C: MDH links from Table I (urdf/ed7220c.toml), URDF inertials."""
    import roboticstoolbox as rtb
    import tomllib

    from armlaws import urdf as bundled

    spec = tomllib.loads(bundled.parameters("ed7220c").read_text())
    lengths = spec["lengths"]
    rows = spec["joints"][:n_joints]
    bodies = merged_inertials(bundled.bundled("ed7220c"), [r["name"] for r in rows])
    links = []
    for row, (m, com, inertia) in zip(rows, bodies, strict=True):
        length = {k: lengths[v] if isinstance(v, str) else float(v)
                  for k, v in (("a", row["a"]), ("d", row["d"]))}
        links.append(rtb.RevoluteMDH(
            a=length["a"], alpha=np.radians(row["alpha"]), d=length["d"], m=m, r=com, I=inertia,
            qlim=np.radians([row["lower"], row["upper"]]), name=row["name"],
        ))
    return rtb.DHRobot(links, name=f"ED7220C-{n_joints}")


# -- measurements --------------------------------------------------------------------


def per_call_us(fn, repeats: int, budget: float = 0.2) -> float:
    """Median over repeats of one call's time [us], about ``budget`` s per repeat."""
    t0 = time.perf_counter()
    fn()
    one = max(time.perf_counter() - t0, 1e-7)
    number = max(1, int(budget / one))
    return statistics.median(t / number * 1e6 for t in timeit.repeat(fn, number=number,
                                                                    repeat=repeats))


def agreement(ours, theirs, rng, n_states=50):
    """Largest |difference| of M, V, g and forward dynamics over random states."""
    lo, hi = ours.limits.lower, ours.limits.upper
    worst = dict.fromkeys(("M", "V", "g", "qdd"), 0.0)
    for _ in range(n_states):
        q = rng.uniform(lo, hi)
        v = rng.uniform(-2.0, 2.0, ours.nv)
        tau = rng.uniform(-5.0, 5.0, ours.nv)
        pairs = {
            "M": (ours.mass_matrix(q), theirs.inertia(q)),
            "V": (ours.coriolis(q, v), theirs.coriolis(q, v) @ v),
            "g": (ours.gravity(q), theirs.gravload(q)),
            "qdd": (ours.forward_dynamics(q, v, tau), theirs.accel(q, v, tau)),
        }
        for k, (a, b) in pairs.items():
            worst[k] = max(worst[k], float(np.max(np.abs(np.asarray(a) - np.asarray(b)))))
    return worst


def closed_loop(inverse_dynamics, forward_dynamics, nv, duration=DURATION):
    """The computed-torque loop written once for both libraries.

    PD auxiliary law at the control period, held; eq. (10)
    ``tau = ID(q, v, u_c - v - q)`` and a semi-implicit step at every physics
    step. Returns (final q, wall time [s]).
    """
    from armlaws.ctrl.laws import make

    law = make("pd", control_period=CONTROL_PERIOD)
    q, v = np.zeros(nv), np.zeros(nv)
    q_ref = np.full(nv, 1.0)  # [rad] step, as the paper's Table III
    law.reset(q, v)
    sub = round(CONTROL_PERIOD / PHYSICS_DT)
    n = round(duration / CONTROL_PERIOD)
    start = time.perf_counter()
    for k in range(n):
        u = law.update(k * CONTROL_PERIOD, q, v, q_ref)
        for _ in range(sub):
            tau = inverse_dynamics(q, v, u - v - q)
            v = v + PHYSICS_DT * forward_dynamics(q, v, tau)
            q = q + PHYSICS_DT * v
    return q, time.perf_counter() - start


def framework_loop(robot, law="pd", duration=DURATION, **params):
    """Our real closed loop, ``armlaws.sim.loop.simulate`` (with logging): wall time [s]."""
    from armlaws.ctrl import FeedbackLinearization
    from armlaws.ctrl.laws import make
    from armlaws.sim.loop import LoopSettings, simulate
    from armlaws.sim.references.joint import Step

    controller = FeedbackLinearization(robot.copy(), make(law, control_period=CONTROL_PERIOD,
                                                          **params))
    run = simulate(robot, controller, Step(1.0), duration,
                   LoopSettings(control_period=CONTROL_PERIOD, physics_dt=PHYSICS_DT), plant="paper")
    return run.wall_time, run.trajectory.q[-1]


def long_chain_urdf(n: int, folder: Path) -> Path:
    """A spatial serial chain of n revolute joints (axes alternate z, y), 0.1 m, 1 kg links."""
    links, joints = ['<link name="base"/>'], []
    for i in range(n):
        links.append(f'<link name="l{i}"><inertial><origin xyz="0.05 0 0"/><mass value="1"/>'
                     '<inertia ixx="0.001" iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/>'
                     '</inertial></link>')
        parent = "base" if i == 0 else f"l{i - 1}"
        axis = "0 0 1" if i % 2 == 0 else "0 1 0"
        joints.append(f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
                      f'<child link="l{i}"/><origin xyz="{0.1 if i else 0} 0 0"/>'
                      f'<axis xyz="{axis}"/><limit lower="-3" upper="3" effort="50" '
                      'velocity="3"/></joint>')
    path = folder / f"chain{n}.urdf"
    path.write_text(f'<robot name="chain{n}">{"".join(links)}{"".join(joints)}</robot>')
    return path


# -- the report -------------------------------------------------------------------


def table(header, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=count(1, 1000), default=5, help="repeats per figure (default 5)")
    parser.add_argument("--quick", action="store_true",
                        help="2 s loops and fewer repeats (a smoke run, not the reported figures)")
    parser.add_argument("--out", type=output_file("--out"), default=str(HERE / "results_rtb.md"),
                        help="markdown output")
    args = parser.parse_args(argv)
    try:
        import roboticstoolbox as rtb
    except ImportError:
        print("bench_rtb needs the Robotics Toolbox: pip install '.[bench]' "
              "(roboticstoolbox-python), then rerun this script", file=sys.stderr)
        return 2
    import pinocchio as pin

    from armlaws.ctrl.mpc import MPC, MPCSettings, design
    from armlaws.sim.model.resolve import resolve

    duration = 2.0 if args.quick else DURATION
    repeats = 2 if args.quick else args.repeats
    rng = np.random.default_rng(0)
    out = [f"# armlaws vs the Robotics Toolbox\n\nPinocchio {pin.__version__}, "
           f"roboticstoolbox-python {rtb.__version__}, numpy {np.__version__}, "
           f"Python {sys.version.split()[0]}; medians of {repeats} repeats, one run of "
           "`python benchmarks/bench_rtb.py`.\n"]

    def emit(text):
        print(text + "\n", flush=True)
        out.append(text + "\n")

    # 1-2: agreement and per-call times on the ED7220C, 4 and 5 joints
    ours = {4: resolve(None).robot, 5: resolve(None, lock=()).robot}
    theirs = {n: rtb_ed7220c(n) for n in (4, 5)}
    rows = []
    for n in (4, 5):
        worst = agreement(ours[n], theirs[n], rng)
        rows.append([f"ED7220C, {n} joints"] + [f"{worst[k]:.1e}" for k in ("M", "V", "g", "qdd")]
                    + ["yes" if max(worst.values()) <= TOLERANCE else "**no**"])
    emit("## Agreement at 50 random states (max abs difference, SI units)\n\n"
         + table(["model", "M", "V = C(q, qd) qd", "g", "forward dynamics", f"<= {TOLERANCE:g}"],
                 rows))

    robot, model = ours[4], theirs[4]
    q, v, tau = rng.uniform(-1, 1, (3, 4))
    calls = [
        ("M(q)", lambda: robot.mass_matrix(q), lambda: model.inertia(q)),
        ("V(q, qd)", lambda: robot.coriolis(q, v), lambda: model.coriolis(q, v) @ v),
        ("g(q)", lambda: robot.gravity(q), lambda: model.gravload(q)),
        ("inverse dynamics (RNEA)", lambda: robot.inverse_dynamics(q, v, tau),
         lambda: model.rne(q, v, tau)),
        ("forward dynamics", lambda: robot.forward_dynamics(q, v, tau),
         lambda: model.accel(q, v, tau)),
    ]
    rows = []
    for name, a, b in calls:
        ta, tb = per_call_us(a, repeats), per_call_us(b, repeats)
        rows.append([name, f"{ta:.2f}", f"{tb:.1f}", f"{tb / ta:.0f}x"])
    emit("## Per call, ED7220C 4 joints [us]\n\n"
         + table(["quantity", "armlaws (Pinocchio)", "Robotics Toolbox", "ratio"], rows))

    # 3: the same closed loop
    pm, pdata = robot.model, robot.model.createData()

    def pin_id(q, v, a):
        return pin.rnea(pm, pdata, q, v, a)

    def pin_fd(q, v, t):
        return pin.aba(pm, pdata, q, v, t)

    walls = {"framework": [], "same loop, Pinocchio": [], "same loop, Toolbox": []}
    finals = {}
    for _ in range(repeats):
        w, finals["framework"] = framework_loop(robot, duration=duration)
        walls["framework"].append(w)
        finals["same loop, Pinocchio"], w = closed_loop(pin_id, pin_fd, 4, duration)
        walls["same loop, Pinocchio"].append(w)
    for _ in range(max(1, repeats // 2)):
        finals["same loop, Toolbox"], w = closed_loop(model.rne, model.accel, 4, duration)
        walls["same loop, Toolbox"].append(w)
    wall = {k: statistics.median(v) for k, v in walls.items()}
    rtf = {k: duration / w for k, w in wall.items()}
    gap = float(np.max(np.abs(finals["same loop, Toolbox"] - finals["same loop, Pinocchio"])))
    rows = [[k, f"{wall[k] * 1e3:.0f}", f"{rtf[k]:.1f}x",
             f"{rtf[k] / rtf['same loop, Toolbox']:.0f}x"] for k in walls]
    ratio = rtf["framework"] / rtf["same loop, Toolbox"]
    emit(f"## {duration:g} s computed-torque loop, ED7220C 4 joints (PD, 5 ms control, 1 ms "
         "semi-implicit physics, eq. (10) at every physics step)\n\n"
         + table(["loop", "wall [ms]", "real-time factor", "vs Toolbox"], rows)
         + f"\n\nRatio armlaws / Toolbox: **{ratio:.0f}x** (target >= 20x: "
         f"{'met' if ratio >= 20 else 'NOT met'}). Final joint angles of the two same-code loops "
         f"differ by {gap:.1e} rad.")

    # 4a: step cost against the number of joints
    with tempfile.TemporaryDirectory() as tmp:
        arms = [("ED7220C", None, None, theirs[4]), ("ED7220C (wrist roll free)", None, (),
                                                      theirs[5]),
                ("UR5", "ur5", None, rtb.models.DH.UR5()),
                ("Panda", "panda", None, rtb.models.DH.Panda()),
                ("12-joint chain", str(long_chain_urdf(12, Path(tmp))), None, None)]
        rows = []
        for label, spec, lock, rtb_model in arms:
            arm = resolve(spec, lock=lock).robot
            n_steps = round(duration / CONTROL_PERIOD)
            cells = [label, str(arm.nv)]
            for law in ("pd", "mpc", "hinf"):
                w = statistics.median(framework_loop(arm, law, duration)[0]
                                      for _ in range(repeats))
                cells.append(f"{w / n_steps * 1e6:.0f}")
            if rtb_model is None:
                cells.append("-")
            else:
                x = np.full(rtb_model.n, 0.3)  # [rad], [rad/s], [N m]
                try:
                    rtb_model.accel(x, x, x)
                except np.linalg.LinAlgError:  # the DH UR5 has massless wrist inertias
                    cells.append("singular M (no forward dynamics)")
                else:
                    step = per_call_us(lambda m=rtb_model, x=x: (m.rne(x, x, x),
                                                                 m.accel(x, x, x)), repeats)
                    cells.append(f"{step * round(CONTROL_PERIOD / PHYSICS_DT):.0f}")
            rows.append(cells)
    emit("## One 5 ms control step against the number of joints [us]\n\n"
         "armlaws: the whole `armlaws.sim.loop.simulate` step (law, 5 physics steps of RNEA + ABA, "
         "logging), per law. Toolbox: its 5 x (rne + accel) alone, without law or loop "
         "(UR5 and Panda from `roboticstoolbox.models.DH`).\n\n"
         + table(["arm", "joints", "PD", "MPC", "H-inf", "Toolbox dynamics only"], rows))

    # 4b: MPC design and step cost against Np and Nc
    rows = []
    for n_p in (50, 100, 200, 400):
        for n_c in (5, 10, 20, 40):
            if n_c > n_p:
                continue
            settings = MPCSettings(n_p=n_p, n_c=n_c)
            try:
                design(settings)
            except Exception as exc:  # an unstable design is a finding, not a crash
                rows.append([n_p, n_c, "-", "-", "-", type(exc).__name__])
                continue
            t_design = per_call_us(lambda s=settings: design(s), repeats, budget=0.1)
            law = MPC(settings)
            law.reset(np.zeros(4), np.zeros(4))
            target = np.ones(4)
            t_update = per_call_us(lambda law=law, t=target: law.update(0.0, q, v, t), repeats)
            w = statistics.median(framework_loop(robot, "mpc", duration, n_p=n_p, n_c=n_c)[0]
                                  for _ in range(repeats))
            rows.append([n_p, n_c, f"{t_design / 1e3:.2f}", f"{t_update:.1f}",
                         f"{w / round(duration / CONTROL_PERIOD) * 1e6:.0f}", "stable"])
    emit(f"## Unconstrained MPC against Np and Nc, ED7220C 4 joints (r_w = {MPCSettings().r_w})\n\n"
         "Design: eq. (9) gains, once. Update: one control step of the law (4 joints). "
         "Loop step: the whole 5 ms step of the closed loop.\n\n"
         + table(["Np", "Nc", "design [ms]", "update [us]", "loop step [us]", "design"], rows))

    write_text(args.out, "\n".join(out))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
