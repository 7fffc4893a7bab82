"""JSON that every strict parser reads: no ``Infinity`` or ``NaN``.

``dumps`` replaces a non-finite number by ``null`` and lists where it was in a top-level
``"non_finite"`` entry (``["joints.shoulder.max_abs_torque_Nm", ...]``), so the reason is beside
the value (a diverged run also says ``diverged``). numpy scalars and arrays become numbers and
lists, paths their text; any other object is a ``TypeError`` (never its repr). ``loads``
refuses ``Infinity`` and ``NaN``, as the tests check every file with.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np


def _clean(value, path, bad):
    if isinstance(value, dict):
        return {k: _clean(v, f"{path}.{k}" if path else str(k), bad) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v, f"{path}[{i}]", bad) for i, v in enumerate(value)]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist(), path, bad)
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if not math.isfinite(x):
            bad.append(path)
            return None
        return x
    if value is None or isinstance(value, (str, int)):
        return value
    if isinstance(value, os.PathLike):  # a record's folder, a run's files
        return os.fspath(value)
    raise TypeError(f"{path or 'the value'}: a {type(value).__name__} is not JSON (numbers, text, lists, dicts "
                    "and paths are; never an object's repr)")


def clean(obj) -> tuple:
    """(obj with non-finite numbers as None, the paths where they were)."""
    bad = []
    return _clean(obj, "", bad), bad


def dumps(obj, **kwargs) -> str:
    """Strict JSON of ``obj`` (a dict gets ``non_finite`` when a value had to become null)."""
    cleaned, bad = clean(obj)
    if bad and isinstance(cleaned, dict):
        cleaned["non_finite"] = bad
    return json.dumps(cleaned, allow_nan=False, **kwargs)


def _refuse(constant):
    raise ValueError(f"{constant} is not JSON")


def loads(text: str):
    """Parse JSON refusing ``Infinity``, ``-Infinity`` and ``NaN``."""
    return json.loads(text, parse_constant=_refuse)
