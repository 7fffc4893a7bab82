"""``armlaws view [--robot PATH] [--q ...]``: a model at a configuration, served or as HTML."""

from __future__ import annotations

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.io.atomic import write_text
from armlaws.core.parsers import comma_names
from armlaws.lab.cli.options import floats
from armlaws.lab.cli.views import add_meshcat_arguments, hold, needs_meshcat, wants_meshcat
from armlaws.lab.experiment import load_robot
from armlaws.lab.outputs import prepare_file
from armlaws.viz.html_export import view_html
from armlaws.viz.server import start_server
from armlaws.viz.viewer import ArmView


def add_arguments(view) -> None:
    view.add_argument("--robot", default=None, metavar="URDF|NAME",
                      help="URDF path or robot name, as for simulate (default: the ED7220C)")
    view.add_argument("--lock", type=comma_names, default=None, metavar="JOINT,...",
                      help="joints to lock, as for simulate ('' locks none)")
    view.add_argument("--q", type=floats, default=0.0, metavar="Q,...",
                      help="joint angles [rad], one value or one per joint (default 0)")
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


def run(args) -> int:
    path = prepare_file(args.html) if args.html is not None else None
    robot = load_robot(args.robot, args.lock)
    q = _configuration(robot, args.q)
    caption = f"{robot.name} at q = [{', '.join(f'{x:.3g}' for x in q)}] rad"
    if path is not None:
        write_text(path, needs_meshcat(view_html, robot, q, caption=caption))
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB; open it in a browser)")
        if not wants_meshcat(args):
            return 0
    with needs_meshcat(start_server, args.meshcat_port) as server:
        view = ArmView(robot, server.visualizer(), ghost=False)
        view.display(q)
        print(f"meshcat: {caption}, view at {server.web_url} (127.0.0.1 only)", flush=True)
        hold(args.meshcat_hold)
    return 0
