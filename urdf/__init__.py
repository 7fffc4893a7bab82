"""Robot descriptions shipped with armlaws: URDF files and the parameter files they are generated from.

``armlaws.urdf.file("ed7220c.urdf")`` returns the path of a shipped file; the files are package
data, so a non-editable install finds them too. Which robots exist, and how each is loaded,
is the robot registry's business (``armlaws.sim.model.catalogue.BUNDLED``).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def file(name: str) -> Path:
    """Path of the shipped file ``name`` (e.g. ``"ed7220c.urdf"``); FileNotFoundError if absent."""
    path = Path(str(resources.files(__name__).joinpath(name)))
    if not path.is_file():
        shipped = sorted(p.name for p in path.parent.iterdir() if p.suffix in (".urdf", ".toml", ".srdf"))
        raise FileNotFoundError(f"no file {name!r} in armlaws.urdf; shipped: {', '.join(shipped)}")
    return path


def ships(path) -> bool:
    """Whether ``path`` is one of the files shipped here (not a copy elsewhere)."""
    path = Path(path)
    try:
        return path.is_file() and path.resolve() == file(path.name).resolve()
    except FileNotFoundError:
        return False


def bundled(name: str = "ed7220c") -> Path:
    """Path of the shipped URDF ``<name>.urdf``."""
    return file(f"{name}.urdf")


def parameters(name: str = "ed7220c") -> Path:
    """Path of the parameter file ``<name>.toml`` a shipped URDF is generated from."""
    return file(f"{name}.toml")
