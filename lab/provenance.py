"""What a run's ``metrics.json`` records so it can be told apart and run again.

``experiment_record(exp)`` is the whole resolved experiment: every ``Experiment`` field, the
loop, the plant (its preset name and every ``PlantSettings`` field), the sensing, and the law's
settings with their defaults (``law_params``: the law's settings class, built-in or plug-in,
every field). ``provenance(exp, robot)`` says what made it: the package version, the robot
file and its SHA-256, ``--model``'s file (its path and SHA-256; None without one), the physics
stepper of the process (``armlaws.sim.compiled.status``; a plant with torque hooks steps in
Python whatever it says) with ``ARMLAWS_COMPILED_STEP``, and the Python and Pinocchio versions.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import platform
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

from armlaws.core.stepper_choice import VARIABLE, choice
from armlaws.ctrl.laws import check_params, resolved_params
from armlaws.sim import compiled, plant_choice

_CHUNK = 1 << 20  # [bytes] read at a time when hashing


def plain(value):
    """``value`` as JSON types: dataclasses as tables, tuples and arrays as lists, paths as text."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


def experiment_record(exp) -> dict:
    """Every setting of the experiment ``exp``, resolved (module docstring)."""
    record = plain(exp)
    # the law's every field, as the run used it (through a position servo, the law's servo defaults)
    record["law_params"] = plain(check_params(exp.law, resolved_params(exp.law, exp.law_params, exp.sensing.interface)))
    record["plant"] = {"preset": plant_choice.name_of(exp.plant), **record["plant"]}
    return record


def sha256(path) -> str | None:
    """The SHA-256 of the file ``path`` (hex), or None when it cannot be read."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(_CHUNK), b""):
                digest.update(block)
    except (OSError, TypeError):
        return None
    return digest.hexdigest()


@functools.cache  # the running package's: read once a process, not at every run of a sweep (about 1 ms)
def _version() -> str | None:
    try:
        return metadata.version("armlaws")
    except metadata.PackageNotFoundError:
        return None


def provenance(exp, robot) -> dict:
    """What made the run of ``exp`` on ``robot`` (module docstring)."""
    model = None
    if exp.model is not None:
        model = {"path": os.path.abspath(exp.model), "sha256": sha256(exp.model)}
    return {
        "armlaws_version": _version(),
        "robot_file": str(robot.urdf_path),
        "robot_file_sha256": sha256(robot.urdf_path),
        "model_file": model,
        "stepper": compiled.status(),
        "stepper_choice": f"{VARIABLE}={choice()}",
        "python": platform.python_version(),
        "pinocchio": pin.__version__,
    }
