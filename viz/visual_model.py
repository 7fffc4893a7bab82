"""The visual geometry of a robot, matched to its (possibly reduced) model.

``armlaws.sim.model.robot.Robot`` keeps only the kinematic and dynamic model. Drawing needs
the URDF's ``<visual>`` elements too, attached to the same joints, so that
geometry placements follow ``robot.model``'s ``q`` of shape (nq,).
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import pinocchio as pin

from armlaws.core.errors import URDFError


def example_robot_data_dir() -> Path:
    """The folder ``package://example-robot-data/...`` URIs resolve against.

    example-robot-data is installed by cmeel under ``site-packages/cmeel.prefix/share``;
    its URDFs name meshes ``package://example-robot-data/robots/...``, so that
    ``share`` folder is the package directory Pinocchio needs.
    """
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise ModuleNotFoundError(
            "example-robot-data is not installed: pip install example-robot-data") from None
    return Path(dist.locate_file("cmeel.prefix/share"))


def example_robot_urdf(relative: str) -> Path:
    """Path of a URDF shipped by example-robot-data.

    Parameters
    ----------
    relative : str
        Path below ``example-robot-data/robots``, e.g.
        ``"ur_description/urdf/ur5_robot.urdf"``.
    """
    path = example_robot_data_dir() / "example-robot-data" / "robots" / relative
    if not path.is_file():
        raise URDFError(path, None, "file not found in example-robot-data")
    return path


def package_dirs_for(robot) -> list:
    """Package folders for ``robot``'s meshes: its own, the URDF's folder and parent,
    and example-robot-data's share folder when that package is installed."""
    dirs = [str(d) for d in robot.package_dirs]
    here = robot.urdf_path.resolve().parent
    dirs += [str(here), str(here.parent)]
    try:
        dirs.append(str(example_robot_data_dir()))
    except ModuleNotFoundError:
        pass
    return dirs


def visual_model(robot):
    """The URDF's visual geometry, attached to the joints of ``robot.model``.

    Pinocchio places each ``<visual>`` on the body frame of its link; the
    reduced model keeps the frames of the links that locked joints carried
    (fixed at ``robot.q_full``), so building on ``robot.model`` itself gives
    the same placements as reducing a full geometry model with
    ``pinocchio.buildReducedModel`` (tests check both), and also suits models
    built from an edited URDF (renamed or one-DOF joints, ``armlaws.sim.model.resolve``).

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot

    Returns
    -------
    pinocchio.GeometryModel
        One object per ``<visual>``.

    Raises
    ------
    URDFError
        A mesh file cannot be found in the package directories.
    """
    path = str(robot.urdf_path)
    dirs = package_dirs_for(robot)
    try:
        return pin.buildGeomFromUrdf(robot.model, path, pin.GeometryType.VISUAL, package_dirs=dirs)
    except (ValueError, RuntimeError, OSError) as exc:
        raise URDFError(path, "visual geometry", f"{exc} (package dirs: {', '.join(dirs)})") from None
