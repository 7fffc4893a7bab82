"""The distribution installs one top-level name, ``armlaws``, and ships every sub-package.

Each repository folder (``core/``, ``urdf/``, ``sim/``, ``ctrl/``, ``viz/``, ``ident/``, ``hw/``, ``emu/``,
``lab/``) installs as ``armlaws.<folder>`` through ``package-dir``, and ``api/`` (the front door, lazy re-exports) as
``armlaws`` itself; sub-packages must be listed one by one in ``pyproject.toml`` (a non-editable
install once shipped without ``armlaws.sim.perturbations``), so a folder with Python files that is
not listed fails here. The installed distribution is looked up outside the repository: after
``pip install -e .`` the checkout holds ``armlaws.egg-info``, which a look-up through the working
directory would find instead (it lists the repository's files, not the install's).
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

ROOT = Path(__file__).resolve().parents[2]
LAYERS = ("core", "urdf", "sim", "ctrl", "viz", "ident", "hw", "emu", "lab", "gym")
FRONT = "api"  # the folder that is the package armlaws itself
SETUPTOOLS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _package_folders() -> set:
    out = {"armlaws"} if any((ROOT / FRONT).glob("*.py")) else set()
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
    assert SETUPTOOLS["package-dir"] == {"armlaws": FRONT, **{f"armlaws.{layer}": layer for layer in LAYERS}}
    for package in folders:
        folder = ROOT.joinpath(*package.split(".")[1:]) if package != "armlaws" else ROOT / FRONT
        assert (folder / "__init__.py").is_file(), f"{folder} has no __init__.py"


def test_the_repository_has_no_armlaws_folder():
    """With one, Python started in the repository would import it instead of the installed
    package and miss the mapped sub-packages (issue 10)."""
    assert not (ROOT / "armlaws").exists()


def _installed() -> metadata.Distribution:
    """The installed distribution, found on ``sys.path`` without the repository and the working
    directory (where ``pip install -e .`` leaves ``armlaws.egg-info``)."""
    here = {ROOT, Path.cwd().resolve()}
    paths = [p for p in sys.path if p and Path(p).resolve() not in here]
    found = list(metadata.distributions(name="armlaws", path=paths))
    if not found:
        pytest.skip("armlaws is not installed (only the checkout is on the path)")
    return found[0]


def _installed_is_editable() -> bool:
    text = _installed().read_text("direct_url.json")
    return bool(text and json.loads(text).get("dir_info", {}).get("editable"))


def test_the_installed_distribution_is_found_from_any_working_directory(tmp_path, monkeypatch):
    """The look-up does not depend on where pytest runs: the repository (with its egg-info) and
    a temporary folder give the same distribution, and it is not the checkout's egg-info."""
    found = {}
    for cwd in (ROOT, tmp_path):
        monkeypatch.chdir(cwd)
        found[cwd] = Path(str(_installed().locate_file(""))).resolve()
    assert found[ROOT] == found[tmp_path]
    assert found[ROOT] != ROOT  # site-packages, not the checkout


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
        names = [str(f) for f in _installed().files]
    else:  # an editable install lists a finder, not the files: build the wheel a user would get
        proc = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w",
                               str(tmp_path)], capture_output=True, text=True, timeout=600)
        if proc.returncode != 0:
            pytest.skip(f"could not build a wheel here: {proc.stderr.strip().splitlines()[-1:]}")
        wheel, = tmp_path.glob("armlaws-*.whl")
        names = zipfile.ZipFile(wheel).namelist()
    assert _top_level(names) == {"armlaws"}
    # armlaws is a regular package now (api/__init__.py: the front door), no longer a namespace
    assert "armlaws/__init__.py" in names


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
