"""armlaws: design, simulate and compare control laws on articulated robot arms.

The front door: the names a user needs, importable from the top::

    import armlaws
    result = armlaws.run(armlaws.Experiment(law="mpc", plant="paper"))
    result.metrics["joints"]["shoulder"]["overshoot_pct"]

Each name is imported when first used (PEP 562 ``__getattr__``), so ``import armlaws``
imports no dynamics (no Pinocchio, numpy or scipy): ``tests/contracts/test_front.py`` measures it. The
package's own modules import exact modules (``armlaws.sim.loop``), never this one.
"""

from __future__ import annotations

from importlib import import_module

# name -> module that defines it. One line per public name; the docs' API reference is built
# from the same modules.
EXPORTS = {
    # the arm
    "Robot": "armlaws.sim.model.robot",
    "resolve": "armlaws.sim.model.resolve",
    # an experiment, end to end
    "Experiment": "armlaws.lab.experiment",
    "Result": "armlaws.lab.experiment",
    "run": "armlaws.lab.experiment",
    "joint_metrics": "armlaws.lab.experiment",
    "metrics_table": "armlaws.lab.result_tables",
    # the closed loop and its plant
    "simulate": "armlaws.sim.loop",
    "LoopSettings": "armlaws.sim.loop",
    "Run": "armlaws.sim.loop",
    "Plant": "armlaws.sim.plant",
    "PlantSettings": "armlaws.sim.perturbations.settings",
    "PLANTS": "armlaws.sim.plant_choice",
    "plant_settings": "armlaws.sim.plant_choice",
    "Trajectory": "armlaws.sim.trajectory",
    "step_metrics": "armlaws.sim.metrics",
    # the laws and their settings
    "LAWS": "armlaws.ctrl.laws",
    "make_law": ("armlaws.ctrl.laws", "make"),
    "AuxiliaryLaw": "armlaws.ctrl.auxiliary",
    "FeedbackLinearization": "armlaws.ctrl.computed_torque",
    "PD": "armlaws.ctrl.pd",
    "PDSettings": "armlaws.ctrl.pd",
    "MPC": "armlaws.ctrl.mpc",
    "MPCSettings": "armlaws.ctrl.mpc",
    "MPCQP": "armlaws.ctrl.mpc_qp",
    "MPCQPSettings": "armlaws.ctrl.mpc_qp",
    "Hinf": "armlaws.ctrl.hinf",
    "HinfSettings": "armlaws.ctrl.hinf",
    # references
    "REFERENCES": "armlaws.sim.references.registry",
    "Reference": "armlaws.sim.references.base",
    "Step": "armlaws.sim.references.joint",
    "Ramp": "armlaws.sim.references.joint",
    "Sine": "armlaws.sim.references.joint",
    "JointQuintic": "armlaws.sim.references.joint",
    # views
    "ArmView": "armlaws.viz.viewer",
    "ViewSettings": "armlaws.viz.viewer",
    "replay": "armlaws.viz.replay",
    "export_html": "armlaws.viz.html_export",
    # errors
    "ArmlawsError": "armlaws.core.errors",
    "ConfigError": "armlaws.core.errors",
    "SimulationDiverged": "armlaws.core.errors",
    "RunStopped": "armlaws.core.errors",
}

__all__ = sorted([*EXPORTS, "__version__"])


def __getattr__(name: str):
    if name == "__version__":
        import importlib.metadata as metadata  # only when asked: 30 of the 33 ms of `import armlaws`

        try:
            value = metadata.version("armlaws")
        except metadata.PackageNotFoundError:  # running from a checkout that was never installed
            value = "0+unknown"
    elif name in EXPORTS:
        where = EXPORTS[name]
        module, attribute = where if isinstance(where, tuple) else (where, name)
        value = getattr(import_module(module), attribute)
    else:
        raise AttributeError(f"module 'armlaws' has no attribute {name!r}")
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list:
    return sorted({*globals(), *__all__})
