"""Where mixsyn behaves: the H-infinity synthesis over W_u and the gain of W_p, and its cost.

For each (wp_gain, W_u) on a grid of half decades, the design of ``armlaws.ctrl.hinf`` is run
in a forked child with a time limit (slycot's sb10ad does not return for some weights), with
the range checks of ``HinfSettings`` bypassed. Printed per point: gamma, or "hang" (no answer
within ``--limit`` s) or "fail" (slycot raised); then the cost of one design in this process
and in the forked child (what ``design`` does), median of ``--repeat``. ``WU_RANGE`` and
``WP_GAIN_RANGE`` in ctrl/hinf.py come from this scan; a timing measured on a loaded
machine is only indicative.

    python benchmarks/bench_hinf_weights.py [--limit 10] [--gains 0.01,0.95,100] [--repeat 20]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np
from argtypes import count, number, numbers, span

from armlaws.ctrl import hinf


def unchecked(wu: float, wp_gain: float) -> hinf.HinfSettings:
    """Settings without the range check (validate is what refuses them)."""
    settings = hinf.HinfSettings()
    object.__setattr__(settings, "wu", float(wu))
    object.__setattr__(settings, "wp_gain", float(wp_gain))
    return settings


def point(wu: float, wp_gain: float, limit: float) -> tuple:
    start = time.perf_counter()
    kind, answer = hinf._in_child(unchecked(wu, wp_gain), limit)
    elapsed = time.perf_counter() - start
    if kind == "ok":
        return f"{answer[4]:.4g}", elapsed
    return ("hang" if kind == "timeout" else "fail"), elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=number("s", positive=True, hi=600), default=10.0, help="[s] per design")
    parser.add_argument("--gains", type=numbers("1", positive=True), default="0.001,0.01,0.1,0.95,10,100,1000,1e6")
    parser.add_argument("--exponents", type=span("log10 W_u"), default="-12:16", help="log10 W_u from:to, half decades")
    parser.add_argument("--repeat", type=count(1, 1000), default=20)
    args = parser.parse_args()
    lo, hi = args.exponents
    exponents = np.arange(lo, hi + 0.25, 0.5)
    hinf.design(hinf.HinfSettings())  # imports and first call outside the timings
    print("| wp_gain \\ log10 W_u | " + " | ".join(f"{e:g}" for e in exponents) + " |")
    print("|---" * (len(exponents) + 1) + "|")
    slowest = {}
    for gain in args.gains:
        cells = []
        for e in exponents:
            text, elapsed = point(10.0 ** e, gain, args.limit)
            cells.append(text)
            if text not in ("hang", "fail"):
                slowest[gain] = max(slowest.get(gain, 0.0), elapsed)
        print(f"| {gain:g} | " + " | ".join(cells) + " |", flush=True)
    print()
    for gain, t in slowest.items():
        print(f"slowest design that returned, wp_gain={gain:g}: {t:.3f} s")
    settings = hinf.HinfSettings()
    for name, limit in (("in this process", None), ("in a forked child", hinf.SYNTHESIS_TIME_LIMIT)):
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            hinf.design(dataclasses.replace(settings), time_limit=limit)
            times.append(time.perf_counter() - start)
        print(f"design with the paper's weights {name}: median {statistics.median(times) * 1e3:.1f} ms, "
              f"min {min(times) * 1e3:.1f} ms, max {max(times) * 1e3:.1f} ms ({args.repeat} runs)")


if __name__ == "__main__":
    main()
