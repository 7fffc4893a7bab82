"""Rendering an environment's episode: meshcat's static HTML, offline (``armlaws.viz.html_export``).

``render_mode="html"`` records the true q and the reference of every sample of the episode;
``render()`` returns the replay as one self-contained page (meshcat's viewer inline, nothing
fetched from the network); ``armlaws.viz.notebook.iframe`` shows it in a notebook cell.
"""

from __future__ import annotations

import numpy as np

from armlaws.sim.trajectory import Trajectory
from armlaws.viz.html_export import replay_html

RENDER_MODES = ("html",)


class EpisodeLog:
    """The samples of the current episode, for ``render``: q [rad] and q_ref [rad], (n, nv)."""

    def __init__(self, robot, control_period: float):
        self.robot = robot
        self.control_period = control_period
        self.q, self.q_ref = [], []

    def start(self, q, q_ref) -> None:
        self.q, self.q_ref = [np.array(q, float)], [np.array(q_ref, float)]

    def add(self, q, q_ref) -> None:
        self.q.append(np.array(q, float))
        self.q_ref.append(np.array(q_ref, float))

    def trajectory(self) -> Trajectory:
        """The episode as a ``Trajectory`` (v, tau and u_c are not recorded: zeros)."""
        q, q_ref = np.array(self.q), np.array(self.q_ref)
        zeros = np.zeros_like(q)
        t = np.arange(len(q)) * self.control_period
        return Trajectory(list(self.robot.joint_names), t, q_ref, q, zeros, zeros.copy(), zeros.copy())

    def html(self) -> str:
        """The episode's replay page (solid: the arm; transparent: the reference)."""
        return replay_html(self.robot, self.trajectory(), title="armlaws gym episode",
                           caption=f"{len(self.q) - 1} steps of {self.control_period * 1e3:g} ms")

