"""A run as a meshcat animation: key frames the browser plays and scrubs by itself.

meshcat's animation API (``meshcat.animation.Animation``) keys the position
and orientation of scene nodes at frame numbers; the browser interpolates
between keys and offers play, pause, reset and a time slider. Here:

- every visual geometry of the arm is keyed at the run's q, and of the ghost
  at q_ref, at ``fps`` frames per second of simulated time;
- keys that repeat the previous one are dropped (a fixed base, a ghost
  holding a step), which interpolation restores to 2e-9;
- the tool path grows as the run plays: it is cut into segments of
  ``trail_chunk`` seconds whose ``visible`` property switches on when the
  tool has drawn them.
"""

from __future__ import annotations

import numpy as np

from armlaws.viz.replay import DEFAULT_FPS, frame_samples
from armlaws.viz.viewer import TOOL_PATH, TOOL_PATH_REF

TRAIL_CHUNK = 0.2  # [s] of tool path revealed at a time
_SAME = 1e-9  # [m] or [-] (quaternion): closer values are one key, far below float32 steps


def _drop_repeated_keys(animation) -> int:
    """Remove keys that repeat the last kept key, as does the key after them.

    Every removed key, and its successor, lies within ``_SAME`` of the kept key
    before it, so linear interpolation between the kept keys is off by at
    most 2 ``_SAME`` anywhere. Returns how many keys were removed.
    """
    removed = 0
    for clip in animation.clips.values():
        for track in clip.tracks.values():
            if track.jstype == "boolean" or len(track.frames) < 3:
                continue
            values = np.asarray(track.values, dtype=float)
            keep = np.ones(len(values), dtype=bool)
            last = values[0]
            for i in range(1, len(values) - 1):
                if (np.abs(values[i] - last).max() <= _SAME
                        and np.abs(values[i + 1] - last).max() <= _SAME):
                    keep[i] = False
                else:
                    last = values[i]
            removed += int(np.count_nonzero(~keep))
            track.frames = [f for f, k in zip(track.frames, keep, strict=True) if k]
            track.values = [v for v, k in zip(track.values, keep, strict=True) if k]
    return removed


def _draw_trail(view, animation, points, times, fps, chunk, reference) -> int:
    """Cut a path into segments revealed over time; returns the number of segments."""
    root = TOOL_PATH_REF if reference else TOOL_PATH
    view.viewer[root].delete()
    if len(points) < 2 or np.ptp(points, axis=0).max() <= 1e-9:
        return 0
    per = max(1, int(round(chunk * fps)))
    n = 0
    for start in range(0, len(points) - 1, per):
        stop = min(start + per, len(points) - 1)
        node = f"{root}/{n:04d}"
        view.set_path(points[start: stop + 1], reference=reference, node=node)
        track = animation.at_frame(view.viewer[node], 0)
        track.set_property("visible", "boolean", False)
        animation.at_frame(view.viewer[node], times[stop] * fps).set_property(
            "visible", "boolean", True)
        n += 1
    return n


def run_animation(view, trajectory, fps: float = DEFAULT_FPS, trail_chunk: float = TRAIL_CHUNK, overlay=None):
    """Key frames of a run for ``viewer.set_animation``.

    Parameters
    ----------
    view : armlaws.viz.viewer.ArmView
        The scene; the tool-path segments are drawn into it.
    trajectory : armlaws.sim.trajectory.Trajectory
    fps : float
        Key frames per second of simulated time [1/s].
    trail_chunk : float
        Duration [s] of the tool-path segments revealed at a time.
    overlay : armlaws.viz.contact_view.ContactOverlay, optional
        The objects and the contact forces' arrows, keyed at the same frames.

    Returns
    -------
    meshcat.animation.Animation
        Its clips play the run in real time (``fps`` is the clip rate, key
        frame numbers are ``t * fps``), from t = 0 to the run's end.
    """
    from meshcat.animation import Animation  # meshcat is imported only when a view is drawn

    idx = frame_samples(trajectory.t, fps)
    times = trajectory.t[idx] - trajectory.t[idx[0]]
    q, q_ref = trajectory.q[idx], trajectory.q_ref[idx]
    animation = Animation(default_framerate=fps)
    root = view.viewer
    view.display(q[0], q_ref[0])  # also sets each node's scale, which tracks do not key
    if overlay is not None:
        overlay.display(idx[0], q[0])
    for k in range(len(idx)):
        frame = times[k] * fps
        poses = view.placements(q[k])
        if view.ghost is not None:
            poses.update(view.placements(q_ref[k], ghost=True))
        for node, pose in poses.items():
            animation.at_frame(root[node], frame).set_transform(pose)
        if overlay is not None:
            overlay.key(animation, frame, idx[k], q[k])
    _drop_repeated_keys(animation)
    _draw_trail(view, animation, view.tool_positions(q), times, fps, trail_chunk, False)
    _draw_trail(view, animation, view.tool_positions(q_ref), times, fps, trail_chunk, True)
    return animation
