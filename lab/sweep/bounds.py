"""The plausibility bounds of a sweep's points: a point that left them is flagged in the table.

A point's ``flags`` (a column of ``table.csv`` after ``status``, ``;``-separated, empty when it
stayed inside): ``diverged`` (its run diverged), ``saturated`` (a joint's logged torque went
beyond its effort limit [N m]: the law asked more than the joint's motor gives), ``limits`` (a
joint spent time at a position limit: ``time_at_limit_s`` > 0), ``overshoot`` (its worst joint overshot more than
``overshoot_pct``), ``warnings`` (``armlaws.lab.plausibility`` warned about it: a reference
beyond a limit, a run too short for its step metrics). Flags are computed when the table is
written, from each record, so ``--resume`` with another bound flags the kept points anew.
"""

from __future__ import annotations

from dataclasses import dataclass

from armlaws.core.fields import Number, Settings, setting


@dataclass(frozen=True)
class Bounds(Settings):
    """What a plausible point stays within (``armlaws sweep`` options)."""

    overshoot_pct: float = setting(100.0, unit="%", check=Number(lo=0.0), flag="--max-overshoot", metavar="PCT",
                                   help="flag a point whose worst joint overshoots more than this (default 100: the "
                                        "step's own height beyond it)")


TORQUE, LIMIT = ".max_abs_torque_Nm", ".effort_limit_Nm"  # per joint, in a record's flat metrics


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _beyond_effort(metrics: dict) -> bool:
    """Whether some joint's ``max_abs_torque_Nm`` exceeds its ``effort_limit_Nm``."""
    for key, torque in metrics.items():
        if key.endswith(TORQUE) and not key.startswith("joints_max."):
            limit = metrics.get(key[: -len(TORQUE)] + LIMIT)
            if _number(torque) and _number(limit) and torque > limit:
                return True
    return False


def flags(record: dict, bounds: Bounds) -> list:
    """The bounds a point's record left (its ``status`` and flat metrics)."""
    metrics = record.get("metrics", {})
    out = []
    if record.get("status") == "diverged":
        out.append("diverged")
    if _beyond_effort(metrics):
        out.append("saturated")
    if (metrics.get("time_at_limit_s") or 0.0) > 0.0:
        out.append("limits")
    overshoot = metrics.get("joints_max.overshoot_pct")
    if overshoot is None:  # some joint without one: the worst of those that have one
        known = [v for k, v in metrics.items() if k.endswith(".overshoot_pct") and not k.startswith("joints_max.")
                 and isinstance(v, (int, float))]
        overshoot = max(known) if known else None
    if overshoot is not None and overshoot > bounds.overshoot_pct:
        out.append("overshoot")
    if (metrics.get("warnings") or 0) > 0:
        out.append("warnings")
    return out
