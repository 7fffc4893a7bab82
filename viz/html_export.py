"""A run as one self-contained HTML file: open it in any browser, offline.

The file holds meshcat's viewer script and the scene (the arm's primitives or
meshes, the ghost, the tool-path segments and the animation's key frames);
nothing is fetched from the network and no server is started. The animation
plays on opening; meshcat's panel (Open Controls > Animations > default)
has play, pause, reset, a time slider and the playback speed (``timeScale``).
"""

from __future__ import annotations

from pathlib import Path

from armlaws.core.io.atomic import make_folder, write_text
from armlaws.viz import contact_view
from armlaws.viz.animation import TRAIL_CHUNK, run_animation
from armlaws.viz.recorder import SceneRecorder
from armlaws.viz.replay import DEFAULT_FPS
from armlaws.viz.viewer import ArmView, ViewSettings, import_meshcat

LEGEND = ("solid: the arm at q  |  transparent blue: the reference q_ref  |  "
          "red line: tool path (blue: reference tool path)\n"
          "Open Controls > Animations > default: play, pause, reset, time")


def replay_html(robot, trajectory, fps: float = DEFAULT_FPS, settings: ViewSettings | None = None,
                title: str = "armlaws replay", caption: str = "", loop: bool = True,
                trail_chunk: float = TRAIL_CHUNK, objects=None) -> str:
    """The HTML text of a run's replay; a run that resolved contacts shows its jaws, objects
    and contact forces (``armlaws.viz.contact_view``).

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
        The model the trajectory was logged on (same joints, shape (nq,)).
    trajectory : armlaws.sim.trajectory.Trajectory
    fps : float
        Key frames per second of simulated time [1/s].
    settings : armlaws.viz.viewer.ViewSettings, optional
        Colours and camera (default ``ViewSettings()``).
    title : str
        Page title.
    caption : str
        First lines of the box at the bottom left; the colour legend follows.
    loop : bool
        Play the run over and over (else once, stopping on the last frame).
    trail_chunk : float
        [s] of tool path revealed at a time.
    objects : sequence of armlaws.sim.contact.objects.Block or Cylinder, optional
        The run's objects (``Result.objects``), drawn as their shapes; None: markers.
    """
    meshcat = import_meshcat()

    recorder = SceneRecorder()
    viewer = meshcat.Visualizer(window=recorder)
    robot, trajectory = contact_view.drawn(robot, trajectory)
    view = ArmView(robot, viewer, settings or ViewSettings())
    view.frame_motion(trajectory.q, trajectory.q_ref)
    overlay = contact_view.overlay(view, trajectory, objects)
    animation = run_animation(view, trajectory, fps, trail_chunk, overlay)
    viewer.set_animation(animation, play=True, repetitions=float("inf") if loop else 1)
    text = (caption + "\n" if caption else "") + LEGEND + (contact_view.LEGEND if overlay is not None else "")
    return recorder.html(title=title, caption=text)


def export_html(robot, trajectory, path, **kwargs) -> Path:
    """Write ``replay_html(robot, trajectory, **kwargs)`` to ``path``; returns the path."""
    path = Path(path)
    make_folder(path.parent)
    write_text(path, replay_html(robot, trajectory, **kwargs))
    return path


def view_html(robot, q, settings: ViewSettings | None = None, title: str = "armlaws view",
              caption: str = "") -> str:
    """The HTML text of a still view of ``robot`` at q [rad], shape (nq,)."""
    meshcat = import_meshcat()

    recorder = SceneRecorder()
    view = ArmView(robot, meshcat.Visualizer(window=recorder), settings or ViewSettings(),
                   ghost=False)
    view.display(q)
    return recorder.html(title=title, caption=caption)
