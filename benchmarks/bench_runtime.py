"""The runtime on the twin over a pseudo-terminal: timing and fidelity, from one run.

The paper's MPC step (``--amplitude`` rad on every joint, 0.3 by default: the physical arm takes
it without a joint stop or a motor at its envelope) runs for ``--duration`` s at 5 ms on the twin
(joint stops enforced, a 1 Mbit/s line), through the wire protocol, pyserial and the supervisor.
Printed: the deadline misses, the wake-up lateness p50 / p99 (target p99 <= 250 us), the read,
compute and write times, and Table III's four step figures per joint against ``simulate`` of
the same experiment with the torque held over the period (``linearize_at="control"``, as a
device holds it), against ``simulate`` with the runtime's sensing (the calibration's counts, the
backward difference: ``armlaws.lab.device.simulated.as_sensed``), and against that with the
delay from each sample to its command acting that the twin measured (its log's median; on a
0.1 ms physics grid, which holds it to 0.1 ms; target: within 5 %). Then the MPC at 1 ms (its horizons kept in
time: Np = 500, Nc = 100) on a 3 Mbit/s line for ``--fast-duration`` s: its missed-deadline share
(target <= 0.1 %). Figures depend on the machine's load at the time.

Run: python benchmarks/bench_runtime.py [--amplitude 0.3] [--duration 8] [--fast-duration 4]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from argtypes import number

from armlaws.lab.device import runtime
from armlaws.lab.device.calibration import Calibration
from armlaws.lab.device.process import DeviceProcess
from armlaws.lab.device.serial_device import SerialDevice
from armlaws.lab.device.simulated import as_sensed
from armlaws.lab.device.supervisor import Supervisor, SupervisorSettings
from armlaws.lab.device.twin import TwinSettings, delays_of_log, twin_for
from armlaws.lab.experiment import Experiment, build_controller, build_reference, joint_metrics, load_robot
from armlaws.lab.experiment import run as simulate
from armlaws.lab.studies.paper import DEFINITIONS
from armlaws.sim.loop import LoopSettings
from armlaws.sim.perturbations import PlantSettings


def experiment(amplitude: float, duration: float, period: float) -> Experiment:
    # at 1 ms the paper's horizons in time (Np T = 0.5 s, Nc T = 0.1 s): Np = 100 samples alone is unstable
    params = {} if period == 0.005 else {"n_p": round(0.5 / period), "n_c": round(0.1 / period)}
    return Experiment(law="mpc", law_params=params, reference="step", amplitude=amplitude, duration=duration,
                      plant=PlantSettings(joint_limits="enforce", collisions="off"),
                      loop=LoopSettings(control_period=period, physics_dt=min(0.001, period), linearize_at="control"))


def on_twin(exp: Experiment, log: Path, baud: int = 1_000_000):
    robot = load_robot()
    reference = build_reference(exp, robot)
    controller = build_controller(exp, robot.copy(), reference)
    period = exp.loop.control_period
    twin = DeviceProcess(lambda: twin_for(exp, TwinSettings(baud=baud), log=log))
    supervisor = Supervisor(robot, "torque", period, SupervisorSettings())
    try:
        run = runtime.run(SerialDevice(twin.port, robot.nv, baud), controller, reference, exp.duration, period,
                          supervisor, Calibration.of_robot(robot))
    finally:
        twin.stop()
    return run, joint_metrics(run.trajectory, reference, robot.limits.effort)


def timing_lines(run) -> list:
    t = run.timing
    f = "p50 {p50:.0f} us, p99 {p99:.0f} us, max {max:.0f} us"
    why = "" if run.reason is None else f": {run.reason}"
    return [f"  status {run.status} ({runtime.EXIT_STATUSES[run.status]}){why}",
            f"  scheduler: {t['scheduler']}; {t['periods']} periods at {t['achieved_rate_hz']:.2f} Hz, "
            f"{t['deadline_misses']} deadline misses ({100 * t['missed_share']:.3f} %)",
            "  wake-up lateness: " + f.format(**t["lateness_us"]),
            "  read (REQUEST -> STATE): " + f.format(**t["read_us"]),
            "  compute (estimator, law, eq. 10, supervisor): " + f.format(**t["compute_us"]),
            "  write (COMMAND): " + f.format(**t["write_us"]),
            f"  link: {run.counters}"]


def figures_table(exp, ours, log) -> None:
    calibration = Calibration.of_robot(load_robot())
    delays = delays_of_log(log)
    delay = delays["p50"] * 1e-6
    references = {
        "simulate": simulate(exp).metrics["joints"],
        "same sensing": simulate(as_sensed(exp, calibration)).metrics["joints"],
        f"and {delay * 1e3:.3f} ms delay": simulate(as_sensed(exp, calibration, delay=delay,
                                                              physics_dt=1e-4)).metrics["joints"],
    }
    print(f"  the twin's delay from a sample to its command acting: p50 {delays['p50']:.0f} us, p99 "
          f"{delays['p99']:.0f} us, max {delays['max']:.0f} us over {delays['commands']} commands")
    print("  Table III's figures on the twin, and their difference [%] from (1) simulate (linearize_at=control, "
          "true state), (2) simulate with the runtime's sensing (counts, backward difference), (3) that and the "
          "twin's median delay from a sample to its command acting (on a 0.1 ms physics grid):")
    worst = dict.fromkeys(references, 0.0)
    worst_pp = dict.fromkeys(references, 0.0)
    for joint in ours:
        cells = []
        for label, key in DEFINITIONS.items():
            a = ours[joint][key]
            diffs = []
            for name, ref in references.items():
                b = ref[joint][key]
                if a is None or b is None:
                    diffs.append(f"{name}: {b}")
                    continue
                d = 100.0 * (a - b) / b
                worst[name] = max(worst[name], abs(d))
                if key == "overshoot_pct":
                    worst_pp[name] = max(worst_pp[name], abs(a - b))
                diffs.append(f"{d:+.1f}")
            cells.append(f"{label} {a if a is None else format(a, '.4g')} ({' / '.join(diffs)})")
        print(f"    {joint}: " + "; ".join(cells))
    print("  largest difference (target 5 %): " + ", ".join(f"({i}) {v:.1f} %" for i, v in
                                                           enumerate(worst.values(), 1)))
    print("  largest overshoot difference: " + ", ".join(f"({i}) {v:.2f} pp" for i, v in
                                                         enumerate(worst_pp.values(), 1)))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--amplitude", type=number("rad", positive=True, hi=1.0), default=0.3,
                   help="step [rad] (default 0.3)")
    p.add_argument("--duration", type=number("s", positive=True, hi=600.0), default=8.0,
                   help="[s] of the 5 ms run (default 8)")
    p.add_argument("--fast-duration", type=number("s", positive=True, hi=600.0), default=4.0,
                   help="[s] of the 1 ms run (default 4)")
    args = p.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="bench_runtime_"))

    exp = experiment(args.amplitude, args.duration, 0.005)
    run, ours = on_twin(exp, folder / "twin5.log")
    print(f"MPC step of {args.amplitude} rad, 5 ms, {args.duration:g} s on the twin (pty, 1 Mbit/s):")
    print("\n".join(timing_lines(run)))
    figures_table(exp, ours, folder / "twin5.log")

    fast = experiment(args.amplitude, args.fast_duration, 0.001)
    run1, _ = on_twin(fast, folder / "twin1.log", baud=3_000_000)
    print(f"MPC step at 1 ms (Np 500, Nc 100), {args.fast_duration:g} s on the twin (pty, 3 Mbit/s):")
    print("\n".join(timing_lines(run1)))
    print(f"  missed-deadline share: {100 * (run1.timing['missed_share'] or 0):.3f} % (target 0.1 %) over "
          f"{run1.timing['periods']} periods")
    print(f"logs: {folder}")


if __name__ == "__main__":
    main()
