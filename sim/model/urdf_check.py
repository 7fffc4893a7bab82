"""Check a URDF before Pinocchio sees it.

Pinocchio accepts many broken descriptions silently (a missing inertial
becomes a massless link, a negative inertia an unphysical one, a NaN in an
inertial origin drops the inertial) or fails deep inside its parser with a
generic message and lines of its own on stderr. ``check_urdf`` first checks
the structure on the XML (``check_structure``: unique link and joint names,
links that exist, one tree without cycles, every number finite, axes
non-zero, lower <= upper), then reads the file with ``yourdfpy``, runs its
validation, then checks the physics of every link a movable joint carries,
and raises ``URDFError`` naming the file and the element. ``build_model``
builds the Pinocchio model with urdfdom's own error lines captured, so what
still fails there is one ``URDFError`` too.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from armlaws.core import stops
from armlaws.core.caps import ENVIRONMENT, check_memory, limit
from armlaws.core.errors import ConfigError, URDFError
from armlaws.core.io.input_file import InputFileError, check_input, check_name, read_input
from armlaws.sim.model.kinematic_tree import MOVABLE, check_tree, read_joints

# Numeric attributes of URDF elements: element tag -> attribute -> (how many numbers, unit).
_ANGLE_OR_LENGTH = "rad, or m for a prismatic joint"
NUMBERS = {
    "origin": {"xyz": (3, "m"), "rpy": (3, "rad")},
    "axis": {"xyz": (3, "1")},
    "limit": {"lower": (1, _ANGLE_OR_LENGTH), "upper": (1, _ANGLE_OR_LENGTH),
              "effort": (1, "N m, or N for a prismatic joint"),
              "velocity": (1, "rad/s, or m/s for a prismatic joint")},
    "dynamics": {"damping": (1, "N m s/rad"), "friction": (1, "N m")},
    "mimic": {"multiplier": (1, "1"), "offset": (1, _ANGLE_OR_LENGTH)},
    "safety_controller": {"soft_lower_limit": (1, _ANGLE_OR_LENGTH),
                          "soft_upper_limit": (1, _ANGLE_OR_LENGTH),
                          "k_position": (1, "1/s"), "k_velocity": (1, "N m s/rad")},
    "calibration": {"rising": (1, _ANGLE_OR_LENGTH), "falling": (1, _ANGLE_OR_LENGTH)},
    "mass": {"value": (1, "kg")},
    "inertia": {k: (1, "kg m^2") for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "box": {"size": (3, "m")},
    "cylinder": {"radius": (1, "m"), "length": (1, "m")},
    "sphere": {"radius": (1, "m")},
    "mesh": {"scale": (3, "1")},
}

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


def _numbers(path, where, el) -> None:
    """URDFError unless every numeric attribute of ``el`` (see ``NUMBERS``) is finite."""
    for attribute, (count, unit) in NUMBERS.get(el.tag, {}).items():
        text = el.get(attribute)
        if text is None:
            continue
        try:
            values = [float(x) for x in text.split()]
        except ValueError:
            values = None
        if values is None or len(values) != count or not all(map(math.isfinite, values)):
            what = "a finite number" if count == 1 else f"{count} finite numbers"
            raise URDFError(path, f"{where} <{el.tag}> {attribute}", f"{text!r} must be {what} [{unit}]")


def _named(path, elements, kind) -> dict:
    """name -> element of the links (or joints); URDFError for a missing or repeated name."""
    named = {}
    for el in elements:
        name = el.get("name")
        if not name:
            raise URDFError(path, f"{kind} on line {el.sourceline}", "has no name")
        if name in named:
            raise URDFError(path, f"{kind} {name!r}",
                            f"defined twice (lines {named[name].sourceline} and {el.sourceline}); "
                            f"{kind} names must be unique")
        named[name] = el
    return named


def check_structure(path, root) -> None:
    """Refuse what Pinocchio misreads or fails on obscurely, from the XML alone.

    Parameters
    ----------
    path : str or Path
        The URDF file, for the message.
    root : lxml.etree._Element
        Its ``<robot>`` element.

    Raises
    ------
    URDFError
        Two links or two joints with one name, an unnamed one, a joint whose
        parent or child link is not defined, a link attached to nothing (a
        second root), a closed chain or a cycle of joints, a floating base, a
        number that is not finite (origin, axis, limits, mass, inertia,
        geometry...), an all-zero axis of a moving joint, or ``lower > upper``.
    """
    links = _named(path, root.findall("link"), "link")
    joints = _named(path, root.findall("joint"), "joint")
    for kind, elements in (("link", links), ("joint", joints)):
        for name, el in elements.items():
            for sub in el.iter():
                _numbers(path, f"{kind} {name!r}", sub)
    for name, el in joints.items():
        for end in ("parent", "child"):
            sub = el.find(end)
            link = None if sub is None else sub.get("link")
            if link is not None and link not in links:
                raise URDFError(path, f"joint {name!r}", f"{end} link {link!r} is not defined")
        axis = el.find("axis")
        if el.get("type") in MOVABLE and axis is not None and axis.get("xyz") is not None \
                and not any(float(x) for x in axis.get("xyz").split()):
            raise URDFError(path, f"joint {name!r} <axis>", f"xyz={axis.get('xyz')!r} must be a non-zero "
                            "direction (a fixed joint's axis is ignored, a moving one's is not)")
        limit = el.find("limit")
        if el.get("type") in ("revolute", "prismatic") and limit is not None:
            lower, upper = float(limit.get("lower", 0.0)), float(limit.get("upper", 0.0))
            if lower > upper:
                raise URDFError(path, f"joint {name!r} <limit>", f"lower={lower:g} > upper={upper:g}")
    check_tree(path, read_joints(path), links)


@contextlib.contextmanager
def _captured_stderr():
    """Collect what C++ code writes on file descriptor 2 (urdfdom's "Error: ..." lines).

    Yields a list that holds the captured lines once the block ends.
    """
    lines = []
    with tempfile.TemporaryFile(mode="w+b") as sink:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(sink.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            lines.extend(ln.strip() for ln in sink.read().decode(errors="replace").splitlines() if ln.strip())


def build_model(path, xml: str | None = None):
    """Pinocchio's model of a URDF (``xml``: its text, possibly edited; None reads ``path``).

    Raises
    ------
    URDFError
        Pinocchio refuses the description; the message carries urdfdom's
        first error line instead of letting it print its own lines.
    """
    with _captured_stderr() as lines:
        try:
            model = pin.buildModelFromXML(xml) if xml is not None else pin.buildModelFromUrdf(str(path))
        except (ValueError, RuntimeError) as exc:
            error = exc
        else:
            error = None
    if error is not None:
        why = next((ln.removeprefix("Error:").strip() for ln in lines if ln.startswith("Error:")), None)
        raise URDFError(path, None, f"Pinocchio cannot build the model ({why or error})") from None
    for line in lines:  # warnings of a model that built: keep them visible
        print(line, file=sys.stderr)
    try:
        check_memory(DATA_COPIES * data_bytes(model.nv), f"a model of {model.nv} joints ({DATA_COPIES} Pinocchio "
                     "Data of it in a run)")
    except ConfigError as exc:
        raise URDFError(path, None, str(exc)) from None
    return model


# A Pinocchio Data grows as nv^3 (its per-joint nv x nv blocks). Measured with Pinocchio 4.1 on
# revolute chains: 34 MB at nv = 100, 235 MB at nv = 200 (about 30 nv^3 bytes).
DATA_BYTES_PER_NV3 = 32
# Data a run creates: the robot's, the controller's copy, the plant's, their gravity-free twins
# (measured: a PD run of a 500-joint chain reached 24 GB, about 6 of 3.9 GB), with a margin.
DATA_COPIES = 8


def data_bytes(nv: int) -> int:
    """[B] estimated memory of one ``pinocchio.Data`` of a model with ``nv`` joints."""
    return DATA_BYTES_PER_NV3 * nv ** 3


# No entities, no network, libxml2's own depth and size guards on (huge_tree=False).
_PARSER = dict(resolve_entities=False, no_network=True, huge_tree=False, remove_comments=True)


def check_size(path, root) -> None:
    """URDFError when the XML nests deeper than ``ARMLAWS_MAX_NESTING`` or has more links or joints
    than ``ARMLAWS_MAX_URDF_LINKS`` (``armlaws.core.caps``): Pinocchio and urdfdom recurse once per
    link of a chain, and a chain of 5,000 links overflows their stack (a crash, no message)."""
    most = limit("max_nesting")
    depth = 0
    for event, _ in etree.iterwalk(root, events=("start", "end")):
        depth += 1 if event == "start" else -1
        if depth > most:
            raise URDFError(path, None, f"elements nest deeper than {most} levels; the limit is {most} "
                                        f"({ENVIRONMENT['max_nesting']} raises it)")
    cap = limit("max_urdf_links")
    for kind in ("link", "joint"):
        count = sum(1 for _ in root.iterchildren(kind))
        if count > cap:
            raise URDFError(path, None, f"{count:,} {kind}s; the limit is {cap:,} "
                                        f"({ENVIRONMENT['max_urdf_links']} raises it)")


def shown_path(path) -> str:
    """A path as a message shows it: cut to 80 characters when longer."""
    text = str(path).replace("\x00", "\\x00")
    return text if len(text) <= 80 else f"{text[:60]}... ({len(text)} characters)"


def read_urdf(path):
    """The ``<robot>`` element of the URDF file ``path``, read by
    ``armlaws.core.io.input_file.read_input`` (a regular file within the size limit) and checked
    by ``check_size`` before anything else parses it.

    Raises
    ------
    URDFError
        Not a readable regular file, too large, not XML, not ``<robot>``, too deep or too many links.
    """
    try:
        check_name(path, "URDF")
        if not os.path.lexists(path):
            raise URDFError(path, None, "file not found")
        raw = read_input(path, "URDF")
    except InputFileError as exc:
        raise URDFError(shown_path(path), None, exc.reason.removeprefix("cannot be read: ")) from None
    try:
        root = etree.fromstring(raw, etree.XMLParser(**_PARSER))
    except etree.XMLSyntaxError as exc:
        raise URDFError(path, f"XML line {exc.lineno}", str(exc.msg)) from None
    if root is None or root.tag != "robot":
        raise URDFError(path, None, f"the root element is <{getattr(root, 'tag', None)}>, not <robot>")
    check_size(path, root)
    return root


def check_urdf(path) -> yourdfpy.URDF:  # noqa: F821 (yourdfpy imported lazily)
    """Validate a URDF file and return the parsed ``yourdfpy.URDF``.

    Raises
    ------
    URDFError
        The file is missing, is not a regular file, is too large (``read_urdf``), is not XML,
        nests too deep or has too many links (``check_size``), fails ``check_structure``, is not a
        valid URDF, or a link moved by a joint has no inertial, a
        non-positive mass, or an inertia that is not positive definite.
    """
    # trimesh (which yourdfpy loads) catches every exception of its own optional imports, a Ctrl-C
    # or a stop signal included: they wait until it is loaded
    with stops.held():
        import yourdfpy  # yourdfpy loads trimesh (about 0.5 s): only when a URDF is checked

    root = read_urdf(path)
    path = Path(path)
    check_structure(path, root)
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


def check_shipped(path) -> None:
    """The checks of a URDF shipped inside armlaws (``armlaws.urdf.ships``): its file, XML, size
    and structure (``read_urdf``, ``check_structure``), as ``check_urdf`` makes them first. The
    rest of ``check_urdf`` (yourdfpy's validation, the inertials) is made on every shipped file by
    the tests (``tests/sim/test_startup.py``), so a run of the bundled arm does not load yourdfpy
    and trimesh (0.5-0.7 s of the start-up)."""
    check_structure(Path(path), read_urdf(path))


def mesh_candidates(filename: str, urdf_dir, package_dirs) -> list:
    """Where a ``<mesh filename=...>`` may be read from: ``package://PKG/REST`` in each package
    folder, ``file://`` and absolute paths as they are, a relative path beside the URDF and in
    each package folder (as Pinocchio looks them up)."""
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        return [Path(d) / rest for d in package_dirs]
    if filename.startswith("file://"):
        return [Path(filename[len("file://"):])]
    if Path(filename).is_absolute():
        return [Path(filename)]
    return [Path(urdf_dir) / filename] + [Path(d) / filename for d in package_dirs]


def check_meshes(path, xml: str | None, package_dirs, tag: str = "collision") -> None:
    """URDFError unless every mesh file the URDF's ``<tag>`` elements name, where it exists, is
    a regular file within ``ARMLAWS_MAX_INPUT_BYTES`` (``armlaws.core.io.input_file``): the mesh
    loader would read ``/dev/zero`` or a FIFO forever. A mesh found nowhere is left to the
    loader's own message."""
    try:
        root = etree.fromstring(xml.encode(), etree.XMLParser(**_PARSER)) if xml is not None else read_urdf(path)
    except etree.XMLSyntaxError as exc:
        raise URDFError(path, f"XML line {exc.lineno}", str(exc.msg)) from None
    for el in root.iter(tag):
        for mesh in el.iter("mesh"):
            filename = mesh.get("filename") or ""
            for candidate in mesh_candidates(filename, Path(path).parent, package_dirs):
                try:
                    exists = os.path.lexists(candidate)
                except (OSError, ValueError):
                    exists = False
                if exists:
                    try:
                        check_input(candidate, "mesh")
                    except InputFileError as exc:
                        raise URDFError(path, f"{tag} mesh {shown_path(filename)}",
                                        f"{shown_path(candidate)} {exc.reason}") from None
                    break


def library_message(exc) -> str:
    """One line from a C++ library's multi-line error (coal's mesh loader writes "From file: ...
    in function: ... at line: ... message: ... Hint: ..."): the message lines, joined."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    start = next((i for i, ln in enumerate(lines) if ln.startswith("message:")), None)
    if start is None:
        return lines[0] if lines else type(exc).__name__
    body = [lines[start].removeprefix("message:").strip()]
    body += [ln for ln in lines[start + 1:] if not ln.startswith("Hint:")]
    return "; ".join(b.rstrip(".") for b in body if b)
