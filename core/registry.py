"""One table per family of named things, and everything else read from it.

Laws, references, plant perturbations, actuators, integrators, bundled robots and CLI commands
each have one ``Registry``: a name, where its object lives (``"package.module:attribute"``,
imported the first time it is needed, so listing the names imports nothing), a one-line help,
and family-specific data. Command-line options, ``--help`` lists, experiment-file keys and the
"expected one of ..." messages are generated from the registries, so they cannot drift from
what the code accepts (as qpsolvers derives ``available_solvers`` from its one table).

Families open to other packages name an entry-point group (e.g. ``armlaws.laws``): after
``pip install`` of a package declaring ::

    [project.entry-points."armlaws.laws"]
    mylaw = "mypackage.law:MyLaw"

``mylaw`` is an entry like the built-in ones. A plug-in that cannot be loaded is reported in
one line naming its distribution (``Registry.broken``) and left out; the built-in entries are
not affected.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from importlib import metadata

from armlaws.core.errors import ConfigError, did_you_mean


class PluginError(ConfigError):
    """A plug-in entry could not be loaded; the message names its distribution."""


@dataclass(frozen=True)
class Entry:
    """One named thing of a family.

    Attributes
    ----------
    name : str
        What users type (``--law mpc``, ``integrator = "rk4"``).
    target : str or object
        ``"package.module:attribute"`` (imported on first use) or the object itself.
    help : str
        One line for ``--help`` and listings.
    data : dict
        Family-specific facts (a reference's kind, a robot's locked joints, ...).
    distribution : str
        ``"armlaws"`` for built-in entries, else the plug-in's distribution name.
    """

    name: str
    target: object
    help: str = ""
    data: dict = field(default_factory=dict)
    distribution: str = "armlaws"


class Registry:
    """Named entries of one family, in the order they were added (plug-ins last).

    Parameters
    ----------
    family : str
        What an entry is, for messages: ``law`` gives ``law='x'; expected one of ...``.
    entry_points : str, optional
        Entry-point group through which other distributions add entries.
    """

    def __init__(self, family: str, entry_points: str | None = None):
        self.family = family
        self.group = entry_points
        self._entries: dict = {}
        self._loaded: dict = {}
        self._plugins_read = entry_points is None
        self.broken: dict = {}  # name -> one-line reason, for plug-ins that failed to load

    # -- building the table ------------------------------------------------------

    def add(self, name: str, target, help: str = "", distribution: str = "armlaws", **data) -> Entry:
        """Add an entry; ConfigError if the name is taken."""
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{self.family} name {name!r} must be a non-empty string")
        if name in self._entries:
            raise ConfigError(f"{self.family} {name!r} is registered twice "
                              f"({self._entries[name].distribution} and {distribution})")
        entry = Entry(name, target, help, dict(data), distribution)
        self._entries[name] = entry
        return entry

    def remove(self, name: str) -> None:
        """Drop an entry (tests and interactive sessions)."""
        self._entries.pop(name, None)
        self._loaded.pop(name, None)

    def _read_plugins(self) -> None:
        if self._plugins_read:
            return
        self._plugins_read = True
        for ep in metadata.entry_points(group=self.group):
            dist = ep.dist.name if ep.dist is not None else "an unknown distribution"
            if ep.name in self._entries:
                self.broken[ep.name] = (f"plug-in {self.family} {ep.name!r} from {dist} is ignored: "
                                        f"the name is taken by {self._entries[ep.name].distribution}")
                continue
            self._entries[ep.name] = Entry(ep.name, ep.value, "", {}, dist)

    # -- reading it ----------------------------------------------------------------

    def names(self, loadable: bool = False) -> tuple:
        """Every name, built-in first; with ``loadable``, only those whose object imports."""
        self._read_plugins()
        if not loadable:
            return tuple(self._entries)
        out = []
        for name in self._entries:
            try:
                self.load(name)
            except PluginError:
                continue
            out.append(name)
        return tuple(out)

    def entries(self) -> list:
        self._read_plugins()
        return list(self._entries.values())

    def __contains__(self, name) -> bool:
        self._read_plugins()
        return name in self._entries

    def __iter__(self):
        """The names, as iterating a dict gives its keys."""
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def expected(self) -> str:
        return ", ".join(self.names())

    def entry(self, name) -> Entry:
        """The entry ``name``; ConfigError listing the names otherwise."""
        self._read_plugins()
        if not isinstance(name, str) or name not in self._entries:
            raise ConfigError(f"{self.family}={name!r}; expected one of {self.expected()}"
                              + did_you_mean(name, self._entries))
        return self._entries[name]

    def load(self, name):
        """The object of entry ``name`` (imported on first use)."""
        if name in self._loaded:
            return self._loaded[name]
        entry = self.entry(name)
        target = entry.target
        if isinstance(target, str):
            try:
                target = _import(target)
            except Exception as exc:  # a plug-in may fail in any way; say which one, in one line
                reason = f"{type(exc).__name__}: {exc}".splitlines()[0][:200]
                if entry.distribution == "armlaws":
                    raise
                message = (f"plug-in {self.family} {name!r} from {entry.distribution} cannot be "
                           f"loaded ({entry.target}): {reason}")
                self.broken[name] = message
                raise PluginError(message) from None
        self._loaded[name] = target
        return target


def _import(path: str):
    """``"package.module:attr.sub"`` -> the object."""
    module, _, attribute = path.partition(":")
    obj = importlib.import_module(module)
    for part in filter(None, attribute.split(".")):
        obj = getattr(obj, part)
    return obj
