"""Names of the robot descriptions armlaws can load without a path.

``BUNDLED`` is the registry of the robots shipped in ``armlaws.urdf``: ``ed7220c``, the arm of
the paper, with the joints it locks by default. Adding a bundled robot is its files in
``urdf/`` and one line below. Every URDF that the installed
``example-robot-data`` package ships is found by its file stem
(``panda``, ``kinova``, ``ur5_robot``, ...), case-insensitively and with ``-``
and ``_`` alike, or by a short form of ``SHORT_FORMS`` (``ur5`` ->
``ur5_robot``). A stem that two descriptions share (``anymal``) is qualified
by its folder: ``anymal_c_simple_description/anymal``. Files are located
through the package's metadata (``importlib.metadata.files``), so a normal,
non-editable install works; meshes load with ``package_dirs()`` as the
package directories of ``package://example-robot-data/...`` URIs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from importlib import metadata
from pathlib import Path

from armlaws import urdf as _urdf
from armlaws.core.errors import ConfigError, did_you_mean
from armlaws.core.registry import Registry

BUNDLED = Registry("bundled robot")
BUNDLED.add("ed7220c", "ed7220c.urdf", parameters="ed7220c.toml", lock=("wrist_roll",),
            lock_reason="the paper's 4-joint model", start_reason="q = 0, the paper's zero (arm stretched, tool down)",
            help="the ED7220C of the paper (Table I, estimated inertias); wrist roll locked, as the paper")
DEFAULT_ROBOT = "ed7220c"  # what no --robot means

DISTRIBUTION = "example-robot-data"
_ROBOTS = ("cmeel.prefix", "share", "example-robot-data", "robots")

# Short forms -> file stems. The UR stems without "_robot" are the bare xacro
# expansions (ur3.urdf is empty), so "ur5" means the complete ur5_robot.urdf.
SHORT_FORMS = {
    "ur3": "ur3_robot",
    "ur5": "ur5_robot",
    "ur10": "ur10_robot",
    "jaco": "kinova",
    "jaco2": "kinova",
    "franka": "panda",
    "talos_arm": "talos_left_arm",
    "xarm": "xarm7",
    "unitree_z1": "z1",
}


@dataclass(frozen=True)
class Entry:
    """One loadable description."""

    name: str  # what --robot accepts
    path: Path  # the URDF file
    package_dirs: tuple  # folders for package:// URIs
    aliases: tuple = ()  # short forms naming it
    bundled: bool = False  # shipped with armlaws (BUNDLED)
    lock: tuple | None = None  # joints locked by default (bundled robots), None: automatic
    lock_reason: str = ""  # why, for the notes
    start_reason: str | None = None  # bundled robots start at q = 0, for this reason; None: the rule of sim.model.start
    description: str = ""  # a bundled robot's help line (armlaws robots)


def _normal(name: str) -> str:
    return name.strip().lower().replace("-", "_")


def package_dirs() -> tuple:
    """Folders that resolve ``package://example-robot-data/...``: the ``share`` folder."""
    entries = _example_robot_data()
    return entries[0].package_dirs if entries else ()


@cache
def _example_robot_data() -> tuple:
    """Entries of every URDF in example-robot-data, file order; () if not installed. Read once a
    process (the package's file list, its RECORD, and the entries take about 12 ms; every path
    resolved asks for them, 70 times in ``armlaws robots``); a package installed while a process
    runs is not seen by it."""
    try:
        files = metadata.files(DISTRIBUTION) or []
    except metadata.PackageNotFoundError:
        return ()
    urdfs = [f for f in files if f.suffix == ".urdf" and tuple(f.parts[:4]) == _ROBOTS]
    if not urdfs:
        return ()
    share = Path(urdfs[0].locate()).parents[len(urdfs[0].parts) - 3]
    stems = [f.stem for f in urdfs]
    out = []
    for f in urdfs:
        name = f.stem if stems.count(f.stem) == 1 else f"{f.parts[4]}/{f.stem}"
        aliases = tuple(a for a, s in SHORT_FORMS.items() if s == f.stem)
        out.append(Entry(name, Path(f.locate()), (str(share),), aliases))
    return tuple(out)


def bundled_entry(name: str = DEFAULT_ROBOT) -> Entry:
    """The catalogue entry of a bundled robot (``BUNDLED``): its own URDF (a file of
    ``armlaws.urdf``, or an absolute path), locks, start and description."""
    e = BUNDLED.entry(name)
    target = Path(e.target)
    path = target if target.is_absolute() else _urdf.file(e.target)
    return Entry(name, path, (), (), bundled=True, lock=tuple(e.data.get("lock", ())),
                 lock_reason=e.data.get("lock_reason", ""), start_reason=e.data.get("start_reason"),
                 description=e.help)


def bundled_at(path) -> Entry | None:
    """The bundled robot whose URDF is the file ``path``, or None."""
    path = Path(path).resolve()
    for name in BUNDLED.names():
        entry = bundled_entry(name)
        if entry.path.resolve() == path:
            return entry
    return None


def entries() -> list:
    """Every loadable description: the bundled robots first, then example-robot-data's."""
    return [*(bundled_entry(n) for n in BUNDLED.names()), *_example_robot_data()]


def find(name: str) -> Entry:
    """The description called ``name`` (a stem, a short form or folder/stem).

    Raises
    ------
    ConfigError
        No description has that name, or the name is ambiguous; the message
        lists the candidates.
    """
    key = _normal(name)
    key = SHORT_FORMS.get(key, key)
    if key in BUNDLED:  # without listing the installed package (about 12 ms, once a process)
        return bundled_entry(key)
    all_entries = entries()
    exact = [e for e in all_entries if _normal(e.name) == key]
    if exact:
        return exact[0]
    by_stem = [e for e in all_entries if _normal(e.path.stem) == key]
    if len(by_stem) == 1:
        return by_stem[0]
    if by_stem:
        raise ConfigError(f"robot {name!r} is ambiguous; expected one of "
                          f"{', '.join(e.name for e in by_stem)}")
    known = [e.name for e in all_entries] + sorted(SHORT_FORMS)
    if len(all_entries) == 1:
        hint = f" ({DISTRIBUTION} is not installed)"
    else:
        hint = "; `armlaws robots` lists the arms"
    raise ConfigError(f"robot {name!r}{did_you_mean(key, known, cutoff=0.75)} is neither a URDF file nor a known robot "
                      f"name{hint}; known: {', '.join(known)}")
