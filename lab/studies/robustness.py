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

from dataclasses import dataclass

import numpy as np
from armlaws.lab.experiment import Experiment, run
from armlaws.sim.errors import ArmlawsError
from armlaws.sim.perturbations import PlantSettings, TorqueDisturbance

LAWS = ("pd", "mpc", "mpc-qp", "hinf")
STEP = (2.0, -1.0, 1.5, 1.5)  # [rad] waist, shoulder (raising the arm), elbow, wrist pitch
DURATION = 6.0  # [s]: H-infinity's step settles in 3.6 s
BAND = 0.05  # [1] "tracks": final error within 5 % of the step
PULSE = TorqueDisturbance("pulse", ("shoulder",), start=3.0, duration=0.1, magnitude=2.0)


@dataclass(frozen=True)
class Scenario:
    """One perturbation of the plant (the controller keeps the nominal model)."""

    name: str
    description: str
    effort_scale: float = 1.0  # [1] factor on the URDF effort limits
    plant: PlantSettings = PlantSettings()


SCENARIOS = (
    Scenario("nominal", "plant = controller model"),
    Scenario("payload", "+1 kg point mass at the tool", plant=PlantSettings(payload=1.0)),
    Scenario("links+30", "link masses and inertias x 1.3", plant=PlantSettings(link_mass_scale=1.3)),
    Scenario("links-30", "link masses and inertias x 0.7", plant=PlantSettings(link_mass_scale=0.7)),
    # estimate: a geared educational arm; b = 0.05 N m s/rad, f_c = 0.1 N m on every joint
    Scenario("friction", "viscous 0.05 N m s/rad + Coulomb 0.1 N m per joint",
             plant=PlantSettings(viscous=0.05, coulomb=0.1)),
    Scenario("pulse", "2 N m on the shoulder for 0.1 s at t = 3 s",
             plant=PlantSettings(disturbances=(PULSE,))),
    # estimate: 13-bit encoder (2 pi / 8192 rad), 0.5 mrad and 5 mrad/s white noise
    Scenario("encoder", "noise 5e-4 rad / 5e-3 rad/s, quantum 2 pi / 8192 rad",
             plant=PlantSettings(q_noise=5e-4, v_noise=5e-3, q_resolution=2 * np.pi / 8192)),
    Scenario("tight", "effort limits x 0.3, actuator saturation", effort_scale=0.3,
             plant=PlantSettings(saturation=True)),
)

COLUMNS = ("scenario", "law", "status", "rms_error_rad", "max_error_rad", "final_error_rad",
           "settling_time_s", "max_abs_torque_Nm", "max_torque_ratio", "torque_violations",
           "position_violations", "qp_failures")


def scenario(name: str) -> Scenario:
    from armlaws.sim.errors import ConfigError

    for s in SCENARIOS:
        if s.name == name:
            return s
    raise ConfigError(f"scenario={name!r}; expected one of {', '.join(s.name for s in SCENARIOS)}")


def run_case(law: str, case: Scenario, duration: float = DURATION, step=STEP, seed: int = 0):
    """(row, result) of one law under one scenario; result is None if it could not start."""
    row = dict.fromkeys(COLUMNS)
    row.update(scenario=case.name, law=law)
    plant = case.plant if seed == case.plant.seed else _reseeded(case.plant, seed)
    exp = Experiment(law=law, amplitude=list(step), duration=duration,
                     effort_scale=case.effort_scale, plant=plant)
    try:
        result = run(exp)
    except ArmlawsError as exc:
        row["status"] = f"failed: {exc}"
        return row, None
    row.update(measure(result, step))
    return row, result


def _reseeded(plant: PlantSettings, seed: int) -> PlantSettings:
    from dataclasses import replace

    return replace(plant, seed=seed)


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
    tau = np.abs(tr.tau)
    out["max_abs_torque_Nm"] = float(tau.max())
    out["max_torque_ratio"] = float(np.max(tau / limit.effort))
    out["torque_violations"] = int(np.count_nonzero(np.any(tau > limit.effort, axis=1)))
    outside = (tr.q < limit.lower) | (tr.q > limit.upper)
    out["position_violations"] = int(np.count_nonzero(np.any(outside, axis=1)))
    out["qp_failures"] = result.metrics.get("qp_failures")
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


def study(laws=LAWS, scenarios=SCENARIOS, duration: float = DURATION, step=STEP, seed: int = 0):
    """Every law under every scenario: (rows, results keyed by (scenario, law))."""
    rows, results = [], {}
    for case in scenarios:
        for law in laws:
            row, result = run_case(law, case, duration, step, seed)
            rows.append(row)
            results[(case.name, law)] = result
    return rows, results
