"""A run that resolves contacts in the 3D view: the jaws move, the objects sit at their logged
poses and the contact forces are arrows of ``FORCE_SCALE`` metres per newton
(``armlaws.viz.contact_view``), in the live replay and in the animation (the HTML file).

Checked against the log, not the clock: the pick-place run's first 1.6 s (the jaws close on the
block at 1.15 s); at every frame the fingers' inner faces are the logged opening apart, the
block's node is at its logged pose, the block's arrow is its logged contact force (m g up
before the grasp: 4.9 mm long) and each jaw's arrow its motor force, pointing at the block
(10 N a jaw: 10 cm) once it grips.
"""

from __future__ import annotations

import base64

import numpy as np
import pinocchio as pin
import pytest

from armlaws.lab.cli import main
from armlaws.lab.experiment import Experiment, run
from armlaws.viz.replay import frame_samples

FPS = 30.0  # [1/s]
FINGER = 0.008  # [m] each finger's thickness across the jaws (urdf/ed7220c.toml [gripper.jaws])


@pytest.fixture(scope="module")
def pick():
    return run(Experiment(law="mpc", reference="pick-place", duration=1.6, plant={"collisions": "resolve"}))


def _scene(result, objects=True):
    from armlaws.viz import contact_view
    from armlaws.viz.animation import run_animation
    from armlaws.viz.recorder import SceneRecorder
    from armlaws.viz.viewer import ArmView, import_meshcat

    meshcat = import_meshcat()
    recorder = SceneRecorder()
    robot, trajectory = contact_view.drawn(result.robot, result.trajectory)
    view = ArmView(robot, meshcat.Visualizer(window=recorder))
    overlay = contact_view.overlay(view, trajectory, result.objects if objects else None)
    animation = run_animation(view, trajectory, FPS, overlay=overlay)
    return recorder, view, trajectory, overlay, {c.lower(): clip for c, clip in animation.clips.items()}


def _at_frames(clip, prop, frames):
    """A track's values at ``frames``, by the linear interpolation the browser does."""
    track = clip.tracks[prop]
    values = np.array(track.values, dtype=float)
    return np.column_stack([np.interp(frames, track.frames, values[:, i]) for i in range(values.shape[1])])


def test_the_jaws_move_in_the_replay_at_the_logged_opening(pick):
    from armlaws.viz import contact_view

    _, view, traj, _, clips = _scene(pick)
    assert traj.joint_names[-2:] == ["jaw_left", "jaw_right"] and view.robot.nq == 6
    idx = frame_samples(traj.t, FPS)
    frames = traj.t[idx] * FPS
    left = _at_frames(clips["/meshcat/arm/visuals/left_jaw_0"], "position", frames)
    right = _at_frames(clips["/meshcat/arm/visuals/right_jaw_0"], "position", frames)
    opening = traj.contact[contact_view.OPENING][idx]
    np.testing.assert_allclose(np.linalg.norm(left - right, axis=1) - FINGER, opening, rtol=0, atol=1e-9)
    assert opening[0] == pytest.approx(0.050, abs=1e-6) and opening[-1] == pytest.approx(0.030, abs=1e-4)


def test_the_block_and_its_force_are_drawn_from_the_log(pick):
    from armlaws.viz import contact_view

    recorder, _, traj, overlay, clips = _scene(pick)
    assert {"/meshcat/contact/objects/block/shape", "/meshcat/contact/forces/block",
            "/meshcat/contact/forces/jaw_left", "/meshcat/contact/forces/jaw_right"} <= set(recorder.paths())
    idx = frame_samples(traj.t, FPS)
    frames = traj.t[idx] * FPS
    c = traj.contact
    logged = np.column_stack([c[f"contact_block_{k}_m"] for k in "xyz"])[idx]
    # the animation drops keys that repeat within 1e-9 (armlaws.viz.animation): restored to 2e-9
    np.testing.assert_allclose(_at_frames(clips["/meshcat/contact/objects/block"], "position", frames), logged,
                               rtol=0, atol=2e-9)
    force = np.column_stack([c[f"contact_block_f{a}_n"] for a in "xyz"])[idx]
    lengths = _at_frames(clips["/meshcat/contact/forces/block"], "scale", frames)[:, 1]
    np.testing.assert_allclose(lengths, np.maximum(contact_view.FORCE_SCALE * np.linalg.norm(force, axis=1), 1e-6),
                               rtol=0, atol=2e-9)
    # at rest before the grasp: the table carries m g, an arrow 4.9 mm long pointing up from its centre
    M, length = overlay.arrows(idx[5], traj.q[idx[5]])["block"]
    assert length == pytest.approx(contact_view.FORCE_SCALE * 0.05 * 9.81, rel=1e-3)
    np.testing.assert_allclose(M[:3, 1], [0.0, 0.0, 1.0], atol=1e-6)  # the arrow's axis
    np.testing.assert_allclose(M[:3, 3] - 0.5 * length * M[:3, 1], logged[5], atol=1e-12)  # from the centre


