"""The ED7220C's gripper as a mechanism in a contact scene: two jaws on prismatic joints, and
the law that drives them.

The paper's arm ends in a rigid gripper (``urdf/ed7220c.urdf``), and so does every model the
laws use: the gripper is locked by default, and Table III does not change. Its mechanism is
``urdf/ed7220c_gripper.urdf`` (generated from the same ``urdf/ed7220c.toml`` with ``--jaws``): a
palm and two fingers, ``jaw_left`` and ``jaw_right``, prismatic along the hand's x, each
joint's q [m] the distance of its finger's inner face from the gripper's axis (the opening is
2 q, 0 to 65 mm), ``jaw_right`` a URDF ``<mimic>`` of ``jaw_left`` (one motor drives both
fingers through the linkage). Pinocchio 4.1's mimic joint (``JointModelMimic``) is refused by
ABA and ``computeMinverse``, which the contact step needs, so the scene loads the two jaws as
two joints (``mimic=False``) and the mimic is the law's: both jaws follow the same reference
with the same gains, which also centres a gripped block (equal gains, equal squeeze).

``mechanism(robot)`` is the arm with its jaws free, locked as ``robot`` is (the wrist roll);
``JawLaw`` is the gripper's position law with its motor's force limit: per jaw
F = kp (q_ref - q) - kd q', held inside the DC motor's envelope
F_s (-1 - q'/v_0) <= F <= F_s (1 - q'/v_0) (F_s the stall force, v_0 the no-load speed: the
jaw joints' URDF effort and velocity limits, estimates of ``[gripper.jaws]``), on jaws whose
inertia includes the motor's rotor through its gearing (``[gripper.jaws] armature``, 1.44 kg
each, the model's armature: it dominates the 30 g finger and keeps the motor's back-EMF
damping, F_s / v_0 = 400 N s/m, stable at a 1 ms step); ``Opening`` is
the opening the user commands over time, in mm (``Opening.from_mm``). A gripped block is
squeezed by kp times half the difference between its width and the commanded opening.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armlaws import urdf as shipped_urdf
from armlaws.core.errors import ConfigError
from armlaws.core.fields import Check, Number, SettingError, Settings, setting
from armlaws.core.io.toml_file import read_toml
from armlaws.sim.contact.arm_contact import ArmContact
from armlaws.sim.contact.scene import Scene
from armlaws.sim.contact.step import ContactStep
from armlaws.sim.model.collision import CollisionModel
from armlaws.sim.model.robot import Robot
from armlaws.sim.plant import same_dynamics

MECHANISM_URDF = "ed7220c_gripper.urdf"  # the ED7220C with its jaws (urdf/generate.py --jaws)
RIGID_URDF = "ed7220c.urdf"  # the same arm with the gripper rigid (the paper's)
JAWS = ("jaw_left", "jaw_right")  # the jaw joints; jaw_right mimics jaw_left in the URDF


@dataclass(frozen=True)
class JawLawSettings(Settings):
    """The gripper's position law (module docstring)."""

    label = "gripper law"
    stiffness: float = setting(2000.0, unit="N/m", check=Number(lo=0.0, lo_open=True),
                               help="kp: each jaw's force per metre short of its reference (a block "
                                    "10 mm wider than the commanded opening is squeezed with 10 N)")
    damping: float = setting(75.0, unit="N s/m", check=Number(lo=0.0),
                             help="kd: each jaw's force per m/s (0.7 of critical on a jaw of 1.47 kg, its "
                                  "finger and armature, at kp = 2000 N/m)")


class JawLaw:
    """Each jaw's force [N] toward its reference, inside its motor's envelope (module docstring).

    Parameters
    ----------
    stall : array, shape (2,)
        [N] each jaw's force at stall (its URDF effort limit).
    speed : array, shape (2,)
        [m/s] each jaw's no-load speed (its URDF velocity limit).
    settings : JawLawSettings
    """

    def __init__(self, stall, speed, settings: JawLawSettings | None = None):
        self.settings = JawLawSettings() if settings is None else settings
        self.stall = np.asarray(stall, dtype=float)
        self.speed = np.asarray(speed, dtype=float)

    def force(self, q_ref, q, v) -> np.ndarray:
        """[N] on each jaw along its axis, shape (2,); q_ref, q [m] and v [m/s] shape (2,)."""
        s = self.settings
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        wanted = s.stiffness * (np.asarray(q_ref, dtype=float) - q) - s.damping * v
        back_emf = self.stall * v / self.speed  # the motor's force lost to its speed
        # (the array's clip is np.clip's ufunc without its dispatch layer: the contact step calls it every step)
        return wanted.clip(-self.stall - back_emf, self.stall - back_emf)


