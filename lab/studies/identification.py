"""Identification study: the simulated ED7220C identified from its own encoder log, and eq. (10) on the result.

The arm's "true" parameters are hidden from the controller and differ from the estimates of
``urdf/ed7220c.toml`` (``true_arm``, seeded): every moving body's mass and rotational inertia
times a factor in [0.7, 1.3] (drawn separately), the armature N^2 J_m of the parameter file's
motors times a factor in [0.7, 1.3], and joint friction (viscous 0.03-0.08 N m s/rad, Coulomb
0.05-0.15 N m, the plant's ``friction`` model). The estimates are the nominal bodies with the
motors' nominal armature and no friction.

1. An excitation designed on the estimates (``armlaws.ident.excitation``; shipped as
   ``urdf/ed7220c_excitation.toml``, ``redesign`` designs it again) is followed for two periods by
   PD with eq. (10) on the estimates, on the true arm.
2. The logged q is read as the ED7220C's encoders would give it (``ENCODER``: the counts per
   radian of the open-source ED7220C simulator's joint ranges, quantized and with one count of
   noise, the ``encoder`` plant effect per joint), and identified (``armlaws identify``'s
   workflow: Butterworth forward-backward at 4 Hz, weighted least squares, a consistent fit).
3. The base parameters are compared with the true ones; the torque predicted by the identified
   model on fresh trajectories, read through the same encoders, is compared with the torque they
   took (NRMSE per joint), beside the estimates' prediction: an excitation of another seed
   (``urdf/ed7220c_validation.toml``, the headline) and a random series of a third seed, not
   optimized (inside the same limits, but exciting the waist mostly through its friction).
4. The paper's step (1 rad on every joint, MPC, 8 s) runs on the true arm with eq. (10) built on
   (a) the estimates, (b) the identified parameters, (c) the true ones, each loaded with
   ``--model``; Table III's four figures of (b) are compared with (c).

``study(out)`` returns the figures; ``write_study(out)`` writes ``identification.md``,
``identification.png`` and the parameter files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from armlaws import urdf as shipped_urdf
from armlaws.core.io.atomic import write_text
from armlaws.core.io.toml_file import read_toml
from armlaws.core.progress import QUIET
from armlaws.ident import excitation, filtering, parameters_file
from armlaws.ident.base import base_parameters
from armlaws.ident.excitation import ExcitationSettings
from armlaws.ident.fit import predict, torque_nrmse
from armlaws.ident.regressor import standard_parameters
from armlaws.ident.workflow import identify
from armlaws.lab.experiment import Experiment, load_robot, run
from armlaws.lab.studies.paper import DEFINITIONS
from armlaws.sim import plant_choice
from armlaws.sim.actuators.build import actuator
from armlaws.sim.perturbations.friction import DEFAULT_SMOOTHING_SPEED
from armlaws.sim.plant import Plant
from armlaws.sim.references.excitation import FourierExcitation
from armlaws.sim.sensing.encoder import Encoder
from armlaws.viz.identification_plots import save_identification

# [counts/rad] estimate: the joint ranges of the open-source ED7220C simulator
# (mateusns12/ED7220C_SIMULATOR, coppelia_controller/robot.lua): base F +-135 deg = +-6500 counts,
# shoulder E -60..10 deg = -2100..450, elbow D -5..45 deg = -200..2000, wrist pitch C -40..165 deg
# = -900..3000 (the wrist roll B, +-180 deg = +-1500, is locked in the paper's model).
ENCODER = {"waist": 13000 / np.radians(270), "shoulder": 2550 / np.radians(70),
           "elbow": 2200 / np.radians(50), "wrist_pitch": 3900 / np.radians(205)}
NOISE_COUNTS = 1.0  # [counts] std of the encoder noise (estimate: one count of jitter)
SCALE = (0.7, 1.3)  # [1] range of the hidden factors on masses, inertias and armature
VISCOUS = (0.03, 0.08)  # [N m s/rad] range of the hidden viscous friction
COULOMB = (0.05, 0.15)  # [N m] range of the hidden Coulomb friction
PERIODS = 2  # [1] excitation periods logged
STEP = 1.0  # [rad] the paper's step, every joint
STEP_DURATION = 8.0  # [s] Table III's MPC run
TARGET_NRMSE = 0.05  # [1] the validation target, per joint
TARGET_STEP = 0.10  # [1] identified-model figures within 10 % of the true-model ones
FIGURES = tuple(DEFINITIONS)
MODELS = ("estimates", "identified", "true")
EXCITATION_FILE = "ed7220c_excitation.toml"  # armlaws.urdf: design(estimates, iterations=60, seed=0)
VALIDATION_FILE = "ed7220c_validation.toml"  # armlaws.urdf: design(estimates, iterations=20, seed=1)
DESIGN_ITERATIONS = 60  # [1] SLSQP iterations of the identification excitation
VALIDATION_ITERATIONS = 20  # [1] and of the validation one


@dataclass
class StudyResult:
    """The study's figures (module docstring)."""

    joint_names: list
    base_names: list
    base_true: np.ndarray
    base_estimated: np.ndarray
    base_identified: np.ndarray
    base_std: np.ndarray
    combinations: list
    nrmse_identified: np.ndarray  # [1] per joint, validation trajectory
    nrmse_estimated: np.ndarray
    fit_nrmse: np.ndarray  # [1] per joint, on the excitation log
    condition_number: float
    step: dict  # model -> joint -> figure -> value
    files: dict = field(default_factory=dict)
    validation: dict = field(default_factory=dict)  # t, measured and predicted torques, for the figure
    responses: dict = field(default_factory=dict)  # model -> (t, q) of the step
    random: dict = field(default_factory=dict)  # the same figures on a random (not optimized) series


