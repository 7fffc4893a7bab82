"""A run's tool positions (``armlaws.sim.kinematics.tool.positions``): the compiled call
(``armlaws.sim._advance.frame_positions``) and the Python bindings make the same Pinocchio calls, so
they agree bit for bit; both against the frame placement Pinocchio gives a configuration."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armlaws.ctrl import FeedbackLinearization
from armlaws.ctrl.laws import make
from armlaws.sim import compiled
from armlaws.sim.kinematics import tool
from armlaws.sim.loop import LoopSettings, simulate
from armlaws.sim.references.joint import Step

needs_extension = pytest.mark.skipif(compiled._advance is None, reason=f"compiled step {compiled._MISSING}")


def _both(robot, q, frame, monkeypatch):
    out = []
    for choice in ("off", "require"):
        monkeypatch.setenv(compiled.VARIABLE, choice)
        out.append(tool.positions(robot, q, frame))
    return out


@needs_extension
def test_compiled_positions_equal_the_python_bindings_on_random_configurations(ed7220c, monkeypatch):
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (2000, ed7220c.model.nq))
    q[500:510] = q[499]  # held rows: computed once, repeated
    frame = tool.tool_frame(ed7220c)
    python, compiled_ = _both(ed7220c, q, frame, monkeypatch)
    assert python.shape == compiled_.shape == (2000, 3)
    np.testing.assert_array_equal(compiled_, python)
    data, fid = ed7220c.model.createData(), ed7220c.frame_id(frame)
    for i in (0, 505, 1999):  # and each is the frame's placement at its configuration
        pin.framesForwardKinematics(ed7220c.model, data, q[i])
        np.testing.assert_allclose(python[i], data.oMf[fid].translation, rtol=0, atol=1e-15)


@needs_extension
def test_compiled_tool_path_equals_the_python_bindings_on_a_run(ed7220c, monkeypatch):
    """The paper's step under the MPC: the tool's path and its error metrics, both ways, ==."""
    run = simulate(ed7220c, FeedbackLinearization(ed7220c.copy(), make("mpc")), Step(1.0), 2.0, LoopSettings(),
                   plant="paper").trajectory
    paths = []
    for choice in ("off", "require"):
        monkeypatch.setenv(compiled.VARIABLE, choice)
        paths.append(tool.track(ed7220c, run, Step(1.0)))
    for key in ("reference", "actual"):
        np.testing.assert_array_equal(paths[1][key], paths[0][key])
    assert tool.metrics(paths[1]) == tool.metrics(paths[0])
    assert tool.metrics(paths[1])["max_error_mm"] > 10.0  # the step: the tool starts far from its target


@needs_extension
def test_a_bad_frame_or_shape_is_refused_by_the_compiled_call(ed7220c):
    model = ed7220c.model
    data, out = model.createData(), np.empty((3, 3))
    with pytest.raises(ValueError, match=r"frame_id=-1 must be one of the model's \d+ frames"):
        compiled._advance.frame_positions(model, data, np.zeros((3, model.nq)), -1, out)
    with pytest.raises(ValueError, match=r"q must be a float64 array of shape \(3, 4\)"):
        compiled._advance.frame_positions(model, data, np.zeros((3, model.nq + 1)), 0, out)


def test_no_configuration_no_position(ed7220c):
    assert tool.positions(ed7220c, np.empty((0, ed7220c.model.nq)), tool.tool_frame(ed7220c)).shape == (0, 3)
