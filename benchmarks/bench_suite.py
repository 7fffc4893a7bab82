"""The test suite's wall time against its goal (issue 28): the README's test command at most 150 s
on the idle 2-core machine.

Runs ``python -m pytest`` in the repository, as the README's test command does after its install
(the project's ``addopts``: two xdist workers), with ``--durations=0`` added, and prints:

- the wall time [s], and the CPU time [s] of pytest and every process it started, with its share
  of the machine's cores (a suite near 200 % on 2 cores gains nothing from a third worker);
- the tests' durations summed (setup, call and teardown of every test, over both workers; pytest
  leaves out those under 5 ms);
- the files whose tests take longest, summed, and the longest single steps;
- the goal, and whether it is met or by how much it is missed.

With pytest arguments after ``--`` (a file, ``-k``), the run is a subset and the goal is not
judged. The exit status is pytest's: a suite that fails is not a measurement (its failures and
figures are printed, no verdict).

Run: python benchmarks/bench_suite.py [--top N] [-- PYTEST_ARGS...]
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

from argtypes import count

ROOT = Path(__file__).resolve().parents[1]
GOAL = 150.0  # [s] the README's test command, idle 2-core machine (issue 28)
DURATION = re.compile(r"^\s*([0-9.]+)s (setup|call|teardown)\s+(\S+)")
SUMMARY = re.compile(r"^=* ?(\d+ (passed|failed|errors?|deselected|skipped)\b.*?) in [0-9.]+s")


class _Stopped(Exception):
    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def parse_durations(lines) -> list:
    """``[(seconds, phase, node id)]`` of pytest's ``--durations=0`` report lines."""
    out = []
    for line in lines:
        m = DURATION.match(line)
        if m:
            out.append((float(m.group(1)), m.group(2), m.group(3)))
    return out


def by_file(durations) -> list:
    """``[(file, seconds summed, steps)]``, longest first."""
    seconds, steps = collections.Counter(), collections.Counter()
    for d, _, node in durations:
        path = node.split("::")[0]
        seconds[path] += d
        steps[path] += 1
    return [(path, s, steps[path]) for path, s in seconds.most_common()]


def failures(lines) -> list:
    """pytest's FAILURES and ERRORS sections (what went wrong, not the durations after them), or
    its last 40 lines when it printed neither (it stopped before its report)."""
    heading = re.compile(r"^=+ (FAILURES|ERRORS) =+$")
    end = re.compile(r"^=+ (slowest durations|short test summary info|warnings summary) =+$")
    out, inside = [], False
    for line in lines:
        if heading.match(line.rstrip("\n")):
            inside = True
        elif end.match(line.rstrip("\n")):
            inside = False
        if inside:
            out.append(line)
    return out + [line for line in lines if line.startswith(("FAILED ", "ERROR "))] if out else lines[-40:]


def verdict(wall: float, goal: float = GOAL) -> str:
    return "met" if wall <= goal else f"not met, by {wall - goal:.1f} s"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    extra = []
    if "--" in argv:
        at = argv.index("--")
        argv, extra = argv[:at], argv[at + 1:]
    parser = argparse.ArgumentParser(prog="bench_suite.py", description=__doc__.splitlines()[0])
    parser.add_argument("--top", type=count(1, 1000), default=12,
                        help="how many files and single steps to list (default 12)")
    args = parser.parse_args(argv)
    command = [sys.executable, "-m", "pytest", "-q", "--durations=0", *extra]
    print(f"running {' '.join(command[2:])} in {ROOT} ({os.cpu_count()} cores)", flush=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    lines, proc = [], None

    def stop(signum, frame):
        raise _Stopped(signum)

    # before pytest starts: a signal between the two would end this script and leave pytest running
    previous = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for line in proc.stdout:
            lines.append(line)
        status = proc.wait()
    except (KeyboardInterrupt, _Stopped) as exc:
        signum = exc.signum if isinstance(exc, _Stopped) else signal.SIGINT
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(s, signal.SIG_IGN)  # a second signal while pytest ends
        if proc is not None:
            if signum != signal.SIGINT:  # (a Ctrl-C reached pytest too: the same process group)
                proc.send_signal(signum)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        name = signal.Signals(signum).name
        print(f"bench_suite.py: stopped by {name}; no figures (the suite did not finish)", file=sys.stderr)
        return 128 + signum
    finally:
        for s, handler in previous.items():
            if signal.getsignal(s) is stop:
                signal.signal(s, handler)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    durations = parse_durations(lines)
    summary = next((m.group(1) for m in map(SUMMARY.match, reversed(lines)) if m), "no summary line")
    print(f"\npytest: {summary}")
    if status != 0:
        print("".join(failures(lines)), end="")
    print(f"wall {wall:.1f} s; CPU {cpu:.1f} s ({100 * cpu / wall:.0f} % of one core, "
          f"{os.cpu_count()} cores); the tests' durations summed {sum(d for d, _, _ in durations):.1f} s")
    print("\nfiles, longest first (summed durations [s], steps):")
    for path, seconds, steps in by_file(durations)[:args.top]:
        print(f"  {seconds:7.1f} {steps:5d}  {path}")
    print("\nsingle steps, longest first [s]:")
    for d, phase, node in sorted(durations, reverse=True)[:args.top]:
        print(f"  {d:7.2f} {phase:8s} {node}")
    if status != 0:  # the figures above still say where the time went
        print(f"bench_suite.py: pytest ended with status {status}: not a measurement", file=sys.stderr)
        return status
    if extra:
        print(f"\ngoal: the whole suite at most {GOAL:.0f} s; not judged on a subset ({' '.join(extra)})")
    else:
        print(f"\ngoal: at most {GOAL:.0f} s on the idle 2-core machine: {wall:.1f} s, {verdict(wall)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