def test_the_grip_shows_as_two_arrows_into_the_block(pick):
    from armlaws.viz import contact_view

    _, _, traj, overlay, _ = _scene(pick)
    k = len(traj.t) - 1  # 0.45 s after the jaws closed on the block
    arrows = overlay.arrows(k, traj.q[k])
    centre = np.array([traj.contact[f"contact_block_{a}_m"][k] for a in "xyz"])
    for name, column in zip(("jaw_left", "jaw_right"), contact_view.JAW_FORCES, strict=True):
        M, length = arrows[name]
        force = traj.contact[column][k]
        assert force == pytest.approx(-10.0, abs=1.0)  # [N] 20 mm commanded on the 30 mm block
        assert length == pytest.approx(contact_view.FORCE_SCALE * abs(force), rel=1e-12)
        start = M[:3, 3] - 0.5 * length * M[:3, 1]
        inward = centre - start
        inward[2] = 0.0
        assert M[:3, 1] @ inward / np.linalg.norm(inward) > 0.99  # it points at the block, across the jaws


def test_without_the_runs_objects_an_object_is_a_marker(pick):
    recorder, *_ = _scene(pick, objects=False)
    assert "/meshcat/contact/objects/block/shape" in recorder.paths()


def test_a_run_without_contacts_draws_no_overlay(ed7220c):
    from armlaws.viz import contact_view

    result = run(Experiment(law="pd", reference="step", duration=0.2))
    robot, traj = contact_view.drawn(result.robot, result.trajectory)
    assert robot is result.robot and traj is result.trajectory and result.objects == ()
    recorder, _, _, overlay, _ = _scene(result)
    assert overlay is None and not [p for p in recorder.paths() if "/contact" in p]


def test_view_replay_of_a_pick_place_log_writes_the_jaws_and_arrows(pick, tmp_path, capsys):
    import umsgpack

    log = pick.trajectory.to_csv(tmp_path / "trajectory.csv")
    html = tmp_path / "replay.html"
    assert main(["view", "--replay", str(log), "--html", str(html)]) == 0, capsys.readouterr().err
    text = html.read_text()
    assert "orange arrows: contact forces, 0.01 m per N" in text  # the scale, stated in the caption
    packed = text.split("var armlawsCommands = [", 1)[1].split("];", 1)[0]
    paths = {umsgpack.unpackb(base64.b64decode(c.strip().strip('"'))).get("path", "")
             for c in packed.split(",") if c.strip()}
    assert {"/meshcat/arm/visuals/left_jaw_0", "/meshcat/contact/forces/jaw_left",
            "/meshcat/contact/objects/block/shape"} <= paths


def test_a_cylinder_stands_on_its_axis_in_the_view():
    from armlaws.sim.contact.objects import Cylinder
    from armlaws.viz import contact_view
    from armlaws.viz.viewer import import_meshcat

    mg = import_meshcat().geometry
    shape, fixed = contact_view.ContactOverlay._shape(mg, Cylinder(radius=0.02, height=0.05))
    np.testing.assert_allclose(fixed[:3, :3] @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-15)  # meshcat's y: our z
    assert (shape.height, shape.radiusTop) == (0.05, 0.02)
    assert np.allclose(pin.utils.rotate("x", np.pi / 2), fixed[:3, :3])


