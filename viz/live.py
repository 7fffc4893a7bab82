"""Live view: the meshcat scene follows a run while it is simulated.

``LiveController`` wraps a controller: at every control sample it passes the
call through, and at ``fps`` frames per simulated second it also draws the
measured q, the reference q_ref and the tool path so far. With a ``speed``
it waits so that simulated time runs at ``speed`` times the wall clock (the
loop is faster than real time otherwise). ``sim/`` stays free of meshcat:
the loop only sees a controller.

    from armlaws.viz.live import simulate_live
    run = simulate_live(view, robot, controller, reference, duration=8.0)
"""

from __future__ import annotations

import time

import numpy as np

from armlaws.core.fields import POSITIVE, Optional, require
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.viz.replay import DEFAULT_FPS


class LiveController:
    """A controller that also draws the state it is given.

    Parameters
    ----------
    controller : ctrl.FeedbackLinearization
        The controller to run (``reset``, ``update``, ``torque_for``, ``law``).
    view : armlaws.viz.viewer.ArmView
    fps : float
        Frames per second of simulated time [1/s].
    speed : float or None
        Simulated seconds per wall-clock second [-]; None: no waiting.
    clock, sleep : callables
        Time source [s] and wait, replaceable in tests.
    """

    def __init__(self, controller, view, fps: float = DEFAULT_FPS, speed: float | None = 1.0,
                 clock=time.perf_counter, sleep=time.sleep):
        fps = require("fps", fps, POSITIVE, "1/s")
        speed = require("speed", speed, Optional(POSITIVE), why="1 = real time")
        self.controller = controller
        self.view = view
        self.period = 1.0 / fps  # [s] of simulated time between frames
        self.speed = speed
        self._clock, self._sleep = clock, sleep
        # The loop binds these once; pass them through untouched (its hot path).
        self.torque_for = controller.torque_for
        self.law = getattr(controller, "law", None)
        self.frames = 0
        self._tool = []
        self._next = 0.0
        self._start = None

    def reset(self, q0, v0):
        self.frames, self._tool, self._next, self._start = 0, [], 0.0, None
        return self.controller.reset(q0, v0)

    def update(self, t, q, v, q_ref):
        if t >= self._next - 1e-12:
            self._draw(t, q, q_ref)
            self._next += self.period
        return self.controller.update(t, q, v, q_ref)

    def _draw(self, t, q, q_ref) -> None:
        if self._start is None:
            self._start = (self._clock(), t)
        elif self.speed is not None:
            wall0, t0 = self._start
            wait = (t - t0) / self.speed - (self._clock() - wall0)
            if wait > 0:
                self._sleep(wait)
        self.view.display(q, q_ref)
        self._tool.append(self.view.tool_positions([q])[0])
        self.view.set_path(np.array(self._tool))
        self.frames += 1


def simulate_live(view, plant, controller, reference, duration: float, settings=None,
                  fps: float = DEFAULT_FPS, speed: float | None = 1.0, **kwargs):
    """``armlaws.sim.loop.simulate`` with the view following the run.

    Parameters are those of ``armlaws.sim.loop.simulate`` (``settings`` defaults to
    ``LoopSettings()``) plus ``view``, ``fps`` and ``speed`` of ``LiveController``.
    """
    live = LiveController(controller, view, fps=fps, speed=speed)
    return simulate(plant, live, reference, duration, settings or LoopSettings(), **kwargs)
