"""``import armlaws``: the public names at the top, imported lazily (PEP 562).

``import armlaws`` must cost no dynamics: no Pinocchio, numpy or scipy until a name is used, as
``import control`` or ``pydrake.all`` give their users one short door.
"""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

import armlaws


def _fresh(code: str) -> str:
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_import_armlaws_imports_no_dynamics():
    out = _fresh("import sys, armlaws; print(sorted(m for m in ('pinocchio', 'numpy', 'scipy', 'coal', "
                 "'matplotlib', 'meshcat') if m in sys.modules))")
    assert out == "[]"


def test_a_name_imports_its_module_when_first_used():
    out = _fresh("import sys, armlaws; r = armlaws.Robot; print('pinocchio' in sys.modules, r.__module__)")
    assert out == "True armlaws.sim.model.robot"


@pytest.mark.parametrize("name", sorted(armlaws.EXPORTS))
def test_every_export_is_the_object_its_module_defines(name):
    where = armlaws.EXPORTS[name]
    module, attribute = where if isinstance(where, tuple) else (where, name)
    assert getattr(armlaws, name) is getattr(importlib.import_module(module), attribute)


def test_dir_and_all_list_the_exports_and_version():
    assert set(armlaws.EXPORTS) | {"__version__"} == set(armlaws.__all__)
    assert set(armlaws.__all__) <= set(dir(armlaws))
    from importlib import metadata

    assert armlaws.__version__ == metadata.version("armlaws")


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="module 'armlaws' has no attribute 'Robott'"):
        armlaws.Robott  # noqa: B018


def test_the_layers_still_resolve_under_the_front_package():
    """armlaws is a regular package mapped from api/; its sub-packages come from their own folders."""
    import armlaws.lab.cli
    import armlaws.sim.loop

    assert armlaws.sim.loop.__file__.replace("\\", "/").endswith("sim/loop.py")
    assert armlaws.lab.cli.__file__.replace("\\", "/").endswith("lab/cli/__init__.py")
