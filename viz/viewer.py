"""A meshcat scene of one arm: the arm, a transparent ghost at q_ref, and tool paths.

``ArmView`` draws through Pinocchio's ``MeshcatVisualizer`` into any meshcat
window: a served one (``armlaws.viz.server``) for a live view, or a
``armlaws.viz.recorder.SceneRecorder`` for an offline HTML file. Scene paths, below
meshcat's root ``/meshcat``::

    arm/visuals/<geometry>      the arm at q (the URDF's visual elements)
    ghost/visuals/<geometry>    the same geometry, transparent, at q_ref
    tool_path, tool_path_ref    lines through the tool positions at q and q_ref

Pinocchio's camera helpers fail with meshcat 0.3.2 (``set_cam_target`` is
missing, the zoom property does nothing), so the camera is set through
meshcat's own paths: ``/Cameras/default`` (the point it orbits) and
``/Cameras/default/rotated/<object>`` (its position around that point).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError
from armlaws.viz.visual_model import visual_model

ARM, GHOST = "arm", "ghost"
_FRAMING = 1.64  # [-] camera distance per radius of the framed sphere (75 deg field)
TOOL_PATH, TOOL_PATH_REF = "tool_path", "tool_path_ref"


@dataclass(frozen=True)
class ViewSettings:
    """How an arm is drawn."""

    ghost_rgba: tuple = (0.25, 0.55, 1.0, 0.25)  # [-] RGBA in [0, 1] of the ghost at q_ref
    path_rgb: int = 0xD62728  # [-] 0xRRGGBB of the tool path (red)
    reference_path_rgb: int = 0x1F77B4  # [-] 0xRRGGBB of the reference tool path (blue)
    tool_frame: str | None = None  # frame the paths follow; None: "tool", else the last frame
    camera_target: tuple | None = None  # [m] world point the camera orbits; None: from the reach
    camera_offset: tuple | None = None  # [m] camera position from the target, world axes; None: auto
    background: str = "gray"  # Pinocchio background preset, "gray" or "white"
    show_axes: bool = False  # meshcat's world triad (its red x axis reads like a path)

    def __post_init__(self):
        rgba = np.asarray(self.ghost_rgba, dtype=float)
        if rgba.shape != (4,) or not np.all((rgba >= 0) & (rgba <= 1)):
            raise ConfigError(f"ghost_rgba={self.ghost_rgba!r} must be 4 numbers in [0, 1]")
        for name in ("camera_target", "camera_offset"):
            value = getattr(self, name)
            if value is not None and np.asarray(value, dtype=float).shape != (3,):
                raise ConfigError(f"{name}={value!r} must be 3 coordinates [m]")
        if self.background not in ("gray", "white"):
            raise ConfigError(f"background={self.background!r}; expected gray or white")


def import_meshcat():
    """``import meshcat``, saying what to install when it is missing.

    meshcat 0.3.2 imports ``zmq.eventloop.ioloop``, deprecated since pyzmq 17,
    and warns on every first import; that warning is about meshcat, not us.
    """
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "zmq.eventloop.ioloop is deprecated",
                                    DeprecationWarning)
            import meshcat  # meshcat only when a view is drawn
            import meshcat.animation  # noqa: F401  (meshcat only when a view is drawn)
            import meshcat.geometry  # noqa: F401  (meshcat only when a view is drawn)
    except ModuleNotFoundError:
        raise ModuleNotFoundError("the 3D view needs meshcat: pip install meshcat") from None
    return meshcat


def _as_triangle_meshes(visuals):
    """A copy of the visual geometry where mesh files are sent as their triangles.

    meshcat's browser viewer loads a mesh file (``_meshfile_object``) with the
    file's own materials and ignores the one sent with it, so a ghost made of
    Collada or STL files would be opaque. Coal has already loaded the file's
    triangles (scaled by ``meshScale``), which meshcat draws with our
    transparent material; the scale is then not applied a second time.
    """
    ghost = visuals.copy()
    for g in ghost.geometryObjects:
        if g.meshPath and type(g.geometry).__name__.startswith("BVHModel"):
            g.meshPath = ""
            g.meshScale = np.ones(3)
    return ghost


def reach(robot) -> float:
    """Largest distance [m] of a frame from the world origin at the neutral configuration."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.neutral())
    return max(float(np.linalg.norm(f.translation)) for f in data.oMf)


