"""Check a URDF before Pinocchio sees it.

Pinocchio accepts many broken descriptions silently (a missing inertial
becomes a massless link, a negative inertia an unphysical one) or fails deep
inside its parser. ``check_urdf`` reads the file with ``yourdfpy``, runs its
validation, then checks the physics of every link a movable joint carries,
and raises ``URDFError`` naming the file and the element.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lxml import etree

from armlaws.sim.errors import URDFError

# Relative tolerance of the inertia checks (eigenvalues, triangle inequality):
# URDFs print inertias with a few significant digits.
_INERTIA_RTOL = 1e-9


def _triangle_ok(principal: np.ndarray) -> bool:
    a, b, c = np.sort(principal)
    return a + b >= c * (1.0 - 1e-6) - _INERTIA_RTOL * c


def check_inertial(path, link) -> None:
    """Raise ``URDFError`` unless a link's mass and inertia are physical.

    Parameters
    ----------
    path : str or Path
        The URDF file, for the message.
    link : yourdfpy.Link
        A link carried by a movable joint.
    """
    if link.inertial is None or link.inertial.mass is None:
        raise URDFError(path, f"link {link.name!r}", "missing <inertial> (mass and inertia) on a moving link")
    mass = float(link.inertial.mass)
    if not np.isfinite(mass) or mass <= 0.0:
        raise URDFError(path, f"link {link.name!r} inertial", f"mass={mass} must be positive [kg]")
    inertia = np.asarray(link.inertial.inertia if link.inertial.inertia is not None else np.zeros((3, 3)))
    eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    scale = max(float(np.max(np.abs(eig))), 1e-300)
    if not np.all(np.isfinite(eig)) or eig.min() <= _INERTIA_RTOL * scale * -1 or eig.min() <= 0.0:
        raise URDFError(
            path, f"link {link.name!r} inertia",
            f"principal moments {np.array2string(eig, precision=4)} [kg m^2] must all be positive "
            "(inertia not positive definite)",
        )
    if not _triangle_ok(eig):
        raise URDFError(
            path, f"link {link.name!r} inertia",
            f"principal moments {np.array2string(eig, precision=4)} [kg m^2] violate the triangle "
            "inequality (no rigid body has them)",
        )


def check_urdf(path) -> yourdfpy.URDF:  # noqa: F821 (yourdfpy imported lazily)
    """Validate a URDF file and return the parsed ``yourdfpy.URDF``.

    Raises
    ------
    URDFError
        The file is missing, is not XML, is not a valid URDF, or a link moved
        by a joint has no inertial, a non-positive mass, or an inertia that is
        not positive definite.
    """
    import yourdfpy  # yourdfpy loads trimesh (about 0.5 s): only when a URDF is checked

    path = Path(path)
    if not path.is_file():
        raise URDFError(path, None, "file not found")
    try:
        etree.parse(str(path))
    except etree.XMLSyntaxError as exc:
        raise URDFError(path, f"XML line {exc.lineno}", str(exc.msg)) from None
    try:
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                  load_collision_meshes=False)
    except Exception as exc:  # yourdfpy raises many kinds on malformed files
        raise URDFError(path, None, f"not a valid URDF ({type(exc).__name__}: {exc})") from None
    errors = []
    if not urdf.validate(validation_fn=lambda errs: errors.extend(errs) or not errs):
        raise URDFError(path, None, "; ".join(str(e) for e in errors))
    links = {link.name: link for link in urdf.robot.links}
    for joint in urdf.robot.joints:
        if joint.type == "fixed":
            continue
        if joint.child not in links:
            raise URDFError(path, f"joint {joint.name!r}", f"child link {joint.child!r} does not exist")
        check_inertial(path, links[joint.child])
    return urdf
