"""Robustness study: the laws side by side under the paper's "future work" perturbations.

The paper leaves "disturbances and uncertainties" to future work; this runs
PD, the paper's MPC, the constrained MPC (mpc-qp) and H-infinity, each wrapped
by eq. (10) on the nominal model, on the ED7220C under each ``SCENARIOS``
entry, for one step ``STEP`` from the zero configuration. The step is inside
every joint limit and large enough that the unconstrained MPC asks for more
torque than the "tight effort limits" scenario allows.

Every case ends in one of three statuses, never in a silent NaN:

- ``tracks``: the run finished and every joint ends within 5 % of its step
  of the reference;
- ``offset``: finished, finite, but some joint ends outside that band (the
  final error is reported);
- ``failed: ...``: the design was refused, or the run diverged (when and why).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from armlaws.core.errors import ArmlawsError, ConfigError
from armlaws.core.progress import QUIET
from armlaws.ctrl.laws import LAWS as KNOWN_LAWS
from armlaws.lab.batch import run_experiments
from armlaws.lab.experiment import Experiment, run
from armlaws.lab.studies.physical_arm import first_event
from armlaws.sim.actuators.registry import ACTUATORS
from armlaws.sim.perturbations import PlantSettings, Scenario
from armlaws.sim.perturbations.registry import effects, owner

# The built-in laws, in registry order (plug-in laws join with --laws).
LAWS = tuple(e.name for e in KNOWN_LAWS.entries() if e.distribution == "armlaws")
STEP = (2.0, -1.0, 1.5, 1.5)  # [rad] waist, shoulder (raising the arm), elbow, wrist pitch
DURATION = 6.0  # [s]: H-infinity's step settles in 3.6 s
BAND = 0.05  # [1] "tracks": final error within 5 % of the step


def scenarios(plugins=()) -> tuple:
    """The nominal plant, then every scenario the built-in perturbations contribute and those of the
    plug-in perturbations ``plugins`` (names, imported now), then the actuator models', each in
    registry order."""
    return (Scenario("nominal", "plant = controller model"),
            *(case for effect in effects(plugins) for case in effect.scenarios),
            *(case for entry in ACTUATORS.entries() for case in entry.data.get("scenarios", ())))


SCENARIOS = scenarios()

COLUMNS = ("scenario", "law", "status", "rms_error_rad", "max_error_rad", "final_error_rad",
           "settling_time_s", "max_abs_torque_Nm", "max_torque_ratio", "torque_violations",
           "position_violations", "qp_failures",
           "first_event")


def scenario(name: str) -> Scenario:
    """The scenario ``name``, read from the registries now (an effect registered after import too; a
    plug-in perturbation's, whose scenarios are in its room, named by it)."""
    plugin = owner(name)
    known = scenarios(() if plugin is None else (plugin,))
    for s in known:
        if s.name == name:
            return s
    raise ConfigError(f"scenario={name!r}; expected one of {', '.join(s.name for s in known)}")


def case_experiment(law: str, case: Scenario, duration: float = DURATION, step=STEP, seed: int = 0) -> Experiment:
    """The experiment of one law under one scenario."""
    plant = replace(case.plant, seed=seed) if isinstance(case.plant, PlantSettings) else \
        PlantSettings(**dict(case.plant), seed=seed)
    return Experiment(law=law, amplitude=list(step), duration=duration, effort_scale=case.effort_scale, plant=plant,
                      **dict(case.experiment))


def run_case(law: str, case: Scenario, duration: float = DURATION, step=STEP, seed: int = 0):
    """(row, result) of one law under one scenario; result is None if it could not start."""
    try:
        result = run(case_experiment(law, case, duration, step, seed))
    except ArmlawsError as exc:
        return case_row(law, case, exc, step), None
    return case_row(law, case, result, step), result


def case_row(law: str, case: Scenario, outcome, step=STEP) -> dict:
    """The table row of one case from its result, or from the error that kept it from starting."""
    row = dict.fromkeys(COLUMNS)
    row.update(scenario=case.name, law=law)
    if isinstance(outcome, Exception):
        row["status"] = f"failed: {outcome}"
    else:
        row.update(measure(outcome, step))
    return row


def measure(result, step=STEP) -> dict:
    """The table's figures for one finished (or diverged) run."""
    tr = result.trajectory
    out = {}
    limit = result.robot.limits
    if len(tr) == 0:
        return {"status": f"failed: {result.error}"}
    e = tr.q_ref - tr.q
    out["rms_error_rad"] = float(np.sqrt(np.mean(e * e)))
    out["max_error_rad"] = float(np.max(np.abs(e)))
    final = np.abs(e[-1])
    out["final_error_rad"] = float(final.max())
    settling = [j["settling_time_5pct_s"] for j in result.metrics["joints"].values()]
    out["settling_time_s"] = None if any(s is None for s in settling) else float(max(settling))
    tau = np.abs(tr.tau)  # as delivered: clipped at the limits where the plant saturates
    out["max_abs_torque_Nm"] = float(tau.max())
    # what the law asked for: the largest commanded |tau| the saturation recorded, else the logged one
    clipped = (result.metrics.get("torque_limits") or {}).get("joints", {})
    asked = [clipped[j]["peak_commanded_Nm"] if clipped.get(j, {}).get("peak_commanded_Nm") is not None
             else float(tau[:, k].max()) for k, j in enumerate(tr.joint_names)]
    out["max_torque_ratio"] = float(np.max(np.asarray(asked) / limit.effort))
    # samples with a joint at or past its limit (a clipped command is logged at the limit)
    out["torque_violations"] = int(np.count_nonzero(np.any(tau >= limit.effort, axis=1)))
    outside = (tr.q < limit.lower) | (tr.q > limit.upper)
    out["position_violations"] = int(np.count_nonzero(np.any(outside, axis=1)))
    out["qp_failures"] = result.metrics.get("qp_failures")
    event = first_event(result.metrics)  # the physical arm's first intervention: a stop, a contact, a motor
    out["first_event"] = None if event is None else event.text()
    finite = all(np.isfinite(v) for k, v in out.items()
                 if isinstance(v, float) and k != "settling_time_s")
    if result.error is not None:
        out["status"] = f"failed: {result.error}"
    elif not finite:
        out["status"] = "failed: non-finite figures"
    elif np.all(final <= BAND * np.abs(np.asarray(step, float))):
        out["status"] = "tracks"
    else:
        out["status"] = f"offset ({out['final_error_rad']:.3g} rad at the end)"
    return out


def study(laws=LAWS, scenarios=SCENARIOS, duration: float = DURATION, step=STEP, seed: int = 0, progress=QUIET):
    """Every law under every scenario, one run after the other: (rows, results keyed by (scenario, law));
    ``progress`` (``armlaws.core.progress``, default quiet) counts one unit per case."""
    rows, results = [], {}
    for case in scenarios:
        for law in laws:
            progress.stage(f"{law} under {case.name}")
            row, result = run_case(law, case, duration, step, seed)
            rows.append(row)
            results[(case.name, law)] = result
            progress.advance()
    return rows, results


def batched_study(laws=LAWS, scenarios=SCENARIOS, duration: float = DURATION, step=STEP, seed: int = 0,
                  batch: int | None = None, threads: int | None = None, progress=QUIET):
    """``study`` with the cases sharing a plant model in batches of up to ``batch`` runs
    (``armlaws.lab.batch``; ``mpc-qp`` on the single loop): (rows, results, plan line)."""
    cases = [(case, law) for case in scenarios for law in laws]
    outcomes, plan = run_experiments([case_experiment(law, case, duration, step, seed) for case, law in cases],
                                     batch=batch, threads=threads, progress=progress)
    rows = [case_row(law, case, outcome, step) for (case, law), outcome in zip(cases, outcomes, strict=True)]
    results = {(case.name, law): None if isinstance(outcome, Exception) else outcome
               for (case, law), outcome in zip(cases, outcomes, strict=True)}
    return rows, results, plan.describe()