@dataclass(frozen=True)
class Opening:
    """The commanded opening over time: ``values[i]`` [m] from ``times[i]`` [s] on (the first
    from t = 0), held between them."""

    times: tuple
    values: tuple

    @classmethod
    def from_mm(cls, schedule) -> Opening:
        """From ``[(t [s], opening [mm]), ...]``, the user's side; times increasing, the first 0."""
        pairs = [(float(t), float(mm)) for t, mm in schedule]
        if not pairs or pairs[0][0] != 0.0 or any(b[0] <= a[0] for a, b in zip(pairs, pairs[1:], strict=False)):
            raise ConfigError(f"gripper schedule {schedule!r}: expected (t [s], opening [mm]) pairs, times "
                              "increasing from 0")
        return cls(tuple(t for t, _ in pairs), tuple(mm * 1e-3 for _, mm in pairs))

    def at(self, t: float) -> float:
        """[m] the opening commanded at time t [s]."""
        return self.values[bisect.bisect_right(self.times, t) - 1]  # np.searchsorted's side="right", on the tuple


class OpeningSchedule(Check):
    """The gripper's commanded opening [mm] (``Experiment.gripper``): one opening, held from t = 0,
    or ``(t [s], opening [mm])`` pairs, times increasing from 0; normalized to a tuple of pairs."""

    expected = "one opening, or (t [s], opening) pairs with times increasing from 0, each opening >= 0"

    def __call__(self, value):
        if isinstance(value, bool):
            raise SettingError(self.expected)
        if isinstance(value, (int, float)):
            value = [(0.0, value)]
        if not isinstance(value, (list, tuple)) or not value:
            raise SettingError(self.expected)
        pairs = []
        for pair in value:
            if (not isinstance(pair, (list, tuple)) or len(pair) != 2
                    or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not np.isfinite(x) for x in pair)):
                raise SettingError(self.expected)
            pairs.append((float(pair[0]), float(pair[1])))
        if pairs[0][0] != 0.0 or any(b[0] <= a[0] for a, b in zip(pairs, pairs[1:], strict=False)) \
                or any(mm < 0.0 for _, mm in pairs):
            raise SettingError(self.expected)
        return tuple(pairs)


def parse_opening(text: str) -> tuple:
    """``--gripper``: ``MM`` (held) or ``T:MM,T:MM,...`` [s, mm], e.g. ``0:50,1.5:20``, as
    ``OpeningSchedule``'s pairs; ConfigError naming the text otherwise."""
    try:
        pairs = [tuple(float(x) for x in item.split(":")) for item in text.split(",")] if ":" in text else None
        value = float(text) if pairs is None else pairs
        return OpeningSchedule()(value)
    except (ValueError, SettingError):
        raise ConfigError(f"{text!r}: expected MM or T:MM,T:MM,... (an opening [mm] >= 0, or (t [s], opening [mm]) "
                          "pairs with times increasing from 0), e.g. 20 or 0:50,1.5:20") from None


def mechanism(robot) -> Robot:
    """The arm of ``robot`` (the bundled ED7220C's rigid model, locked as it is, with its joints'
    armature) with its jaws free: its q is the arm's, then ``jaw_left`` and ``jaw_right`` [m].
    ConfigError for another robot or a changed model (a payload or scaled links: the mechanism's
    file does not have them)."""
    rigid = shipped_urdf.file(RIGID_URDF)
    if not shipped_urdf.ships(robot.urdf_path) or robot.urdf_path.name != RIGID_URDF:
        raise ConfigError(f"the gripper's jaws are the bundled ED7220C's ({RIGID_URDF}); robot {robot.name!r} "
                          f"is {robot.urdf_path}")
    locked_at = _locked_at(robot)  # (it parses the robot's URDF once)
    reference = Robot.from_urdf(rigid, locked=robot.locked, q_locked=locked_at)
    reference.model.armature = robot.model.armature  # the joints' motors (--actuators) carry over
    if not same_dynamics(robot.model, reference.model):
        raise ConfigError("the gripper's jaws need the ED7220C's own model; this one was changed (a payload or "
                          "scaled links), which its mechanism's file does not have")
    path = shipped_urdf.file(MECHANISM_URDF)
    xml = path.read_text()
    full = pin.buildModelFromXML(xml)  # mimic=False: the two jaws as two joints (module docstring)
    ids = [full.getJointId(name) for name in robot.locked]
    q_full = pin.neutral(full)
    for name, angle in locked_at.items():
        q_full[full.joints[full.getJointId(name)].idx_q] = angle
    model = pin.buildReducedModel(full, ids, q_full) if ids else full
    model.name = full.name
    armature = float(read_toml(shipped_urdf.parameters("ed7220c"), "robot parameter file")["gripper"]["jaws"]
                     ["armature"])
    model.armature[:robot.nv] = robot.model.armature  # [kg m^2] the joints' motors, if the plant has them
    for name in JAWS:
        model.armature[model.joints[model.getJointId(name)].idx_v] = armature  # [kg] the motor's rotor, geared
    return Robot(model, path, robot.locked, q_full, xml=xml, locked_ids=tuple(ids), srdf=robot.srdf,
                 start=(np.concatenate([robot.start[0], np.zeros(len(JAWS))]), robot.start[1]))


def _locked_at(robot) -> dict:
    """The angles [rad] at which ``robot``'s locked joints are held."""
    full = pin.buildModelFromXML(robot.source_xml())
    return {name: float(robot.q_full[full.joints[full.getJointId(name)].idx_q]) for name in robot.locked}


