"""The arm is drawn in a real browser: headless Chromium on a live server and on the HTML file.

Skipped only where no Chromium is installed (``.ci/run`` installs Debian's
``chromium``). Drawing is checked by what the page renders: every visual link
has its mesh in the page's scene tree, the nodes sit where Pinocchio places
them, and hiding the arm changes the pixels of its region of the screenshot.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from armlaws.lab.experiment import Experiment, run
from armlaws.viz import browser as web
from armlaws.viz.replay import frame_samples

pytestmark = pytest.mark.skipif(
    web.find_chromium() is None,
    reason="no chromium on PATH; install Debian's chromium (.ci/run does) to run browser checks")

WIDTH, HEIGHT = 800, 600


@pytest.fixture(scope="module")
def chromium():
    with web.Browser() as b:
        yield b


@pytest.fixture(scope="module")
def pd_3s():
    return run(Experiment(law="pd", reference="step", duration=3.0))


def _quaternion_xyzw(rotation) -> np.ndarray:
    import pinocchio as pin

    return pin.Quaternion(rotation).coeffs()  # x, y, z, w, as three.js


def _assert_pose(page, node, pose, atol):
    position, quaternion = web.node_pose(page, node)
    np.testing.assert_allclose(position, pose[:3, 3], atol=atol)
    q_ref = _quaternion_xyzw(pose[:3, :3])
    assert min(np.abs(np.array(quaternion) - q_ref).max(),
               np.abs(np.array(quaternion) + q_ref).max()) < atol


def _assert_drawn(page, nodes, min_pixels):
    """Hiding the nodes changes at least min_pixels pixels; showing them restores the image."""
    shown = page.screenshot()
    web.set_visible(page, nodes, False)
    hidden = page.screenshot()
    web.set_visible(page, nodes, True)
    count, box = web.changed_pixels(shown, hidden)
    assert count >= min_pixels, f"arm covers {count} px"
    left, top, right, bottom = box
    assert 0 < left < right < WIDTH - 1 and 0 < top < bottom < HEIGHT - 1  # framed, not cut
    again, _ = web.changed_pixels(shown, page.screenshot())
    assert again < 0.01 * count
    return count


def test_live_server_draws_the_arm_and_ghost_at_the_replayed_state(chromium, pd_3s):
    from armlaws.viz.replay import replay
    from armlaws.viz.server import start_server
    from armlaws.viz.viewer import ArmView

    traj = pd_3s.trajectory
    with start_server() as server:
        view = ArmView(pd_3s.robot, server.visualizer())
        page = chromium.open(server.web_url, WIDTH, HEIGHT)
        nodes, ghost = view.geometry_nodes(), view.geometry_nodes(ghost=True)
        web.wait_for_meshes(page, nodes + ghost)  # the browser joined before the replay
        assert replay(view, traj, speed=None) == 91
        # the page follows the stream: last frame = last sample, on every link
        deadline = time.monotonic() + 10
        pose = view.placements(traj.q[-1])
        while time.monotonic() < deadline:
            position, _ = web.node_pose(page, nodes[3])
            if np.allclose(position, pose[nodes[3]][:3, 3], atol=1e-6):
                break
            time.sleep(0.05)
        for node in nodes:
            _assert_pose(page, node, pose[node], 1e-6)
        ghost_pose = view.placements(traj.q_ref[-1], ghost=True)
        for node in ghost:
            _assert_pose(page, node, ghost_pose[node], 1e-6)
        assert _assert_drawn(page, ["/meshcat/arm"], min_pixels=3000)
        # a second page opened now gets the whole scene from the server
        late = chromium.open(server.web_url, WIDTH, HEIGHT)
        web.wait_for_meshes(late, nodes + ghost)
        assert page.errors == [] and late.errors == []
        page.close()
        late.close()


def test_html_file_plays_the_run_offline(chromium, pd_3s, tmp_path):
    from armlaws.viz.html_export import export_html
    from armlaws.viz.recorder import SceneRecorder
    from armlaws.viz.viewer import ArmView, import_meshcat

    meshcat = import_meshcat()

    traj = pd_3s.trajectory
    path = export_html(pd_3s.robot, traj, tmp_path / "run.html", caption="ED7220C, pd, step")
    page = chromium.open(str(path), WIDTH, HEIGHT)
    page.wait_for_function("() => window.armlawsReady === true", timeout=30_000)
    view = ArmView(pd_3s.robot, meshcat.Visualizer(window=SceneRecorder()))  # same nodes, poses
    nodes, ghost = view.geometry_nodes(), view.geometry_nodes(ghost=True)
    web.wait_for_meshes(page, nodes + ghost)
    state = web.animation_state(page)
    assert state["duration"] == pytest.approx(3.0, abs=1e-6)  # frames for the whole run
    assert state["actions"] >= len(nodes) + len(ghost)
    idx = frame_samples(traj.t, 30.0)
    for t in (0.5, 1.0, 3.0):  # the page, paused at t, shows the logged sample of t
        web.seek(page, t)
        k = idx[int(round(t * 30))]
        pose = view.placements(traj.q[k])
        for node in nodes:
            _assert_pose(page, node, pose[node], 1e-5)
    web.seek(page, 0.5)
    pixels = _assert_drawn(page, ["/meshcat/arm"], min_pixels=3000)
    trail = web.changed_pixels(page.screenshot(), _hidden(page, ["/meshcat/tool_path"]))[0]
    assert trail > 20  # the red tool path drawn so far
    assert page.errors == []
    assert [u for u in page.requests if not u.startswith(("file:", "data:"))] == []  # offline
    text = page.evaluate("() => document.getElementById('armlaws-caption').innerText")
    assert "ED7220C, pd, step" in text and pixels > trail
    page.close()


def _hidden(page, nodes):
    web.set_visible(page, nodes, False)
    shot = page.screenshot()
    web.set_visible(page, nodes, True)
    return shot


def test_mesh_robot_dae_visuals_render(chromium, tmp_path):
    """UR5 from example-robot-data: Collada meshes resolved and drawn, none silently missing."""
    from armlaws.sim.model.robot import Robot
    from armlaws.viz.html_export import view_html
    from armlaws.viz.visual_model import example_robot_data_dir, example_robot_urdf

    robot = Robot.from_urdf(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), locked=(),
                            package_dirs=(str(example_robot_data_dir()),))
    q = np.array([0.3, -1.2, 1.4, -0.6, 1.2, 0.0])
    path = tmp_path / "ur5.html"
    path.write_text(view_html(robot, q))
    page = chromium.open(str(path), WIDTH, HEIGHT)
    page.wait_for_function("() => window.armlawsReady === true", timeout=30_000)
    nodes = [f"/meshcat/arm/visuals/{n}" for n in page.evaluate(
        "() => Object.keys(viewer.scene_tree.find(['meshcat','arm','visuals']).children)")]
    assert len(nodes) == 7
    web.wait_for_meshes(page, nodes)
    _assert_drawn(page, ["/meshcat/arm"], min_pixels=3000)
    assert page.errors == []
    page.close()


def test_cli_meshcat_serves_on_loopback_replays_and_holds(chromium, tmp_path):
    """armlaws simulate --meshcat: URL printed, files written, page shows the arm, loopback only."""
    from test_viz_server import LOOPBACK_IPS, descendants, listening

    out = tmp_path / "out"
    cmd = [sys.executable, "-c", "import sys; from armlaws.lab.cli import main; sys.exit(main())",
           "simulate", "--duration", "0.5", "--out", str(out), "--meshcat", "--meshcat-hold", "60"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if "serving for" in line:
                break
        text = "".join(lines)
        url = re.search(r"view at (http://127\.0\.0\.1:\d+/static/)", text).group(1)
        assert "replayed 16 frames" in text
        assert (out / "trajectory.csv").is_file() and (out / "metrics.json").is_file()
        page = chromium.open(url, WIDTH, HEIGHT)
        web.wait_for_meshes(page, [f"/meshcat/arm/visuals/{n}" for n in
                                   ("base_link_0", "body_0", "upper_arm_0", "forearm_0",
                                    "wrist_0", "hand_0", "gripper_0")])
        assert web.animation_state(page)["duration"] == pytest.approx(0.5, abs=1e-6)
        ours = descendants(proc.pid)
        assert len(ours) >= 2  # the CLI and its server
        if os.path.exists("/proc/net/tcp"):
            sockets = [a for p in ours for a in listening(p)]
            assert len(sockets) >= 2 and {ip for ip, _ in sockets} <= LOOPBACK_IPS, sockets
        page.close()
    finally:
        proc.send_signal(signal.SIGINT)  # ends the hold; the CLI closes its server
        proc.wait(timeout=20)
    assert proc.returncode == 130
    assert not [p for p in ours if os.path.exists(f"/proc/{p}")]  # the server is gone too
