"""What a short ``armlaws simulate`` loads before it runs: not the packages only some runs need.

``resolve`` checks a URDF shipped in ``armlaws.urdf`` by its XML and structure only
(``check_shipped``); the full check (yourdfpy's validation and the inertials, which load
yourdfpy and trimesh) is made here, on every shipped file. scipy (the laws' designs, the
Kalman filter, IK) and qpsolvers (mpc-qp) are imported where they are used.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from armlaws import urdf as shipped
from armlaws.sim.model.urdf_check import check_shipped, check_urdf

SHIPPED = sorted(p.name for p in Path(shipped.__file__).parent.glob("*.urdf"))


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_urdf_passes_the_full_check(name):
    path = shipped.file(name)
    assert shipped.ships(path)
    urdf = check_urdf(path)  # yourdfpy's validation and the inertials: what resolve leaves out for it
    assert urdf.robot.links
    check_shipped(path)


def test_a_copy_of_a_shipped_urdf_is_checked_in_full(tmp_path):
    copy = tmp_path / SHIPPED[0]
    copy.write_text(shipped.file(SHIPPED[0]).read_text())
    assert not shipped.ships(copy)  # a file elsewhere, even with the same name and content


PROBE = """
import json, sys
from armlaws.lab.cli import main
code = main(["simulate", "--duration", "0.1", "--out", sys.argv[1]])
heavy = ["yourdfpy", "trimesh", "scipy", "qpsolvers"]
print(json.dumps({"code": code, "loaded": [m for m in heavy if m in sys.modules]}))
"""


def test_a_short_simulate_loads_no_yourdfpy_scipy_or_qpsolvers(tmp_path):
    proc = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path / "run")], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report == {"code": 0, "loaded": []}
    assert (tmp_path / "run" / "metrics.json").is_file()
