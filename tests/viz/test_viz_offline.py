"""The 3D view without a browser: geometry, frames, animation, HTML size, import isolation."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from helpers import modules

from armlaws.core.errors import ConfigError
from armlaws.lab.experiment import Experiment, run
from armlaws.viz.replay import frame_samples


@pytest.fixture(scope="module")
def pd_8s():
    """The CLI's default run: PD, 1 rad step on every joint, 8 s."""
    return run(Experiment(law="pd", reference="step", duration=8.0))


def _recorded_view(robot, ghost=True):
    from armlaws.viz.recorder import SceneRecorder
    from armlaws.viz.viewer import ArmView, import_meshcat

    meshcat = import_meshcat()

    recorder = SceneRecorder()
    return recorder, ArmView(robot, meshcat.Visualizer(window=recorder), ghost=ghost)


# -- importing -----------------------------------------------------------


def test_importing_every_module_loads_no_meshcat_nor_matplotlib():
    """Optional parts stay optional at import time: every module of every layer, the CLI's too."""
    # module names from the repository's files: pkgutil.walk_packages sees nothing through an
    # editable install's finder, which made this test pass vacuously there
    names = [m for m in modules() if not m.endswith("__main__")]
    assert len(names) > 50
    code = (
        "import importlib, sys\n"
        f"for name in {names!r}:\n"
        "    importlib.import_module(name)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('meshcat', 'matplotlib'))\n"
        "print(' '.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == []


# -- visual geometry -----------------------------------------------------


def test_visual_model_equals_the_reduced_full_geometry(ed7220c, rng):
    """Geometry built on the reduced model = full geometry reduced by buildReducedModel."""
    from armlaws.viz.visual_model import visual_model

    ours = visual_model(ed7220c)
    path = str(ed7220c.urdf_path)
    full, _, full_visual = pin.buildModelsFromUrdf(path)
    locked = [full.getJointId(j) for j in ed7220c.locked]
    model, (reduced,) = pin.buildReducedModel(full, [full_visual], locked, ed7220c.q_full)
    assert model.nq == ed7220c.nq == 4 and full.nq == 5
    assert ours.ngeoms == reduced.ngeoms == open(path).read().count("<visual")
    assert [g.name for g in ours.geometryObjects] == [g.name for g in reduced.geometryObjects]
    data = ed7220c.model.createData()
    for _ in range(5):
        q = rng.uniform(ed7220c.limits.lower, ed7220c.limits.upper)
        pin.forwardKinematics(ed7220c.model, data, q)
        a, b = ours.createData(), reduced.createData()
        pin.updateGeometryPlacements(ed7220c.model, data, ours, a)
        pin.updateGeometryPlacements(ed7220c.model, data, reduced, b)
        for ma, mb in zip(a.oMg, b.oMg, strict=True):
            np.testing.assert_allclose(ma.homogeneous, mb.homogeneous, atol=1e-12)


def test_mesh_robot_resolves_every_dae_with_example_robot_data_dirs():
    """UR5's visuals are Collada files under example-robot-data's cmeel share folder."""
    from armlaws.sim.model.robot import Robot
    from armlaws.viz.visual_model import example_robot_data_dir, example_robot_urdf, visual_model

    urdf = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    assert example_robot_data_dir().name == "share"
    robot = Robot.from_urdf(urdf, locked=(), package_dirs=(str(example_robot_data_dir()),))
    geoms = visual_model(robot).geometryObjects
    assert len(geoms) == 7
    for g in geoms:
        assert g.meshPath.endswith(".dae")
        assert open(g.meshPath).read(200).lstrip().startswith("<?xml")
    recorder, view = _recorded_view(robot, ghost=False)
    kinds = {p: recorder._objects[tuple(p.strip("/").split("/"))] for p in view.geometry_nodes()}
    assert len(kinds) == 7 and all(b"_meshfile_object" in v and b"dae" in v for v in kinds.values())


# -- frames and replay ---------------------------------------------------


def test_frame_samples_of_a_log_of_one_sample():
    """A run that diverged at its first step logged one sample: one frame, no IndexError."""
    assert frame_samples(np.array([0.0])).tolist() == [0]
    assert frame_samples(np.array([])).tolist() == []


def test_frame_samples_are_the_nearest_logged_samples():
    t = np.arange(1601) * 0.005  # 8 s at the paper's 5 ms
    idx = frame_samples(t, 30.0)
    assert len(idx) == 241 and idx[0] == 0 and idx[-1] == 1600
    assert np.all(np.diff(idx) > 0)
    ticks = np.arange(241) / 30.0
    assert np.max(np.abs(t[idx] - ticks)) <= 0.0025 + 1e-12  # half a control period
    with pytest.raises(ConfigError, match="fps=0"):
        frame_samples(t, 0)


def test_replay_paces_to_the_speed_and_ends_at_the_last_sample(ed7220c, pd_8s):
    from armlaws.viz.replay import replay

    traj = pd_8s.trajectory.truncated(401)  # 2 s
    recorder, view = _recorded_view(ed7220c)
    now = [0.0]
    frames = replay(view, traj, speed=2.0, clock=lambda: now[0],
                    sleep=lambda s: now.__setitem__(0, now[0] + s))
    assert frames == 61
    assert now[0] == pytest.approx(1.0, abs=1e-9)  # 2 s of run at twice real time
    # the last transform sent for each link is its placement at the final sample
    import umsgpack

    for node, pose in view.placements(traj.q[-1]).items():
        sent = umsgpack.unpackb(recorder._transforms[tuple(node.strip("/").split("/"))])
        np.testing.assert_allclose(np.array(sent["matrix"]).reshape(4, 4).T, pose, atol=1e-6)
    with pytest.raises(ConfigError, match="speed"):
        replay(view, traj, speed=0.0)


def test_live_controller_is_transparent_and_draws_at_the_frame_rate(ed7220c):
    from armlaws.ctrl.computed_torque import FeedbackLinearization
    from armlaws.ctrl.laws import make
    from armlaws.sim.loop import simulate
    from armlaws.sim.references.joint import Step
    from armlaws.viz.live import LiveController

    def controller():
        return FeedbackLinearization(ed7220c.copy(), make("pd", control_period=0.005))

    plain = simulate(ed7220c, controller(), Step(0.5), 1.0).trajectory
    _, view = _recorded_view(ed7220c)
    now = [0.0]
    live = LiveController(controller(), view, fps=30.0, speed=1.0, clock=lambda: now[0],
                          sleep=lambda s: now.__setitem__(0, now[0] + s))
    seen = simulate(ed7220c, live, Step(0.5), 1.0).trajectory
    np.testing.assert_array_equal(seen.q, plain.q)
    np.testing.assert_array_equal(seen.tau, plain.tau)
    assert live.frames == 31  # t = 0, 1/30, ..., 1 s
    assert now[0] == pytest.approx(1.0, abs=0.005)  # paced to real time (within one sample)


# -- the animation and the HTML file --------------------------------------


def test_animation_keys_the_run_and_drops_only_repeated_keys(ed7220c, pd_8s):
    from armlaws.viz.animation import run_animation

    traj = pd_8s.trajectory
    _, view = _recorded_view(ed7220c)
    anim = run_animation(view, traj, fps=30.0)
    clips = {c.lower(): clip for c, clip in anim.clips.items()}
    idx = frame_samples(traj.t, 30.0)
    frames = traj.t[idx] * 30.0
    poses = [view.placements(q) for q in traj.q[idx]]
    for node in view.geometry_nodes():
        track = clips[node].tracks["position"]
        assert track.frames[0] == 0.0 and track.frames[-1] / 30.0 == pytest.approx(8.0)
        # linear interpolation between the kept keys restores every frame
        kept = np.array(track.values)
        restored = np.column_stack([np.interp(frames, track.frames, kept[:, i]) for i in range(3)])
        np.testing.assert_allclose(restored, [p[node][:3, 3] for p in poses], rtol=0, atol=2e-9)
    forearm = "/meshcat/arm/visuals/forearm_0"
    moving = clips[forearm].tracks["position"].frames
    assert len(idx) == 241 and 100 < len(moving) < 241  # settled within 1e-9 m before 8 s
    # the base never moves, the ghost holds the step from t = 0: first and last keys only
    fixed = [view.geometry_nodes()[0]] + view.geometry_nodes(ghost=True)
    for node in fixed:
        assert len(clips[node].tracks["position"].frames) == 2
        assert len(clips[node].tracks["quaternion"].frames) == 2
    trail = [p for p in clips if "/tool_path/" in p]
    assert len(trail) == 40  # 8 s in 0.2 s segments
    reveal = sorted(clips[p].tracks["visible"].frames[-1] / 30.0 for p in trail)
    assert reveal[0] == pytest.approx(0.2) and reveal[-1] == pytest.approx(8.0)


def test_html_replay_of_8_s_is_under_2_mb_and_self_contained(ed7220c, pd_8s, tmp_path):
    from armlaws.viz.html_export import export_html

    path = export_html(ed7220c, pd_8s.trajectory, tmp_path / "run.html", caption="ED7220C, pd")
    text = path.read_text()
    size = path.stat().st_size
    assert size < 2_000_000, f"{size / 1e6:.2f} MB"
    assert "http://" not in text.split("<script>", 1)[0]  # nothing fetched before the viewer
    assert "armlawsCommands" in text and "MeshCat.Viewer" in text
    assert "ED7220C, pd" in text


def test_recorder_keeps_the_latest_state_per_path():
    from armlaws.viz.recorder import SceneRecorder
    from armlaws.viz.viewer import import_meshcat

    meshcat = import_meshcat()
    mg = meshcat.geometry

    rec = SceneRecorder()
    vis = meshcat.Visualizer(window=rec)
    vis["a/b"].set_object(mg.Box([1, 1, 1]))
    vis["a/b"].set_property("visible", False)
    vis["a/b"].set_property("visible", True)
    vis["a/c"].set_object(mg.Sphere(0.1))
    assert rec.paths() == ["/meshcat/a/b", "/meshcat/a/c"]
    assert len(rec.packed_commands()) == 3  # two objects, one (latest) property
    vis["a/b"].delete()
    assert rec.paths() == ["/meshcat/a/c"] and len(rec.packed_commands()) == 1


@pytest.mark.parametrize("kwargs, match", [
    ({"ghost_rgba": (1, 0, 0)}, "ghost_rgba"),
    ({"ghost_rgba": (1, 0, 0, 2)}, "ghost_rgba"),
    ({"camera_target": (0, 0)}, "camera_target"),
    ({"background": "black"}, "background"),
])
def test_view_settings_reject_bad_values(kwargs, match):
    from armlaws.viz.viewer import ViewSettings

    with pytest.raises(ConfigError, match=match):
        ViewSettings(**kwargs)


# -- Table III bar chart ---------------------------------------------------


def test_table3_bar_chart_draws_the_given_numbers(tmp_path):
    from armlaws.viz.bars import table3_bar_chart, table3_figure

    rows = [  # the paper's Table III and made-up "ours"
        {"parameter": "rise time", "unit": "s", "paper_hinf": 4.305, "ours_hinf": 4.1,
         "paper_mpc": 0.77, "ours_mpc": 0.8},
        {"parameter": "overshoot", "unit": "%", "paper_hinf": 1.9, "ours_hinf": None,
         "paper_mpc": 4.5, "ours_mpc": 4.0},
    ]
    fig = table3_figure(rows)
    heights = [[p.get_height() for p in ax.patches] for ax in fig.axes]
    assert heights == [[4.305, 4.1, 0.77, 0.8], [1.9, 0.0, 4.5, 4.0]]
    assert "n/a" in [t.get_text() for t in fig.axes[1].texts]
    path = table3_bar_chart(rows, tmp_path / "t3.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ConfigError, match="not a number"):
        table3_figure([{"parameter": "x", "paper_hinf": "fast"}])


def test_table3_bands_draw_hinf_above_and_the_mpc_readings_below(tmp_path):
    from armlaws.viz.bars import mpc_reading_series, table3_figure

    rows = [{"parameter": "rise time", "unit": "s", "paper_hinf": 4.305, "ours_hinf": 4.2, "paper_mpc": 0.77,
             "ours_mpc": 0.65, "ours_mpc_b": 0.71, "ours_mpc_c": None}]
    bands = mpc_reading_series([("ours_mpc", "(1) a", "(1)"), ("ours_mpc_b", "(2) b", "(2)"),
                                ("ours_mpc_c", "(3) c", "(3)")])
    fig = table3_figure(rows, bands=bands)
    heights = [[p.get_height() for p in ax.patches] for ax in fig.axes]
    assert heights == [[4.305, 4.2], [0.77, 0.65, 0.71, 0.0]]  # each band on its own scale
    assert [t.get_text() for t in fig.axes[1].get_xticklabels()] == ["MPC\npaper", "(1)", "(2)", "(3)"]
    assert len(fig.legends[0].get_texts()) == 6
