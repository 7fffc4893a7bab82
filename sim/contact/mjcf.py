"""A contact scene as MuJoCo's MJCF, for the cross-checks against MuJoCo (the ``peers`` extra).

``to_mjcf(scene, dt)`` writes the table as a plane (tilted as the scene's) and every object as a
free body with a box or cylinder geom of the same mass, size, start pose and sliding friction,
stepped by MuJoCo's semi-implicit Euler at ``dt`` with elliptic friction cones (the exact Coulomb
cone, as here; MuJoCo's default is pyramidal). MuJoCo's contacts stay soft: ``solref`` [s, 1]
is its time constant and damping ratio (MuJoCo's default (0.02, 1)). Pinocchio's quaternion is
(x, y, z, w), MuJoCo's (w, x, y, z). The arm is not written: MuJoCo reads it from the URDF.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError
from armlaws.sim.contact.objects import Block, Cylinder


def _numbers(*values) -> str:
    """Space-separated, each with the digits that round-trip it (``repr`` of a float)."""
    return " ".join(repr(float(x)) for x in values)


def _geom(obj) -> str:
    if isinstance(obj, Block):
        return f'type="box" size="{_numbers(*(0.5 * np.array(obj.size)))}"'
    if isinstance(obj, Cylinder):
        return f'type="cylinder" size="{_numbers(obj.radius, 0.5 * obj.height)}"'
    raise ConfigError(f"object {obj.name!r} of type {type(obj).__name__} has no MJCF geometry")


def to_mjcf(scene, dt: float = 1e-3, solref=(0.02, 1.0)) -> str:
    """MJCF text of ``scene``'s table and objects (module docstring); ``dt`` [s] the time step."""
    if scene.nq_arm:
        raise ConfigError("to_mjcf writes the table and the objects; this scene has an arm")
    table = scene.table.placement()
    tq = pin.SE3ToXYZQUAT(table)
    ref = f'solref="{_numbers(*solref)}"'
    bodies = []
    for obj in scene.objects:
        q = pin.SE3ToXYZQUAT(obj.placement())
        bodies.append(
            f'  <body name="{obj.name}" pos="{_numbers(*q[:3])}" quat="{_numbers(q[6], *q[3:6])}">'
            f'<freejoint/><geom {_geom(obj)} mass="{_numbers(obj.mass)}" friction="{_numbers(obj.friction)} 0 0" '
            f'{ref}/></body>')
    # the plane's friction is the objects': MuJoCo takes the larger of a pair's two, so 0 here
    return "\n".join([
        f'<mujoco><option timestep="{_numbers(dt)}" integrator="Euler" cone="elliptic" '
        f'gravity="{_numbers(*scene.model.gravity.linear)}"/>',
        "<worldbody>",
        f'  <geom name="table" type="plane" size="2 2 0.01" pos="{_numbers(*tq[:3])}" '
        f'quat="{_numbers(tq[6], *tq[3:6])}" friction="0 0 0" {ref}/>',
        *bodies, "</worldbody></mujoco>"])
