"""Collision geometry of an arm (the URDF's collision elements), and which pairs are checked.

``CollisionModel(robot, q_ref)`` builds Pinocchio's ``GeometryModel`` from the same URDF text
as the robot's model, reduced as the robot is (locked joints), and checks pairs with coal
(``pinocchio.computeCollisions``). Every pair of geometries is a candidate except

- geometries moved by the same joint (one rigid body), or by a joint and its parent joint
  (``adjacent``: they touch at the joint by construction);
- the pairs the robot's SRDF disables (``srdf``; example-robot-data ships them);
- the pairs already in contact at the reference configuration ``q_ref``
  (``in contact at the reference``: estimated geometry that overlaps at rest, e.g. the ED7220C's
  forearm and hand boxes at q = 0 when the wrist roll moves), which would otherwise report a
  contact from the first sample.

Optionally a table: a half-space below the base, its top at ``table_height`` [m] (``"base"``:
the lowest point of the geometry fixed to the world at ``q_ref``), checked against every
moving geometry. A mesh is checked against the table through its convex hull (coal's, by
qhull): a half-space holds a point set's lowest point, which is one of the hull's vertices, so
the hull touches the table exactly where the mesh does and its depth is the mesh's deepest
vertex below the top. Coal's half-space against the mesh itself tests every triangle (1-8 ms a
link for example-robot-data's Kinova, against about 15 us for its hull) and reports the depth of
the first triangle it finds in contact, not the deepest. A mesh too flat for qhull (whose crash on
a flat point set would end the process) keeps the mesh. Contact forces are not modelled: a
contact is reported, not resolved.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError
from armlaws.sim.model.urdf_check import check_meshes, library_message

TABLE = "table"
HULL = ":hull"  # the name of a mesh's convex hull, checked against the table: the mesh's name and this
# [1] a mesh whose point set is thinner than this share of its widest spread (singular values of the
# centred vertices) keeps its triangles against the table: qhull crashed on sets 1e-8 thick, not on 1e-6
HULL_FLATNESS = 1e-4


def hull_of(geometry):
    """The convex hull of a mesh (coal's ``buildConvexHull``, qhull), or None for a shape that is not a
    mesh, a mesh too flat for qhull (``HULL_FLATNESS``) and one with a non-finite vertex."""
    if not isinstance(geometry, coal.BVHModelBase):
        return None
    points = np.asarray(geometry.vertices(), dtype=float)
    if len(points) < 4 or not np.isfinite(points).all():  # (qhull's input: four points or more, all finite)
        return None
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    if not spread[0] > 0.0 or spread[2] < HULL_FLATNESS * spread[0]:
        return None
    geometry.buildConvexHull(False, "Qt")
    return geometry.convex


def _link(model, geom) -> str:
    """The link a geometry belongs to (its parent frame's name)."""
    return model.frames[geom.parentFrame].name


def _lowest_point(model, data, geom_model, geom_data, q, joint=0) -> float | None:
    """The lowest z [m] of the geometries moved by ``joint`` at q, from their bounding boxes."""
    pin.updateGeometryPlacements(model, data, geom_model, geom_data, q)
    zs = []
    for i, g in enumerate(geom_model.geometryObjects):
        if g.parentJoint != joint:
            continue
        g.geometry.computeLocalAABB()
        box = g.geometry.aabb_local
        lo, hi = np.asarray(box.min_), np.asarray(box.max_)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        M = geom_data.oMg[i]
        zs.append(float(np.min(corners @ M.rotation.T[:, 2] + M.translation[2])))
    return min(zs) if zs else None


class CollisionModel:
    """The collision geometry of ``robot`` and its checked pairs (module docstring).

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
    q_ref : array, shape (nq,)
        The reference configuration [rad]; pairs in contact there are not checked.
    table_height : float, "base" or None
        [m] top of a table half-space; "base": the base's lowest collision point; None: no table.

    Attributes
    ----------
    pairs : list of (str, str)
        The checked pairs, as link names.
    excluded : dict of str to list of (str, str)
        Pairs not checked, by reason: ``adjacent``, ``srdf``, ``in contact at the reference``.
    table_z : float or None
        [m] the table's top.
    """

    def __init__(self, robot, q_ref, table_height="base"):
        xml = robot.source_xml()
        full = pin.buildModelFromXML(xml)
        # The URDF's folder and its parent too, as for the visual geometry: a mesh named relative to
        # the URDF was "could not be found" here while the viewer showed it.
        here = robot.urdf_path.resolve().parent
        dirs = [*map(str, robot.package_dirs), str(here), str(here.parent)]
        check_meshes(robot.urdf_path, xml, dirs)  # no /dev/zero or FIFO to the mesh loader
        try:
            geom_full = pin.buildGeomFromUrdfString(full, xml, pin.COLLISION, package_dirs=dirs)
        except Exception as exc:  # a mesh that will not load: say which robot, in one line
            raise ConfigError(f"{robot.urdf_path}: collision geometry cannot be built: "
                              f"{library_message(exc)}") from None
        if robot.locked_ids:
            model, (geom,) = pin.buildReducedModel(full, [geom_full], list(robot.locked_ids), robot.q_full)
        else:
            model, geom = full, geom_full
        self.model, self.geom = model, geom
        self.data = model.createData()
        q_ref = np.asarray(q_ref, float)
        self.excluded = {"adjacent": [], "srdf": [], "in contact at the reference": []}
        parents = model.parents
        objects = list(geom.geometryObjects)
        names = [_link(model, g) for g in objects]
        geom.removeAllCollisionPairs()
        for a in range(len(objects)):
            for b in range(a + 1, len(objects)):
                ja, jb = objects[a].parentJoint, objects[b].parentJoint
                if ja == jb:
                    continue  # one rigid body
                if parents[ja] == jb or parents[jb] == ja:
                    self.excluded["adjacent"].append((names[a], names[b]))
                    continue
                geom.addCollisionPair(pin.CollisionPair(a, b))
        if robot.srdf is not None:
            before = {self._names(p) for p in geom.collisionPairs}
            pin.removeCollisionPairs(model, geom, str(robot.srdf))
            after = {self._names(p) for p in geom.collisionPairs}
            self.excluded["srdf"] = sorted(before - after)
        self.table_z = None
        self._hulls = set()  # the geometry objects that are meshes' hulls (_add_table)
        if table_height is not None:
            data = pin.GeometryData(geom)
            z = _lowest_point(model, self.data, geom, data, q_ref) if table_height == "base" else float(table_height)
            if z is not None:
                self._add_table(z)
        self.geom_data = self._fresh_data()
        self.pairs = [self._names(p) for p in geom.collisionPairs]
        self._active = list(range(len(self.pairs)))
        for k in self.touching(q_ref):
            self.excluded["in contact at the reference"].append(self.pairs[k])
        kept = [p for p in geom.collisionPairs
                if self._names(p) not in set(self.excluded["in contact at the reference"])]
        geom.removeAllCollisionPairs()
        for p in kept:
            geom.addCollisionPair(p)
        self.geom_data = self._fresh_data()
        self.pairs = [self._names(p) for p in geom.collisionPairs]
        self._active = list(range(len(self.pairs)))

    def _add_table(self, z: float) -> None:
        """The table's half-space, and its pairs with every moving geometry: a mesh's through its
        convex hull, an object of its own on the mesh's joint and frame (module docstring)."""
        self.table_z = z
        shape = coal.Halfspace(np.array([0.0, 0.0, 1.0]), z)  # the solid below its top: n . x <= z
        table = pin.GeometryObject(TABLE, 0, 0, pin.SE3.Identity(), shape)
        # copies: the vector's own elements move when an object is added
        links = [pin.GeometryObject(g) for g in self.geom.geometryObjects]
        t = self.geom.addGeometryObject(table)
        for i, g in enumerate(links):
            if g.parentJoint == 0:
                continue
            hull, checked = hull_of(g.geometry), i  # checked: the object paired with the table
            if hull is not None:
                checked = self.geom.addGeometryObject(pin.GeometryObject(g.name + HULL, g.parentJoint,
                                                                         g.parentFrame, g.placement, hull))
                self._hulls.add(checked)
            self.geom.addCollisionPair(pin.CollisionPair(checked, t))

    def link_objects(self) -> list:
        """``[(index, GeometryObject), ...]`` of the robot's own collision geometries (the URDF's
        collision elements), without the table and the hulls it is checked against."""
        return [(i, g) for i, g in enumerate(self.geom.geometryObjects) if g.name != TABLE and i not in self._hulls]

    def _fresh_data(self):
        """Geometry data whose requests only say yes or no (cheap); ``contacts`` asks for the
        depth of the pairs that do touch."""
        data = pin.GeometryData(self.geom)
        for request in data.collisionRequests:
            request.enable_contact = False
        self._depth_request = coal.CollisionRequest()
        self._depth_request.enable_contact = True
        return data

    def _names(self, pair) -> tuple:
        objs = self.geom.geometryObjects
        a, b = objs[pair.first], objs[pair.second]
        return (TABLE if a.name == TABLE else _link(self.model, a), TABLE if b.name == TABLE else _link(self.model, b))

    def touching(self, q) -> list:
        """Indices (into ``pairs``) of the active pairs in contact at q; about 3 us when none is."""
        if not pin.computeCollisions(self.model, self.data, self.geom, self.geom_data, np.asarray(q, float), False):
            return []
        results = self.geom_data.collisionResults
        return [k for k in self._active if results[k].isCollision()]

    def deactivate(self, k: int) -> None:
        """Stop checking pair k (its first contact is known); ``activate_all`` undoes it."""
        if k in self._active:
            self._active.remove(k)
            self.geom_data.deactivateCollisionPair(k)

    def activate_all(self) -> None:
        self._active = list(range(len(self.pairs)))
        for k in self._active:
            self.geom_data.activateCollisionPair(k)

    def depth(self, k: int) -> float:
        """Penetration depth [m] of pair k, which ``touching`` just found in contact."""
        pair = self.geom.collisionPairs[k]
        objs, placements = self.geom.geometryObjects, self.geom_data.oMg
        a, b = pair.first, pair.second
        result = coal.CollisionResult()
        pose_a = coal.Transform3s(placements[a].rotation, placements[a].translation)
        pose_b = coal.Transform3s(placements[b].rotation, placements[b].translation)
        coal.collide(objs[a].geometry, pose_a, objs[b].geometry, pose_b, self._depth_request, result)
        depths = [-c.penetration_depth for c in result.getContacts()]
        return max(0.0, max(depths)) if depths else 0.0

    def contacts(self, q) -> list:
        """``[((link_a, link_b), depth [m]), ...]`` of the checked pairs in contact at q."""
        return [(self.pairs[k], self.depth(k)) for k in self.touching(q)]

    def describe(self) -> dict:
        """JSON-ready: the checked pairs, the excluded ones by reason, the table."""
        return {"checked_pairs": [list(p) for p in self.pairs],
                "excluded_pairs": {k: [list(p) for p in v] for k, v in self.excluded.items()},
                "table_z_m": self.table_z}
