"""The 3D outputs of the CLI: ``--html`` replay files and the served meshcat view.

``armlaws simulate ... --html FILE`` writes the run's replay as one HTML file (no server);
``--meshcat`` serves the view on 127.0.0.1, prints its URL, replays the run and waits for
Enter (or ``--meshcat-hold SECONDS``). When meshcat cannot start, one line says why (exit
status 2); ``simulate`` has written its files by then.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from armlaws.viz import contact_view
from armlaws.viz.animation import run_animation
from armlaws.viz.html_export import export_html
from armlaws.viz.replay import replay
from armlaws.viz.server import ViewerUnavailable, start_server
from armlaws.viz.viewer import ArmView

# [1] replay speeds --meshcat-speed accepts: slower than 1/1000 real time, an 8 s run replays for
# over 2 hours, and at 1e-300 each frame's wait (t / speed) overflowed time.sleep.
SPEEDS = (1e-3, 1e6)


def _finite(above_zero: bool, note: str = "", bounds=None):
    """A finite number >= 0 (> 0 if ``above_zero``; within ``bounds`` if given), refused by
    argparse before the run."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not (np.isfinite(value) and (value > 0 if above_zero else value >= 0)):
            raise argparse.ArgumentTypeError(f"{text!r} must be a finite number {'>' if above_zero else '>='} 0{note}")
        if bounds is not None and not bounds[0] <= value <= bounds[1]:
            raise argparse.ArgumentTypeError(f"{text!r} must be in [{bounds[0]:g}, {bounds[1]:g}]{note}")
        return value
    return parse


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} must be a port number in 1..65535")
    return value


def add_meshcat_arguments(p, replay: bool) -> None:
    """Options of the served view (``simulate`` and ``view``)."""
    p.add_argument("--meshcat", action="store_true",
                   help="serve the 3D view on 127.0.0.1, print its URL" +
                   (", replay the run" if replay else "") + ", wait for Enter")
    p.add_argument("--meshcat-hold", type=_finite(False), default=None, metavar="SECONDS",
                   help="with the view served, wait this long instead of for Enter (implies --meshcat)")
    p.add_argument("--meshcat-port", type=_port, default=None, metavar="PORT",
                   help="web port of the view (default: the first free one from 7000)")
    if replay:
        p.add_argument("--meshcat-speed", type=_finite(True, " (1 = real time)", SPEEDS), default=1.0, metavar="X",
                       help="replay speed, 1 = real time (default 1)")


def add_simulate_arguments(p) -> None:
    """``simulate``'s 3D outputs: the HTML replay and the served view."""
    g = p.add_argument_group("3D replay")
    g.add_argument("--html", default=None, metavar="FILE",
                   help="write the run's 3D replay as a self-contained HTML file (no server)")
    add_meshcat_arguments(g, replay=True)


def _caption(result) -> str:
    m = result.metrics
    text = (f"{m['robot']}: law {m['law']}, {m['reference']} reference, "
            f"{m['simulated_s']:g} s simulated")
    if result.error is not None:
        text += f"\n{result.error}"
    return text


def wants_meshcat(args) -> bool:
    return bool(args.meshcat) or args.meshcat_hold is not None


def after_simulate(args, result) -> None:
    """After ``simulate`` wrote its files: the HTML replay, then the served view."""
    if args.html is None and not wants_meshcat(args):
        return
    if len(result.trajectory) == 0:
        print("armlaws simulate: nothing logged, no 3D replay", file=sys.stderr)
        return
    if args.html is not None:
        path = needs_meshcat(export_html, result.robot, result.trajectory, args.html,
                              title=f"armlaws: {result.metrics['law']}, {result.metrics['reference']}",
                              caption=_caption(result), objects=result.objects or None)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB; open it in a browser)")
    if wants_meshcat(args):
        _serve_replay(args, result)


def needs_meshcat(func, *a, **kw):
    try:
        return func(*a, **kw)
    except ModuleNotFoundError as exc:
        raise ViewerUnavailable(str(exc)) from None


def _serve_replay(args, result) -> None:
    speed = args.meshcat_speed  # finite and > 0 (checked by argparse, before the run)
    with needs_meshcat(start_server, args.meshcat_port) as server:
        print(f"meshcat: view at {server.web_url} (127.0.0.1 only)", flush=True)
        robot, trajectory = contact_view.drawn(result.robot, result.trajectory)  # with its jaws, if logged
        view = ArmView(robot, server.visualizer())
        view.frame_motion(trajectory.q, trajectory.q_ref)
        overlay = contact_view.overlay(view, trajectory, result.objects or None)
        frames = replay(view, trajectory, speed=speed, overlay=overlay)
        # Whoever opens the page later gets the same replay, looping, with its controls.
        view.viewer.set_animation(run_animation(view, trajectory, overlay=overlay), play=True,
                                  repetitions=float("inf"))
        print(f"meshcat: replayed {frames} frames; the page keeps looping the run", flush=True)
        hold(args.meshcat_hold)


def hold(seconds) -> None:
    """Keep the server up: for ``seconds``, or until Enter (or end of input)."""
    if seconds is not None:
        print(f"meshcat: serving for {seconds:g} s", flush=True)
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            time.sleep(min(left, 86400.0))  # one sleep of 1e12 s overflows the platform's time_t
        return
    try:
        input("meshcat: press Enter to stop the viewer ")
    except EOFError:
        pass
