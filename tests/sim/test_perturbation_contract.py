"""The plug-in perturbation contract in one process: a plug-in's room (the keys, flags and scenarios
its name covers), the settings class a named plug-in extends, and what is refused. Entries are
added with a distribution name of their own (what an entry point gives) and removed afterwards;
``tests/lab/test_perturbation_plugins.py`` installs real distributions and runs the CLI."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from armlaws.core.errors import ConfigError
from armlaws.core.fields import Number, Settings, setting
from armlaws.core.registry import PluginError
from armlaws.sim.perturbations import PERTURBATIONS, PlantSettings, build_plant
from armlaws.sim.perturbations.registry import builtin, in_room, owner, plugin_names
from armlaws.sim.perturbations.settings import field_names_for, plugins_named, settings_class
from armlaws.sim.plant_effect import Perturbation, PlantEffect, Scenario

BUILTIN_FIELDS = [f.name for f in dataclasses.fields(PlantSettings)]


@pytest.mark.parametrize(("name", "word", "inside"), [
    ("tilt", "tilt", True), ("tilt", "tilt_rate", True), ("tilt", "--tilt", True), ("tilt", "--tilt-rate", True),
    ("tilt", "--no-tilt-hold", True), ("tilt", "tilt-big", True),  # a scenario may use a hyphen
    ("tilt", "tilted", False), ("tilt", "--tilted", False), ("tilt", "--tiltrate", False), ("tilt", "rate", False),
    ("wind_gust", "--wind-gust-speed", True), ("wind_gust", "wind_gust_speed", True), ("wind_gust", "--wind", False),
])
def test_a_plugins_room_is_its_name_alone_or_followed_by_a_separator(name, word, inside):
    assert in_room(name, word) is inside


class _Offset(Perturbation):
    def __init__(self, offset):
        self.offset = offset

    def torque(self, t, q, v, tau):
        return tau + self.offset


def _effect(name, fields, scenarios=()):
    """A PlantEffect named ``name`` whose settings have ``fields`` (name -> flag), each a constant
    torque [N m] on every joint (their sum)."""
    settings = dataclasses.make_dataclass(
        f"{name}_settings", [(k, float, setting(0.0, unit="N m", check=Number(), flag=flag, help="a torque"))
                             for k, flag in fields.items()], bases=(Settings,), frozen=True)

    class Effect(PlantEffect):
        settings_class = settings
        stage = "joint"

        def active(self, s):
            return any(getattr(s, k) != 0 for k in fields)

        def hooks(self, robot, s):
            return [_Offset(np.full(robot.nv, sum(getattr(s, k) for k in fields)))]

    effect = Effect()
    effect.name = name
    effect.scenarios = tuple(scenarios)
    return effect


@pytest.fixture
def plugins():
    """Add plug-in entries for one test: ``plugins(name, effect)``; removed (and forgotten) after."""
    added = []

    def add(name, effect):
        PERTURBATIONS.add(name, effect, distribution=f"{name}_dist")
        added.append(name)

    yield add
    for name in added:
        PERTURBATIONS.remove(name)
        PERTURBATIONS.broken.pop(name, None)


def test_a_named_plugin_extends_plant_settings_and_acts(plugins, ed7220c):
    plugins("tilt", _effect("tilt", {"tilt": "--tilt", "tilt_extra": "--tilt-extra"},
                            [Scenario("tilt", "0.5 N m", {"tilt": 0.5})]))
    assert "tilt" in plugin_names() and owner("--tilt-extra") == "tilt" and owner("--viscous") is None
    assert plugins_named(["viscous", "tilt_extra"]) == ("tilt",)
    assert field_names_for(["viscous"]) == BUILTIN_FIELDS  # a table naming no plug-in: the built-in fields
    assert field_names_for(["tilt"]) == [*BUILTIN_FIELDS, "tilt", "tilt_extra"]  # its fields after them

    s = PlantSettings.idealized(tilt=0.5)
    assert type(s) is settings_class(("tilt",)) and isinstance(s, PlantSettings) and type(s).plugins == ("tilt",)
    assert s.active() == ["tilt"] and s.describe()["tilt"] == 0.5
    assert pickle.loads(pickle.dumps(s)) == s and dataclasses.replace(s, seed=2).tilt == 0.5
    assert type(PlantSettings()) is PlantSettings and [f.name for f in dataclasses.fields(PlantSettings)] == \
        BUILTIN_FIELDS  # the built-in class is left as it was

    # acting: its hook adds 0.5 N m, as a built-in step disturbance of 0.5 N m from t = 0 does
    from armlaws.sim.perturbations import TorqueDisturbance

    step = PlantSettings.idealized(disturbances=(TorqueDisturbance(kind="step", start=0.0, magnitude=0.5),))
    tau = np.array([1.0, -2.0, 0.25, 3.0])
    q = v = np.zeros(4)
    ours, theirs = build_plant(ed7220c, s), build_plant(ed7220c, step)
    for plant in (ours, theirs):
        plant.reset()
    assert [type(h).__name__ for h in ours.perturbations] == ["_Offset"]
    assert np.array_equal(ours.applied_torque(0.0, q, v, tau), tau + 0.5)
    assert np.array_equal(ours.applied_torque(0.0, q, v, tau), theirs.applied_torque(0.0, q, v, tau))


def test_an_unknown_key_is_still_the_dataclass_error():
    with pytest.raises(TypeError, match="unexpected keyword argument 'viscus'"):
        PlantSettings(viscus=0.1)


@pytest.mark.parametrize(("fields", "scenarios", "reason"), [
    ({"offset": "--drift"}, (), "its key offset is not drift or drift_* (a plug-in's keys start with its name)"),
    ({"drift": "--offset"}, (),
     "its flag --offset is not --drift or --drift-* (a plug-in's flags start with its name)"),
    ({"drift": "--drift"}, [Scenario("wind", "x", {"drift": 1.0})],
     "its scenario 'wind' is not drift or drift_* (a plug-in's scenarios start with its name)"),
])
def test_a_plugin_outside_its_room_is_refused_in_one_line(plugins, fields, scenarios, reason):
    plugins("drift", _effect("drift", fields, scenarios))
    message = f"plug-in perturbation 'drift' from drift_dist is refused: {reason}"
    with pytest.raises(PluginError) as caught:
        PlantSettings(drift_x=1.0)  # in its room: named, imported, refused
    assert str(caught.value) == message and PERTURBATIONS.broken["drift"] == message


def test_a_key_hiding_a_method_of_plant_settings_is_refused(plugins):
    plugins("active", _effect("active", {"active": "--active"}))
    with pytest.raises(PluginError, match="its key active is the name of a PlantSettings method or attribute"):
        PlantSettings(active_x=1.0)


def test_a_plugin_taking_a_builtin_key_is_refused_naming_both(plugins):
    plugins("coulomb", _effect("coulomb", {"coulomb_speed": "--coulomb-speed"}))
    with pytest.raises(PluginError, match=r"^plug-in perturbation 'coulomb' from coulomb_dist is refused: its key "
                                          r"coulomb_speed is already the built-in perturbation 'friction''s$"):
        field_names_for(["coulomb_x"])
    assert PlantSettings(coulomb=0.1).coulomb == 0.1  # the built-in key is the built-in effect's


def test_overlapping_or_invalid_names_are_refused_without_importing(plugins):
    plugins("gust", "not_a_module:EFFECT")  # never imported: a name alone is refused
    plugins("gust_x", "not_a_module:EFFECT")
    plugins("my-gust", "not_a_module:EFFECT")
    assert "gust" in plugin_names() and "gust_x" not in plugin_names() and "my-gust" not in plugin_names()
    assert PERTURBATIONS.broken["gust_x"] == (
        "plug-in perturbation 'gust_x' from gust_x_dist is refused: its keys (gust_x, gust_x_*) overlap those of "
        "plug-in perturbation 'gust' (from gust_dist); rename it in its entry point")
    assert PERTURBATIONS.broken["my-gust"].startswith(
        "plug-in perturbation 'my-gust' from my-gust_dist is refused: its name must be a Python identifier")
    with pytest.raises(PluginError, match="from gust_x_dist is refused"):
        settings_class(("gust_x",))
    with pytest.raises(PluginError, match=r"plug-in perturbation 'gust' from gust_dist cannot be loaded "
                                          r"\(not_a_module:EFFECT\): ModuleNotFoundError"):
        PlantSettings(gust=1.0)  # named: imported, and its failure is one line naming its distribution


def test_settings_class_refuses_a_name_that_is_not_installed():
    with pytest.raises(ConfigError, match=r"^plug-in perturbation 'nothing' is not installed; installed: "):
        settings_class(("nothing",))
    assert builtin()[:2] == ("saturation", "friction")
