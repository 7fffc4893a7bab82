"""What acts on the simulated arm besides the controller, as one frozen setting, and the plant it builds.

``PlantSettings`` is assembled from the registry (``registry.PERTURBATIONS``): a ``seed``, then
every field of every built-in effect's settings class, in registry order, with their units,
defaults, checks and options. A plug-in perturbation's fields join only when it is named
(``registry``'s docstring): ``settings_class(("bias",))`` is ``PlantSettings`` with the fields of
the plug-in ``bias`` after its own, and ``PlantSettings(bias=0.5)`` makes one (a key in a plug-in's
room picks that class), so a run without plug-ins never imports one.

Every perturbation is off by default but saturation, the physical arm's torque
limits (off on the paper's plant, ``IDEALIZED``); random ones draw from the generator
the ``Plant`` seeds with ``seed``, so the same settings and seed give the same trajectory.

``build_plant`` copies the robot first: model changes (payload, link scaling) reach the plant
only, never the controller's model. Effects act by stage (``perturbation.STAGES``): model
changes, then on the command (its delay: what a device does to the command it is sent), then the
joints' motors when the run models them, then on the torque the actuator (saturation), then the
joint (friction, disturbances); the sensors (the encoder) act on the measurement.
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict

import numpy as np

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Check, Integer, Number, OneOf, SettingError, Settings, check_keys, setting
from armlaws.core.registry import PluginError
from armlaws.sim import collision_monitor, joint_stops
from armlaws.sim.collision_monitor import CollisionMonitor
from armlaws.sim.contact import objects as contact_objects
from armlaws.sim.contact.arm_contact import ArmContact
from armlaws.sim.contact.scene import Scene, Table
from armlaws.sim.contact.step import ContactStep
from armlaws.sim.joint_stops import JointStops
from armlaws.sim.model.collision import CollisionModel
from armlaws.sim.perturbations import registry
from armlaws.sim.perturbations.registry import effects
from armlaws.sim.plant import Plant
from armlaws.sim.plant_effect import STAGES


class _TableHeight(Check):
    """The table's top: a number [m], "base" (the base's lowest collision point) or "none"."""

    expected = 'a height, "base" (the base\'s lowest collision point) or "none" (no table)'

    def __call__(self, value):
        if value in ("base", "none"):
            return value
        try:
            return Number()(value)
        except SettingError:
            raise SettingError(self.expected) from None


def _table_height(text: str):
    """``--table-height``: a number, or the words base and none."""
    if text in ("base", "none"):
        return text
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"--table-height {text!r}: expected a height [m], base or none") from None


# The physical arm's own limits and checks (not perturbations: on by default). The paper's
# idealized plant is joint_limits = "off", collisions = "off".
PHYSICAL = [
    ("seed", int, setting(0, unit="1", check=Integer(lo=0), flag="--seed",
                          help="seed of the plant's random effects (default 0)")),
    ("joint_limits", str, setting("enforce", check=OneOf(joint_stops.MODES), flag="--joint-limits",
                                  help="URDF position limits as hard stops (enforce, default), reported "
                                       "only (warn), or ignored as in the paper's plant (off)")),
    ("restitution", float, setting(0.0, unit="1", check=Number(lo=0.0, hi=1.0, hi_open=True),
                                   help="share of the speed into a joint stop that bounces back (0: inelastic)")),
    ("collisions", str, setting("warn", check=OneOf(collision_monitor.MODES), flag="--collisions",
                                help="self- and table collisions: report the first contacts (warn, default), "
                                     "end the run at the first (stop, exit status 3), resolve them by "
                                     "Pinocchio's constraint solver and report the first (resolve), or "
                                     "ignore (off)")),
    ("table_height", object, setting("base", unit="m", check=_TableHeight(), flag="--table-height",
                                     metavar="M|base|none", parse=_table_height,
                                     help="top of a table under the base (default base: the base's lowest "
                                          "collision point; none: no table)")),
    ("objects", tuple, setting((), unit="kg, m, 1", check=contact_objects.ObjectList(), flag="--object",
                               metavar="KIND[:KEY=VALUE]...", parse=contact_objects.parse, repeat=True,
                               help="an object on the table (block or cylinder: mass [kg], size or radius and "
                                    "height [m], friction [1], position [m], rpy [rad]) under collisions "
                                    "resolve; repeatable")),
    ("collision_stride", int, setting(1, unit="samples", check=Integer(lo=1),
                                      help="check collisions every this many logged samples (1: at the "
                                           "control period)")),
]


# the paper's plant: no stops, no contacts, ideal torque sources
IDEALIZED = {"joint_limits": "off", "collisions": "off", "saturation": False}


class _NamedPlugins(type):
    """``PlantSettings(bias=0.5)``: keys in a plug-in perturbation's room (``registry.owner``) make the
    settings class extended by that plug-in (``settings_class``), importing it; others are the
    dataclass's own (an unknown key is its TypeError, as before)."""

    def __call__(cls, *args, **kwargs):
        if set(kwargs) - set(cls.__dataclass_fields__):
            named = plugins_named(kwargs, cls.plugins)
            if named != cls.plugins:
                cls = settings_class(named)
        return super().__call__(*args, **kwargs)


