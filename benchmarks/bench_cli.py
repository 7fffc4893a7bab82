"""Start-up time of the command line: ``armlaws --help`` and ``armlaws simulate --help``.

``armlaws --help`` reads only the command registry (issue 10 target: under 0.3 s); a command's
own ``--help`` imports that command and the registries its options come from. Each is run
``--repeat`` times as a fresh process; the median and the range are printed.

    python benchmarks/bench_cli.py [--repeat 15]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

from argtypes import count

CASES = {
    "armlaws --help": ["--help"],
    "armlaws simulate --help": ["simulate", "--help"],
    "python -c pass (interpreter alone)": None,
}


def run(argv) -> float:
    cmd = [sys.executable, "-c", "pass"] if argv is None else [sys.executable, "-m", "armlaws.lab.cli", *argv]
    start = time.perf_counter()
    subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=argv is None)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=count(1, 1000), default=15)
    args = parser.parse_args()
    times = {name: [] for name in CASES}
    for _ in range(args.repeat):  # interleaved, so load changes hit every case alike
        for name, argv in CASES.items():
            times[name].append(run(argv))
    print(f"| command | median [s] | min-max [s] | ({args.repeat} runs, interleaved) |")
    print("|---|---|---|---|")
    for name, ts in times.items():
        print(f"| `{name}` | {statistics.median(ts):.3f} | {min(ts):.3f}-{max(ts):.3f} | |")


if __name__ == "__main__":
    main()
