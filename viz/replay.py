"""Replay a finished run in a live meshcat view, at real time or a chosen speed.

The log has one row per control sample (5 ms by default); a replay shows
frames at ``fps`` [1/s], each the logged sample nearest to the frame's time,
so what is drawn is exactly what was simulated.
"""

from __future__ import annotations

import time

import numpy as np

from armlaws.core.fields import POSITIVE, Optional, require

DEFAULT_FPS = 30.0  # [1/s]: smooth to the eye, and what the HTML export keys at


def frame_samples(t, fps: float = DEFAULT_FPS) -> np.ndarray:
    """Indices of the samples nearest to the frame times t[0], t[0] + 1/fps, ..., t[-1].

    Parameters
    ----------
    t : array, shape (n_steps,)
        Sample times [s], increasing.
    fps : float
        Frames per second [1/s].

    Returns
    -------
    numpy.ndarray of int, shape (n_frames,)
        Increasing, unique, starting at 0 and ending at n_steps - 1.
    """
    t = np.asarray(t, dtype=float)
    fps = require("fps", fps, POSITIVE, "1/s")
    if len(t) <= 1:  # nothing logged, or one sample (a run that diverged at its first step)
        return np.arange(len(t))
    span = t[-1] - t[0]
    times = t[0] + np.arange(int(np.floor(span * fps + 1e-9)) + 1) / fps
    right = np.clip(np.searchsorted(t, times), 1, max(len(t) - 1, 1))
    left = right - 1
    idx = np.where(np.abs(t[left] - times) <= np.abs(t[right] - times), left, right)
    return np.unique(np.concatenate([np.clip(idx, 0, len(t) - 1), [len(t) - 1]]))


def replay(view, trajectory, speed: float | None = 1.0, fps: float = DEFAULT_FPS,
           clock=time.perf_counter, sleep=time.sleep, overlay=None) -> int:
    """Show a run frame by frame: the arm at q, the ghost at q_ref, the tool path so far, and
    with ``overlay`` its objects and contact forces.

    Parameters
    ----------
    view : armlaws.viz.viewer.ArmView
    trajectory : armlaws.sim.trajectory.Trajectory
    speed : float or None
        Playback speed [-]: 1 is real time, 0.5 half speed; None draws as fast
        as the viewer takes the frames.
    fps : float
        Frames per second of simulated time [1/s].
    clock, sleep : callables
        Time source [s] and wait, replaceable in tests.
    overlay : armlaws.viz.contact_view.ContactOverlay, optional
        The objects and the contact forces' arrows (``contact_view.overlay``).

    Returns
    -------
    int
        Number of frames drawn.
    """
    speed = require("speed", speed, Optional(POSITIVE), why="1 = real time")
    idx = frame_samples(trajectory.t, fps)
    if len(idx) == 0:
        return 0
    t = trajectory.t[idx] - trajectory.t[idx[0]]
    q, q_ref = trajectory.q[idx], trajectory.q_ref[idx]
    tool, tool_ref = view.tool_positions(q), view.tool_positions(q_ref)
    start = clock()
    for j in range(len(idx)):
        if speed is not None:
            wait = t[j] / speed - (clock() - start)
            if wait > 0:
                sleep(wait)
        view.display(q[j], q_ref[j])
        if overlay is not None:
            overlay.display(idx[j], q[j])
        view.set_path(tool[: j + 1])
        view.set_path(_path_or_nothing(tool_ref[: j + 1]), reference=True)
    return len(idx)


def _path_or_nothing(points):
    """A path that never moves (a step's reference after the step) is not drawn."""
    return points if np.ptp(points, axis=0).max() > 1e-9 else points[:1]
