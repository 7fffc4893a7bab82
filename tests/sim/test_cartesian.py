"""Task-space references: timing laws, paths, IK conversion, feedforward and MPC preview."""

from __future__ import annotations

import numpy as np
import pytest

from armlaws.core.errors import ConfigError, Unreachable
from armlaws.core.io import strict_json
from armlaws.ctrl.feedforward import Feedforward, with_reference
from armlaws.ctrl.laws import LAWS
from armlaws.ctrl.laws import make as make_law
from armlaws.ctrl.mpc import MPC, MPCSettings
from armlaws.ctrl.mpc_preview import MPCPreview
from armlaws.lab.experiment import Experiment, run, task_description
from armlaws.sim.references import paths
from armlaws.sim.references import tasks as C
from armlaws.sim.references.joint import Sine, Step

T = 0.005  # [s] the paper's control period


@pytest.fixture(scope="module")
def line_ref(ed7220c):
    return C.make("line", ed7220c)


@pytest.fixture(scope="module")
def circle_ref(ed7220c):
    return C.make("circle", ed7220c)


@pytest.mark.parametrize("timing", [paths.Timing("quintic"), paths.Timing("trapezoid", 0.3)])
def test_timing_laws_rest_to_rest_and_consistent(timing):
    t = np.linspace(0.0, 2.0, 4001)
    s, sd, sdd = timing.profile(t, 2.0)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0) and sd[0] == 0.0 and sd[-1] == 0.0
    h = t[1] - t[0]
    assert np.allclose(np.gradient(s, h)[1:-1], sd[1:-1], atol=2e-3)
    assert np.max(np.abs(np.diff(sd))) < 2e-3  # velocity continuous
    peak = 1.875 / 2.0 if timing.kind == "quintic" else 1.0 / ((1 - 0.3) * 2.0)
    assert sd.max() == pytest.approx(peak, rel=1e-4)


def test_line_and_circle_geometry():
    line = paths.line((0.3, -0.1, 0.2), (0.3, 0.1, 0.2), 2.0)
    p, v, _ = line.evaluate(np.linspace(0, 2, 201))
    assert np.allclose(p[:, [0, 2]], [0.3, 0.2]) and p[0, 1] == pytest.approx(-0.1)
    assert p[-1, 1] == pytest.approx(0.1)
    assert np.allclose(np.cross(v, [0, 1, 0]), 0)  # moves along the line only
    circle = paths.circle((0.3, 0.0, 0.2), 0.1, (0, 0, 1), 4.0)
    p, v, a = circle.evaluate(np.linspace(0, 4, 801))
    assert np.allclose(np.linalg.norm(p - (0.3, 0.0, 0.2), axis=1), 0.1, atol=1e-15)
    assert np.allclose(p[:, 2], 0.2) and np.allclose(p[0], p[-1])
    assert np.allclose(np.sum(v * (p - (0.3, 0.0, 0.2)), axis=1), 0, atol=1e-15)  # tangent


def test_joint_references_reach_the_path_with_consistent_derivatives(ed7220c, line_ref, circle_ref):
    for ref in (line_ref, circle_ref):
        for k in range(0, len(ref.times), 50):  # FK of q_ref is the path
            assert np.allclose(ed7220c.frame_placement(ref.q[k])[:3, 3], ref.tool_positions(ref.times[k]),
                               atol=1e-12)
        fd_v = (ref.q[2:] - ref.q[:-2]) / (2 * T)
        fd_a = (ref.qd[2:] - ref.qd[:-2]) / (2 * T)
        scale_v, scale_a = np.abs(ref.qd).max(), np.abs(ref.qdd).max()
        assert np.max(np.abs(fd_v - ref.qd[1:-1])) < 1e-3 * scale_v  # O(T^2) central differences
        assert np.max(np.abs(fd_a - ref.qdd[1:-1])) < 1e-2 * scale_a


def test_joint_velocities_finite_and_continuous(ed7220c):
    for name in ("line", "circle", "waypoints"):
        ref = C.make(name, ed7220c)
        assert np.all(np.isfinite(ref.qd)) and np.all(np.isfinite(ref.qdd))
        jumps = np.abs(np.diff(ref.qd, axis=0))
        # continuous: each step changes q' by at most what the largest q'' allows (plus 10 %)
        assert np.all(jumps <= 1.1 * np.abs(ref.qdd).max(axis=0) * T + 1e-12)
        assert np.allclose(ref.qd[0], 0) and np.allclose(ref.qd[-1], 0)  # rest to rest
    ref = C.make("waypoints", ed7220c)
    rest = ref.path.segments[1].t0 - 0.1  # inside the dwell after the first move
    _, qd, qdd = ref.sample_derivatives([rest], None)
    assert np.allclose(qd, 0) and np.allclose(qdd, 0)


