"""Where an arm starts by default: a configuration inside its joint limits, and where it came from.

- A bundled robot starts where its registry entry says (the ED7220C: q = 0, the paper's zero).
- An arm with an SRDF (example-robot-data ships several) starts at the reference configuration
  the SRDF names (``<group_state>``), preferring ``default``, ``home``, ``ready``, ``neutral``,
  then the first one; joints the state does not name take the rule below.
- Otherwise each joint starts at the point of its range nearest to 0 (0 when 0 is inside).

``default_start`` returns the configuration and a sentence saying which rule gave it, for
``metrics.json``; ``--q0`` (``Experiment.q0``) overrides it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lxml import etree

from armlaws.core.errors import ConfigError
from armlaws.core.io.input_file import read_input

PREFERRED_STATES = ("default", "home", "ready", "neutral")


def nearest_to_zero(lower, upper) -> np.ndarray:
    """The point of each joint's range [lower, upper] nearest to 0 [rad], shape (nv,)."""
    return np.clip(0.0, np.asarray(lower, float), np.asarray(upper, float))


def srdf_states(path) -> dict:
    """``{state name: {joint: value}}`` of an SRDF's ``<group_state>`` elements, file order."""
    try:
        root = etree.fromstring(read_input(path, "SRDF"), etree.XMLParser(resolve_entities=False, no_network=True))
    except etree.XMLSyntaxError as exc:
        raise ConfigError(f"SRDF {path}: XML line {exc.lineno}: {exc.msg}") from None
    out = {}
    for state in root.iter("group_state"):
        values = {}
        for joint in state.iter("joint"):
            try:
                values[joint.get("name")] = float(joint.get("value"))
            except (TypeError, ValueError):
                continue
        out.setdefault(state.get("name"), values)
    return out


def find_srdf(urdf_path) -> Path | None:
    """The SRDF beside a URDF: ``arm.srdf`` next to it, or ``../srdf/arm.srdf`` (example-robot-data,
    where ``ur5_robot.urdf`` goes with ``ur5.srdf``)."""
    urdf_path = Path(urdf_path)
    stems = [urdf_path.stem] + ([urdf_path.stem[: -len("_robot")]] if urdf_path.stem.endswith("_robot") else [])
    for stem in stems:
        for candidate in (urdf_path.with_name(f"{stem}.srdf"), urdf_path.parent.parent / "srdf" / f"{stem}.srdf"):
            if candidate.is_file():
                return candidate
    return None


def default_start(joint_names, lower, upper, srdf=None, bundled_q0=None) -> tuple:
    """(q0 [rad] shape (nv,), the sentence saying where it came from)."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if bundled_q0 is not None:
        return np.asarray(bundled_q0, float).copy(), "the bundled robot's default start"
    q = nearest_to_zero(lower, upper)
    rule = "the point of each joint's range nearest to q = 0"
    if srdf is not None:
        states = srdf_states(srdf)
        name = next((s for s in PREFERRED_STATES if s in states), next(iter(states), None))
        if name is not None:
            values = states[name]
            named = [j for j in joint_names if j in values]
            for i, j in enumerate(joint_names):
                if j in values:
                    q[i] = np.clip(values[j], lower[i], upper[i])
            if named:
                rest = "" if len(named) == len(joint_names) else "; the other joints " + rule
                return q, f"the SRDF reference configuration {name!r} of {Path(srdf).name}{rest}"
    if np.all(q == 0.0):
        return q, "q = 0, inside every joint's range"
    return q, rule