class _PlantSettingsBase(Settings, metaclass=_NamedPlugins):
    """Methods of ``PlantSettings`` (its fields come from the registry)."""

    #: the plug-in perturbations whose fields this class has (``settings_class``), in registry order
    plugins = ()

    @classmethod
    def effects(cls) -> list:
        """The ``PlantEffect`` objects whose fields these settings have: the built-in ones, then the
        named plug-ins', in registry order."""
        return effects(cls.plugins)

    @classmethod
    def idealized(cls, **changes):
        """The paper's idealized plant (joints pass their limits, links pass through each other,
        ideal torque sources), with ``changes`` on top."""
        return cls(**{**IDEALIZED, **changes})

    def active(self) -> list:
        """Names of the perturbations switched on, in registry order."""
        return [e.name for e in self.effects() if e.active(self)]

    def describe(self) -> dict:
        """JSON-serialisable settings and the list of active perturbations."""
        d = asdict(self)
        d = {k: (np.asarray(v).tolist() if isinstance(v, (np.ndarray, tuple, list))
                 and k != "disturbances" else v) for k, v in d.items()}
        d["disturbances"] = [asdict(x) | {"joints": list(x.joints)} for x in self.disturbances]
        d["objects"] = [{"kind": contact_objects.kind_of(o), **asdict(o)} for o in self.objects]
        d["active"] = self.active()
        return d


def _fields_of(effect_list) -> list:
    out = []
    for effect in effect_list:
        for f in dataclasses.fields(effect.settings_class):
            default = dict(default=f.default) if f.default is not dataclasses.MISSING else \
                dict(default_factory=f.default_factory)
            out.append((f.name, f.type, dataclasses.field(metadata=f.metadata, **default)))
    return out


def _plant_settings_class():
    # __module__ in the namespace: pickling (sweep workers) finds the class here (3.10 and 3.11
    # have no module= argument)
    cls = dataclasses.make_dataclass("PlantSettings", [*PHYSICAL, *_fields_of(effects())],
                                     bases=(_PlantSettingsBase,), frozen=True, namespace={"__module__": __name__})
    cls.__doc__ = "Plant-side perturbations (all off by default): fields of every built-in effect."
    return cls


PlantSettings = _plant_settings_class()

# One class per set of named plug-ins, made once: settings of the same plug-ins are of one class,
# so they compare equal and pickle to the same class.
_EXTENDED: dict = {(): PlantSettings}


def _rebuild(plugins: tuple, values: dict):
    """Unpickle settings with plug-in fields: the plug-ins are named again (a sweep worker imports them)."""
    return settings_class(plugins)(**values)


def settings_class(plugins=()) -> type:
    """``PlantSettings`` with the fields of the plug-in perturbations ``plugins`` (names) after its
    own, in registry order (importing them: ``registry.plugin``, PluginError for one that is broken
    or unknown); ``()`` gives ``PlantSettings`` itself."""
    installed = registry.plugin_names()
    for name in plugins:
        if name in registry.PERTURBATIONS.broken:  # refused for its name, or failed to import before
            raise PluginError(registry.PERTURBATIONS.broken[name])
        if name not in installed:
            raise ConfigError(f"plug-in perturbation {name!r} is not installed; installed: "
                              f"{', '.join(installed) or 'none'}")
    key = tuple(n for n in installed if n in plugins)
    if key not in _EXTENDED:
        fields = _fields_of(registry.plugin(n) for n in key)

        def __reduce__(self):
            return _rebuild, (type(self).plugins, {f.name: getattr(self, f.name) for f in dataclasses.fields(self)})

        cls = dataclasses.make_dataclass("PlantSettings", fields, bases=(PlantSettings,), frozen=True,
                                         namespace={"__module__": __name__, "plugins": key,
                                                    "__reduce__": __reduce__})
        cls.__doc__ = f"PlantSettings with the fields of the plug-in perturbations {', '.join(key)}."
        _EXTENDED[key] = cls
    return _EXTENDED[key]


