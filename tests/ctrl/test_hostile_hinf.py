"""H-infinity weights outside the range where mixsyn behaves are refused in one line naming the
range; the synthesis runs under a time limit in a child process and fails in one line."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest

from armlaws.core.errors import ConfigError, DesignError
from armlaws.ctrl import hinf
from armlaws.ctrl.hinf import WP_GAIN_RANGE, WU_RANGE, HinfSettings, design
from armlaws.lab.cli import main


def _unchecked(**values) -> HinfSettings:
    """Settings past the range check, to reach mixsyn with weights it cannot handle."""
    settings = HinfSettings()
    for name, value in values.items():
        object.__setattr__(settings, name, value)
    return settings


@pytest.mark.parametrize("wu", ["1e300", "1e-10", "1e15", "1e-6"])
def test_cli_refuses_wu_outside_the_range(tmp_path, capfd, wu):
    """--wu 1e300 printed eleven lines (a multi-line slycot message); --wu 1e-10 never returned."""
    start = time.monotonic()
    assert main(["simulate", "--law", "hinf", "--wu", wu, "--duration", "0.1", "--out", str(tmp_path)]) == 2
    assert time.monotonic() - start < 5
    err = capfd.readouterr().err
    assert err.count("\n") == 1, err
    assert f"wu={float(wu):g} is outside [1e-05, 1e+10], the range where the H-infinity synthesis" in err


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"wu": 1e-10}, r"wu=1e-10 is outside \[1e-05, 1e\+10\]"),
    ({"wu": 1e300}, r"wu=1e\+300 is outside"),
    ({"wp_gain": 1e6}, r"wp_gain=1e\+06 is outside \[0.01, 100\]"),
    ({"wp_gain": 1e-3}, r"wp_gain=0.001 is outside"),
])
def test_api_refuses_weights_outside_the_range(kwargs, pattern):
    with pytest.raises(ConfigError, match=pattern):
        HinfSettings(**kwargs)


def test_the_range_holds_the_papers_weights_and_the_study():
    assert WU_RANGE[0] <= 0.001 and 0.3 <= WU_RANGE[1]  # lab/studies/claims.py wu_study
    assert WP_GAIN_RANGE[0] <= 0.95 <= WP_GAIN_RANGE[1]
    for wu in WU_RANGE:
        for gain in WP_GAIN_RANGE:  # the corners design: a stable loop, in time
            d = design(HinfSettings(wu=wu, wp_gain=gain))
            assert np.all(d.closed_loop_poles.real < 0)


def test_child_design_equals_the_in_process_one():
    a, b = design(HinfSettings()), design(HinfSettings(), time_limit=None)
    assert a.gamma == b.gamma
    for m in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(a.K, m), getattr(b.K, m))
    assert a.gamma == pytest.approx(0.95, rel=1e-6)  # |W_p(inf)| bounds gamma (eq. 16-17)


def test_a_hanging_synthesis_is_stopped_at_the_time_limit():
    """W_u = 1e-10 (past the range check): sb10ad does not return; the child is killed."""
    children = set(psutil.Process().children())
    start = time.monotonic()
    with pytest.raises(DesignError, match=r"did not finish within 1 s for W_p = 0.95 \(s\^2 \+ 1.5 s \+ 1\) "
                                          r"/ \(s\^2 \+ 40 s \+ 0.1\), W_u = 1e-10") as info:
        design(_unchecked(wu=1e-10), time_limit=1.0)
    assert time.monotonic() - start < 6  # the limit and a kill (generous: a loaded machine)
    assert "\n" not in str(info.value)
    assert set(psutil.Process().children()) == children  # killed and reaped


def test_a_failing_synthesis_is_one_line():
    with pytest.raises(DesignError, match=r"failed for W_p = .*, W_u = 1e\+300: .*not full column rank") as info:
        design(_unchecked(wu=1e300))
    assert "\n" not in str(info.value)


@pytest.mark.slow
def test_the_synthesis_child_ends_with_its_parent(tmp_path, still_running):
    """SIGKILL the process waiting for a hanging synthesis: its child goes too (PDEATHSIG)."""
    code = ("import sys; from armlaws.ctrl import hinf; s = hinf.HinfSettings(); "
            "object.__setattr__(s, 'wu', 1e-10); print('go', flush=True); hinf.design(s, time_limit=600)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        assert proc.stdout.readline() == "go\n"
        deadline = time.monotonic() + 30
        while not psutil.Process(proc.pid).children() and time.monotonic() < deadline:
            time.sleep(0.05)
        (child,) = psutil.Process(proc.pid).children()
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    left = still_running([child], 3.0)
    for p in left:
        p.kill()
    assert not left, "the synthesis child outlived its parent by 3 s"


def test_weights_text():
    assert hinf.weights_text(HinfSettings()) == "W_p = 0.95 (s^2 + 1.5 s + 1) / (s^2 + 40 s + 0.1), W_u = 0.01"
    assert hinf._polynomial((1.0, -2.0, 0.0)) == "s^2 - 2 s"