class ArmView:
    """The arm, its ghost and tool paths in a meshcat window.

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
        The model whose ``q`` (shape (nq,)) is drawn.
    viewer : meshcat.Visualizer
        Where to draw: served, or over a ``SceneRecorder``.
    settings : ViewSettings
    ghost : bool
        Draw the transparent reference arm.
    """

    def __init__(self, robot, viewer, settings: ViewSettings = ViewSettings(), ghost: bool = True):
        import_meshcat()
        from pinocchio.visualize import MeshcatVisualizer  # it imports meshcat: only when a view is drawn

        self.robot = robot
        self.viewer = viewer
        self.settings = settings
        visuals = visual_model(robot)
        self.arm = MeshcatVisualizer(robot.model, None, visuals)
        self.arm.initViewer(viewer=viewer)
        self.arm.loadViewerModel(rootNodeName=ARM)
        self.ghost = None
        if ghost:
            ghost_visuals = _as_triangle_meshes(visuals)
            self.ghost = MeshcatVisualizer(robot.model, None, ghost_visuals)
            self.ghost.initViewer(viewer=viewer)
            self.ghost.loadViewerModel(rootNodeName=GHOST, visual_color=list(settings.ghost_rgba))
        self.tool_frame = self._tool_frame(settings.tool_frame)
        self.arm.setBackgroundColor(settings.background)
        viewer["/Axes"].set_property("visible", bool(settings.show_axes))
        self.set_camera(settings.camera_target, settings.camera_offset)

    # -- description -----------------------------------------------------

    def _tool_frame(self, name):
        model = self.robot.model
        if name is None:
            name = "tool" if model.existFrame("tool") else model.frames[model.nframes - 1].name
        return self.robot.frame_id(name)

    def geometry_nodes(self, ghost: bool = False) -> list:
        """Scene paths of the visual geometry, e.g. ``"/meshcat/arm/visuals/forearm_0"``."""
        vis = self.ghost if ghost else self.arm
        if vis is None:
            return []
        return [self.viewer[vis.getViewerNodeName(g, pin.GeometryType.VISUAL)].path.lower()
                for g in vis.visual_model.geometryObjects]

    # -- camera ----------------------------------------------------------

    def set_camera(self, target=None, offset=None, radius=None) -> None:
        """Point the camera at ``target`` [m] from ``target + offset`` [m] (world axes).

        Defaults frame a sphere of ``radius`` [m] (default: the arm's reach r at
        the neutral configuration) around ``target`` (default: height 0.4 r),
        seen from 30 deg round from x and 20 deg up.
        """
        r = reach(self.robot)
        target = np.array([0.0, 0.0, 0.4 * r] if target is None else target, dtype=float)
        if offset is None:
            # 30 deg round from x, 20 deg up: the ED7220C's arm plane for the CLI's default
            # step (waist 0 -> 1 rad) stays in view, in front of the body. meshcat's
            # camera has a 75 deg vertical field: a sphere fits at 1.64 radii.
            az, el = np.radians(30.0), np.radians(20.0)
            dist = _FRAMING * (0.85 * r if radius is None else radius)
            offset = dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        offset = np.asarray(offset, dtype=float)
        pose = np.eye(4)
        pose[:3, 3] = target
        self.viewer["/Cameras/default"].set_transform(pose)
        # The camera lives in a y-up frame rotated about x: world (x, y, z) is (x, z, -y) there.
        x, y, z = offset
        self.viewer["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])

    def frame_motion(self, *paths) -> None:
        """Aim the camera at everything the joints reach along paths of q, shape (n, nq) each.

        Unless the settings fix the camera: then it stays.
        """
        if self.settings.camera_target is not None or self.settings.camera_offset is not None:
            return
        model, data = self.robot.model, self.robot.model.createData()
        points = [np.zeros(3)]
        for q in paths:
            q = np.asarray(q, dtype=float)
            for qk in q[:: max(1, len(q) // 50)].tolist() + [q[-1]]:
                pin.framesForwardKinematics(model, data, np.asarray(qk))
                points += [f.translation.copy() for f in data.oMf]
        points = np.array(points)
        centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
        radius = max(float(np.linalg.norm(points - centre, axis=1).max()), 0.1 * reach(self.robot))
        self.set_camera(centre, None, radius * 1.5)  # margin: link volumes reach beyond frames

    # -- drawing ---------------------------------------------------------

    def display(self, q, q_ref=None) -> None:
        """Place the arm at q [rad] and the ghost at q_ref [rad], shapes (nq,)."""
        self.arm.display(np.asarray(q, dtype=float))
        if self.ghost is not None and q_ref is not None:
            self.ghost.display(np.asarray(q_ref, dtype=float))

    def placements(self, q, ghost: bool = False) -> dict:
        """World transforms of the visual geometry at q: scene path -> (4, 4) array.

        The mesh scale is left out (it is set once by ``display``): meshcat's
        animation tracks carry position and orientation only.
        """
        vis = self.ghost if ghost else self.arm
        pin.forwardKinematics(vis.model, vis.data, np.asarray(q, dtype=float))
        pin.updateGeometryPlacements(vis.model, vis.data, vis.visual_model, vis.visual_data)
        nodes = self.geometry_nodes(ghost)
        return {n: vis.visual_data.oMg[i].homogeneous for i, n in enumerate(nodes)}

    def tool_positions(self, q) -> np.ndarray:
        """Tool frame positions [m] along a path of configurations q, shape (n, 3)."""
        model, data = self.robot.model, self.robot.model.createData()
        out = np.empty((len(q), 3))
        for k, qk in enumerate(np.asarray(q, dtype=float)):
            pin.framesForwardKinematics(model, data, qk)
            out[k] = data.oMf[self.tool_frame].translation
        return out

    def set_path(self, points, reference: bool = False, node: str | None = None) -> None:
        """Draw a line through points [m], shape (n, 3) (the tool path, or the reference's)."""
        mg = import_meshcat().geometry
        points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        colour = self.settings.reference_path_rgb if reference else self.settings.path_rgb
        name = node or (TOOL_PATH_REF if reference else TOOL_PATH)
        if len(points) < 2:
            self.viewer[name].delete()
            return
        self.viewer[name].set_object(
            mg.Line(mg.PointsGeometry(points.T.copy()), mg.LineBasicMaterial(color=colour)))
