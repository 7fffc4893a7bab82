"""Generate a URDF from a modified-DH parameter file (e.g. ``ed7220c.toml``).

The parameter file lists the paper's Table I rows and a uniform-box estimate
of each link; this module turns them into a ``yourdfpy`` robot and writes the
URDF. Run ``python -m armlaws.urdf.generate PARAMS.toml OUT.urdf``; with ``--jaws`` the
gripper is a mechanism (a palm and two prismatic fingers: ``ed7220c_gripper.urdf``).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

# Link colours (RGBA) cycled along the chain so neighbouring links read apart.
_COLOURS = ((0.25, 0.25, 0.28, 1.0), (0.95, 0.55, 0.10, 1.0), (0.85, 0.85, 0.88, 1.0))


def dh_origin(alpha: float, a: float, d: float) -> np.ndarray:
    """Joint origin of a modified-DH row, eq. (1) of the paper at theta = 0.

    Parameters
    ----------
    alpha : float
        Link twist alpha_{i-1} [rad].
    a : float
        Link length a_{i-1} [m].
    d : float
        Joint distance d_i [m].

    Returns
    -------
    numpy.ndarray
        RotX(alpha) TransX(a) TransZ(d), shape (4, 4). RotZ(theta) and
        TransZ(d) commute, so the joint's own rotation can follow.
    """
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [1.0, 0.0, 0.0, a],
            [0.0, ca, -sa, -sa * d],
            [0.0, sa, ca, ca * d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def box_inertia(mass: float, size) -> np.ndarray:
    """Inertia of a uniform box about its centre [kg m^2], shape (3, 3)."""
    x, y, z = size
    return np.diag([y * y + z * z, x * x + z * z, x * x + y * y]) * mass / 12.0


def _length(value, lengths: dict) -> float:
    if isinstance(value, str):
        if value not in lengths:
            raise KeyError(f"length {value!r} is not in [lengths] ({', '.join(lengths)})")
        return float(lengths[value])
    return float(value)


def _translation(xyz) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = xyz
    return T


def _box_link(spec: dict, colour) -> yourdfpy.Link:
    origin = _translation(spec["com"])
    geometry = yourdfpy.Geometry(box=yourdfpy.Box(size=np.array(spec["box"], dtype=float)))
    material = yourdfpy.Material(name=f"{spec['name']}_colour",
                                 color=yourdfpy.Color(rgba=np.array(colour)))
    return yourdfpy.Link(
        name=spec["name"],
        inertial=yourdfpy.Inertial(
            origin=origin, mass=float(spec["mass"]), inertia=box_inertia(spec["mass"], spec["box"])
        ),
        visuals=[yourdfpy.Visual(name=f"{spec['name']}_visual", origin=origin, geometry=geometry,
                                 material=material)],
        collisions=[yourdfpy.Collision(name=f"{spec['name']}_collision", origin=origin, geometry=geometry)],
    )


def _add_jaws(gripper: dict, links: list, joints: list) -> None:
    """The gripper's two fingers (``[gripper.jaws]``): prismatic joints from the gripper's frame
    along +x and -x, the second a ``<mimic>`` of the first; q [m] is each finger's inner face's
    distance from the gripper's axis, so the opening is 2 q, from 0 to ``opening``."""
    spec = gripper["jaws"]
    thickness = float(spec["box"][0])
    for i, (joint, link) in enumerate(zip(spec["names"], spec["links"], strict=True)):
        links.append(_box_link({"name": link, "mass": spec["mass"], "box": spec["box"],
                                "com": [(1.0 if i == 0 else -1.0) * 0.5 * thickness, 0.0, spec["centre_z"]]},
                               _COLOURS[2]))
        joints.append(yourdfpy.Joint(
            name=joint, type="prismatic", parent=gripper["name"], child=link, origin=np.eye(4),
            axis=np.array([1.0 if i == 0 else -1.0, 0.0, 0.0]),
            limit=yourdfpy.Limit(effort=float(spec["effort"]), velocity=float(spec["velocity"]), lower=0.0,
                                 upper=0.5 * float(spec["opening"])),
            mimic=None if i == 0 else yourdfpy.Mimic(joint=spec["names"][0], multiplier=1.0, offset=0.0),
        ))