def plugins_named(keys, already=()) -> tuple:
    """The plug-in perturbations ``keys`` (settings keys that are not built-in fields) name, with
    ``already``, in registry order; nothing is imported."""
    named = set(already) | {registry.owner(k) for k in keys if k not in PlantSettings.__dataclass_fields__}
    return tuple(n for n in registry.plugin_names() if n in named)


def check_plant_keys(table: dict, where: str, source: str, extra=()) -> None:
    """``check_keys`` of a ``[plant]`` table: ``PlantSettings``' fields, those of the plug-ins its
    keys name (imported now), and ``extra`` (the preset's key); a misspelled plug-in key gets a
    "did you mean" too, and the plug-ins not named are listed by their keys."""
    others = [n for n in registry.plugin_names() if n not in plugins_named(table)]
    text = f"; or a plug-in perturbation's keys ({'; '.join(f'{n}, {n}_*' for n in others)})" if others else ""
    check_keys(table, [*extra, *field_names_for(table)], where, source, also=others, also_text=text)


def field_names_for(keys) -> list:
    """The ``[plant]`` keys a table with ``keys`` may have: ``PlantSettings``' fields, and those of
    the plug-ins ``keys`` name (imported now: a broken one is its one-line PluginError)."""
    return [f.name for f in dataclasses.fields(settings_class(plugins_named(keys)))]


def build_plant(robot, settings=None, physics_dt: float = 0.001, q_start=None, actuator=None,
                collisions=None) -> Plant:
    """The plant for ``robot`` under ``settings`` (``PlantSettings``; on a copy of the robot).

    Parameters
    ----------
    robot : armlaws.sim.model.robot.Robot
        The nominal arm (its effort limits are the ones saturation uses).
    settings : PlantSettings, optional
        Default: none of the perturbations; joint stops enforced, collisions reported.
    physics_dt : float
        [s] the physics step (the joint stops count time in steps).
    q_start : array, shape (nq,), optional
        [rad] the run's start: collision pairs already in contact there are not checked
        (default: the robot's default start).
    actuator : armlaws.sim.actuators.actuator.Actuator, optional
        The joints' motors: their armature goes into the plant's model, their torque limits
        act first on the commanded torque, in place of the effort-limit saturation. None: the
        torque sources are ideal but for that saturation (``settings.saturation``).
    collisions : armlaws.sim.model.collision.CollisionModel, optional
        The collision model to check, already built for this plant's model, start and table (the
        runs of a batch share one: ``armlaws.lab.batch``); default: built here.
    """
    settings = PlantSettings() if settings is None else settings
    on = [e for e in settings.effects() if e.active(settings)]
    plant_robot = robot.copy()
    for effect in on:
        if effect.stage == "model":
            plant_robot = effect.model(plant_robot, settings)
    hooks = []
    if actuator is not None:
        plant_robot.model.armature = actuator.armature()
    motors = actuator is not None and actuator.limits_torque
    for stage in STAGES[1:]:
        if stage == "actuator" and actuator is not None:  # the motors take the command as it arrives
            hooks.append(actuator)
        for effect in on:
            if effect.stage == stage and not (motors and effect.motors_replace):
                hooks += effect.hooks(plant_robot, settings)
    nyquist = 0.5 / physics_dt
    for d in settings.disturbances:
        if d.kind == "noise" and d.bandwidth > nyquist:
            raise ConfigError(f"disturbance bandwidth={d.bandwidth:g} Hz must not exceed {nyquist:g} Hz, the "
                              f"Nyquist frequency of physics_dt={physics_dt:g} s (the plant cannot represent it)")
    stops = None
    if settings.joint_limits != "off":
        stops = JointStops(plant_robot, settings.joint_limits, settings.restitution, physics_dt)
    monitors, contact = [], None
    if settings.objects and settings.collisions != "resolve":
        raise ConfigError(f"objects={', '.join(o.name for o in settings.objects)} need collisions='resolve' "
                          f"(the plant resolves their contacts); collisions={settings.collisions!r}")
    if settings.collisions != "off":
        q_ref = plant_robot.start[0] if q_start is None else q_start
        table = None if settings.table_height == "none" else settings.table_height
        model = CollisionModel(plant_robot, q_ref, table) if collisions is None else collisions
        monitors.append(CollisionMonitor(model, settings.collisions, settings.collision_stride))
        if settings.collisions == "resolve":
            if model.table_z is None:
                raise ConfigError("collisions='resolve' needs the table the arm and the objects stand on; "
                                  "table_height='none' gives none")
            scene = Scene(settings.objects, Table(height=model.table_z), robot=plant_robot, collisions=model)
            contact = ArmContact(ContactStep(scene))
            monitors[-1].contact = contact  # its summary reports what the contacts did
    return Plant(plant_robot, hooks, seed=int(settings.seed), stops=stops, monitors=monitors, contact=contact)