def test_sampling_off_the_grid_and_beyond_the_end(line_ref):
    q, qd, _ = line_ref.sample_derivatives([0.0125, 1.0, 5.0], None)
    assert np.allclose(q[1], line_ref.q[200]) and np.allclose(q[2], line_ref.q[-1])
    assert np.allclose(qd[2], 0)
    mid = 0.5 * (line_ref.q[2] + line_ref.q[3])
    assert np.allclose(q[0], mid, atol=1e-5)  # solved directly, between its neighbours


def test_numeric_conversion_matches_the_analytic_one(ed7220c_full):
    """Same arm, both solvers. The analytic task holds the joint roll theta5, the numeric one
    the tool's world orientation: with the tool pointing down that is theta5 = theta1 + const."""
    analytic = C.make("circle", ed7220c_full)
    numeric = C.make("circle", ed7220c_full, {"solver": "numeric", "q_seed": list(analytic.q_start)})
    assert np.allclose(numeric.q[:, :4], analytic.q[:, :4], atol=1e-6)
    assert np.allclose(numeric.qd[:, :4], analytic.qd[:, :4], atol=1e-6)
    assert np.allclose(numeric.qdd[:, :4], analytic.qdd[:, :4], atol=1e-5)
    assert np.allclose(numeric.q[:, 4], analytic.q[:, 0] - analytic.q[0, 0], atol=1e-6)
    assert np.allclose(numeric.qd[:, 4], analytic.qd[:, 0], atol=1e-6)


