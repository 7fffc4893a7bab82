"""Tool-position tracking of a finished run: where the tool was against where it should be.

The reference tool position is the path itself for a task-space reference
(``armlaws.sim.references.tasks.CartesianReference.tool_positions``) and the forward
kinematics of q_ref for a joint reference; the actual one is the forward
kinematics of the logged q. Errors are Euclidean distances, reported in mm.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armlaws.sim import compiled


def tool_frame(robot) -> str:
    """The frame that stands for the tool: "tool" if the model has one, else its last frame."""
    if robot.model.existFrame("tool"):
        return "tool"
    return robot.model.frames[len(robot.model.frames) - 1].name


def positions(robot, q, frame: str) -> np.ndarray:
    """Positions [m] of ``frame`` at configurations q (n, nq), shape (n, 3).

    A row equal to the one before it is not computed again (a step reference holds its value),
    and only the joint placements and the one frame's are computed: Pinocchio's
    ``forwardKinematics`` and ``updateFramePlacement`` per row, in one compiled call
    (``armlaws.sim.compiled.frame_positions_function``) when it is built, else through the
    Python bindings (the same calls: the same bits, ``tests/sim/test_tool_positions.py``)."""
    model, data, fid = robot.model, robot.model.createData(), robot.frame_id(frame)
    q = np.asarray(q, dtype=float)
    if len(q) == 0:
        return np.empty((0, 3))
    new = np.r_[True, np.any(q[1:] != q[:-1], axis=1)]  # rows unlike the one before
    rows = np.ascontiguousarray(q[new])
    out = np.empty((rows.shape[0], 3))
    compiled_positions = compiled.frame_positions_function()
    if compiled_positions is not None and rows.ndim == 2 and rows.shape[1] == model.nq:
        compiled_positions(model, data, rows, fid, out)
    else:
        forward, place = pin.forwardKinematics, pin.updateFramePlacement
        for k, row in enumerate(rows):
            forward(model, data, row)
            out[k] = place(model, data, fid).translation
    return out[np.cumsum(new) - 1]


def track(robot, trajectory, reference) -> dict | None:
    """Reference and actual tool paths of a run.

    Returns
    -------
    dict or None
        ``{"frame", "t" (n,), "reference" (n, 3), "actual" (n, 3)}`` [s, m];
        None for an empty log.
    """
    if not len(trajectory):
        return None
    frame = getattr(reference, "frame", None) or tool_frame(robot)
    if hasattr(reference, "tool_positions"):
        ref = reference.tool_positions(trajectory.t)
    else:
        ref = positions(robot, trajectory.q_ref, frame)
    return {"frame": frame, "t": trajectory.t, "reference": ref,
            "actual": positions(robot, trajectory.q, frame)}


def metrics(path: dict | None) -> dict:
    """RMS and max tool-position error [mm] of a ``track`` result (None values if empty)."""
    if path is None:
        return {"frame": None, "rms_error_mm": None, "max_error_mm": None}
    e = np.linalg.norm(path["actual"] - path["reference"], axis=1) * 1e3
    return {"frame": path["frame"], "rms_error_mm": float(np.sqrt(np.mean(e * e))),
            "max_error_mm": float(np.max(e))}


AXES = ("x", "y", "z")


def motion_plane(path: dict):
    """The plane the tool moved in, for a flat plot of a ``track`` result.

    The plane through the centre of the reference's bounding box spanned by the two principal
    directions of the reference and actual points together (for a line, the
    line and the direction of the largest deviation). When its normal is
    within 8 deg of a base axis, the other two base axes are used instead,
    so a horizontal circle is drawn in (x, y).

    Returns
    -------
    origin : numpy.ndarray, shape (3,)
        [m].
    basis : numpy.ndarray, shape (2, 3)
        Unit vectors of the plot's horizontal and vertical axes.
    labels : tuple of str
        Axis names ("x", "y", or the vector, e.g. "(0.71, 0.71, 0)").
    """
    ref, act = np.asarray(path["reference"]), np.asarray(path["actual"])
    origin = 0.5 * (ref.min(axis=0) + ref.max(axis=0))
    points = np.vstack([ref, act]) - origin
    _, _, vt = np.linalg.svd(points, full_matrices=True)
    normal = vt[2]
    k = int(np.argmax(np.abs(normal)))
    if abs(normal[k]) > np.cos(np.radians(8.0)):
        i, j = (a for a in range(3) if a != k)
        basis = np.eye(3)[[i, j]]
        return origin, basis, (AXES[i], AXES[j])
    basis = vt[:2]
    labels = tuple("(" + ", ".join(f"{c:.2g}" for c in b) + ")" for b in basis)
    return origin, basis, labels
