"""The plant perturbations by name: one table (``PERTURBATIONS``) for settings, options and studies.

Each entry's object is a ``PlantEffect`` (``perturbation``): its settings fields become fields of
``PlantSettings`` (the ``[plant]`` table of an experiment file, the ``--saturate``, ``--viscous``,
... options), and its scenarios rows of ``armlaws robustness``. The order here is the order of
``PlantSettings``' fields, of ``active()`` and of the robustness scenarios. Adding a perturbation
is one file (its settings, hook and effect) and one line here.

Another package adds one through the entry-point group ``armlaws.perturbations``; it is imported
only when it is named, which its name alone tells without importing it: a plug-in named ``bias``
owns the settings keys ``bias`` and ``bias_*``, the options ``--bias`` and ``--bias-*`` and the
robustness scenarios ``bias``, ``bias_*`` and ``bias-*`` (``owner``). A key, option or scenario in that room names the
plug-in; ``--help`` names all of them. Named, its fields extend ``PlantSettings``
(``armlaws.sim.perturbations.settings.settings_class``). A plug-in that cannot be loaded, or
breaks the contract (``plugin``), is refused in one line naming its distribution
(``PERTURBATIONS.broken``), when named; the built-in effects are never affected.
"""

from __future__ import annotations

import dataclasses

from armlaws.core.fields import Settings
from armlaws.core.registry import PluginError, Registry
from armlaws.sim.plant_effect import PlantEffect

PERTURBATIONS = Registry("perturbation", entry_points="armlaws.perturbations")
PERTURBATIONS.add("saturation", "armlaws.sim.perturbations.saturation:EFFECT",
                  help="clip the torque at the (scaled) effort limits")
PERTURBATIONS.add("friction", "armlaws.sim.perturbations.friction:EFFECT",
                  help="viscous and Coulomb joint friction")
PERTURBATIONS.add("payload", "armlaws.sim.perturbations.payload:EFFECT",
                  help="a point mass at a frame, in the plant's model only")
PERTURBATIONS.add("link_mass_scale", "armlaws.sim.perturbations.link_mass:EFFECT",
                  help="link masses and inertias scaled in the plant's model only")
PERTURBATIONS.add("disturbances", "armlaws.sim.perturbations.disturbance:EFFECT",
                  help="torque steps, pulses and band-limited noise on chosen joints")
PERTURBATIONS.add("encoder", "armlaws.sim.sensing.encoder:EFFECT",
                  help="noise and quantization of the measured q and v")
PERTURBATIONS.add("counts", "armlaws.sim.sensing.counts:EFFECT",
                  help="encoder counts per joint instead of q and v (v not measured)")
PERTURBATIONS.add("measurement_delay", "armlaws.sim.sensing.measurement_delay:EFFECT",
                  help="the controller sees the measurement of some time ago")
PERTURBATIONS.add("actuation_delay", "armlaws.sim.sensing.actuation_delay:EFFECT",
                  help="the joints receive the torque of some time ago (physics grid), with jitter")


def builtin() -> tuple:
    """The names of the built-in effects (this package's), in registry order: always loaded."""
    return tuple(e.name for e in PERTURBATIONS.entries() if e.distribution == "armlaws")


def effects(plugins=()) -> list:
    """The built-in ``PlantEffect`` objects, then those of the plug-ins ``plugins`` (names), in
    registry order."""
    return [PERTURBATIONS.load(n) for n in builtin()] + [plugin(n) for n in plugin_names() if n in plugins]


def _room(name: str) -> tuple:
    """A plug-in's keys, options and scenarios: ``(key prefix, option prefix)``, each taken alone or
    followed by ``_`` / ``-`` and more."""
    return name, "--" + name.replace("_", "-")


def in_room(name: str, word: str) -> bool:
    """Whether ``word`` (a key, an option, a scenario) is in the plug-in ``name``'s room."""
    key, flag = _room(name)
    if word.startswith("--no-"):  # --no-bias-hold: a boolean option's negation
        word = "--" + word[5:]
    return any(word == p or word.startswith(p + sep) for p, sep in ((key, "_"), (flag, "-"), (key, "-")))


