"""The joint tree of a URDF, and which joints an arm keeps.

Feedback linearization (eq. 10) needs ``nq == nv``: every kept joint is a
1-DoF joint that its own actuator drives. ``plan_locks`` reads a URDF's joints
and decides, before Pinocchio builds anything:

- the *chain*: the movable joints from the root to the tip. Without a tip
  given, the tip is the end of the longest branch of movable joints once
  gripper fingers are set aside; two branches of equal length (a bimanual
  robot, a quadruped) are an error that names the candidate tips;
- the joints locked automatically, each with its reason: gripper fingers
  (a joint whose name contains one of ``FINGER_WORDS``) and every movable
  joint off the chain;
- the chain's continuous joints, loaded as revolute joints without position
  limits (Pinocchio models a continuous joint by (cos, sin), nq = 2, nv = 1).

A URDF describes a tree, so a closed chain can only appear as a link with two
parent joints (invalid URDF) or as mimic joints (a coupled linkage). Both are
refused where they would be simulated, as are floating and planar joints
(floating base) and a chain with no movable joint. ``check_tree`` also refuses
what is not a tree at all: a cycle of joints (a link its own ancestor), a
second root, two joints with one name.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from armlaws.core.errors import JointNotFound, URDFError

MOVABLE = ("revolute", "prismatic", "continuous")
MULTI_DOF = ("floating", "planar")

# Joint names of gripper fingers, matched case-insensitively on the joint name
# (not the child link: so100 calls its wrist-roll link "gripper").
FINGER_WORDS = ("finger", "gripper", "jaw", "knuckle", "thumb", "claw")
_FINGER = re.compile("|".join(FINGER_WORDS), re.IGNORECASE)


@dataclass(frozen=True)
class URDFJoint:
    """One ``<joint>`` of a URDF, as written in the file."""

    name: str
    type: str  # URDF joint type
    parent: str  # parent link
    child: str  # child link
    mimic: str | None = None  # joint this one mimics
    effort: float | None = None  # [N m] or [N]; None when the URDF gives none
    velocity: float | None = None  # [rad/s] or [m/s]; None when the URDF gives none

    @property
    def movable(self) -> bool:
        return self.type in MOVABLE

    @property
    def finger(self) -> bool:
        return bool(_FINGER.search(self.name))


@dataclass(frozen=True)
class LockPlan:
    """What an arm keeps and locks.

    Attributes
    ----------
    chain : tuple of str
        Kept movable joints, root to tip.
    tip : str
        Link at the end of the chain (the child of its last joint).
    locked : dict of str to str
        Locked joint -> reason ("gripper finger", "off the chain", "--lock").
    continuous : tuple of str
        Kept continuous joints (loaded as revolute joints without limits).
    automatic : bool
        False when the locked joints were given by the user.
    """

    chain: tuple
    tip: str
    locked: dict = field(default_factory=dict)
    continuous: tuple = ()
    automatic: bool = True


def read_joints(path) -> list:
    """The joints of a URDF file in file order, as ``URDFJoint``."""
    path = Path(path)
    try:
        root = etree.parse(str(path)).getroot()
    except (OSError, etree.XMLSyntaxError) as exc:
        raise URDFError(path, None, f"cannot read the URDF ({exc})") from None
    joints = []
    for el in root.iter("joint"):
        if el.getparent() is not root:  # e.g. <joint> inside <transmission>
            continue
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None:
            raise URDFError(path, f"joint {el.get('name')!r}", "needs <parent> and <child> links")
        mimic = el.find("mimic")
        limit = el.find("limit")
        joints.append(URDFJoint(
            name=el.get("name"), type=el.get("type"), parent=parent.get("link"),
            child=child.get("link"), mimic=None if mimic is None else mimic.get("joint"),
            effort=_positive(path, el, limit, "effort"), velocity=_positive(path, el, limit, "velocity"),
        ))
    return joints


def _positive(path, joint, limit, attribute):
    """A limit attribute as a float; None if absent or <= 0 (URDFs write 0 for 'unknown');
    URDFError if it is not a finite number."""
    if limit is None or limit.get(attribute) is None:
        return None
    try:
        value = float(limit.get(attribute))
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise URDFError(path, f"joint {joint.get('name')!r} <limit> {attribute}",
                        f"{limit.get(attribute)!r} must be a finite number")
    return value if value > 0 else None


def check_tree(path, joints, links=None) -> None:
    """Refuse what is not one open tree of known joint types.

    Parameters
    ----------
    path : str or Path
        The URDF, for messages.
    joints : list of URDFJoint
        From ``read_joints``.
    links : iterable of str, optional
        Every link the file defines (a link no joint attaches is then a second root).

    Raises
    ------
    URDFError
        Two joints with one name, a closed chain (a link with two parent joints), a cycle of
        joints, more than one root link, a multi-DoF joint (floating base), an unknown joint
        type.
    """
    parents, seen = {}, {}
    for j in joints:
        if j.name in seen:
            raise URDFError(path, f"joint {j.name!r}", "defined twice; joint names must be unique")
        seen[j.name] = j
        if j.child in parents:
            raise URDFError(
                path, f"link {j.child!r}",
                f"closed kinematic chain: it is the child of joints {parents[j.child]!r} and "
                f"{j.name!r}; armlaws simulates open chains only",
            )
        parents[j.child] = j.name
        if j.type in MULTI_DOF:
            raise URDFError(
                path, f"joint {j.name!r}",
                f"type {j.type!r} is a floating base; armlaws needs a fixed-base arm whose "
                "joints are 1-DoF (revolute, prismatic or continuous)",
            )
        if j.type not in MOVABLE and j.type != "fixed":
            raise URDFError(path, f"joint {j.name!r}", f"unknown joint type {j.type!r}")
    _check_acyclic(path, joints)
    every = set(links or ()) | {j.parent for j in joints} | {j.child for j in joints}
    roots = sorted(every - set(parents))
    if len(roots) > 1:
        raise URDFError(path, None, f"{len(roots)} root links ({', '.join(roots)}): a URDF is one tree, "
                        "every link but the root must be the child of a joint")


def _check_acyclic(path, joints) -> None:
    """URDFError naming the joints of a cycle (each link has one parent joint at most here)."""
    by_child = {j.child: j for j in joints}
    done = set()
    for start in by_child:
        walk, link = [], start
        while link in by_child and link not in done:
            if link in walk:
                cycle = walk[walk.index(link):]
                names = [by_child[k].name for k in reversed(cycle)]
                raise URDFError(path, f"link {link!r}",
                                f"joint cycle {' -> '.join(names + names[:1])}: the link is its own "
                                "ancestor; a URDF is a tree")
            walk.append(link)
            link = by_child[link].parent
        done.update(walk)


def _paths(joints):
    """For each link, the joints from the root to it (root first); ``check_tree`` first."""
    by_child = {j.child: j for j in joints}
    memo = {}
    links = {j.child for j in joints} | {j.parent for j in joints}
    for link in links:
        up = []  # iterative: a long chain must not hit Python's recursion limit
        while link not in memo and link in by_child:
            up.append(link)
            link = by_child[link].parent
        base = memo.setdefault(link, ())
        for k in reversed(up):
            base = memo[k] = base + (by_child[k],)
    return {link: memo[link] for link in links}


def plan_locks(path, joints, tip=None, lock=None, reason="--lock") -> LockPlan:
    """Choose the chain and the locked joints of an arm.

    Parameters
    ----------
    path : str or Path
        The URDF, for messages.
    joints : list of URDFJoint
        From ``read_joints``.
    tip : str, optional
        Link ending the chain (default: the end of the longest branch).
    lock : iterable of str, optional
        Joints to lock, replacing the automatic choice (then every other
        movable joint is kept, and ``tip`` is ignored).
    reason : str
        Why the joints of ``lock`` are locked, for the notes.

    Raises
    ------
    URDFError
        Floating base, closed chain, a kept mimic joint, no movable joint, or
        two longest branches (give a tip).
    JointNotFound
        A locked joint or the tip does not exist.
    """
    check_tree(path, joints)
    movable = [j for j in joints if j.movable]
    names = [j.name for j in movable]
    if not movable:
        raise URDFError(path, None, "no movable joint (revolute, prismatic or continuous)")
    paths = _paths(joints)
    if lock is not None:
        lock = tuple(lock)
        for name in lock:
            if name not in names:
                raise JointNotFound(name, names)
        kept = [j for j in movable if j.name not in lock]
        locked = dict.fromkeys(lock, reason)
        tip_link = kept[-1].child if kept else ""
        automatic = False
    else:
        if tip is not None:
            if tip not in paths:
                raise JointNotFound(tip, sorted(paths), what="link")
            kept = [j for j in paths[tip] if j.movable]
        else:
            kept = _longest_branch(path, paths)
        tip_link = tip if tip is not None else (kept[-1].child if kept else "")
        on_chain = {j.name for j in kept}
        locked = {j.name: "gripper finger" if j.finger else "off the chain"
                  for j in movable if j.name not in on_chain}
        automatic = True
    if not kept:
        raise URDFError(path, None, f"locking {', '.join(locked)} leaves no movable joint")
    for j in kept:
        if j.mimic is not None:
            raise URDFError(
                path, f"joint {j.name!r}",
                f"joint {j.name!r} mimics {j.mimic!r}: a coupled (closed) linkage, which eq. (10) "
                f"cannot drive joint by joint; lock {j.name} with --lock",
            )
    continuous = tuple(j.name for j in kept if j.type == "continuous")
    return LockPlan(tuple(j.name for j in kept), tip_link, locked, continuous, automatic)


def _longest_branch(path, paths):
    """Movable non-finger joints of the longest root-to-link path; URDFError on a tie."""
    best, ends = 0, {}
    for joints in paths.values():
        chain = tuple(j for j in joints if j.movable and not j.finger)
        if not chain:
            continue
        n = len(chain)
        if n > best:
            best, ends = n, {}
        if n == best:
            ends[chain[-1].name] = chain
    if not ends:  # only fingers move: keep them
        return [j for j in max(paths.values(), key=lambda js: sum(j.movable for j in js))
                if j.movable]
    if len(ends) > 1:
        tips = sorted(chain[-1].child for chain in ends.values())
        raise URDFError(
            path, None,
            f"{len(ends)} branches tie with {best} movable joints each (tips {', '.join(tips)}); "
            f"choose one by appending @TIP_LINK to the robot, e.g. @{tips[0]}",
        )
    return list(next(iter(ends.values())))
