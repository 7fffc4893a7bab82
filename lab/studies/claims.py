"""The paper's parameter claims, as studies on the nonlinear arm.

- Horizons (section IV.A): "the performance is enhanced when the size is
  increased" and (conclusion) "the size of the prediction window can be
  increased to reduce overshoot": overshoot and settling time against Np at
  fixed Nc, and against Nc at fixed Np.
- W_u (section IV.B): "the selected value is a good choice".
- Where eq. (10) is evaluated: the same steps with the torque held at the
  control period, joint by joint.
"""

from __future__ import annotations

from dataclasses import replace

from armlaws.core.errors import DesignError
from armlaws.lab.experiment import Experiment, run

STUDY_KEYS = ("rise_time_0_100_s", "peak_time_s", "settling_time_5pct_s", "overshoot_pct",
              "steady_state_error_rad")


def _one_joint(exp: Experiment, joint: str = "shoulder", cache: dict | None = None) -> dict:
    """Step metrics of one joint, or the reason the run could not be made (``cache``: ``run``'s)."""
    try:
        result = run(exp, cache=cache)
    except DesignError as exc:
        return {"status": f"design refused: {exc}"}
    if result.error is not None:
        return {"status": str(result.error)}
    m = result.metrics["joints"][joint]
    row = {k: m[k] for k in STUDY_KEYS}
    row["max_abs_torque_Nm"] = m["max_abs_torque_Nm"]
    row["status"] = "ok"
    row["design"] = result.metrics["law_design"]
    return row


def horizon_study(base: Experiment, n_p_values=(60, 80, 100, 150, 200, 300), n_c_values=(5, 10, 20, 40, 60),
                  n_c_fixed: int = 20, n_p_fixed: int = 100, cache: dict | None = None) -> dict:
    """MPC step metrics against Np (Nc fixed) and against Nc (Np fixed) (``cache``: ``run``'s).

    Returns
    -------
    dict
        ``{"np": [row, ...], "nc": [row, ...]}``, each row with ``n_p``,
        ``n_c``, the step metrics of the shoulder and a ``status``.
    """
    out = {"np": [], "nc": []}
    for n_p in n_p_values:
        if n_p < n_c_fixed:
            continue
        exp = replace(base, law="mpc", law_params={**base.law_params, "n_p": n_p, "n_c": n_c_fixed})
        out["np"].append({"n_p": n_p, "n_c": n_c_fixed, **_one_joint(exp, cache=cache)})
    for n_c in n_c_values:
        if n_c > n_p_fixed:
            continue
        exp = replace(base, law="mpc", law_params={**base.law_params, "n_p": n_p_fixed, "n_c": n_c})
        out["nc"].append({"n_p": n_p_fixed, "n_c": n_c, **_one_joint(exp, cache=cache)})
    return out


def wu_study(base: Experiment, wu_values=(0.001, 0.003, 0.01, 0.03, 0.1, 0.3), cache: dict | None = None) -> list:
    """H-infinity step metrics and gamma against W_u (W_p of eq. 17 kept) (``cache``: ``run``'s)."""
    rows = []
    for wu in wu_values:
        exp = replace(base, law="hinf", law_params={**base.law_params, "wu": wu})
        row = {"wu": wu, **_one_joint(exp, cache=cache)}
        row["gamma"] = row.get("design", {}).get("gamma")
        rows.append(row)
    return rows


def held_torque_comparison(experiments: dict, cache: dict | None = None) -> dict:
    """Step metrics per joint with eq. (10) at every physics step and held at the control period.

    Parameters
    ----------
    experiments : dict
        law name -> Experiment (a step).
    cache : dict, optional
        ``armlaws.lab.experiment.run``'s, shared by the runs.

    Returns
    -------
    dict
        law -> {"physics": {joint: metrics}, "control": {joint: metrics}, "diverged": {...}}.
    """
    out = {}
    for law, exp in experiments.items():
        out[law] = {}
        for mode in ("physics", "control"):
            result = run(replace(exp, loop=replace(exp.loop, linearize_at=mode)), cache=cache)
            out[law][mode] = result.metrics["joints"]
            if result.error is not None:
                out[law][mode + "_status"] = str(result.error)
    return out