def true_arm(seed: int = 0):
    """(estimated robot, true robot, viscous (nv,), Coulomb (nv,)) of the module docstring."""
    estimated = load_robot()
    estimated.model.armature = actuator("robot", estimated, 0.001).armature()  # the motors' N^2 J_m
    rng = np.random.default_rng(seed)
    true = estimated.copy()
    model = true.model
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        model.inertias[j] = pin.Inertia(inertia.mass * rng.uniform(*SCALE), inertia.lever.copy(),
                                        inertia.inertia * rng.uniform(*SCALE))
    model.armature = np.asarray(model.armature, float) * rng.uniform(*SCALE, model.nv)
    return estimated, true, rng.uniform(*VISCOUS, model.nv), rng.uniform(*COULOMB, model.nv)


def true_plant(true, viscous, coulomb) -> Plant:
    """The true arm as the paper's idealized plant (no stops, no contacts) with its friction."""
    settings = plant_choice.plant_settings("paper", viscous=[float(x) for x in viscous],
                                           coulomb=[float(x) for x in coulomb], coulomb_speed=DEFAULT_SMOOTHING_SPEED)
    return plant_choice.build(true, settings)


def encoder_reading(q, joint_names, seed: int = 0) -> np.ndarray:
    """q [rad] (n, nv) as the ED7220C's encoders give it: per joint the ``encoder`` effect with
    the quantum 1 / counts per radian and ``NOISE_COUNTS`` of noise."""
    rng = np.random.default_rng(seed)
    out = np.empty_like(q)
    for j, name in enumerate(joint_names):
        quantum = 1.0 / ENCODER[name]
        encoder = Encoder(q_noise=NOISE_COUNTS * quantum, q_resolution=quantum)
        encoder.reset(rng)
        out[:, j] = [encoder.measure(k, 0.0, np.array([x]), np.zeros(1))[0][0] for k, x in enumerate(q[:, j])]
    return out


def step_figures(metrics: dict, joint_names) -> dict:
    """Table III's four figures per joint of a run's metrics."""
    return {j: {k: metrics["joints"][j][DEFINITIONS[k]] for k in FIGURES} for j in joint_names}


def _parameters(robot, phi, name, source, path):
    params = parameters_file.from_standard(phi, robot.joint_names, robot.name, source, DEFAULT_SMOOTHING_SPEED)
    return parameters_file.write(params, path)


STAGES = ("the excitation run", "the identification", "the validation", "the paper's step on three models")


