"""``armlaws view [--robot PATH] [--q ...]``: a model at a configuration, served or as HTML.

``--replay trajectory.csv`` replays a logged run instead (``simulate``'s or ``run``'s log, which
have the same format) as an HTML file (``--html``) or in the served view.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from armlaws.core import stops
from armlaws.core.errors import ConfigError
from armlaws.core.io.atomic import write_text
from armlaws.core.parsers import comma_names
from armlaws.lab.cli.options import floats
from armlaws.lab.cli.views import add_meshcat_arguments, hold, needs_meshcat, wants_meshcat
from armlaws.lab.experiment import load_robot
from armlaws.lab.outputs import prepare_file
from armlaws.sim.trajectory import Trajectory
from armlaws.viz import contact_view
from armlaws.viz.html_export import export_html, view_html
from armlaws.viz.replay import replay
from armlaws.viz.server import start_server
from armlaws.viz.viewer import ArmView


def add_arguments(view) -> None:
    view.add_argument("--robot", default=None, metavar="URDF|NAME",
                      help="URDF path or robot name, as for simulate (default: the ED7220C)")
    view.add_argument("--lock", type=comma_names, default=None, metavar="JOINT,...",
                      help="joints to lock, as for simulate ('' locks none)")
    view.add_argument("--q", type=floats, default=0.0, metavar="Q,...",
                      help="joint angles [rad], one value or one per joint (default 0)")
    view.add_argument("--replay", default=None, metavar="trajectory.csv",
                      help="replay a run's log (simulate's or run's trajectory.csv) instead of one configuration")
    view.add_argument("--html", default=None, metavar="FILE",
                      help="write the view as a self-contained HTML file instead of serving it")
    add_meshcat_arguments(view, replay=False)


def _configuration(robot, q) -> np.ndarray:
    q = np.broadcast_to(np.asarray(q, dtype=float), (robot.nq,)) if np.ndim(q) == 0 else \
        np.asarray(q, dtype=float)
    if q.shape != (robot.nq,):
        raise ConfigError(f"--q has {q.size} values; expected 1 or {robot.nq} "
                          f"({', '.join(robot.joint_names)}) [rad]")
    if not np.all(np.isfinite(q)):
        raise ConfigError(f"--q {q.tolist()} must be finite [rad]")
    return q.copy()


def _log(robot, text: str) -> Trajectory:
    path = Path(text)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "is not a regular file" if path.exists() else "no such file"
        raise ConfigError(f"--replay {text}: {what}; expected a trajectory.csv")
    try:
        trajectory = Trajectory.from_csv(path)
    except (OSError, ValueError, KeyError, StopIteration, UnicodeDecodeError):
        raise ConfigError(f"--replay {text}: not a trajectory.csv written by simulate or run") from None
    if trajectory.joint_names != list(robot.joint_names) or len(trajectory) == 0:
        raise ConfigError(f"--replay {text}: logs joints {', '.join(trajectory.joint_names) or 'none'}; "
                          f"{robot.name} moves {', '.join(robot.joint_names)} (give its --robot and --lock)")
    return trajectory


def _replay(args, robot, path) -> int:
    trajectory = _log(robot, args.replay)
    caption = f"{robot.name}: {args.replay}, {trajectory.t[-1]:g} s"
    if path is not None:
        needs_meshcat(export_html, robot, trajectory, path, title="armlaws replay", caption=caption)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB; open it in a browser)")
        if not wants_meshcat(args):
            return 0
    with needs_meshcat(start_server, args.meshcat_port) as server:
        arm, trajectory = contact_view.drawn(robot, trajectory)  # with its jaws, if logged
        view = ArmView(arm, server.visualizer())
        view.frame_motion(trajectory.q, trajectory.q_ref)
        print(f"meshcat: {caption}, view at {server.web_url} (127.0.0.1 only)", flush=True)
        frames = replay(view, trajectory, speed=1.0, overlay=contact_view.overlay(view, trajectory))
        print(f"meshcat: replayed {frames} frames", flush=True)
        hold(args.meshcat_hold)
    return 0


def run(args) -> int:
    path = prepare_file(args.html) if args.html is not None else None
    with stops.stage("loading the robot"):
        robot = load_robot(args.robot, args.lock)
    if args.replay is not None:
        return _replay(args, robot, path)
    q = _configuration(robot, args.q)
    caption = f"{robot.name} at q = [{', '.join(f'{x:.3g}' for x in q)}] rad"
    if path is not None:
        with stops.stage(f"writing {path}"):
            write_text(path, needs_meshcat(view_html, robot, q, caption=caption))
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB; open it in a browser)")
        if not wants_meshcat(args):
            return 0
    with stops.stage("serving the view"), needs_meshcat(start_server, args.meshcat_port) as server:
        view = ArmView(robot, server.visualizer(), ghost=False)
        view.display(q)
        print(f"meshcat: {caption}, view at {server.web_url} (127.0.0.1 only)", flush=True)
        hold(args.meshcat_hold)
    return 0