def build(params: dict, jaws: bool = False) -> yourdfpy.URDF:
    """Build the robot described by a parameter dictionary (see ed7220c.toml); ``jaws``: the
    gripper as a palm and two fingers on prismatic joints (``[gripper.palm]``, ``[gripper.jaws]``),
    else the rigid gripper (the paper's end effector)."""
    lengths = {k: v for k, v in params["lengths"].items() if k != "source"}
    links = [_box_link(params["base"], _COLOURS[0])]
    joints = []
    parent = params["base"]["name"]
    by_joint = {link["child_of"]: link for link in params["links"]}
    for i, row in enumerate(params["joints"]):
        child = by_joint[row["name"]]
        links.append(_box_link(child, _COLOURS[(i + 1) % len(_COLOURS)]))
        joints.append(
            yourdfpy.Joint(
                name=row["name"],
                type="revolute",
                parent=parent,
                child=child["name"],
                origin=dh_origin(
                    math.radians(row["alpha"]), _length(row["a"], lengths), _length(row["d"], lengths)
                ),
                axis=np.array([0.0, 0.0, 1.0]),
                limit=yourdfpy.Limit(
                    effort=float(row["effort"]),
                    velocity=float(row["velocity"]),
                    lower=math.radians(row["lower"]),
                    upper=math.radians(row["upper"]),
                ),
            )
        )
        parent = child["name"]
    gripper = params["gripper"]
    if jaws:
        links.append(_box_link({"name": gripper["name"], **gripper["palm"]}, _COLOURS[1]))
    else:
        links.append(_box_link(gripper, _COLOURS[1]))
    joints.append(
        yourdfpy.Joint(
            name=f"{gripper['name']}_fixed", type="fixed", parent=gripper["parent"],
            child=gripper["name"], origin=np.eye(4),
        )
    )
    if jaws:
        _add_jaws(gripper, links, joints)
    tool = params["tool"]
    links.append(yourdfpy.Link(name=tool["name"]))
    joints.append(
        yourdfpy.Joint(
            name=f"{tool['name']}_fixed", type="fixed", parent=tool["parent"], child=tool["name"],
            origin=_translation([0.0, 0.0, _length(tool["d"], lengths)]),
        )
    )
    robot = yourdfpy.Robot(name=params["name"], links=links, joints=joints)
    return yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)


def _write_mimics(root, robot) -> None:
    """Add the ``<mimic>`` elements yourdfpy's writer leaves out (it parses them, and has a
    writer for them that it never calls)."""
    for joint in robot.joints:
        if joint.mimic is None:
            continue
        element = root.find(f"joint[@name='{joint.name}']")
        etree.SubElement(element, "mimic", attrib={"joint": joint.mimic.joint,
                                                   "multiplier": repr(float(joint.mimic.multiplier)),
                                                   "offset": repr(float(joint.mimic.offset))})


def load_params(path) -> dict:
    """Read a parameter file."""
    with open(path, "rb") as f:
        return tomllib.load(f)


def generate_string(params_path, jaws: bool = False) -> str:
    """The URDF text generated from a parameter file, indented, with a header; ``jaws`` as for
    ``build``."""
    robot = build(load_params(params_path), jaws)
    root = robot.write_xml().getroot()
    _write_mimics(root, robot.robot)
    option = " with jaws" if jaws else ""
    root.insert(0, etree.Comment(
        f" generated by urdf/generate.py{option} from {Path(params_path).name}; edit that file, not this one "
    ))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8").decode()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("params", type=Path, help="parameter file (.toml)")
    parser.add_argument("out", type=Path, help="URDF to write")
    parser.add_argument("--jaws", action="store_true",
                        help="the gripper as a palm and two prismatic fingers (ed7220c_gripper.urdf)")
    args = parser.parse_args(argv)
    args.out.write_text(generate_string(args.params, args.jaws))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
