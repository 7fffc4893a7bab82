"""CLI: ``armlaws view`` and the meshcat options of ``armlaws simulate``.

``armlaws simulate ... --html FILE`` writes the run's replay as one HTML file
(no server); ``--meshcat`` serves the view on 127.0.0.1, prints its URL,
replays the run and waits for Enter (or ``--meshcat-hold SECONDS``).
``armlaws view [--robot PATH] [--q ...]`` shows a model at a configuration.
When meshcat cannot start, one line says why (exit status 2); ``simulate``
has written its files by then.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from armlaws.lab.cli import core as cli
from armlaws.sim.errors import ConfigError


def _positive(text: str) -> float:
    import argparse

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (np.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a non-negative number")
    return value


def add_meshcat_arguments(p, replay: bool) -> None:
    """Options of the served view (``simulate`` and ``view``)."""
    p.add_argument("--meshcat", action="store_true",
                   help="serve the 3D view on 127.0.0.1, print its URL" +
                   (", replay the run" if replay else "") + ", wait for Enter")
    p.add_argument("--meshcat-hold", type=_positive, default=None, metavar="SECONDS",
                   help="with the view served, wait this long instead of for Enter (implies --meshcat)")
    p.add_argument("--meshcat-port", type=int, default=None, metavar="PORT",
                   help="web port of the view (default: the first free one from 7000)")
    if replay:
        p.add_argument("--meshcat-speed", type=float, default=1.0, metavar="X",
                       help="replay speed, 1 = real time (default 1)")


def extend(subparsers, parsers) -> None:
    """Add the meshcat options to ``simulate`` and the ``view`` command."""
    sim = parsers["simulate"]
    sim.add_argument("--html", default=None, metavar="FILE",
                     help="write the run's 3D replay as a self-contained HTML file (no server)")
    add_meshcat_arguments(sim, replay=True)

    view = subparsers.add_parser("view", help="show a robot model at a configuration (meshcat)")
    view.add_argument("--robot", default=None, metavar="URDF|NAME",
                      help="URDF path or robot name, as for simulate (default: the ED7220C)")
    view.add_argument("--lock", type=cli.comma_names, default=None, metavar="JOINT,...",
                      help="joints to lock, as for simulate ('' locks none)")
    view.add_argument("--q", type=cli._floats, default=0.0, metavar="Q,...",
                      help="joint angles [rad], one value or one per joint (default 0)")
    view.add_argument("--html", default=None, metavar="FILE",
                      help="write the view as a self-contained HTML file instead of serving it")
    add_meshcat_arguments(view, replay=False)
    view.set_defaults(func=cmd_view)


# -- simulate ------------------------------------------------------------


def _caption(result) -> str:
    m = result.metrics
    text = (f"{m['robot']}: law {m['law']}, {m['reference']} reference, "
            f"{m['simulated_s']:g} s simulated")
    if result.error is not None:
        text += f"\n{result.error}"
    return text


def _wants_meshcat(args) -> bool:
    return bool(args.meshcat) or args.meshcat_hold is not None


def simulate_hook(args, result) -> None:
    """After ``simulate`` wrote its files: the HTML replay, then the served view."""
    if args.html is None and not _wants_meshcat(args):
        return
    if len(result.trajectory) == 0:
        print("armlaws simulate: nothing logged, no 3D replay", file=sys.stderr)
        return
    if args.html is not None:
        from armlaws.viz.html_export import export_html

        path = _needs_meshcat(export_html, result.robot, result.trajectory, args.html,
                              title=f"armlaws: {result.metrics['law']}, {result.metrics['reference']}",
                              caption=_caption(result))
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB; open it in a browser)")
    if _wants_meshcat(args):
        _serve_replay(args, result)


def _needs_meshcat(func, *a, **kw):
    from armlaws.viz.server import ViewerUnavailable

    try:
        return func(*a, **kw)
    except ModuleNotFoundError as exc:
        raise ViewerUnavailable(str(exc)) from None


def _serve_replay(args, result) -> None:
    from armlaws.viz.animation import run_animation
    from armlaws.viz.replay import replay
    from armlaws.viz.server import start_server
    from armlaws.viz.viewer import ArmView

    speed = args.meshcat_speed
    if not (np.isfinite(speed) and speed > 0):
        raise ConfigError(f"--meshcat-speed {speed!r} must be positive (1 = real time)")
    with _needs_meshcat(start_server, args.meshcat_port) as server:
        print(f"meshcat: view at {server.web_url} (127.0.0.1 only)", flush=True)
        view = ArmView(result.robot, server.visualizer())
        view.frame_motion(result.trajectory.q, result.trajectory.q_ref)
        frames = replay(view, result.trajectory, speed=speed)
        # Whoever opens the page later gets the same replay, looping, with its controls.
        view.viewer.set_animation(run_animation(view, result.trajectory), play=True,
                                  repetitions=float("inf"))
        print(f"meshcat: replayed {frames} frames; the page keeps looping the run", flush=True)
        _hold(args.meshcat_hold)


def _hold(seconds) -> None:
    """Keep the server up: for ``seconds``, or until Enter (or end of input)."""
    if seconds is not None:
        print(f"meshcat: serving for {seconds:g} s", flush=True)
        time.sleep(seconds)
        return
    try:
        input("meshcat: press Enter to stop the viewer ")
    except EOFError:
        pass


# -- view ----------------------------------------------------------------


def _configuration(robot, q) -> np.ndarray:
    q = np.broadcast_to(np.asarray(q, dtype=float), (robot.nq,)) if np.ndim(q) == 0 else \
        np.asarray(q, dtype=float)
    if q.shape != (robot.nq,):
        raise ConfigError(f"--q has {q.size} values; expected 1 or {robot.nq} "
                          f"({', '.join(robot.joint_names)}) [rad]")
    if not np.all(np.isfinite(q)):
        raise ConfigError(f"--q {q.tolist()} must be finite [rad]")
    return q.copy()


def cmd_view(args) -> int:
    from armlaws.lab.experiment import load_robot

    robot = load_robot(args.robot, args.lock)
    q = _configuration(robot, args.q)
    caption = f"{robot.name} at q = [{', '.join(f'{x:.3g}' for x in q)}] rad"
    if args.html is not None:
        from armlaws.viz.html_export import view_html

        path = Path(args.html)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(_needs_meshcat(view_html, robot, q, caption=caption), encoding="utf-8")
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB; open it in a browser)")
        if not _wants_meshcat(args):
            return 0
    from armlaws.viz.server import start_server
    from armlaws.viz.viewer import ArmView

    with _needs_meshcat(start_server, args.meshcat_port) as server:
        view = ArmView(robot, server.visualizer(), ghost=False)
        view.display(q)
        print(f"meshcat: {caption}, view at {server.web_url} (127.0.0.1 only)", flush=True)
        _hold(args.meshcat_hold)
    return 0


cli.PARSER_EXTENSIONS.append(extend)
cli.SIMULATE_HOOKS.append(simulate_hook)
