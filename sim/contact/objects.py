"""The objects of a contact scene: rigid free bodies with a mass, a size, a friction coefficient
and a start pose.

``OBJECTS`` is the one table of object kinds (``block``, ``cylinder``); each entry carries its
settings class, whose fields have units. An object knows its inertia (uniform density) and the
points of its surface that may touch a flat table (``contact_points``): a block's 8 corners,
a cylinder's two rims as regular polygons of ``RIM_POINTS`` points. A flat face on a plane is
then exact (its corners carry the load); a cylinder rolling on its side rolls as a polygonal
prism (``docs/guide/contact.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Check, Number, Sequence, SettingError, Settings, Text, field_names, setting
from armlaws.core.registry import Registry

RIM_POINTS = 16  # points per rim of a cylinder [1]: the rim as a 16-gon (inscribed, 2 % short of the radius)


class _Object(Settings):
    """Fields every object has; subclasses add their size."""

    label = "object"

    def inertia(self) -> pin.Inertia:
        """Spatial inertia in the body frame (origin at the centroid) [kg, m]."""
        raise NotImplementedError

    def contact_points(self) -> np.ndarray:
        """Surface points that may touch a plane, in the body frame [m], shape (k, 3)."""
        raise NotImplementedError

    def geometry(self):
        """The collision shape (coal), centred on the body frame."""
        raise NotImplementedError

    def placement(self) -> pin.SE3:
        """The start pose: world from body (rotation from roll, pitch, yaw [rad])."""
        return pin.SE3(pin.rpy.rpyToMatrix(*self.rpy), np.array(self.position, dtype=float))


_POSITION = setting((0.0, 0.0, 0.0), unit="m", check=Sequence(Number(), length=3),
                    help="the centroid's start position in the world frame (x, y, z)")
_RPY = setting((0.0, 0.0, 0.0), unit="rad", check=Sequence(Number(), length=3),
               help="the start orientation as roll, pitch, yaw about the world's x, y, z")
_MASS = setting(0.05, unit="kg", check=Number(lo=0.0, lo_open=True),
                help="mass (default 0.05 kg: the 50 g block of a pick-and-place task)")
_FRICTION = setting(0.5, unit="1", check=Number(lo=0.0),
                    help="Coulomb friction coefficient against the table (default 0.5: estimate, wood or "
                         "plastic on wood)")


@dataclass(frozen=True)
class Block(_Object):
    """A rectangular block.

    size is (x, y, z) edge lengths [m] in the body frame; default a 30 mm cube.
    """

    name: str = setting("block", check=Text(), help="the object's name in logs and messages")
    mass: float = _MASS
    size: tuple = setting((0.03, 0.03, 0.03), unit="m", check=Sequence(Number(lo=0.0, lo_open=True), length=3),
                          help="edge lengths along the body's x, y, z (default a 30 mm cube)")
    friction: float = _FRICTION
    position: tuple = _POSITION
    rpy: tuple = _RPY

    def inertia(self) -> pin.Inertia:
        return pin.Inertia.FromBox(self.mass, *self.size)

    def geometry(self):
        return coal.Box(*self.size)

    def contact_points(self) -> np.ndarray:
        half = 0.5 * np.array(self.size)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half


@dataclass(frozen=True)
class Cylinder(_Object):
    """A solid cylinder whose axis is the body's z."""

    name: str = setting("cylinder", check=Text(), help="the object's name in logs and messages")
    mass: float = _MASS
    radius: float = setting(0.015, unit="m", check=Number(lo=0.0, lo_open=True), help="radius (default 15 mm)")
    height: float = setting(0.04, unit="m", check=Number(lo=0.0, lo_open=True),
                            help="length along the body's z (default 40 mm)")
    friction: float = _FRICTION
    position: tuple = _POSITION
    rpy: tuple = _RPY

    def inertia(self) -> pin.Inertia:
        return pin.Inertia.FromCylinder(self.mass, self.radius, self.height)

    def geometry(self):
        return coal.Cylinder(self.radius, self.height)

    def contact_points(self) -> np.ndarray:
        angles = 2.0 * np.pi * np.arange(RIM_POINTS) / RIM_POINTS
        rim = np.column_stack([self.radius * np.cos(angles), self.radius * np.sin(angles)])
        return np.vstack([np.column_stack([rim, np.full(RIM_POINTS, z)]) for z in (-0.5 * self.height,
                                                                                   0.5 * self.height)])


OBJECTS = Registry("object")
OBJECTS.add("block", Block, help="a rectangular block: mass [kg], size (x, y, z) [m], friction [-], pose")
OBJECTS.add("cylinder", Cylinder, help="a solid cylinder on its z axis: mass [kg], radius [m], height [m], "
                                       "friction [-], pose")


def make(kind: str, **fields) -> _Object:
    """An object of kind ``kind`` (a name of ``OBJECTS``) from its fields; ConfigError naming the
    kind or the field otherwise."""
    if not isinstance(kind, str) or kind not in OBJECTS:
        raise ConfigError(f"object kind={kind!r}; expected one of {OBJECTS.expected()}")
    return OBJECTS.load(kind)(**fields)


def kind_of(obj) -> str:
    """The name in ``OBJECTS`` of ``obj``'s kind."""
    return next(e.name for e in OBJECTS.entries() if e.target is type(obj))


def from_table(table: dict, index: int = 0) -> _Object:
    """An object from a table of its fields and ``kind`` (default ``block``); without ``name`` it
    is named after its kind and place in the list (``block0``). Unknown keys are named
    (``objects[0].colour``)."""
    fields = dict(table)
    kind = fields.pop("kind", "block")
    if not isinstance(kind, str) or kind not in OBJECTS:
        raise ConfigError(f"objects[{index}].kind={kind!r}; expected one of {OBJECTS.expected()}")
    cls = OBJECTS.load(kind)
    allowed = field_names(cls)
    for key in fields:
        if key not in allowed:
            raise ConfigError(f"unknown key 'objects[{index}].{key}'; expected one of kind, {', '.join(allowed)}")
    fields.setdefault("name", f"{kind}{index}")
    return cls(**fields)


class ObjectList(Check):
    """The objects of a scene: a list of objects or of tables of their fields (``from_table``)."""

    expected = "a list of object tables ([[plant.objects]] with kind = \"block\" or \"cylinder\")"

    def __call__(self, value):
        if isinstance(value, (dict, _Object)):
            value = [value]
        if not isinstance(value, (list, tuple)):
            raise SettingError(self.expected)
        out = []
        for i, item in enumerate(value):
            if isinstance(item, _Object):
                out.append(item)
            elif isinstance(item, dict):
                out.append(from_table(item, i))
            else:
                raise SettingError(self.expected)
        return tuple(out)


def parse(text: str) -> dict:
    """``KIND[:KEY=VALUE]...`` (``--object``), a vector's values joined by commas:
    ``block:mass=0.05:size=0.03,0.03,0.03:position=0.3,0,0.015`` [kg, m]; ConfigError otherwise."""
    kind, *pairs = text.split(":")
    out = {"kind": kind}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ConfigError(f"{text!r}: expected KIND[:KEY=VALUE]..., e.g. "
                              "block:mass=0.05:size=0.03,0.03,0.03:position=0.3,0,0.015")
        if key == "name":
            out[key] = value
            continue
        try:
            numbers = [float(x) for x in value.split(",")]
        except ValueError:
            raise ConfigError(f"{text!r}: {key}={value!r} must be a number or numbers joined by "
                              "commas") from None
        out[key] = numbers[0] if len(numbers) == 1 else tuple(numbers)  # the field's check says if it fits
    return out
