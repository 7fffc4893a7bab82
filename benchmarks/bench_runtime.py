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
0.1 ms physics grid, which holds it to 0.1 ms; target: within 5 %); every run's figures read
from its positions in whole counts, as the twin's log holds them (``figures_through``). Then the MPC at 1 ms (its
horizons kept in time: Np = 500, Nc = 100) on a 3 Mbit/s line, ``--fast-runs`` runs of
``--fast-duration`` s: each run's missed-deadline share and status, and the share over all
(target <= 0.1 %); last, the pseudo-terminal alone (an echo with no armlaws code): how often
the line itself takes more than one or two milliseconds. Figures depend on the machine's load
at the time.

Run: python benchmarks/bench_runtime.py [--amplitude 0.3] [--duration 8] [--fast-duration 15] [--fast-runs 3]
"""

from __future__ import annotations

import argparse
import os
import select
import tempfile
import time
from pathlib import Path

import numpy as np
import serial
from argtypes import number

from armlaws.emu.process import DeviceProcess
from armlaws.emu.pseudo_terminal import open_pair
from armlaws.emu.twin import TwinSettings, delays_of_log
from armlaws.hw import runtime
from armlaws.hw.calibration import Calibration
from armlaws.hw.serial_device import SerialDevice
from armlaws.hw.supervisor import Supervisor, SupervisorSettings
from armlaws.lab.device.simulated import as_sensed, figures_through
from armlaws.lab.device.twin_of import twin_for
from armlaws.lab.experiment import Experiment, build_reference, controller_stack, joint_metrics, load_robot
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
    calibration = Calibration.of_robot(robot)
    sensor = (1.0 / calibration.resolution(), "backward-difference")  # the device's encoders, as `armlaws run`
    stack = controller_stack(exp, robot, reference, None, sensor=sensor)
    period = exp.loop.control_period
    twin = DeviceProcess(lambda: twin_for(exp, TwinSettings(baud=baud), log=log))
    supervisor = Supervisor(robot, "torque", period, SupervisorSettings())
    try:
        run = runtime.run(SerialDevice(twin.port, robot.nv, baud), stack, reference, exp.duration, period,
                          supervisor, calibration)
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
    references = {  # each read through the encoders, as the twin's log is
        "simulate": figures_through(simulate(exp), calibration),
        "same sensing": figures_through(simulate(as_sensed(exp, calibration)), calibration),
        f"and {delay * 1e3:.3f} ms delay": figures_through(simulate(as_sensed(exp, calibration, delay=delay,
                                                                              physics_dt=1e-4)), calibration),
    }
    print(f"  the twin's delay from a sample to its command acting: p50 {delays['p50']:.0f} us, p99 "
          f"{delays['p99']:.0f} us, max {delays['max']:.0f} us over {delays['commands']} commands")
    print("  Table III's figures on the twin, and their difference [%] from (1) simulate (linearize_at=control, "
          "true state), (2) simulate with the runtime's sensing (counts, backward difference), (3) that and the "
          "twin's median delay from a sample to its command acting (on a 0.1 ms physics grid); every run's "
          "positions read through the encoders (whole counts), as the twin's log holds them:")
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


def echo_round_trips(n: int = 20000, gap: float = 5e-4) -> np.ndarray:
    """[s] round trips of a REQUEST-sized write and a STATE-sized answer over a pseudo-terminal pair
    echoed by a forked child that does nothing else: what the line costs without armlaws."""
    master, slave, path = open_pair()
    child = os.fork()
    if child == 0:  # the echo: answer every read with 34 bytes, until the parent's b"q"
        try:
            while True:
                if select.select([master], [], [], 1.0)[0]:
                    data = os.read(master, 4096)
                    if data.endswith(b"q"):
                        break
                    os.write(master, b"x" * 34)
        finally:
            os._exit(0)
    port = serial.Serial(path, 3_000_000, timeout=0)
    out = np.zeros(n)
    try:
        for i in range(n):
            start = time.monotonic()
            port.write(b"r" * 7)
            got = 0
            while got < 34:
                select.select([port.fileno()], [], [], 0.1)
                got += len(port.read(port.in_waiting or 1))
            out[i] = time.monotonic() - start
            time.sleep(gap)
    finally:
        port.write(b"q")
        os.waitpid(child, 0)
        port.close()
        os.close(master)
        os.close(slave)
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--amplitude", type=number("rad", positive=True, hi=1.0), default=0.3,
                   help="step [rad] (default 0.3)")
    p.add_argument("--duration", type=number("s", positive=True, hi=600.0), default=8.0,
                   help="[s] of the 5 ms run (default 8)")
    p.add_argument("--fast-duration", type=number("s", positive=True, hi=600.0), default=15.0,
                   help="[s] of each 1 ms run (default 15)")
    p.add_argument("--fast-runs", type=int, choices=range(1, 21), default=3, metavar="1..20",
                   help="1 ms runs (default 3)")
    args = p.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="bench_runtime_"))

    exp = experiment(args.amplitude, args.duration, 0.005)
    run, ours = on_twin(exp, folder / "twin5.log")
    print(f"MPC step of {args.amplitude} rad, 5 ms, {args.duration:g} s on the twin (pty, 1 Mbit/s):")
    print("\n".join(timing_lines(run)))
    figures_table(exp, ours, folder / "twin5.log")

    fast = experiment(args.amplitude, args.fast_duration, 0.001)
    periods = misses = completed = 0
    for i in range(args.fast_runs):
        run1, _ = on_twin(fast, folder / f"twin1_{i}.log", baud=3_000_000)
        print(f"MPC step at 1 ms (Np 500, Nc 100), run {i + 1} of {args.fast_runs}, {args.fast_duration:g} s on the "
              "twin (pty, 3 Mbit/s):")
        print("\n".join(timing_lines(run1)))
        periods += run1.timing["periods"]
        misses += run1.timing["deadline_misses"]
        completed += run1.status == runtime.EXIT_DONE
    print(f"1 ms, all runs: {misses} missed deadlines in {periods} periods, {100 * misses / periods:.3f} % (target "
          f"0.1 %); {completed} of {args.fast_runs} runs completed")
    rt = echo_round_trips()
    print(f"the pseudo-terminal alone (an echo of 7 bytes out, 34 back, no armlaws code, {rt.size} round trips "
          f"0.5 ms apart): p50 {np.median(rt) * 1e6:.0f} us, p99.9 {np.percentile(rt, 99.9) * 1e6:.0f} us, max "
          f"{rt.max() * 1e6:.0f} us; {np.sum(rt > 1e-3)} over 1 ms, {np.sum(rt > 2e-3)} over 2 ms")
    print(f"logs: {folder}")


if __name__ == "__main__":
    main()