def plugin_names() -> tuple:
    """The plug-in perturbations installed (entry points, none imported), in registry order, those
    that fail to import included (naming one reports it); a name that is no identifier or lies in
    another plug-in's room is refused (``PERTURBATIONS.broken``) and left out."""
    out = []
    for entry in PERTURBATIONS.entries():
        name = entry.name
        if entry.distribution == "armlaws" or PERTURBATIONS.broken.get(name, "").endswith(_ROOM_REFUSAL):
            continue
        if not name.isidentifier():
            PERTURBATIONS.broken[name] = (f"plug-in perturbation {name!r} from {entry.distribution} is refused: "
                                          f"its name must be a Python identifier (its keys are its name and "
                                          f"{name}_*){_ROOM_REFUSAL}")
            continue
        other = next((o for o in out if in_room(o, name) or in_room(name, o)), None)
        if other is not None:
            PERTURBATIONS.broken[name] = (
                f"plug-in perturbation {name!r} from {entry.distribution} is refused: its keys ({name}, "
                f"{name}_*) overlap those of plug-in perturbation {other!r} (from "
                f"{PERTURBATIONS.entry(other).distribution}){_ROOM_REFUSAL}")
            continue
        out.append(name)
    return tuple(out)


_ROOM_REFUSAL = "; rename it in its entry point"
# what PlantSettings has besides its fields (armlaws.sim.perturbations.settings): a key may not hide it
RESERVED = ("plugins", "effects", "idealized", "active", "describe", "validate", "label")


def owner(word: str):
    """The plug-in perturbation whose room ``word`` (a key, an option, a scenario) is in, or None;
    nothing is imported."""
    return next((n for n in plugin_names() if in_room(n, word)), None)


def plugin(name: str):
    """The ``PlantEffect`` of the plug-in perturbation ``name``, imported now and checked against the
    contract (module docstring): its settings a ``Settings`` dataclass whose every field has a default,
    keys, options and scenarios in its room, no key of a built-in effect's. PluginError (one line
    naming its distribution, recorded in ``PERTURBATIONS.broken``) otherwise."""
    if name in PERTURBATIONS.broken:
        raise PluginError(PERTURBATIONS.broken[name])
    effect = PERTURBATIONS.load(name)  # PluginError for a failed import, recorded by the registry
    problem = _breach(name, effect)
    if problem is not None:
        message = (f"plug-in perturbation {name!r} from {PERTURBATIONS.entry(name).distribution} is refused: "
                   f"{problem}")
        PERTURBATIONS.broken[name] = message
        raise PluginError(message)
    return effect


def _breach(name: str, effect):
    """What in ``effect`` breaks the plug-in contract, or None."""
    cls = getattr(effect, "settings_class", None)
    if not isinstance(effect, PlantEffect) or not (isinstance(cls, type) and issubclass(cls, Settings)
                                                   and dataclasses.is_dataclass(cls)):
        return "it is not a PlantEffect whose settings_class is a Settings dataclass"
    builtin_keys = {f.name: n for n in builtin() for f in dataclasses.fields(PERTURBATIONS.load(n).settings_class)}
    for f in dataclasses.fields(cls):
        flag = f.metadata.get("flag")
        if f.name in builtin_keys:
            return f"its key {f.name} is already the built-in perturbation {builtin_keys[f.name]!r}'s"
        if f.name in RESERVED:
            return f"its key {f.name} is the name of a PlantSettings method or attribute"
        if not in_room(name, f.name):
            return f"its key {f.name} is not {name} or {name}_* (a plug-in's keys start with its name)"
        if flag and not in_room(name, flag):
            prefix = _room(name)[1]
            return f"its flag {flag} is not {prefix} or {prefix}-* (a plug-in's flags start with its name)"
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            return f"its key {f.name} has no default (a perturbation is off unless set)"
    for case in getattr(effect, "scenarios", ()):
        if not in_room(name, case.name):
            return f"its scenario {case.name!r} is not {name} or {name}_* (a plug-in's scenarios start with its name)"
    return None