class Gripper:
    """The jaws of a scene's arm and their law, stepped with the contact step.

    Parameters
    ----------
    model : pinocchio.Model
        The scene's model (it has the joints ``JAWS``).
    opening : Opening
        What the user commands.
    settings : JawLawSettings, optional
    """

    def __init__(self, model, opening: Opening, settings: JawLawSettings | None = None):
        ids = [model.getJointId(name) for name in JAWS]
        if any(i >= model.njoints for i in ids):
            raise ConfigError(f"the scene's model has no joints {', '.join(JAWS)}: load the arm with "
                              "armlaws.sim.contact.gripper.mechanism")
        self.q_index = np.array([model.joints[i].idx_q for i in ids])
        self.v_index = np.array([model.joints[i].idx_v for i in ids])
        self.upper = np.array(model.upperPositionLimit)[self.q_index]
        self.law = JawLaw(np.array(model.effortLimit)[self.v_index], np.array(model.velocityLimit)[self.v_index],
                          settings)
        self.opening = opening
        self._references = {}  # opening [m] -> the jaws' references for it (a schedule holds a few)

    def reference(self, t: float) -> np.ndarray:
        """[m] each jaw's reference at t [s]: half the commanded opening, within the jaws' travel."""
        return self._reference(t).copy()

    def _reference(self, t: float) -> np.ndarray:
        """``reference``'s array itself, kept for its opening (read, never written)."""
        opening = self.opening.at(t)
        q_ref = self._references.get(opening)
        if q_ref is None:
            q_ref = self._references[opening] = np.clip(np.full(len(JAWS), 0.5 * opening), 0.0, self.upper)
        return q_ref

    def force(self, t: float, q, v) -> np.ndarray:
        """[N] on the jaws at t [s] from the scene's q, v; shape (2,)."""
        return self.law.force(self._reference(t), q[self.q_index], v[self.v_index])


def attach(plant, opening: Opening, settings: JawLawSettings | None = None, q_start=None,
           objects=(), contact_settings=None) -> ArmContact:
    """Give ``plant`` (built with ``collisions="resolve"``) the gripper's jaws: its contact step
    becomes one on the same table, objects and contact settings with the arm's jaws free
    (``mechanism``), driven by ``JawLaw`` to ``opening``; the loop still steps the arm's joints
    only. ``q_start`` [rad] the arm's start (default its ``Robot.start``): the collision monitor's
    reference, where touching pairs are not checked; ``objects`` more objects for the scene;
    ``contact_settings`` (``ContactSettings``) the step's, default the plant's. Returns the new ``ArmContact`` (also
    ``plant.contact``, and the collision monitor's)."""
    old = plant.contact
    if old is None:
        raise ConfigError("the gripper's jaws need a plant that resolves contacts (collisions='resolve')")
    arm = mechanism(plant.robot)
    q_arm = plant.robot.start[0] if q_start is None else np.asarray(q_start, dtype=float)
    q_ref = np.concatenate([q_arm, np.full(len(JAWS), 0.5 * opening.at(0.0))])
    scene = Scene((*old.scene.objects, *objects), old.scene.table, robot=arm,
                  collisions=CollisionModel(arm, q_ref, old.scene.table.height))
    step = ContactStep(scene, old.contact.settings if contact_settings is None else contact_settings)
    contact = ArmContact(step, Gripper(scene.model, opening, settings))
    plant.contact = contact
    for monitor in plant.monitors:
        if getattr(monitor, "contact", None) is old:
            monitor.contact = contact
    return contact


def equip(plant, schedule, q_start=None) -> ArmContact:
    """``plant`` (resolving contacts) with the gripper's jaws driven to ``schedule``
    (``OpeningSchedule``'s pairs, [s, mm]) on any reference: ``attach`` after checking the
    openings against the jaws' travel; ConfigError in one line on a plant that does not resolve
    contacts or a robot without the jaws (``mechanism``)."""
    if plant.contact is None:
        raise ConfigError(f"gripper={_shown(schedule)}: the jaws need collisions='resolve' (simulate's contact "
                          "step drives them and holds what they grip)")
    try:
        contact = attach(plant, Opening.from_mm(schedule), q_start=q_start)
    except ConfigError as exc:  # a robot without the jaws: say which setting asked for them
        raise ConfigError(f"gripper={_shown(schedule)}: {exc}") from None
    travel = 2e3 * float(contact.gripper.upper.min())  # [mm] the opening's range (the jaws' URDF limits)
    wide = [mm for _, mm in schedule if mm > travel]
    if wide:  # (the plant is the refused run's: it is not used again)
        raise ConfigError(f"gripper={_shown(schedule)}: opening {wide[0]:g} mm exceeds the jaws' travel, 0 to "
                          f"{travel:g} mm")
    return contact


def _shown(schedule) -> str:
    """The schedule as ``--gripper`` takes it: ``MM`` or ``T:MM,...``."""
    if len(schedule) == 1:
        return f"{schedule[0][1]:g}"
    return ",".join(f"{t:g}:{mm:g}" for t, mm in schedule)
