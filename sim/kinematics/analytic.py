"""Closed-form kinematics of the ED7220C from eq. (2) and Table I of the paper.

Forward kinematics, eq. (2), with ``psi = theta2 + theta3 + theta4`` and
``r_hat = (c1, s1, 0)`` the horizontal direction of the arm's vertical plane::

    R    = RotZ(theta1) P(psi) RotZ(theta5),  P(psi) = [[c, 0, -s], [0, -1, 0], [-s, 0, -c]]
    r    = l2 c2 + l3 c23 - l4 s_psi             (signed distance from the waist axis along r_hat)
    p    = (r c1, r s1, l1 - l2 s2 - l3 s23 - l4 c_psi)

The tool (approach) axis, the third column of R, is
``a = -sin(psi) r_hat - cos(psi) z``. So the **approach pitch** ``psi`` is the
angle of the tool axis from straight down, measured in the arm's vertical
plane, positive when the tool tip turns towards the waist axis: ``psi = 0``
points down (the paper's zero), ``psi = -pi/2`` horizontally away from the
waist, ``psi = +pi/2`` horizontally towards it. The **roll** is ``theta5``,
the rotation about the tool axis.

Inverse kinematics, for a tool position, pitch and roll, has up to four
branches:

- ``elbow``: ``"up"`` (theta3 >= 0: the elbow lies above the shoulder-wrist
  line, since a positive angle lowers a link) or ``"down"`` (theta3 <= 0);
- ``reach``: ``"front"`` (theta1 = atan2(y, x), the tool on the r_hat side
  of the waist axis) or ``"back"`` (theta1 turned by pi, the arm folded over
  the waist axis). The pitch and roll are joint-space angles of eq. (2), so
  the same pitch gives the mirrored tool axis on the back branch.

A 5-joint arm cannot take every 6-D pose: the tool axis must lie in the
vertical plane through the waist axis and the tool point. ``inverse_placement``
says so (``OrientationUnreachable``, carrying the closest pose: the tool axis
projected onto that plane, the roll that best aligns the remaining axes) or,
with ``project=True``, solves for that closest pose.

Angles are [rad], lengths [m]; joint vectors ``theta`` follow Table I,
shape (5,) = (waist, shoulder, elbow, wrist_pitch, wrist_roll).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError, OrientationUnreachable, Unreachable
from armlaws.core.fields import NONNEGATIVE, Number, Sequence, Settings, setting

JOINTS = ("waist", "shoulder", "elbow", "wrist_pitch", "wrist_roll")
ELBOWS = ("up", "down")
REACHES = ("front", "back")
_DEG = math.pi / 180.0
# A wrist centre this far [m] beyond full reach still counts as stretched
# (rounding of a pose computed by forward kinematics).
REACH_TOLERANCE = 1e-12
# A tool point closer than this [m] to the waist axis is on it (theta1 free).
AXIS_TOLERANCE = 1e-12
# |off-plane component| of the unit tool axis below which an orientation is
# taken as reachable (1e-9 rad of axis tilt).
PLANE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Geometry(Settings):
    """Link lengths of Table I and joint limits; defaults from urdf/ed7220c.toml."""

    l1: float = setting(0.385, unit="m", check=NONNEGATIVE, help="base plate to shoulder axis, d_1 of Table I")
    l2: float = setting(0.220, unit="m", check=NONNEGATIVE, help="shoulder to elbow, a_2")
    l3: float = setting(0.220, unit="m", check=NONNEGATIVE, help="elbow to wrist pitch axis, a_3")
    l4: float = setting(0.155, unit="m", check=NONNEGATIVE, help="wrist pitch axis to tool point, d_6")
    lower: tuple = setting((-155 * _DEG, -130 * _DEG, -130 * _DEG, -130 * _DEG, -360 * _DEG), unit="rad",
                           check=Sequence(Number(finite=False), length=5), help="lower joint limits")
    upper: tuple = setting((155 * _DEG, 35 * _DEG, 130 * _DEG, 130 * _DEG, 360 * _DEG), unit="rad",
                           check=Sequence(Number(finite=False), length=5), help="upper joint limits")

    def validate(self):
        if not (self.l2 > 0 and self.l3 > 0):
            raise ConfigError(f"l2={self.l2}, l3={self.l3} must be positive [m]")
        lo, hi = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if lo.shape != (5,) or hi.shape != (5,) or np.any(np.isnan(lo)) or np.any(lo > hi):
            raise ConfigError(f"lower={self.lower}, upper={self.upper} must be 5 ordered limits [rad]")

    @classmethod
    def from_robot(cls, robot) -> Geometry:
        """The geometry of a loaded ED7220C-like ``Robot`` (see ``RobotKinematics``)."""
        return RobotKinematics(robot).geometry


@dataclass(frozen=True)
class ToolPose:
    """A tool pose the 5-joint arm can take: position, approach pitch and roll."""

    position: tuple  # [m] (x, y, z) of the tool point in the base frame
    pitch: float  # [rad] psi = theta2 + theta3 + theta4 (module docstring)
    roll: float  # [rad] theta5, about the tool axis

    def __str__(self):
        x, y, z = self.position
        return (f"tool at ({x:.4f}, {y:.4f}, {z:.4f}) m, pitch {self.pitch:.4f} rad, "
                f"roll {self.roll:.4f} rad")


def _wrap(angle: float) -> float:
    """angle in [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _pitch_matrix(psi: float) -> np.ndarray:
    """P(psi): the tool rotation at theta1 = theta5 = 0, eq. (2); shape (3, 3)."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, 0.0, -s], [0.0, -1.0, 0.0], [-s, 0.0, -c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def forward(geometry: Geometry, theta) -> ToolPose:
    """Tool pose of joint angles ``theta`` [rad], shape (5,), by eq. (2)."""
    t1, t2, t3, t4, t5 = (float(x) for x in theta)
    g = geometry
    psi = t2 + t3 + t4
    r = g.l2 * math.cos(t2) + g.l3 * math.cos(t2 + t3) - g.l4 * math.sin(psi)
    z = g.l1 - g.l2 * math.sin(t2) - g.l3 * math.sin(t2 + t3) - g.l4 * math.cos(psi)
    return ToolPose((r * math.cos(t1), r * math.sin(t1), z), psi, t5)


def placement(geometry: Geometry, theta) -> np.ndarray:
    """Homogeneous transform 0_6T of eq. (2) [m], shape (4, 4)."""
    pose = forward(geometry, theta)
    T = np.eye(4)
    T[:3, :3] = _rot_z(float(theta[0])) @ _pitch_matrix(pose.pitch) @ _rot_z(pose.roll)
    T[:3, 3] = pose.position
    return T


def _fit(angle: float, lo: float, hi: float) -> float:
    """``angle + 2 pi k`` inside [lo, hi] with the least |k|, or ``angle`` if none."""
    if lo <= angle <= hi:
        return angle
    for k in (1, -1, 2, -2):
        shifted = angle + 2.0 * math.pi * k
        if lo <= shifted <= hi:
            return shifted
    return angle


def _branch(geometry, x, y, z, psi, roll, elbow, reach, waist):
    """Joint angles of one branch, or the text of the condition that fails."""
    g = geometry
    rho = math.hypot(x, y)
    t1 = math.atan2(y, x) if rho > AXIS_TOLERANCE else waist  # on the waist axis any theta1 will do
    r = rho
    if reach == "back":
        t1, r = _wrap(t1 + math.pi), -rho
    # Wrist centre W = p - l4 a, in the arm plane: (r_w, z_w); shoulder at (0, l1).
    X = r + g.l4 * math.sin(psi)
    Y = g.l1 - (z + g.l4 * math.cos(psi))  # positive below the shoulder (angles lower the arm)
    D = math.hypot(X, Y)
    if D > g.l2 + g.l3 + REACH_TOLERANCE:
        return (f"wrist centre {D:.4f} m from the shoulder exceeds l2 + l3 = "
                f"{g.l2 + g.l3:.4f} m")
    if D < abs(g.l2 - g.l3) - REACH_TOLERANCE:
        return (f"wrist centre {D:.4f} m from the shoulder is inside |l2 - l3| = "
                f"{abs(g.l2 - g.l3):.4f} m")
    c3 = min(1.0, max(-1.0, (D * D - g.l2 * g.l2 - g.l3 * g.l3) / (2.0 * g.l2 * g.l3)))
    s3 = math.sqrt(max(0.0, (1.0 - c3) * (1.0 + c3)))
    if elbow == "down":
        s3 = -s3
    t3 = math.atan2(s3, c3)
    t2 = _wrap(math.atan2(Y, X) - math.atan2(g.l3 * s3, g.l2 + g.l3 * c3))
    t4 = _wrap(psi - t2 - t3)
    theta = [t1, t2, t3, t4, float(roll)]
    bad = []
    for i, name in enumerate(JOINTS):
        lo, hi = g.lower[i], g.upper[i]
        theta[i] = _fit(theta[i], lo, hi)
        if not lo <= theta[i] <= hi:
            bad.append(f"{name} = {theta[i]:.4f} rad outside [{lo:.4f}, {hi:.4f}]")
    return "; ".join(bad) if bad else theta


def _choices(value, options, what):
    if value == "any":
        return options
    if value not in options:
        raise ConfigError(f"{what}={value!r}; expected one of {', '.join(options)}, any")
    return (value,)


def inverse(geometry: Geometry, position, pitch: float, roll: float = 0.0, elbow: str = "up",
            reach: str = "front", waist: float = 0.0) -> np.ndarray:
    """Joint angles putting the tool at ``position`` with approach ``pitch`` and ``roll``.

    Parameters
    ----------
    geometry : Geometry
    position : array, shape (3,)
        Tool point in the base frame [m].
    pitch : float
        psi = theta2 + theta3 + theta4 [rad] (module docstring).
    roll : float
        theta5 [rad].
    elbow : {"up", "down", "any"}
        Branch; "any" tries up, then down.
    reach : {"front", "back", "any"}
        Waist branch; "any" tries front, then back.
    waist : float
        theta1 [rad] used when the tool point is on the waist axis (there any
        theta1 reaches it).

    Returns
    -------
    numpy.ndarray
        theta [rad], shape (5,), within the joint limits; theta1..theta4 in
        [-pi, pi).

    Raises
    ------
    Unreachable
        For every branch tried, the condition that failed (outside the
        workspace, or the joint beyond its limit).
    """
    x, y, z = (float(v) for v in np.asarray(position, dtype=float).reshape(3))
    psi, roll = float(pitch), float(roll)
    if not all(math.isfinite(v) for v in (x, y, z, psi, roll, waist)):
        raise ConfigError(f"position={tuple(position)}, pitch={pitch}, roll={roll} must be finite")
    reasons = {}
    for rch in _choices(reach, REACHES, "reach"):
        for elb in _choices(elbow, ELBOWS, "elbow"):
            out = _branch(geometry, x, y, z, psi, roll, elb, rch, float(waist))
            if not isinstance(out, str):
                return np.array(out)
            reasons[f"elbow-{elb}, {rch}"] = out
    raise Unreachable(str(ToolPose((x, y, z), psi, roll)), reasons)


def branches(geometry: Geometry, position, pitch: float, roll: float = 0.0,
             waist: float = 0.0) -> dict:
    """Every branch that reaches the pose: ``{(elbow, reach): theta (5,)}`` (may be empty)."""
    out = {}
    for rch in REACHES:
        for elb in ELBOWS:
            try:
                out[(elb, rch)] = inverse(geometry, position, pitch, roll, elb, rch, waist)
            except Unreachable:
                pass
    return out


def inverse_placement(geometry: Geometry, target, elbow: str = "up", reach: str = "front",
                      waist: float = 0.0, project: bool = False):
    """Joint angles for a full 6-D tool pose, or the closest pose the arm can take.

    Parameters
    ----------
    target : array, shape (4, 4)
        Requested tool placement in the base frame (homogeneous, [m]).
    elbow, reach, waist
        As in ``inverse`` (``reach="any"`` is not accepted here: the branch
        fixes the arm plane's orientation).
    project : bool
        If True, solve for the closest reachable pose instead of raising.

    Returns
    -------
    theta : numpy.ndarray, shape (5,)
    reached : numpy.ndarray, shape (4, 4)
        The placement of theta (equal to ``target`` when it is reachable).

    Raises
    ------
    OrientationUnreachable
        The tool axis is not in the arm's vertical plane (and ``project`` is
        False); ``.closest`` is the projected pose, ``.angle`` the tilt [rad].
    Unreachable
        The (projected) pose is out of the workspace or the joint limits.
    """
    T = np.asarray(target, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ConfigError(f"target must be a finite 4 x 4 placement, got shape {T.shape}")
    R, p = T[:3, :3], T[:3, 3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise ConfigError("target rotation is not a rotation matrix (R^T R != I or det < 0)")
    (rch,) = _choices(reach, REACHES, "reach")
    rho = math.hypot(p[0], p[1])
    if rho > AXIS_TOLERANCE:
        t1 = math.atan2(p[1], p[0])
    else:  # tool on the waist axis: the tool axis, if not vertical, fixes the plane
        a = R[:, 2]
        t1 = math.atan2(-a[1], -a[0]) if math.hypot(a[0], a[1]) > PLANE_TOLERANCE else float(waist)
    if rch == "back":
        t1 = _wrap(t1 + math.pi)
    Rp = _rot_z(-t1) @ R  # in the arm plane's frame: a' = (-s_psi, 0, -c_psi) if reachable
    a = Rp[:, 2]
    in_plane = math.hypot(a[0], a[2])
    if in_plane < PLANE_TOLERANCE:
        raise Unreachable(f"tool at {tuple(np.round(p, 4))} m", {
            "orientation": "tool axis is normal to the arm's vertical plane; its projection "
                           "onto the plane is undefined"})
    psi = math.atan2(-a[0], -a[2])
    M = _pitch_matrix(psi).T @ Rp  # RotZ(theta5) when reachable
    roll = math.atan2(M[1, 0] - M[0, 1], M[0, 0] + M[1, 1])
    tilt = math.asin(min(1.0, abs(a[1])))
    if abs(a[1]) > PLANE_TOLERANCE and not project:
        closest = np.eye(4)
        closest[:3, :3] = _rot_z(t1) @ _pitch_matrix(psi) @ _rot_z(roll)
        closest[:3, 3] = p
        raise OrientationUnreachable(
            f"tool at {tuple(np.round(p, 4))} m", f"the tool axis is {tilt:.4g} rad out of the "
            "arm's vertical plane (a 5-joint arm keeps it in the plane); the closest reachable "
            "pose has the axis projected onto the plane (see .closest)", closest, tilt)
    theta = inverse(geometry, p, psi, roll, elbow, rch, t1)
    return theta, placement(geometry, theta)


class RobotKinematics:
    """The analytic IK of a loaded ``Robot`` with the ED7220C's structure.

    The robot's joints must be the five of Table I (``JOINTS``), of which
    only the wrist roll may be locked (the paper's 4-joint model). The
    lengths are read from the model and the structure checked against eq. (2)
    at a few configurations.

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
    frame : str
        The tool frame (default "tool").

    Raises
    ------
    ConfigError
        The robot is not an ED7220C-like arm (use ``armlaws.sim.kinematics.numeric_ik`` instead).
    """

    def __init__(self, robot, frame: str = "tool"):
        names = robot.joint_names
        self.robot = robot
        self.frame = frame
        missing = [j for j in JOINTS[:4] if j not in names]
        extra = [j for j in names if j not in JOINTS]
        if missing or extra:
            raise ConfigError(
                f"analytic IK needs the joints {', '.join(JOINTS)} (only wrist_roll may be "
                f"locked); {robot.name} lacks {missing or 'none'} and has extra {extra or 'none'}; "
                "use armlaws.sim.kinematics.numeric_ik for numeric IK")
        self.index = [names.index(j) if j in names else None for j in JOINTS]  # theta i -> q index
        self.roll_locked = self.index[4] is None
        self.locked_roll = float(robot.q_full[4]) if self.roll_locked else None
        model, data = robot.model, robot.model.createData()
        q = robot.neutral()
        pin.framesForwardKinematics(model, data, q)
        origin = {n: data.oMf[robot.frame_id(n)].translation.copy()
                  for n in ("shoulder", "elbow", "wrist_pitch", frame)}
        l1 = float(origin["shoulder"][2])
        l2 = float(np.linalg.norm(origin["elbow"] - origin["shoulder"]))
        l3 = float(np.linalg.norm(origin["wrist_pitch"] - origin["elbow"]))
        l4 = float(np.linalg.norm(origin[frame] - origin["wrist_pitch"]))
        lo, hi = np.full(5, -np.inf), np.full(5, np.inf)
        lim = robot.limits
        for i, k in enumerate(self.index):
            if k is not None:
                lo[i], hi[i] = lim.lower[k], lim.upper[k]
        self.geometry = Geometry(l1, l2, l3, l4, tuple(map(float, lo)), tuple(map(float, hi)))
        rng = np.random.default_rng(0)  # fixed probes: the check is deterministic
        for _ in range(3):
            q = rng.uniform(-1.0, 1.0, robot.nq)
            if not np.allclose(robot.frame_placement(q, frame), placement(self.geometry, self.theta(q)),
                               atol=1e-9):
                raise ConfigError(f"{robot.name} does not follow eq. (2) (modified DH of Table I) "
                                  f"at its frame {frame!r}; use armlaws.sim.kinematics.numeric_ik for numeric IK")

    def theta(self, q) -> np.ndarray:
        """Table I joint angles [rad], shape (5,), of the robot configuration q (nq,)."""
        q = np.asarray(q, dtype=float)
        return np.array([q[k] if k is not None else self.locked_roll for k in self.index])

    def q(self, theta) -> np.ndarray:
        """The robot configuration [rad], shape (nq,), of Table I angles theta (5,)."""
        return np.array([theta[i] for i, k in enumerate(self.index) if k is not None])

    def solve(self, position, pitch: float, roll=None, elbow: str = "up", reach: str = "front",
              waist: float = 0.0) -> np.ndarray:
        """Robot configuration q [rad], shape (nq,), for a tool position, pitch and roll.

        ``roll`` None means 0, or the locked value when the wrist roll is
        locked; a different roll on a locked wrist is a ConfigError.
        """
        if self.roll_locked:
            if roll is not None and abs(_wrap(float(roll) - self.locked_roll)) > 1e-12:
                raise ConfigError(f"roll={roll} rad but wrist_roll is locked at {self.locked_roll} rad")
            roll = self.locked_roll
        theta = inverse(self.geometry, position, pitch, 0.0 if roll is None else roll, elbow, reach, waist)
        return self.q(theta)

    def pose(self, q) -> ToolPose:
        """Tool pose (position, pitch, roll) of the robot configuration q (nq,)."""
        return forward(self.geometry, self.theta(q))

    def branch(self, q) -> tuple:
        """(elbow, reach) of configuration q: elbow by the sign of theta3, reach by r."""
        theta = self.theta(q)
        g = self.geometry
        psi = theta[1] + theta[2] + theta[3]
        r = g.l2 * math.cos(theta[1]) + g.l3 * math.cos(theta[1] + theta[2]) - g.l4 * math.sin(psi)
        return ("up" if theta[2] >= 0 else "down", "front" if r >= 0 else "back")
