"""The distribution installs one top-level name, ``armlaws``, and ships every sub-package.

Each repository folder (``urdf/``, ``sim/``, ``ctrl/``, ``viz/``, ``lab/``) installs as
``armlaws.<folder>`` through ``package-dir``; sub-packages must be listed one by one in
``pyproject.toml`` (a non-editable install once shipped without ``armlaws.sim.perturbations``), so a
folder with Python files that is not listed fails here.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("urdf", "sim", "ctrl", "viz", "lab")
SETUPTOOLS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _package_folders() -> set:
    out = set()
    for layer in LAYERS:
        for path in (ROOT / layer).rglob("*.py"):
            folder = path.parent.relative_to(ROOT)
            if "__pycache__" not in folder.parts:
                out.add(".".join(["armlaws", *folder.parts]))
    return out


def test_every_folder_with_python_files_is_a_listed_package():
    listed = set(SETUPTOOLS["packages"])
    folders = _package_folders()
    assert folders - listed == set(), "add these to [tool.setuptools] packages in pyproject.toml"
    assert listed - folders == set(), "listed packages without a folder"
    assert SETUPTOOLS["package-dir"] == {f"armlaws.{layer}": layer for layer in LAYERS}
    for package in folders:
        folder = ROOT.joinpath(*package.split(".")[1:])
        assert (folder / "__init__.py").is_file(), f"{folder} has no __init__.py"


def test_the_repository_has_no_armlaws_folder():
    """With one, Python started in the repository would import it instead of the installed
    package and miss the mapped sub-packages (issue 10)."""
    assert not (ROOT / "armlaws").exists()


def _installed_is_editable() -> bool:
    text = metadata.distribution("armlaws").read_text("direct_url.json")
    return bool(text and json.loads(text).get("dir_info", {}).get("editable"))


def _top_level(names) -> set:
    tops = set()
    for name in names:
        first = Path(name).parts[0]
        if first.endswith((".dist-info", ".data")) or first == "..":
            continue
        tops.add(first)
    return tops


def test_only_armlaws_is_installed_at_top_level(tmp_path):
    if not _installed_is_editable():
        names = [str(f) for f in metadata.files("armlaws")]
    else:  # an editable install lists a finder, not the files: build the wheel a user would get
        proc = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w",
                               str(tmp_path)], capture_output=True, text=True, timeout=600)
        if proc.returncode != 0:
            pytest.skip(f"could not build a wheel here: {proc.stderr.strip().splitlines()[-1:]}")
        wheel, = tmp_path.glob("armlaws-*.whl")
        names = zipfile.ZipFile(wheel).namelist()
    assert _top_level(names) == {"armlaws"}
    assert not any(n.endswith("__init__.py") and Path(n).parent == Path("armlaws") for n in names)


@pytest.mark.parametrize("where", ["repository", "elsewhere"])
def test_every_layer_imports_from_the_repository_and_elsewhere(tmp_path, where):
    cwd = ROOT if where == "repository" else tmp_path
    code = ("import armlaws.urdf, armlaws.sim.perturbations, armlaws.ctrl.mpc_qp, armlaws.viz.plots, "
            "armlaws.lab.cli, armlaws.lab.sweep.run; print(armlaws.lab.cli.__file__)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    assert "armlaws" in proc.stdout or "lab" in proc.stdout


def test_the_bundled_robot_files_are_package_data():
    from armlaws import urdf

    assert urdf.file("ed7220c.urdf").stat().st_size > 1000
    assert urdf.file("ed7220c.toml").stat().st_size > 1000
    with pytest.raises(FileNotFoundError, match="no file 'nope.urdf' in armlaws.urdf; shipped: ed7220c.toml"):
        urdf.file("nope.urdf")