def test_task_references_on_another_arm():
    from armlaws.sim.model.resolve import resolve

    ur5 = resolve("ur5").robot
    q_seed = [0.0, -1.2, 1.5, -1.9, -1.57, 0.0]
    from armlaws.sim.kinematics.tool import tool_frame

    frame = tool_frame(ur5)
    p0 = ur5.frame_placement(np.array(q_seed), frame)[:3, 3]
    task = {"q_seed": q_seed, "line": {"start": list(p0), "end": list(p0 + (0.0, 0.2, 0.0))}}
    ref = C.make("line", ur5, task)
    for k in (0, len(ref.times) // 2, len(ref.times) - 1):
        T_k = ur5.frame_placement(ref.q[k], frame)
        assert np.allclose(T_k[:3, 3], ref.tool_positions(ref.times[k]), atol=1e-9)
        assert np.allclose(T_k[:3, :3], ur5.frame_placement(np.array(q_seed), frame)[:3, :3], atol=1e-9)
    assert np.all(np.isfinite(ref.qd))


def test_unreachable_paths_and_bad_task_files(ed7220c, tmp_path):
    with pytest.raises(Unreachable, match="line path at t=.*exceeds l2 \\+ l3"):
        C.make("line", ed7220c, {"line": {"start": [0.3, 0, 0.2], "end": [0.7, 0, 0.2]},
                                 "check_velocity": False})
    with pytest.raises(ConfigError, match="above its limit"):
        C.make("line", ed7220c, {"line": {"duration": 0.05}})
    with pytest.raises(ConfigError, match="unknown key 'task.speed'"):
        C.make("line", ed7220c, {"speed": 1.0})
    with pytest.raises(ConfigError, match="unknown key 'task.circle.centre'"):
        C.make("circle", ed7220c, {"circle": {"centre": [0, 0, 0]}})
    with pytest.raises(ConfigError, match="timing='cubic'"):
        C.make("line", ed7220c, {"timing": "cubic"})
    with pytest.raises(ConfigError, match="describes reference='circle'"):
        C.make("line", ed7220c, {"reference": "circle"})
    f = tmp_path / "exp.toml"  # an experiment file (armlaws.lab.experiment_file) carrying the task
    f.write_text('law = "mpc"\nreference = "line"\n[task]\npitch_deg = 10.0\n'
                 '[task.line]\nstart = [0.3, -0.05, 0.2]\nend = [0.3, 0.05, 0.2]\n')
    ref = C.make("line", ed7220c, task_description(f))
    assert ref.settings.pitch == pytest.approx(np.radians(10.0))
    assert ref.path.start == pytest.approx([0.3, -0.05, 0.2])


def test_joint_quintic_reference():
    ref = C.make("quintic", None, {"quintic": {"displacement": [0.5, -0.2, 0.1, 0.0], "move_time": 1.0}})
    q0 = np.array([0.1, 0.0, 0.0, 0.3])
    t = np.array([0.0, 0.5, 1.0, 2.0])
    q, qd, qdd = ref.sample_derivatives(t, q0)
    assert np.allclose(q[0], q0) and np.allclose(q[-1], q0 + [0.5, -0.2, 0.1, 0.0])
    assert np.allclose(q[1], q0 + 0.5 * np.array([0.5, -0.2, 0.1, 0.0]))
    assert np.allclose(qd[1], 1.875 * np.array([0.5, -0.2, 0.1, 0.0])) and np.allclose(qd[[0, 3]], 0)
    assert np.allclose(ref.sample(t, q0), q)


def test_feedforward_pd_is_kp_e_plus_kd_edot():
    """The wrapped PD acts on the error and its derivative, plus r'' + r' + r."""
    ref = Sine(amplitude=0.3, frequency=0.5)
    law = Feedforward(make_law("pd"), ref, T, offset=0.0)
    q0 = np.zeros(2)
    law.reset(q0, q0)
    t, q, v = 0.4, np.array([0.05, -0.1]), np.array([0.2, 0.1])
    r, rd, rdd = (x[0] for x in ref.sample_derivatives([t], q0))
    expected = rdd + rd + r + 24.0 * (r - q) + 7.0 * (rd - v)
    assert np.allclose(law.update(t, q, v, r), expected, atol=1e-12)


@pytest.mark.parametrize("s", [MPCSettings(), MPCSettings(form="positional", r_w=0.003, beyond_nc="zero")],
                         ids=["incremental", "positional"])
def test_preview_mpc_equals_the_papers_mpc_for_a_constant_reference(s):
    preview = MPCPreview(s, Step(amplitude=1.0))
    assert preview.L.sum() == pytest.approx(preview.design.K_y, rel=1e-12)
    plain = MPC(s)
    q0 = np.zeros(3)
    preview.reset(q0, q0)
    plain.reset(q0, q0)
    rng = np.random.default_rng(0)
    for k in range(20):
        q, v = rng.normal(size=3), rng.normal(size=3)
        assert np.allclose(preview.update(k * T, q, v, np.ones(3)), plain.update(k * T, q, v, np.ones(3)))


def test_option_errors(line_ref):
    with pytest.raises(ConfigError, match="law 'pd' has none"):
        with_reference(make_law("pd"), line_ref, T, preview=True)
    with pytest.raises(ConfigError, match="alternatives"):
        with_reference(make_law("mpc"), line_ref, T, feedforward=True, preview=True)
    if "mpc-qp" in LAWS:
        with pytest.raises(ConfigError, match="needs the true state"):
            run(Experiment(law="mpc-qp", reference="line", duration=0.1, feedforward=True))


LAWS_TRACKED = [law for law in ("pd", "mpc", "mpc-qp", "hinf") if law in LAWS]
# Tool RMS error [mm] without feedforward over the motion, as measured (README): the
# paper's laws see only r(k) and lag a moving reference; the bound is 20 % above.
LAG_RMS_MM = {("line", "pd"): 37.3, ("line", "mpc"): 39.8, ("line", "mpc-qp"): 39.8,
              ("line", "hinf"): 115.2, ("circle", "pd"): 56.3, ("circle", "mpc"): 63.5,
              ("circle", "mpc-qp"): 63.5, ("circle", "hinf"): 114.6}


@pytest.mark.parametrize("path, duration", [("line", 2.0), ("circle", 4.0)])
@pytest.mark.parametrize("law", LAWS_TRACKED)
def test_every_law_tracks_the_line_and_the_circle(law, path, duration):
    plain = run(Experiment(law=law, reference=path, duration=duration))
    assert plain.error is None
    tool = plain.metrics["tool"]
    assert tool["rms_error_mm"] < 1.2 * LAG_RMS_MM[(path, law)]
    # the arm starts at rest on the path (q_start)
    assert np.linalg.norm(plain.tool_path["actual"][0] - plain.tool_path["reference"][0]) < 1e-9
    if law == "mpc-qp":
        return  # feedforward refused (test_option_errors)
    ff = run(Experiment(law=law, reference=path, duration=duration, feedforward=True))
    assert ff.error is None
    assert ff.metrics["tool"]["rms_error_mm"] < 1.0
    assert ff.metrics["tool"]["rms_error_mm"] < 0.01 * tool["rms_error_mm"]
    if law == "mpc":
        preview = run(Experiment(law=law, reference=path, duration=duration, preview=True))
        assert preview.metrics["tool"]["rms_error_mm"] < 0.2 * tool["rms_error_mm"]


def test_cli_writes_tool_metrics_and_panel(tmp_path):
    from armlaws.lab.cli import main

    out = tmp_path / "out"
    assert main(["simulate", "--law", "mpc", "--reference", "circle", "--duration", "4",
                 "--feedforward", "--out", str(out)]) == 0
    metrics = strict_json.loads((out / "metrics.json").read_text())
    assert metrics["tool"]["rms_error_mm"] < 1.0 and metrics["feedforward"] is True
    assert (out / "response.png").stat().st_size > 0
    assert main(["simulate", "--law", "pd", "--reference", "line", "--preview", "--out", str(out)]) == 2


def test_pick_and_place_example_file(tmp_path):
    from pathlib import Path

    from armlaws.lab.cli import main

    example = Path(__file__).resolve().parents[2] / "examples" / "task_pick_place.toml"
    assert main(["simulate", "--config", str(example), "--out", str(tmp_path)]) == 0
    metrics = strict_json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["reference"] == "waypoints" and metrics["law"] == "mpc"
    assert metrics["tool"]["rms_error_mm"] < 1.0
