"""Every option ``armlaws run`` shares with ``simulate`` acts on the device as it does in ``simulate``,
or is refused in one line (exit status 2).

The shared options are read from the two commands' own parsers, so a new one fails here until it is
given an expectation (``EXPECT``). Each run is ``armlaws run --device twin`` in this process, through
the command line's whole path (its parsing, checks, controller stack, supervisor, runtime and files),
with the one twin the command builds for the experiment (``armlaws.lab.device.twin_of.twin_for``)
reached in-process on a virtual clock (``armlaws.emu.loopback``) instead of in a child on a pty:
deterministic, in no wall time. The pty itself is the device tests' (``test_device_runtime``,
``test_device_cli``).

What "acts as in simulate" means per option (``EXPECT``):

- ``first_command``: the controller's options (law, gains, eq. (10)'s model, the start). The first
  command the device is sent equals the first torque of ``simulate`` with the same options and the
  device's sensing (``armlaws.lab.device.simulated.as_sensed``), bit for bit, and ``simulate``'s
  first torque without the option differs (the option acts there too).
- ``reference``: the reference the device was given is ``simulate``'s, sample for sample (``==``),
  and ``simulate``'s without the option is not.
- ``trajectory``: the plant's options (the twin's arm). The twin's true positions (recorded at each
  reading) stay within ``TOLERANCE_COUNTS`` encoder counts of ``simulate``'s at every sample, while
  ``simulate`` without the option moves some joint more than ``MARGIN`` times that from it (so an
  option the twin ignored could not pass).
- a check of its own: the loop's (``--duration``, ``--control-period``, ``--physics-dt``), the
  noise's (another ``--seed``, another run; the same, the same run), the estimators' (their design
  record is ``simulate``'s), an encoder quantum's, the files' and views' (``--out``, ``--html``,
  ``--meshcat...``, ``--config``, ``--overwrite``).
- ``Refused``: one line naming the option, exit status 2, nothing written.

Runs are grouped (``GROUPS``): each run shows several options acting, each checked against
``simulate`` with the group's other options, so a group's other options cannot stand in for it.
The last test holds a run's files complete when a signal comes while they are written.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from helpers import cli, one_error, run_on_twin_pty

from armlaws.emu.loopback import LoopbackDevice
from armlaws.emu.twin import delays_of_log
from armlaws.hw.calibration import Calibration
from armlaws.lab.cli import simulate as simulate_command
from armlaws.lab.cli import views
from armlaws.lab.cli.app import build_parser
from armlaws.lab.cli.run import with_device_defaults
from armlaws.lab.device import registry as devices
from armlaws.lab.device.simulated import as_sensed
from armlaws.lab.experiment import load_robot
from armlaws.lab.experiment import run as simulate_experiment
from armlaws.lab.studies.sensing import one_blas_thread
from armlaws.sim import plant_choice
from armlaws.sim.sensing.actuation_delay import ActuationDelay
from armlaws.sim.trajectory import Trajectory

# [counts] the twin's true positions against simulate's, per joint: the twin steps its plant on a grid of
# its own (a command acts 0.25 ms after its sample, ending a step there); the arm's own servo (--command
# position) reads on the twin's clock, 1 ms (the runtime's lead) out of phase with the run's samples
TOLERANCE_COUNTS = 3
SERVO_TOLERANCE_COUNTS = 6
BASE = ["--duration", "0.3", "--amplitude", "0.1"]  # a step every joint takes well inside its limits
FINE_DT = 1e-4  # [s] simulate's physics step, fine enough to hold the command's time on the line


def _parser(command: str):
    parser = build_parser(only=command)
    sub = next(a for a in parser._actions if a.dest == "command")  # argparse keeps its subparsers here
    return sub.choices[command]


def shared_flags() -> set:
    """Every option string both ``run`` and ``simulate`` take."""
    flags = {command: {s for a in _parser(command)._actions for s in a.option_strings if s.startswith("--")}
             for command in ("run", "simulate")}
    return flags["run"] & flags["simulate"]


@dataclass(frozen=True)
class Acts:
    """The option acts on the device: ``check`` (``first_command``, ``trajectory`` or a function's
    name below) on the run of group ``group``."""

    group: str
    check: str
    argv: tuple = ()  # the option as the group types it (its flag and value)


@dataclass(frozen=True)
class Refused:
    """The option (as ``argv`` types it) is refused on a device: one line matching ``match``."""

    argv: tuple
    match: str


# ------------------------------------------------------------------------------------- the runs

_BROKEN = ("--link-mass-scale", "1.3", "--payload", "1", "--viscous", "1.5", "--coulomb", "0.4")
GROUPS = {
    # the controller: a law, its gains and what it is told of the arm
    "pd": ("--law", "pd", "--kd", "5", "--reference", "ramp", "--slope", "0.3", "--feedforward",
           "--q0", "{q0}", "--effort-scale", "0.9"),
    "mpc": ("--law", "mpc", "--np", "60", "--nc", "10", "--rw", "0.05", "--mpc-form", "positional", "--preview",
            "--reference", "sine", "--frequency", "2", "--amplitude", "0.15"),
    "hinf": ("--law", "hinf", "--wu", "0.02"),
    "mpc-qp": ("--law", "mpc-qp", "--solver", "proxqp", "--rate-limit", "0.5"),
    "motors": ("--law", "mpc", "--actuators", "robot", "--armature-in-controller", "no"),
    "robot": ("--robot", "TwoDofs"),
    "lock": ("--lock", "wrist_roll,wrist_pitch", "--kp", "30"),
    "model": ("--model", "{model}"),
    # the twin's arm: its plant and its encoders
    "plant": (*_BROKEN, "--payload-frame", "wrist", "--disturbance", "step:shoulder:0.1:0.1:3",
              "--q-resolution", "0.005"),
    "sensing": ("--counts-per-rad", "400",
                "--measurement-delay", "0.02", "--actuation-delay", "0.01"),
    "servo": ("--command", "position", "--law", "pd", "--kp", "0", "--kd", "0", "--servo-bandwidth", "12",
              "--servo-damping", "0.9", "--servo-integral", "5", "--servo-period", "0.004", "--amplitude", "0.05"),
}


EXPECT = {
    # the experiment
    "--law": Acts("motors", "first_command", ("--law", "mpc")),
    "--reference": Acts("pd", "reference", ("--reference", "ramp")),
    "--amplitude": Acts("mpc", "reference", ("--amplitude", "0.15")),
    "--slope": Acts("pd", "reference", ("--slope", "0.3")),
    "--frequency": Acts("mpc", "reference", ("--frequency", "2")),
    "--duration": Acts("base", "duration"),
    "--robot": Acts("robot", "first_command", ("--robot", "TwoDofs")),
    "--lock": Acts("lock", "first_command", ("--lock", "wrist_roll,wrist_pitch")),
    "--effort-scale": Acts("pd", "effort_scale", ("--effort-scale", "0.9")),
    "--q0": Acts("pd", "first_command", ("--q0", "{q0}")),
    "--actuators": Acts("motors", "trajectory", ("--actuators", "robot")),
    "--armature-in-controller": Acts("motors", "first_command", ("--armature-in-controller", "no")),
    "--feedforward": Acts("pd", "first_command", ("--feedforward",)),
    "--preview": Acts("mpc", "first_command", ("--preview",)),
    "--model": Acts("model", "first_command", ("--model", "{model}")),
    # the loop
    "--control-period": Acts("base", "control_period"),
    "--physics-dt": Acts("base", "physics_dt"),
    "--linearize-at": Refused(("--linearize-at", "physics"), "a device is commanded once per control period"),
    # the plant: the twin's arm
    # the paper's plant, no torque limits, joints past their limits: a device's supervisor clips every
    # command at the (scaled) effort limits and stops the run limit_margin inside the joints' limits
    "--plant": Refused(("--plant", "paper"), "a device's supervisor"),
    "--seed": Acts("noise", "seed"),
    "--joint-limits": Refused(("--joint-limits", "off"), "a device's supervisor"),
    "--collisions": Refused(("--collisions", "warn"), "the contact report is simulate's"),
    "--table-height": Refused(("--table-height", "0.1"), "the contact report is simulate's"),
    "--object": Refused(("--object", "block"), "so are the objects on the table"),
    "--gripper": Refused(("--gripper", "20"), "a device's plant has no jaws"),
    "--saturate": Acts("base", "default", ("--saturate",)),
    "--no-saturate": Refused(("--no-saturate",), "a device's supervisor"),
    "--viscous": Acts("plant", "trajectory", ("--viscous", "1.5")),
    "--coulomb": Acts("plant", "trajectory", ("--coulomb", "0.4")),
    "--payload": Acts("plant", "trajectory", ("--payload", "1")),
    "--payload-frame": Acts("plant", "trajectory", ("--payload-frame", "wrist")),
    "--link-mass-scale": Acts("plant", "trajectory", ("--link-mass-scale", "1.3")),
    "--disturbance": Acts("plant", "trajectory", ("--disturbance", "step:shoulder:0.1:0.1:3")),
    "--q-noise": Acts("noise", "noise"),
    "--count-noise": Acts("noise", "noise"),
    "--missed-counts": Acts("noise", "noise"),
    "--v-noise": Refused(("--v-noise", "0.1"), "a device reports encoder counts"),
    "--v-resolution": Refused(("--v-resolution", "0.1"), "a device reports encoder counts"),
    "--measure-velocity": Refused(("--measure-velocity",), "a device reports encoder counts"),
    "--q-resolution": Acts("plant", "quantum", ("--q-resolution", "0.005")),
    "--counts-per-rad": Acts("sensing", "trajectory", ("--counts-per-rad", "400")),
    "--count-offset": Acts("offset", "count_offset"),
    "--measurement-delay": Acts("sensing", "trajectory", ("--measurement-delay", "0.02")),
    "--actuation-delay": Acts("sensing", "trajectory", ("--actuation-delay", "0.01")),
    "--delay-jitter": Acts("noise", "noise"),
    # sensing: the estimator, the command kind, the arm's servo
    "--estimator": Acts("estimators", "estimator"),
    "--filter-order": Acts("estimators", "estimator"),
    "--cutoff": Acts("estimators", "estimator"),
    "--process-noise": Acts("estimators", "estimator"),
    "--measurement-noise": Acts("estimators", "estimator"),
    "--observer-bandwidth": Acts("estimators", "estimator"),
    "--computation-delay": Refused(("--computation-delay", "0.01"), "on a device the delay is the real one"),
    "--command": Acts("servo", "trajectory", ("--command", "position")),
    "--servo-bandwidth": Acts("servo", "trajectory", ("--servo-bandwidth", "12")),
    "--servo-damping": Acts("servo", "trajectory", ("--servo-damping", "0.9")),
    "--servo-integral": Acts("servo", "trajectory", ("--servo-integral", "5")),
    # the servo's readings are on the twin's clock, out of phase with the run's samples by the time from the
    # twin's start to the run's: compared with simulate at the servo's period, not in phase with it
    "--servo-period": Acts("servo", "servo_period", ("--servo-period", "0.004")),
    # the laws' settings
    "--kp": Acts("lock", "first_command", ("--kp", "30")),
    "--kd": Acts("pd", "first_command", ("--kd", "5")),
    "--np": Acts("mpc", "first_command", ("--np", "60")),
    "--nc": Acts("mpc", "first_command", ("--nc", "10")),
    "--rw": Acts("mpc", "first_command", ("--rw", "0.05")),
    "--mpc-form": Acts("mpc", "first_command", ("--mpc-form", "positional")),
    "--wu": Acts("hinf", "first_command", ("--wu", "0.02")),
    "--solver": Acts("mpc-qp", "law_design", ("--solver", "proxqp")),
    "--rate-limit": Acts("mpc-qp", "first_command", ("--rate-limit", "0.5")),
    # the command's own
    "--help": Acts("help", "help"),
    "--config": Acts("config", "config"),
    "--out": Acts("base", "files"),
    "--overwrite": Acts("overwrite", "overwrite"),
    "--html": Acts("views", "views"),
    "--meshcat": Acts("views", "views"),
    "--meshcat-hold": Acts("views", "views"),
    "--meshcat-port": Acts("views", "views"),
    "--meshcat-speed": Acts("views", "views"),
}


def test_every_shared_option_has_an_expectation():
    """A new option ``run`` shares with ``simulate`` fails here until ``EXPECT`` says what it does on a device."""
    shared = shared_flags()
    assert len(shared) > 60
    assert not shared - set(EXPECT), f"shared with simulate, no expectation on a device: {sorted(shared - set(EXPECT))}"
    assert not set(EXPECT) - shared, f"expected but no longer shared: {sorted(set(EXPECT) - shared)}"
    for flag, expect in EXPECT.items():
        if isinstance(expect, Acts) and expect.check in ("first_command", "trajectory", "reference"):
            assert expect.argv[0] == flag and _contains(GROUPS[expect.group], expect.argv), flag


def _contains(argv, part) -> bool:
    return any(tuple(argv[i:i + len(part)]) == tuple(part) for i in range(len(argv)))


# ------------------------------------------------------------------------------------- the twin in-process

@pytest.fixture(autouse=True)
def blas_on_one_thread():
    """BLAS on one thread: beside another worker, the H-infinity synthesis and the loops' small
    matrices ran 4-5 times slower on BLAS threads than on one (the hinf group: 12-16 s against 3 s)."""
    with one_blas_thread():
        yield


@pytest.fixture
def quick_plots(monkeypatch):
    """``response.png`` as an empty file: the runs here check what the options do, not the plot
    (simulate's writer, drawn for real by ``test_the_loop_and_the_runs_files``), and a plot is a
    third of a short run's time."""
    from armlaws.lab import outputs

    def placeholder(trajectory, path, *args, **kwargs):
        Path(path).write_bytes(b"")
        return Path(path)

    monkeypatch.setattr(outputs, "save_response", placeholder)


def run_on_twin(capsys, tmp_path, argv, name="out"):
    """``armlaws run --device twin ARGV`` (``BASE`` first; ``run_on_twin_pty``: made once more after a
    stall): (exit status, stdout, stderr, its folder)."""
    out = tmp_path / name
    code, stdout, err = run_on_twin_pty(capsys, out, *BASE, *argv)
    return code, stdout, err, out


def simulated(argv, out=None):
    """``simulate BASE ARGV`` as the device senses it (the calibration's encoders, its estimator, the
    command's time on the line measured by the twin in ``out``'s log): the run (``lab.experiment.run``)
    and the calibration."""
    args = _parser("simulate").parse_args([*BASE, *argv, "--out", "unused"])
    args.argv = [*BASE, *argv]
    exp = simulate_command.experiment_of(args, with_device_defaults(simulate_command.given_data(args)))
    robot = load_robot(exp.robot, exp.locked)
    cal = Calibration.of_robot(robot)
    estimator = exp.sensing.estimator
    delay = delays_of_log(out / "twin.log")["p50"] * 1e-6 if out is not None else 250e-6
    sensed = as_sensed(exp, cal, estimator=estimator, delay=delay, physics_dt=FINE_DT)
    if exp.plant.counts_per_rad != dataclasses.replace(exp.plant, counts_per_rad=0.0).counts_per_rad:
        # the twin's encoders read the plant's counts (the option's) through the calibration's
        sensed = dataclasses.replace(sensed, plant=dataclasses.replace(sensed.plant,
                                                                       counts_per_rad=exp.plant.counts_per_rad))
    return simulate_experiment(sensed), cal


def without(argv, part) -> list:
    argv = list(argv)
    for i in range(len(argv)):
        if tuple(argv[i:i + len(part)]) == tuple(part):
            return argv[:i] + argv[i + len(part):]
    raise AssertionError((argv, part))



@dataclass
class Seen:
    """What the twin did in-process: its true positions [rad] at each reading, and the twin."""

    q: list
    twin: object = None


class Recording(LoopbackDevice):
    """The loopback device, keeping the twin's true positions [rad] at each reading (what the arm did,
    apart from what its encoders and the estimator made of it)."""

    def __init__(self, twin, clock, record: Seen):
        super().__init__(twin, clock)
        self.record = record
        record.q.clear()
        record.twin = twin

    def read(self):
        sample = super().read()
        self.record.q.append(self.twin.q.copy())
        return sample


@pytest.fixture
def true_q(twin_here, monkeypatch):
    """The twin's true positions at the run's readings (the first is the reading before the run)."""
    record, kinds = Seen([]), devices.device_kind
    here = kinds("twin")

    def open_recording(request):
        device, stop, info = here.open(request)
        return Recording(device.twin, device.clock, record), stop, info

    recording = dataclasses.replace(here, open=open_recording)
    monkeypatch.setattr(devices, "device_kind", lambda name: recording if name == "twin" else kinds(name))
    return record


MARGIN = 3  # an option's own effect in simulate: more than MARGIN x the tolerance somewhere


def _first_commands(flag, argv, part, dev, sim):
    assert np.array_equal(dev.tau[0], sim.trajectory.tau[0]), (flag, dev.tau[0], sim.trajectory.tau[0])
    other, _ = simulated(without(argv, part))
    assert not np.array_equal(other.trajectory.tau[0], sim.trajectory.tau[0]), f"{flag} does not act in simulate here"


def _trajectory(flag, argv, part, q, sim, cal):
    res = cal.resolution()  # [rad] per count, per joint
    tolerance = SERVO_TOLERANCE_COUNTS if "position" in argv else TOLERANCE_COUNTS
    n = len(q)
    worst = np.max(np.abs(q - sim.trajectory.q[:n]) / res, axis=0)
    assert np.all(worst <= tolerance), (flag, worst)
    other, _ = simulated(without(argv, part))
    m = min(n, len(other.trajectory))
    own = np.max(np.abs(other.trajectory.q[:m] - sim.trajectory.q[:m]) / res)
    assert own > MARGIN * tolerance, f"{flag} moves simulate by {own:.2g} counts only"


def _reference(flag, argv, part, dev):
    other, _ = simulated(without(argv, part))
    assert not np.array_equal(other.trajectory.q_ref, dev.q_ref), f"{flag} does not act in simulate here"


GROUP_CHECKS = ("first_command", "trajectory", "reference", "law_design", "effort_scale", "servo_period", "quantum")
CHECKED_BY_GROUP = sorted({e.group for e in EXPECT.values() if isinstance(e, Acts) and e.check in GROUP_CHECKS})


@pytest.mark.parametrize("group", CHECKED_BY_GROUP)
def test_the_controllers_and_the_twins_options_act_as_in_simulate(capsys, tmp_path, quick_plots, true_q, group):
    fill = {"{model}": str(scaled_model(tmp_path)), "{q0}": on_counts(0.05)}
    argv = [fill.get(a, a) for a in GROUPS[group]]
    code, _, err, out = run_on_twin(capsys, tmp_path, argv)
    assert code == 0, err
    dev = Trajectory.from_csv(out / "trajectory.csv")
    sim, cal = simulated(argv, out)
    assert len(dev) == len(sim.trajectory)
    assert np.array_equal(dev.q_ref, sim.trajectory.q_ref)  # the reference the device was given is simulate's
    metrics = json.loads((out / "metrics.json").read_text())
    assert _design(metrics["law_design"]) == _design(json.loads(json.dumps(sim.controller.law.describe())))
    q = np.array(true_q.q[1:1 + len(dev)])
    for flag, expect in EXPECT.items():
        if not (isinstance(expect, Acts) and expect.group == group):
            continue
        part = [fill.get(a, a) for a in expect.argv]
        if expect.check == "first_command":
            _first_commands(flag, argv, part, dev, sim)
        elif expect.check == "trajectory":
            _trajectory(flag, argv, part, q, sim, cal)
        elif expect.check == "reference":
            _reference(flag, argv, part, dev)
        elif expect.check == "effort_scale":  # the supervisor's command limit and the plant's: the scaled limits
            limits = sim.robot.limits.effort
            assert metrics["supervisor"]["command_limit"] == pytest.approx(list(limits), rel=1e-12)
            assert np.allclose(limits, 0.9 * load_robot().limits.effort, rtol=1e-12)
        elif expect.check == "quantum":  # every reading on the quantum's grid (then to a count), the arm off it
            quantum, count = float(part[1]), cal.resolution()
            off = np.abs(dev.q - quantum * np.round(dev.q / quantum))
            assert np.all(off <= 0.5 * count + 1e-12), flag
            assert np.max(np.abs(q - quantum * np.round(q / quantum))) > 0.25 * quantum
        elif expect.check == "servo_period":  # the arm's servo reads every servo period, as simulate's
            servo = next(p for p in true_q.twin.plant.perturbations if hasattr(p, "next_sample"))
            assert servo.period == float(part[1]) == sim.experiment.sensing.servo_period
        elif expect.check == "law_design":
            assert metrics["law_design"]["solver"] == part[1] if "solver" in metrics["law_design"] else \
                metrics["experiment"]["law_params"]["solver"] == part[1]
        else:
            raise AssertionError((flag, expect))


def _design(record: dict) -> dict:
    """A law's design record without what the machine's speed sets (a QP's solve times)."""
    return {k: v for k, v in record.items() if "time_s" not in k}


def on_counts(q: float) -> str:
    """``--q0``: ``q`` [rad] rounded to each joint's encoder count, so that the device's first reading is
    its start exactly (a reference starts where the device reads the arm)."""
    cal = Calibration.of_robot(load_robot())
    return ",".join(repr(float(x)) for x in cal.to_q(cal.to_counts(np.full(len(cal.joint_names), q))))


def scaled_model(folder) -> Path:
    """An identified parameter file of the ED7220C with every inertial parameter 1.3 x the URDF's:
    eq. (10)'s M, V and g 1.3 x (the plant unchanged)."""
    from armlaws.ident import parameters_file
    from armlaws.ident.regressor import standard_parameters

    robot = load_robot()
    params = parameters_file.from_standard(1.3 * standard_parameters(robot.model), robot.joint_names, robot.name,
                                           "scaled", 0.05)
    return parameters_file.write(params, Path(folder) / "scaled.toml")


REFUSED = {flag: e for flag, e in EXPECT.items() if isinstance(e, Refused)}


@pytest.mark.parametrize("flag", sorted(REFUSED))
def test_what_a_device_cannot_honour_is_refused_in_one_line(capsys, tmp_path, flag):
    code, _, err, out = run_on_twin(capsys, tmp_path, REFUSED[flag].argv)
    line = one_error(err, "run")
    assert code == 2 and REFUSED[flag].match in line, line
    assert flag in line, line  # the option as typed
    assert not out.exists()  # refused before anything was started or written


def test_the_loop_and_the_runs_files(capsys, tmp_path, true_q):
    """``--duration``, ``--control-period``, ``--physics-dt``, ``--out`` act as in simulate; ``--saturate``
    is the physical plant's default (and a device's: its supervisor clips at the same limits)."""
    argv = ["--duration", "0.2", "--control-period", "0.004", "--physics-dt", "0.0005", "--saturate"]
    code, _, err, out = run_on_twin(capsys, tmp_path, argv)
    assert code == 0, err
    dev = Trajectory.from_csv(out / "trajectory.csv")
    sim, _ = simulated(argv, out)
    assert len(dev) == len(sim.trajectory) == 51 and np.array_equal(dev.t, sim.trajectory.t)  # 0.2 s at 4 ms
    assert "ENABLE: period 4 ms" in (out / "twin.log").read_text()
    assert true_q.twin.settings.physics_dt == 0.0005  # simulate's own step here is FINE_DT, holding the line's time
    assert true_q.twin.plant.perturbations and sim.experiment.plant.saturation is True
    assert {"trajectory.csv", "metrics.json", "response.png", "timing.json"} <= {f.name for f in out.iterdir()}
    assert np.array_equal(dev.tau[0], sim.trajectory.tau[0])


NOISE = {"--q-noise": "0.003", "--count-noise": "2", "--missed-counts": "0.3", "--delay-jitter": "0.003"}


@pytest.mark.parametrize("flag", sorted(NOISE))
def test_noise_acts_from_the_plants_seed(capsys, tmp_path, quick_plots, true_q, flag):
    """A noise option acts on the device (its readings, or its torque's delay, differ from the run
    without it) and draws from ``--seed`` (another seed, another run; the same seed, the same run, bit for
    bit). The encoders' noise is drawn as simulate's plant draws it, one per sample from the run's start
    (the reference, though, starts at the device's first reading: noise included)."""
    assert EXPECT[flag].group == "noise" and EXPECT["--seed"].group == "noise"
    extra = ["--actuation-delay", "0.002"] if flag == "--delay-jitter" else []
    runs = {}
    for name, argv in {"without": extra, "seed 3": [flag, NOISE[flag], *extra, "--seed", "3"],
                       "seed 4": [flag, NOISE[flag], *extra, "--seed", "4"],
                       "seed 3 again": [flag, NOISE[flag], *extra, "--seed", "3"]}.items():
        code, _, err, out = run_on_twin(capsys, tmp_path, ["--duration", "0.15", *argv], name=name.replace(" ", "-"))
        assert code == 0, (name, err)
        runs[name] = (Trajectory.from_csv(out / "trajectory.csv"), np.array(true_q.q[1:]))
    for name in ("without", "seed 4"):
        assert not np.array_equal(runs[name][0].q, runs["seed 3"][0].q), (flag, name)
    assert np.array_equal(runs["seed 3"][0].q, runs["seed 3 again"][0].q)
    if flag == "--delay-jitter":
        # simulate's hook on the twin's plant, with the plant's seed: the same delay, jitter and stream; its
        # draws fall on the twin's physics steps, timed by its own clock (the wire), so the trajectories
        # differ from simulate's by the realization, not the law of the delay
        hook, = [p for p in true_q.twin.plant.perturbations if isinstance(p, ActuationDelay)]
        assert (hook.delay, hook.jitter, true_q.twin.plant.seed) == (0.002, 0.003, 3)
    if flag == "--q-noise":  # the readings' error is the noise asked for: std 3 mrad (within 30 %, 30 samples)
        dev, q = runs["seed 3"]
        assert np.std(dev.q - q[:len(dev)]) == pytest.approx(0.003, rel=0.3)
        # and simulate's draws: a plant built as simulate builds it, measuring the arm where the twin had
        # it at each sample, reads the counts the device reported, one draw per sample from the run's start
        robot = load_robot()
        plant = plant_choice.build(robot, plant_choice.plant_settings(q_noise=0.003, seed=3), 0.001, q[0])
        plant.reset()
        cal = Calibration.of_robot(robot)
        seen = np.array([cal.to_counts(plant.measure(k, k * 0.005, q[k].copy(), np.zeros(robot.nv))[0])
                         for k in range(len(dev))])
        assert np.array_equal(seen, cal.to_counts(dev.q))


def test_a_count_offset_shifts_every_reading(capsys, tmp_path, quick_plots, true_q):
    """``--count-offset 5`` adds 5 counts to every reading, as simulate's; on a device the reference
    starts at the first reading (``armlaws.hw.runtime``), so it starts 5 counts off the arm too."""
    code, _, err, out = run_on_twin(capsys, tmp_path, ["--count-offset", "5"])
    assert code == 0, err
    dev = Trajectory.from_csv(out / "trajectory.csv")
    cal = Calibration.of_robot(load_robot())
    q = np.array(true_q.q[1:1 + len(dev)])
    # each reading is the arm's count plus 5 (the calibration's encoders read the plant's counts again)
    assert np.array_equal(cal.to_counts(dev.q), cal.to_counts(q) + 5)
    assert np.allclose(dev.q_ref[0], 0.1 + 5 * cal.resolution(), rtol=0, atol=1e-12)


ESTIMATORS_RUN = {
    "filtered-difference": ("--estimator", "filtered-difference", "--filter-order", "3", "--cutoff", "15"),
    "kalman": ("--estimator", "kalman", "--process-noise", "8", "--measurement-noise", "0.001"),
    "luenberger": ("--estimator", "luenberger", "--observer-bandwidth", "40"),
}


@pytest.mark.parametrize("name", sorted(ESTIMATORS_RUN))
def test_the_estimators_options_build_simulates_estimator(capsys, tmp_path, quick_plots, twin_here, name):
    """The estimator and its settings are simulate's: its design record is the one simulate's stack
    builds with the same options, and its velocity estimates are not the default's."""
    argv = list(ESTIMATORS_RUN[name])
    assert {EXPECT[f].group for f in argv if f.startswith("--")} == {"estimators"}
    code, _, err, out = run_on_twin(capsys, tmp_path, argv)
    assert code == 0, err
    sim, _ = simulated(argv, out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["device"]["estimator"] == json.loads(json.dumps(sim.controller.estimator.describe()))
    assert metrics["device"]["estimator"]["estimator"] == name
    base, _ = simulated([], out)
    assert sim.controller.estimator.describe() != base.controller.estimator.describe()
    dev = Trajectory.from_csv(out / "trajectory.csv")
    assert np.all(np.isfinite(dev.v)) and np.any(dev.v != 0)


def test_config_overwrite_html_meshcat_and_help(capsys, tmp_path, quick_plots, twin_here, monkeypatch):
    """``--config`` reads the experiment file as simulate does (its law, its gain); ``--overwrite``
    lets a second run into a folder that holds a run; ``--html`` writes the replay, the ``--meshcat``
    options serve it (the view simulate serves, given the run); ``--help`` is the command's."""
    config = tmp_path / "exp.toml"
    config.write_text('law = "pd"\n[law_params]\nkp = 40.0\n')
    served = []
    monkeypatch.setattr(views, "_serve_replay", lambda args, result: served.append((args, result)))
    html, target = tmp_path / "replay.html", tmp_path / "elsewhere.html"
    target.write_text("")
    html.symlink_to(target)  # a link given as --html is written where it leads, as simulate writes it
    argv = ["--config", str(config), "--html", str(html), "--meshcat", "--meshcat-hold", "0", "--meshcat-port",
            "7123", "--meshcat-speed", "2"]
    code, stdout, err, out = run_on_twin(capsys, tmp_path, argv)
    assert code == 0, err
    dev = Trajectory.from_csv(out / "trajectory.csv")
    sim, _ = simulated(["--config", str(config)], out)
    assert np.array_equal(dev.tau[0], sim.trajectory.tau[0])
    assert json.loads((out / "metrics.json").read_text())["experiment"]["law_params"]["kp"] == 40.0
    assert html.is_symlink() and "armlawsCommands" in target.read_text() and f"wrote {target}" in stdout
    (args, result), = served
    assert (args.meshcat, args.meshcat_hold, args.meshcat_port, args.meshcat_speed) == (True, 0.0, 7123, 2.0)
    assert np.array_equal(result.trajectory.q, dev.q)
    code, _, err, _ = run_on_twin(capsys, tmp_path, [])  # a folder holding a run: refused, then overwritten
    assert code == 2 and "--overwrite" in one_error(err, "run")
    code, _, err, _ = run_on_twin(capsys, tmp_path, ["--overwrite"])
    assert code == 0, err
    code, stdout, _ = cli(capsys, "run", "--help")
    assert code == 0 and "--device" in stdout and "--kp" in stdout


def test_every_check_is_run():
    """Each expectation's check is one this file runs."""
    own = {"duration", "control_period", "physics_dt", "files", "default", "seed", "noise", "count_offset",
           "estimator", "config", "overwrite", "views", "help"}
    assert {e.check for e in EXPECT.values() if isinstance(e, Acts)} <= set(GROUP_CHECKS) | own


# ------------------------------------------------------------------------ a stop while the files are written

@pytest.mark.parametrize("first, then", [
    (None, signal.SIGTERM),  # a run that ended by itself, stopped while its files are written
    (signal.SIGINT, signal.SIGTERM),  # Ctrl-C mid-run, then a SIGTERM in its cleanup
    (signal.SIGTERM, signal.SIGINT),  # and the other way round
    (signal.SIGHUP, signal.SIGHUP),
])
def test_a_stop_while_a_runs_files_are_written_leaves_them_complete(capsys, tmp_path, true_q, monkeypatch,
                                                                    first, then):
    """A run on a device cannot be made again: a signal while its files are written is acted on once
    they are complete (its status, one line); a second signal after a stop is ignored."""
    from armlaws.lab.device import logs

    if first is not None:  # the first stop 20 periods into the run
        read = Recording.read

        def read_then_stop(self):
            if len(self.record.q) == 21:
                os.kill(os.getpid(), first)
            return read(self)

        monkeypatch.setattr(Recording, "read", read_then_stop)
    write_run = logs.write_run

    def write_then_signal(*args, **kwargs):
        files = write_run(*args, **kwargs)
        os.kill(os.getpid(), then)  # before timing.json
        return files

    monkeypatch.setattr(logs, "write_run", write_then_signal)
    code, _, err, out = run_on_twin(capsys, tmp_path, [])
    assert code == 128 + (first or then), err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert {"trajectory.csv", "metrics.json", "response.png", "timing.json"} <= {f.name for f in out.iterdir()}
    timing = json.loads((out / "timing.json").read_text())
    assert timing["periods"] == (20 if first is not None else 61)
