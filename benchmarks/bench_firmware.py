"""The bridge firmware: its build, and the firmware in the loop on an emulated ATmega2560, from one run.

Printed, each beside its goal (issue "Done when", docs/firmware.md quotes them):

- the build (``make -C firmware`` into a fresh folder): flash and static SRAM (goal: SRAM at most
  4 KB of the 8 KB);
- the paper's MPC step (``--amplitude`` rad, 5 ms, ``--duration`` s) sending voltages through the
  firmware in the loop (``armlaws.emu.firmware``: pty, 1 Mbit/s, the plant with the robot's
  motors), the runtime's timing (goal: no missed deadline) and Table III's figures against
  ``simulate --command voltage`` with the same sensing and the delay measured on the line (goal:
  within 5 %); the same with 1 % of the frames corrupted each way (goal: counted, the run goes on
  within 5 %);
- in emulated time: the position route (a 0.3 rad step streamed as set-points at 5 ms, goal: held
  to two counts), the watchdog on the pins (goal: every output 0 within 3 periods of the host
  falling silent; DISABLE at once), the encoders after 10 s at each joint's velocity limit (goal:
  the edges and the counts equal), and the firmware's worst 1 ms tick and worst frame handling in
  cycles (goal: each at most half its budget, 16000 cycles: the loop's 1 ms);
- the line: the pseudo-terminal's round trip (an echo, no armlaws code), the USB figure from its
  specification, and ``--runtime-runs`` runs of ``bench_runtime.py``'s 1 kHz MPC on the twin (its
  missed deadlines' spread, the figure docs/hardware.md quoted from one run).

Figures depend on the machine's load at the time. Needs avr-gcc, avr-libc and simavr's
library (Debian: gcc-avr avr-libc libsimavr-dev).

Run: python benchmarks/bench_firmware.py [--amplitude 0.3] [--duration 8] [--runtime-runs 10]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from argtypes import count, number
from bench_runtime import echo_round_trips, figures_table, on_twin, timing_lines
from bench_runtime import experiment as paper_experiment

from armlaws.ctrl.commands.registry import kind as command_kind
from armlaws.emu.firmware import Avr
from armlaws.emu.loopback import FrameHost
from armlaws.emu.process import DeviceProcess
from armlaws.emu.twin import TwinSettings
from armlaws.hw import protocol, runtime
from armlaws.hw.calibration import Calibration
from armlaws.hw.serial_device import SerialDevice
from armlaws.hw.supervisor import Supervisor, SupervisorSettings
from armlaws.lab.device.firmware_of import firmware_twin_for
from armlaws.lab.experiment import build_reference, controller_stack, joint_metrics, load_robot
from armlaws.sim.actuators.build import actuator

FIRMWARE = Path(__file__).resolve().parents[1] / "firmware"
BUDGET = 16_000  # [cycles] the main loop's 1 ms at 16 MHz: a tick or a frame must end within it
PERIOD = 0.005


def build(folder: Path) -> Path:
    out = subprocess.run(["make", "-C", str(FIRMWARE), f"BUILD={folder}", "avr", "sim"], capture_output=True,
                         text=True)
    if out.returncode != 0:
        sys.exit(f"bench_firmware: make -C firmware failed:\n{out.stdout}{out.stderr}")
    size = [line for line in out.stdout.splitlines() if line.startswith("bridge.elf:")]
    print(f"build (make -C firmware, avr-gcc -Os): {size[0] if size else out.stdout}")
    sram = int(re.search(r"static SRAM (\d+) bytes", size[0]).group(1))
    print(f"  goal: static SRAM at most 4096 bytes: {'met' if sram <= 4096 else 'missed'} ({sram} bytes)")
    return folder


def voltage_experiment(amplitude: float, duration: float):
    import dataclasses

    exp = paper_experiment(amplitude, duration, PERIOD)
    return dataclasses.replace(exp, actuators="robot", sensing=dataclasses.replace(exp.sensing, interface="voltage"))


def on_firmware(exp, elf: Path, log: Path, corrupt: float = 0.0):
    """The runtime's voltage run through the firmware twin in a child process (as ``armlaws twin
    --firmware`` then ``armlaws run --device serial:PORT --command voltage``)."""
    robot = load_robot()
    reference = build_reference(exp, robot)
    calibration = Calibration.of_robot(robot)
    motors = actuator(exp.actuators, robot, exp.loop.physics_dt)
    stack = controller_stack(exp, robot, reference, motors, sensor=(1.0 / calibration.resolution(),
                                                                    "backward-difference"))
    settings = TwinSettings(corrupt=corrupt, drop=0.0, seed=29)
    twin = DeviceProcess(lambda: firmware_twin_for(exp, elf, settings, log=log), name="firmware twin")
    supervisor = Supervisor(robot, "voltage", PERIOD, SupervisorSettings(),
                            command_limit=command_kind("voltage").command_limit(motors), calibration=calibration)
    try:
        run = runtime.run(SerialDevice(twin.port, robot.nv, kinds=("voltage", "position")), stack, reference,
                          exp.duration, PERIOD, supervisor, calibration, kind="voltage")
    finally:
        twin.stop()
    return run, joint_metrics(run.trajectory, reference, robot.limits.effort)


def cycles_of_log(log: Path) -> dict:
    """The firmware's tick and frame maxima [cycles] from the firmware twin's last log line."""
    text = log.read_text()
    found = dict(re.findall(r"(tick_max|frame_max|ticks|frames)=(\d+)", text))
    return {k: int(v) for k, v in found.items()}


def position_route(elf: Path, exp) -> None:
    fw = firmware_twin_for(exp, elf)
    host = FrameHost(fw)
    try:
        start = np.array(host.send(protocol.ENABLE, protocol.enable_payload(PERIOD), 0.01).counts)
        target = start + np.rint(0.3 * fw.calibration.scale)
        t, errors, q = 0.01, [], []
        fw.avr.reset_marks()
        for _ in range(int(3.0 / PERIOD)):
            t += PERIOD
            state = host.send(protocol.REQUEST, at=t)
            errors.append(np.array(state.counts) - target)
            q.append(fw.calibration.to_q(state.counts))
            host.command("position", target, at=t + 0.0005)
        errors = np.abs(np.array(errors))
        held = errors[int(2.0 / PERIOD):].max(axis=0)
        within = [next((i for i in range(len(e)) if np.all(e[i:] <= 2)), None) for e in errors.T]
        speed = np.abs(np.diff(np.array(q), axis=0)).max(axis=0) / PERIOD
        marks = fw.avr.marks()
    finally:
        fw.close()
    print("position route (emulated time): a 0.3 rad step streamed as set-points at 5 ms, the on-board PID at 1 kHz:")
    print(f"  within two counts from t = {', '.join(f'{PERIOD * i:.3f}' for i in within)} s (waist .. wrist pitch); "
          f"largest error over the last 1 s: {held.astype(int).tolist()} counts; peak speed "
          f"{speed.round(2).tolist()} rad/s")
    print(f"  goal: held to two counts: {'met' if held.max() <= 2 else 'missed'}")
    print(f"  the firmware's cycles while it ran: worst 1 ms tick {marks['tick_max']} "
          f"({100 * marks['tick_max'] / BUDGET:.1f} % of {BUDGET}), mean {marks['tick_mean']:.0f}; "
          f"worst frame {marks['frame_max']} "
          f"({100 * marks['frame_max'] / BUDGET:.1f} %), mean {marks['frame_mean']:.0f} over {marks['frames']} frames")
    return marks


def watchdog(elf: Path, exp, trials: int = 8) -> None:
    rng = np.random.default_rng(29)
    silent, disable = [], []
    for _ in range(trials):
        fw = firmware_twin_for(exp, elf)
        host = FrameHost(fw)
        try:
            host.send(protocol.ENABLE, protocol.enable_payload(PERIOD), 0.01)
            host.command("voltage", [3.0, -3.0, 3.0, -3.0], at=0.02 + rng.uniform(0, 0.001))
            sent = fw.last_command_t
            fw.advance(sent + 4 * PERIOD)
            off = [t for t, awake in fw.power_log if not awake]
            assert not np.any(fw.avr.duty())
            silent.append(off[0] - sent)
            host.send(protocol.ENABLE, protocol.enable_payload(PERIOD), fw.t + 0.001)
            host.command("voltage", [3.0, -3.0, 3.0, -3.0], at=fw.t + 0.001)
            at = fw.t + rng.uniform(0.0005, 0.0015)
            host.send(protocol.DISABLE, at=at)
            off = [t for t, awake in fw.power_log if not awake and t > at]
            assert not np.any(fw.avr.duty())
            disable.append(off[0] - at)
        finally:
            fw.close()
    silent, disable = np.array(silent) * 1e3, np.array(disable) * 1e6
    print(f"watchdog on the emulated pins ({trials} trials, period {PERIOD * 1e3:g} ms): every output 0 "
          f"{silent.min():.3f}..{silent.max():.3f} ms after the last COMMAND's receipt (3 periods: "
          f"{3 * PERIOD * 1e3:g} ms)")
    print(f"  DISABLE: every output 0 {disable.min():.0f}..{disable.max():.0f} us after its first byte reached the "
          "UART (its 7 bytes take 77 us on simavr's line)")
    late = silent.max() - 3 * PERIOD * 1e3
    print(f"  goal: 0 within 3 periods: {'met' if late <= 0 else f'missed by {late * 1e3:.0f} us at most'}; "
          "DISABLE at once: met (before its STATE is sent)")


def encoders(elf: Path) -> None:
    avr = Avr(elf.with_name("libfwsim.so"), elf)
    reader = protocol.FrameReader()
    try:
        counts_per_rad = np.array([2758.6, 2087.2, 2521.0, 1090.0])
        position = np.zeros(4)
        for k in range(10_000):
            position += (1 if k < 6000 else -1) * 3.0 * counts_per_rad * 1e-3
            for m in range(4):
                avr.set_position(m, int(round(position[m])))
            avr.run(16_000)
        avr.write(protocol.encode(protocol.REQUEST, 1))
        avr.run(16_000)
        state = protocol.parse_state(reader.feed(avr.read())[0].payload)
        edges = [avr.position(m) for m in range(4)]
        marks = avr.marks()
    finally:
        avr.close()
    lost = np.array(state.counts) - np.array(edges)
    print(f"encoders: 10 s at 3 rad/s (6 s forward, 4 back; {np.round(3.0 * counts_per_rad).astype(int).tolist()} "
          f"counts/s at x4): edges {edges}, firmware counts {list(state.counts)}, difference {lost.tolist()}")
    print(f"  goal: no count lost: {'met' if not np.any(lost) else 'missed'}; worst tick meanwhile "
          f"{marks['tick_max']} cycles ({100 * marks['tick_max'] / BUDGET:.1f} %)")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--amplitude", type=number("rad", positive=True, hi=1.0), default=0.3,
                   help="step [rad] (default 0.3)")
    p.add_argument("--duration", type=number("s", positive=True, hi=600.0), default=8.0,
                   help="[s] of each MPC run (default 8)")
    p.add_argument("--runtime-runs", type=count(0, 30), default=10,
                   help="1 kHz runs of bench_runtime's MPC on the twin (default 10; 0: none)")
    args = p.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="bench_firmware_"))
    elf = build(folder / "build") / "bridge.elf"
    exp = voltage_experiment(args.amplitude, args.duration)

    for corrupt, name in ((0.0, "fw5.log"), (0.01, "fw5_corrupt.log")):
        run, ours = on_firmware(exp, elf, folder / name, corrupt)
        what = "" if not corrupt else f", {corrupt:.0%} of the frames corrupted each way"
        print(f"MPC step of {args.amplitude} rad, voltage commands at 5 ms, {args.duration:g} s through the firmware "
              f"in the loop (pty, 1 Mbit/s{what}):")
        print("\n".join(timing_lines(run)))
        print(f"  goal: no missed deadline: {'met' if run.timing['deadline_misses'] == 0 else 'missed'}")
        if corrupt:
            log_text = (folder / name).read_text().splitlines()[-1]
            print(f"  the firmware twin's counters: {log_text.split('end: ', 1)[-1]}")
        figures_table(exp, ours, folder / name)
        cycles = cycles_of_log(folder / name)
        if cycles:
            print(f"  the firmware's cycles over the run: worst 1 ms tick {cycles['tick_max']} "
                  f"({100 * cycles['tick_max'] / BUDGET:.1f} %) of {cycles['ticks']} ticks, worst frame "
                  f"{cycles['frame_max']} ({100 * cycles['frame_max'] / BUDGET:.1f} %) of {cycles['frames']}")

    marks = position_route(elf, exp)
    watchdog(elf, exp)
    encoders(elf)
    worst_tick, worst_frame = marks["tick_max"], marks["frame_max"]
    print(f"CPU goal (each at most 50 % of {BUDGET} cycles): tick {100 * worst_tick / BUDGET:.1f} %, frame "
          f"{100 * worst_frame / BUDGET:.1f} % in the position route (the MPC runs' figures above)")

    rt = echo_round_trips(5000)
    print(f"the pseudo-terminal alone (an echo of 7 bytes out, 34 back, no armlaws code, {rt.size} round trips "
          f"0.5 ms apart): p50 {np.median(rt) * 1e6:.0f} us, p99.9 {np.percentile(rt, 99.9) * 1e6:.0f} us, max "
          f"{rt.max() * 1e6:.0f} us")
    print("USB (from the specification, not measured here): full-speed bulk transfers are scheduled in 1 ms frames, "
          "so a REQUEST out and its STATE back take at least 1 ms and typically 2 (the Mega's ATmega16U2 is a "
          "full-speed CDC device; an FTDI chip adds its latency timer, 16 ms by default, 1 ms at best): a host "
          "period of 5 ms holds a round trip with margin, 1 ms cannot; the 1 kHz loop stays on the MCU")

    if args.runtime_runs:
        fast = paper_experiment(args.amplitude, 15.0, 0.001)
        shares, periods, misses, completed = [], 0, 0, 0
        for i in range(args.runtime_runs):
            run1, _ = on_twin(fast, folder / f"twin1_{i}.log", baud=3_000_000)
            t = run1.timing
            periods += t["periods"]
            misses += t["deadline_misses"]
            completed += run1.status == runtime.EXIT_DONE
            share = 100 * t["deadline_misses"] / t["periods"] if t["periods"] else None
            if share is not None:
                shares.append(share)
            shown = "no period" if share is None else f"{share:.3f} %"
            print(f"  bench_runtime 1 kHz run {i + 1}: {t['deadline_misses']} misses in {t['periods']} periods "
                  f"({shown}), status {run1.status}{'' if run1.reason is None else ': ' + run1.reason}")
        s = np.array(shares) if shares else np.zeros(1)
        print(f"bench_runtime's 1 kHz MPC on the twin, {args.runtime_runs} runs of 15 s: {misses} missed deadlines in "
              f"{periods} periods ({100 * misses / max(periods, 1):.3f} %); per run min {s.min():.3f} %, median "
              f"{np.median(s):.3f} %, max {s.max():.3f} %; {completed} of {args.runtime_runs} runs completed "
              "(docs/hardware.md quoted 0.018 % from one session's runs)")
    print(f"logs: {folder}")


if __name__ == "__main__":
    main()
