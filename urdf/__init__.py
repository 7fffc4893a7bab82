"""Robot descriptions shipped with armlaws.

``urdf.bundled("ed7220c")`` returns the path of a bundled URDF; the files are
package data, so a non-editable install finds them too.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

BUNDLED = ("ed7220c",)


def bundled(name: str = "ed7220c") -> Path:
    """Path of a bundled URDF.

    Parameters
    ----------
    name : str
        Robot name, one of ``BUNDLED``.
    """
    if name not in BUNDLED:
        raise KeyError(f"no bundled robot {name!r}; bundled: {', '.join(BUNDLED)}")
    return Path(str(resources.files(__name__).joinpath(f"{name}.urdf")))


def parameters(name: str = "ed7220c") -> Path:
    """Path of the parameter file a bundled URDF is generated from."""
    return bundled(name).with_suffix(".toml")
