"""mkdocs hooks: a source tree laid out as the installed package, for mkdocstrings; the
notebook course as pages.

The repository's folders are not named after their packages (``api/`` is ``armlaws``,
``sim/`` is ``armlaws.sim``: ``package-dir`` in pyproject.toml), so griffe cannot find
``armlaws.sim.loop`` under the checkout, nor under an editable install. This hook builds, in a
temporary folder, ``armlaws/`` out of symbolic links that follow ``package-dir``, and points
the python handler of mkdocstrings at it. Nothing is imported.

The course's notebooks live in ``notebooks/`` (beside ``docs/``, where the tests and Jupyter
find them); ``on_files`` adds each as the page ``notebooks/<name>.py``, which mkdocs-jupyter renders
(``mkdocs.yml``: its ``include`` pattern, and whether it executes them).
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent


def source_tree(root: Path = ROOT) -> Path:
    """A temporary folder holding ``armlaws/`` as ``package-dir`` maps the folders."""
    mapping = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    top = Path(tempfile.mkdtemp(prefix="armlaws-docs-"))
    atexit.register(shutil.rmtree, top, True)
    package = top / "armlaws"
    package.mkdir()
    for name, folder in sorted(mapping.items()):
        source = root / folder
        if name == "armlaws":
            for path in source.glob("*.py"):
                (package / path.name).symlink_to(path)
        else:
            (package / name.split(".", 1)[1]).symlink_to(source, target_is_directory=True)
    return top


@event_priority(100)  # before mkdocstrings reads its handlers' configuration
def on_config(config):
    handlers = config["plugins"]["mkdocstrings"].config["handlers"]
    handlers.setdefault("python", {})["paths"] = [str(source_tree())]
    return config


NOTEBOOKS = "[0-9][0-9]_*.py"  # the course's files in notebooks/


@event_priority(50)  # before mkdocs-jupyter (priority 0) turns them into notebook pages
def on_files(files, config):
    for path in sorted((ROOT / "notebooks").glob(NOTEBOOKS)):
        # a file of the repository's root (mkdocs-jupyter reads it from its own path), as notebooks/NAME.py
        files.append(File(f"notebooks/{path.name}", str(ROOT), config["site_dir"], config["use_directory_urls"]))
    return files