_SCALE = """(p) => viewer.scene_tree.find(p.split("/").filter(x => x)).object.scale.toArray()"""


def test_the_html_file_moves_the_jaws_and_scales_the_arrows_in_chromium(pick, tmp_path):
    """In headless Chromium, paused at t: the fingers where the log puts them, each arrow as long
    as its logged force times FORCE_SCALE (skipped without chromium, as test_viz_browser.py)."""
    from armlaws.viz import browser as web
    from armlaws.viz import contact_view
    from armlaws.viz.html_export import export_html

    if web.find_chromium() is None:
        pytest.skip("no chromium on PATH; install Debian's chromium (.ci/run does) to run browser checks")
    _, view, traj, overlay, _ = _scene(pick)
    path = export_html(pick.robot, pick.trajectory, tmp_path / "pick.html", objects=pick.objects)
    jaws = ["/meshcat/arm/visuals/left_jaw_0", "/meshcat/arm/visuals/right_jaw_0"]
    arrows = ["/meshcat/contact/forces/block", "/meshcat/contact/forces/jaw_left", "/meshcat/contact/forces/jaw_right"]
    with web.Browser() as browser:
        page = browser.open(str(path), 800, 600)
        page.wait_for_function("() => window.armlawsReady === true", timeout=30_000)
        web.wait_for_meshes(page, [*jaws, *arrows, "/meshcat/contact/objects/block/shape"])
        idx = frame_samples(traj.t, FPS)
        for t in (0.5, 1.6):  # open (50 mm), then closed on the block
            web.seek(page, t)
            k = idx[int(round(t * FPS))]
            pose = view.placements(traj.q[k])
            for node in jaws:
                np.testing.assert_allclose(web.node_pose(page, node)[0], pose[node][:3, 3], atol=1e-5)
            lengths = {name: length for name, (_, length) in overlay.arrows(k, traj.q[k]).items()}
            for node in arrows:
                scale = page.evaluate(_SCALE, node)
                assert scale[1] == pytest.approx(lengths[node.rsplit("/", 1)[1]], rel=1e-5, abs=1e-8)
        assert lengths["jaw_left"] == pytest.approx(contact_view.FORCE_SCALE * 10.0, rel=0.1)  # a 10 N grip
        assert page.errors == []
        page.close()


def test_the_arm_pressing_on_the_table_shows_the_tables_force_at_its_centre_of_pressure(ed7220c):
    """The arm pressing under FL + PD (test_contact_arm.py's run): its arrow is the logged force
    (1.84 N up there) from the logged centre of pressure, on the top (z = the table's height)."""
    q0 = np.array([0.0, 0.358, 0.4, -0.6])  # [rad] the gripper 2.3 mm over the table
    result = run(Experiment(law="pd", reference="step", amplitude=[0.0, 0.1, 0.0, 0.0], q0=q0.tolist(),
                            duration=1.0, plant={"collisions": "resolve"}))
    _, _, traj, overlay, clips = _scene(result)
    c = traj.contact
    k = len(traj.t) - 1
    force = np.array([c[f"contact_arm_table_f{a}_n"][k] for a in "xyz"])
    point = np.array([c[f"contact_arm_table_{a}_m"][k] for a in "xyz"])
    assert force[2] > 1.0  # it presses [N]
    M, length = overlay.arrows(k, traj.q[k])["arm_table"]
    assert length == pytest.approx(0.01 * np.linalg.norm(force), rel=1e-12)
    np.testing.assert_allclose(M[:3, 3] - 0.5 * length * M[:3, 1], point, atol=1e-12)
    np.testing.assert_allclose(M[:3, 1], force / np.linalg.norm(force), atol=1e-12)
    assert abs(point[2] - result.metrics["collisions"]["table_z_m"]) < 1e-12  # on the top
    assert abs(point[0] - 0.38) < 0.01  # under the gripper, at x = 0.37 to 0.39 m at rest
    assert "/meshcat/contact/forces/arm_table" in clips