def study(out, quick: bool = False, seed: int = 0, redesign: bool = False, progress=QUIET) -> StudyResult:
    """Run the study (module docstring), writing its parameter and excitation files into ``out``.

    ``quick``: shorter step runs (a check of the pipeline, not the figures). ``redesign``: design
    the excitation and validation trajectories again (about a minute each) instead of following
    the shipped ones (``EXCITATION_FILE``, ``VALIDATION_FILE``, designed by the same calls).
    ``progress`` (``armlaws.core.progress``) is told each of the ``STAGES``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    estimated, true, viscous, coulomb = true_arm(seed)
    names = estimated.joint_names
    plant = true_plant(true, viscous, coulomb)
    phi_true = standard_parameters(true.model, viscous, coulomb)
    phi_est = standard_parameters(estimated.model)
    files = {"true": _parameters(true, phi_true, "true", "the hidden true arm of the study", out / "true.toml"),
             "estimates": _parameters(estimated, phi_est, "estimates", "urdf/ed7220c.toml's estimates and motors",
                                      out / "estimates.toml")}

    # 1. excitation on the estimates, logged on the true arm
    progress.stage(STAGES[0])
    if redesign:
        design = excitation.design(estimated, ExcitationSettings(iterations=DESIGN_ITERATIONS, seed=seed))
        files["excitation"] = excitation.write(design, out / "excitation.toml", estimated.name)
    else:
        files["excitation"] = shipped_urdf.file(EXCITATION_FILE)
    reference = FourierExcitation.from_table(read_toml(files["excitation"], "excitation file")["excitation"])
    condition = excitation.condition_number(estimated, reference, base_parameters(
        estimated.model, names, DEFAULT_SMOOTHING_SPEED), DEFAULT_SMOOTHING_SPEED, ExcitationSettings().samples)
    log = run(Experiment(law="pd", reference="excitation", task=str(files["excitation"]),
                         duration=PERIODS * reference.period, model=str(files["estimates"])), plant=plant).trajectory

    progress.advance()

    # 2. encoder reading and identification
    progress.stage(STAGES[1])
    q_enc = encoder_reading(log.q, names, seed)
    fit = identify(estimated, log.t, q_enc, log.tau)
    files["identified"] = parameters_file.write(
        parameters_file.from_standard(fit.standard, names, estimated.name, "the study's excitation log",
                                      fit.coulomb_speed), out / "identified.toml")

    progress.advance()

    # 3. validation on fresh trajectories: an excitation of another seed, and a random series
    progress.stage(STAGES[2])
    if redesign:
        fresh = excitation.design(estimated, ExcitationSettings(iterations=VALIDATION_ITERATIONS, seed=seed + 1))
        files["validation"] = excitation.write(fresh, out / "validation.toml", estimated.name)
    else:
        files["validation"] = shipped_urdf.file(VALIDATION_FILE)
    random = excitation.design(estimated, ExcitationSettings(iterations=0, seed=seed + 2))
    files["random"] = excitation.write(random, out / "random.toml", estimated.name)
    validation = {name: _validate(estimated, plant, files[name], fit, phi_est, files["estimates"], seed + k + 1)
                  for k, name in enumerate(("validation", "random"))}

    progress.advance()

    # 4. the paper's step on the three models
    progress.stage(STAGES[3])
    step, responses = {}, {}
    for model_name in MODELS:
        result = run(Experiment(law="mpc", reference="step", amplitude=STEP,
                                duration=2.0 if quick else STEP_DURATION, model=str(files[model_name])), plant=plant)
        step[model_name] = step_figures(result.metrics, names)
        responses[model_name] = (result.trajectory.t, result.trajectory.q)
    progress.advance()
    base = fit.base
    main = validation["validation"]
    return StudyResult(names, base.base_names(), base.of(phi_true), base.of(phi_est), fit.values, fit.std,
                       base.combinations(), main["nrmse_identified"], main["nrmse_estimated"], fit.nrmse, condition,
                       step, files, main, responses, validation["random"])


def _validate(estimated, plant, path, fit, phi_est, estimates_file, seed) -> dict:
    """Run the trajectory of excitation file ``path`` on the plant, read its encoders, and compare its
    torque with the identified model's and the estimates' predictions."""
    reference = FourierExcitation.from_table(read_toml(path, "excitation file")["excitation"])
    vlog = run(Experiment(law="pd", reference="excitation", task=str(path), duration=reference.period,
                          model=str(estimates_file)), plant=plant).trajectory
    vq = encoder_reading(vlog.q, estimated.joint_names, seed)
    qf, v, a = filtering.differentiate(vlog.t, vq)
    keep = filtering.kept(vlog.t)
    measured = vlog.tau[keep]
    predicted = predict(estimated.model, fit.standard, qf[keep], v[keep], a[keep], fit.coulomb_speed)
    predicted_est = predict(estimated.model, phi_est, qf[keep], v[keep], a[keep], fit.coulomb_speed)
    return {"t": vlog.t[keep], "measured": measured, "predicted": predicted, "estimated": predicted_est,
            "nrmse_identified": torque_nrmse(predicted, measured),
            "nrmse_estimated": torque_nrmse(predicted_est, measured)}


def step_differences(result: StudyResult) -> dict:
    """Per joint and figure: (identified - true) / true [1], None where a figure is missing."""
    out = {}
    for j in result.joint_names:
        row = {}
        for k in FIGURES:
            b, c = result.step["identified"][j][k], result.step["true"][j][k]
            row[k] = None if b is None or c is None or c == 0 else (b - c) / abs(c)
        out[j] = row
    return out


def _fmt(x, spec=".4g") -> str:
    return "-" if x is None else format(x, spec)


def report(result: StudyResult) -> str:
    """identification.md."""
    lines = ["# Identification of the simulated ED7220C", "",
             "The true arm (masses and inertias x [0.7, 1.3], armature x [0.7, 1.3], joint friction) is hidden from "
             "the controller; its encoder log (counts per radian "
             + ", ".join(f"{j} {ENCODER[j]:.0f}" for j in result.joint_names)
             + f", {NOISE_COUNTS:g} count of noise) is identified by `armlaws identify`'s workflow "
             f"(lab/studies/identification.py). Excitation: condition number {result.condition_number:.3g} of the "
             "column-scaled base regressor.", "",
             "## Base parameters", "",
             "| base parameter | true | estimate | identified | std | error |", "|---|---|---|---|---|---|"]
    scale = np.max(np.abs(result.base_true))
    for k in range(len(result.base_names)):
        t, e, i, s = result.base_true[k], result.base_estimated[k], result.base_identified[k], result.base_std[k]
        err = f"{100 * (i - t) / abs(t):+.2f} %" if abs(t) > 1e-3 * scale else f"{i - t:+.2e} (abs)"
        lines.append(f"| {result.combinations[k]} | {t:.5g} | {e:.5g} | {i:.5g} | {s:.2g} | {err} |")
    lines += ["", "## Torque prediction on a fresh trajectory (NRMSE per joint)", "",
              "| joint | identified | estimates | target |", "|---|---|---|---|"]
    for j, name in enumerate(result.joint_names):
        ok = "met" if result.nrmse_identified[j] <= TARGET_NRMSE else \
            f"missed by {100 * (result.nrmse_identified[j] - TARGET_NRMSE):.2f} pp"
        lines.append(f"| {name} | {100 * result.nrmse_identified[j]:.2f} % | {100 * result.nrmse_estimated[j]:.2f} % "
                     f"| <= {100 * TARGET_NRMSE:.0f} % ({ok}) |")
    lines += ["", "On a random series (another seed, not optimized; same limits), for comparison:", "",
              "| joint | identified | estimates | target |", "|---|---|---|---|"]
    for j, name in enumerate(result.joint_names):
        e = result.random["nrmse_identified"][j]
        ok = "met" if e <= TARGET_NRMSE else f"missed by {100 * (e - TARGET_NRMSE):.2f} pp"
        lines.append(f"| {name} | {100 * e:.2f} % | {100 * result.random['nrmse_estimated'][j]:.2f} % "
                     f"| <= {100 * TARGET_NRMSE:.0f} % ({ok}) |")
    lines += ["", "## The paper's step (1 rad, MPC) with eq. (10) on each model", "",
              "| joint | figure | (a) estimates | (b) identified | (c) true | (b) vs (c) |",
              "|---|---|---|---|---|---|"]
    diffs = step_differences(result)
    worst = 0.0
    for j in result.joint_names:
        for k in FIGURES:
            d = diffs[j][k]
            worst = max(worst, abs(d)) if d is not None else worst
            lines.append(f"| {j} | {k} | " + " | ".join(_fmt(result.step[m][j][k]) for m in MODELS)
                         + f" | {'-' if d is None else f'{100 * d:+.2f} %'} |")
    verdict = "met" if worst <= TARGET_STEP else f"missed by {100 * (worst - TARGET_STEP):.2f} pp"
    lines += ["", f"Largest difference of (b) from (c): {100 * worst:.2f} % (target <= {100 * TARGET_STEP:.0f} %: "
              f"{verdict}).", ""]
    return "\n".join(lines)


def write_study(out, quick: bool = False, seed: int = 0, redesign: bool = False, progress=QUIET) -> list:
    """Run the study and write ``identification.md`` and ``identification.png`` into ``out``;
    returns one line per file written."""
    out = Path(out)
    result = study(out, quick, seed, redesign, progress)
    md = write_text(out / "identification.md", report(result))
    png = save_identification(result, out / "identification.png")
    written = [p for p in result.files.values() if Path(p).parent == out]  # not the shipped trajectories
    return [f"wrote {md}", f"wrote {png}", *(f"wrote {p}" for p in written)]
