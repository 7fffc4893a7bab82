"""``--robot``: from a URDF path or a robot name to a ``Robot`` the laws can drive.

    from armlaws.sim.model.resolve import resolve
    arm = resolve("panda")          # Resolution: .robot, .plan, .notes()
    arm.robot.joint_names           # panda_joint1 ... panda_joint7

A spec is ``None`` (the bundled ED7220C), a URDF path, or a name of
``armlaws.sim.model.catalogue`` (``ur5``, ``panda``, ``kinova``, any example-robot-data
stem), optionally followed by ``@TIP_LINK`` to choose the chain of a branching
robot (``baxter@right_gripper``). Then, as ``armlaws.sim.model.kinematic_tree`` explains,
gripper fingers and movable joints off the chain are locked (at 0, or at the
limit nearest 0), unless ``lock`` names the locked joints instead; the
bundled ED7220C locks the wrist roll, as the paper. Kept continuous joints
become revolute joints without position limits, so ``nq == nv`` as eq. (10)
needs. Limits come from the URDF; a kept joint without an effort or velocity
limit (absent, or 0 as many URDFs write for "unknown") gets
``DEFAULT_EFFORT`` / ``DEFAULT_VELOCITY``, and ``notes()`` says so.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from armlaws import urdf as shipped_urdf
from armlaws.core.errors import ArmlawsError, ConfigError
from armlaws.sim.model.catalogue import DEFAULT_ROBOT, Entry, entries, find, package_dirs
from armlaws.sim.model.kinematic_tree import LockPlan, plan_locks, read_joints
from armlaws.sim.model.robot import Robot
from armlaws.sim.model.start import find_srdf
from armlaws.sim.model.urdf_check import build_model, check_shipped, check_urdf

# Defaults for a kept joint whose URDF gives no limit. Estimate: about twice
# the largest limits of the example-robot-data arms (UR10 shoulder 330 N m,
# Panda 87 N m; UR joints 3.15 rad/s, Panda 2.6 rad/s), so a missing limit
# does not bind before the URDF's real ones would on a comparable arm.
DEFAULT_EFFORT = {"revolute": 500.0, "continuous": 500.0, "prismatic": 2000.0}  # [N m] / [N]
DEFAULT_VELOCITY = {"revolute": 6.0, "continuous": 6.0, "prismatic": 2.0}  # [rad/s] / [m/s]
UNITS = {"effort": "N m, or N for a prismatic joint", "velocity": "rad/s, or m/s for a prismatic joint"}


@dataclass
class Resolution:
    """A loaded arm and how it was obtained.

    Attributes
    ----------
    robot : armlaws.sim.model.robot.Robot
    name : str
        The catalogue name, or the file stem of a path.
    plan : armlaws.sim.model.kinematic_tree.LockPlan
        Chain, locked joints and their reasons.
    defaults : dict of str to list of str
        ``{"effort": [joints], "velocity": [joints]}`` that got a default limit.
    """

    robot: Robot
    name: str
    plan: LockPlan
    defaults: dict = field(default_factory=dict)

    def notes(self) -> list:
        """One line per fact a user should see: locks, continuous joints, default limits."""
        r, p = self.robot, self.plan
        lines = [f"robot {self.name} ({r.urdf_path}): {r.nv} joints "
                 f"{', '.join(r.joint_names)}"]
        if p.locked:
            by_reason = {}
            for joint, reason in p.locked.items():
                by_reason.setdefault(reason, []).append(joint)
            how = "automatically" if p.automatic else "as set"
            lines.append(f"locked {how}: " + "; ".join(
                f"{', '.join(js)} ({reason})" for reason, js in by_reason.items()))
        if p.continuous:
            lines.append(f"continuous joints {', '.join(p.continuous)} loaded as revolute joints "
                         "without position limits (eq. 10 needs nq == nv)")
        lim = r.limits
        for kind, values in (("effort", lim.effort), ("velocity", lim.velocity)):
            joints = self.defaults.get(kind)
            if joints:
                given = ", ".join(f"{j} {values[r.joint_names.index(j)]:g}" for j in joints)
                lines.append(f"no {kind} limit in the URDF: using the default of "
                             f"armlaws.sim.model.resolve.DEFAULT_{kind.upper()} for {given} "
                             f"[{UNITS[kind]}]")
        return lines


def split_spec(spec) -> tuple:
    """``"baxter@right_gripper"`` -> ``("baxter", "right_gripper")``; no tip -> None."""
    if spec is None:
        return None, None
    text = str(spec)
    if "@" in text and not _is_file(text):
        name, tip = text.rsplit("@", 1)
        return name, tip or None
    return text, None


def _is_file(path) -> bool:
    """Whether ``path`` names a file; False for a name the system refuses (too long: a robot
    name of 300 characters is an unknown name, not an OSError)."""
    try:
        return Path(path).is_file()
    except OSError:
        return False


def _exists(path) -> bool:
    try:
        return os.path.lexists(path)
    except (OSError, ValueError):
        return False


def locate(spec):
    """The catalogue entry (``armlaws.sim.model.catalogue.Entry``) of a robot name or URDF path."""
    if spec is None:
        spec = DEFAULT_ROBOT
    path = Path(spec).expanduser()
    if path.suffix.lower() == ".urdf" or _is_file(path):  # check_urdf says if it is missing
        return Entry(path.stem, path, package_dirs())
    try:
        return find(str(spec))
    except ConfigError:
        # a folder, a FIFO, /dev/zero, a path too long: check_urdf says what it is
        if _exists(path) or os.sep in str(spec):
            return Entry(path.stem or str(path), path, package_dirs())
        raise


def resolve(spec=None, lock=None, tip=None, q_locked=None) -> Resolution:
    """Load the arm named by ``spec``.

    Parameters
    ----------
    spec : str or Path or None
        URDF path, robot name, either with ``@TIP_LINK``; None = the ED7220C.
    lock : iterable of str, optional
        Joints to lock, replacing the automatic choice; ``()`` locks none.
    tip : str, optional
        Link ending the chain (overrides an ``@TIP`` in ``spec``).
    q_locked : dict of str to float, optional
        Positions [rad or m] of locked joints (default 0, clamped to limits).

    Raises
    ------
    ConfigError
        Unknown name, missing file.
    URDFError
        Invalid URDF, floating base, closed chain or mimic joint kept, no
        movable joint, or an ambiguous chain.
    JointNotFound
        A locked joint or the tip does not exist.
    """
    name_spec, spec_tip = split_spec(spec)
    entry = locate(name_spec)
    name, path = entry.name, entry.path
    reason = "--lock"
    if lock is None and entry.lock is not None:
        lock, reason = entry.lock, entry.lock_reason
    if entry.bundled and shipped_urdf.ships(path):  # checked in full by the tests
        check_shipped(path)
    else:
        check_urdf(path)
    joints = read_joints(path)
    plan = plan_locks(path, joints, tip=tip or spec_tip, lock=lock, reason=reason)
    locked = tuple(plan.locked)
    # Pinocchio cannot lock a joint that shares its name with a link (so100's
    # "gripper"): such a joint is renamed in the model it builds.
    links = {j.child for j in joints} | {j.parent for j in joints}
    built_name = {j: f"{j}__locked" if j in links else j for j in locked}
    xml = _as_one_dof(path, built_name)
    full = build_model(path, xml)
    full.name = full.name or name
    defaults = _fill_limits(full, joints, built_name)
    ids = [full.getJointId(built_name[j]) for j in locked]
    q_full = pin.neutral(full)
    lo, hi = full.lowerPositionLimit, full.upperPositionLimit
    for j in locked:
        i = full.joints[full.getJointId(built_name[j])].idx_q
        q_full[i] = float(np.clip(0.0, lo[i], hi[i]))
    for j, value in (q_locked or {}).items():
        if j not in locked:
            raise ConfigError(f"q_locked names {j!r}, which is not a locked joint ({locked})")
        q_full[full.joints[full.getJointId(built_name[j])].idx_q] = float(value)
    model = pin.buildReducedModel(full, ids, q_full) if ids else full
    model.name = full.name
    robot = Robot(model, path, locked, q_full, entry.package_dirs, xml=xml, locked_ids=tuple(ids),
                  srdf=find_srdf(path))
    if entry.start_reason is not None:
        robot.start = (np.zeros(robot.nq), entry.start_reason)
    kept = set(robot.joint_names)
    defaults = {k: [j for j in v if j in kept] for k, v in defaults.items()}
    return Resolution(robot, name, plan, {k: v for k, v in defaults.items() if v})


def _as_one_dof(path, rename) -> str:
    """The URDF text with every continuous joint made revolute (limits are set after)
    and the joints of ``rename`` (old -> new name) renamed."""
    tree = etree.parse(str(path))
    for el in tree.getroot().iter("joint"):
        if el.getparent() is tree.getroot() and el.get("name") in rename:
            el.set("name", rename[el.get("name")])
        if el.get("type") != "continuous":
            continue
        el.set("type", "revolute")
        limit = el.find("limit")
        if limit is None:
            limit = etree.SubElement(el, "limit")
        limit.set("lower", "-1")
        limit.set("upper", "1")
        for attribute in ("effort", "velocity"):
            if limit.get(attribute) is None:
                limit.set(attribute, "0")
    return etree.tostring(tree, encoding="unicode")


def _fill_limits(model, joints, rename) -> dict:
    """Unbounded positions for continuous joints; default effort/velocity where missing."""
    lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    effort, velocity = model.effortLimit.copy(), model.velocityLimit.copy()
    missing = {"effort": [], "velocity": []}
    for j in joints:
        if not j.movable:
            continue
        i = model.joints[model.getJointId(rename.get(j.name, j.name))].idx_v
        if j.type == "continuous":
            lo[i], hi[i] = -np.inf, np.inf
        if j.effort is None:
            effort[i] = DEFAULT_EFFORT[j.type]
            missing["effort"].append(j.name)
        if j.velocity is None:
            velocity[i] = DEFAULT_VELOCITY[j.type]
            missing["velocity"].append(j.name)
    model.lowerPositionLimit, model.upperPositionLimit = lo, hi
    model.effortLimit, model.velocityLimit = effort, velocity
    return missing


def available(include_failures: bool = False) -> list:
    """What ``--robot`` can name: one row per description, for ``armlaws robots``.

    Each row is a dict with ``name``, ``aliases``, ``nv`` (kept joints),
    ``locked`` (joint -> reason), ``kind`` ("arm" when nothing but fingers or
    the paper's choice is locked, "chain" when joints off the chain are) and
    ``error`` (None, or why the description cannot be loaded; such rows only
    with ``include_failures``).
    """
    rows = []
    for entry in entries():
        row = {"name": entry.name, "aliases": list(entry.aliases), "path": str(entry.path),
               "nv": None, "locked": {}, "kind": None, "error": None, "description": entry.description}
        try:
            res = resolve(entry.name if entry.bundled else entry.path)  # a bundled robot: its own entry
        except ArmlawsError as exc:
            if not include_failures:
                continue
            row["error"] = str(exc).replace(str(entry.path) + ": ", "")
        else:
            row["nv"] = res.robot.nv
            row["locked"] = dict(res.plan.locked)
            off = [j for j, why in res.plan.locked.items() if why == "off the chain"]
            row["kind"] = "chain" if off else "arm"
        rows.append(row)
    return rows
