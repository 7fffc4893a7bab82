"""The plant perturbations by name: one table (``PERTURBATIONS``) for settings, options and studies.

Each entry's object is a ``PlantEffect`` (``perturbation``): its settings fields become fields of
``PlantSettings`` (the ``[plant]`` table of an experiment file, the ``--saturate``, ``--viscous``,
... options), and its scenarios rows of ``armlaws robustness``. The order here is the order of
``PlantSettings``' fields, of ``active()`` and of the robustness scenarios. Adding a perturbation
is one file (its settings, hook and effect) and one line here; another package adds one through
the entry-point group ``armlaws.perturbations`` (read when ``PlantSettings`` is assembled, at the
first import of ``armlaws.sim.perturbations``; a plug-in that cannot be loaded is left out and
reported in one line, ``PERTURBATIONS.broken``).
"""

from __future__ import annotations

from armlaws.core.registry import Registry

PERTURBATIONS = Registry("perturbation", entry_points="armlaws.perturbations")
PERTURBATIONS.add("saturation", "armlaws.sim.perturbations.saturation:EFFECT",
                  help="clip the torque at the (scaled) effort limits")
PERTURBATIONS.add("friction", "armlaws.sim.perturbations.friction:EFFECT",
                  help="viscous and Coulomb joint friction")
PERTURBATIONS.add("payload", "armlaws.sim.perturbations.payload:EFFECT",
                  help="a point mass at a frame, in the plant's model only")
PERTURBATIONS.add("link_mass_scale", "armlaws.sim.perturbations.link_mass:EFFECT",
                  help="link masses and inertias scaled in the plant's model only")
PERTURBATIONS.add("disturbances", "armlaws.sim.perturbations.disturbance:EFFECT",
                  help="torque steps, pulses and band-limited noise on chosen joints")
PERTURBATIONS.add("encoder", "armlaws.sim.sensing.encoder:EFFECT",
                  help="noise and quantization of the measured q and v")
PERTURBATIONS.add("counts", "armlaws.sim.sensing.counts:EFFECT",
                  help="encoder counts per joint instead of q and v (v not measured)")
PERTURBATIONS.add("measurement_delay", "armlaws.sim.sensing.measurement_delay:EFFECT",
                  help="the controller sees the measurement of some time ago")
PERTURBATIONS.add("actuation_delay", "armlaws.sim.sensing.actuation_delay:EFFECT",
                  help="the joints receive the torque of some time ago (physics grid), with jitter")


def effects() -> list:
    """Every registered ``PlantEffect``, in registry order."""
    return [PERTURBATIONS.load(name) for name in PERTURBATIONS.names(loadable=True)]
