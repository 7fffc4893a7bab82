"""The studies ``armlaws reproduce`` runs after Table III and Figures 2-5, by name.

Each entry names a function ``study(context) -> Written`` (``armlaws.lab.studies.study``); they
run in this order, and their facts and lines make the rest of ``summary.json`` and
``summary.md``. Adding a study is one file and one line here; another package adds one through
the entry-point group ``armlaws.studies``.
"""

from __future__ import annotations

from armlaws.core.registry import Registry

STUDIES = Registry("study", entry_points="armlaws.studies")
STUDIES.add("horizons", "armlaws.lab.studies.claim_reports:horizons",
            help="MPC overshoot and settling against Np and Nc (the paper's section IV.A claim)")
STUDIES.add("wu", "armlaws.lab.studies.claim_reports:wu",
            help="H-infinity step against W_u (\"W_u = 0.01 is a good choice\")")
STUDIES.add("physical_arm", "armlaws.lab.studies.physical_arm_report:physical_arm",
            help="Table III's step with joint stops, collisions and DC motors")
STUDIES.add("held_torque", "armlaws.lab.studies.claim_reports:held_torque",
            help="eq. (10) exact between samples against the torque held over a control period")
