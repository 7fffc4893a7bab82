"""A fuzz of the device path: ``armlaws run --device twin`` with hostile option values and files,
and signals at each stage of a run. Whatever the input: a documented exit status, at most one line
on stderr and no traceback, no process left behind, and a run's files complete when it ran."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import psutil
import pytest
from helpers import PTY_MISSING
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from armlaws.core.exits import MEANINGS

HOSTILE_VALUES = ["nan", "-1", "1e308", "0", "", "x", "1,2", "2147483648", "/dev/zero", "-0.0"]
OPTIONS = ["--control-period", "--physics-dt", "--amplitude", "--duration", "--kp", "--baud", "--twin-delay",
           "--twin-drop", "--limit-margin", "--velocity-scale", "--miss-budget", "--spin", "--calibration",
           "--model", "--counts-per-rad", "--q0", "--servo-period", "--estimator", "--command", "--seed"]
RUN_FILES = {"trajectory.csv", "metrics.json", "timing.json"}


def _handlers_in(pid: int, timeout: float = 30.0) -> None:
    """Wait until process ``pid`` catches SIGTERM (its ``SigCgt`` in /proc), i.e. armlaws' code runs
    and has installed its handlers, or it ended: a SIGINT that lands in the interpreter's own start
    (the ``site`` import, 40 ms here, longer under load) ends it with "Fatal Python error:
    init_import_site" and status 1 before any armlaws code exists to handle it."""
    bit = 1 << (signal.SIGTERM - 1)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with open(f"/proc/{pid}/status") as f:
                fields = dict(line.split(":", 1) for line in f if ":" in line)
            caught, state = int(fields["SigCgt"], 16), fields["State"].split()[0]
        except (OSError, KeyError, ValueError):
            return  # ended (or no /proc): the run's outcome is checked as it is
        if caught & bit or state in ("Z", "X"):  # handlers in, or ended and not yet reaped
            return
        time.sleep(0.002)


def _run(argv, out, stop_after=None, sig=signal.SIGTERM):
    proc = subprocess.Popen([sys.executable, "-m", "armlaws.lab.cli", "run", "--device", "twin", *argv,
                             "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    children = []
    if stop_after is not None:
        started = time.monotonic()
        _handlers_in(proc.pid)
        time.sleep(max(0.0, stop_after - (time.monotonic() - started)))
        try:
            children = psutil.Process(proc.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            pass
        proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    # a signal that lands while the interpreter still starts (before armlaws runs) ends it as the
    # signal's default does: the shell reports 128 + the signal, as for a stop armlaws handles
    code = proc.returncode if proc.returncode >= 0 else 128 - proc.returncode
    return code, err, children


def _check(code, err, children, out):
    assert code in MEANINGS, (code, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, err
    time.sleep(0.3)  # an orphaned twin notices its parent's end within 0.2 s
    assert not [c for c in children if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
    log = out / "twin.log"
    if code != 2 and log.is_file() and "ENABLE" in log.read_text():  # a run that started writes its files
        assert RUN_FILES <= {f.name for f in out.iterdir()}, (code, err)


@pytest.mark.slow
@settings(max_examples=5, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(option=st.sampled_from(OPTIONS), value=st.sampled_from(HOSTILE_VALUES))
def test_hostile_option_values_on_the_twin(tmp_path_factory, option, value):
    out = tmp_path_factory.mktemp("fuzz") / "out"
    code, err, children = _run([option, value, "--law", "pd", "--amplitude", "0.05", "--duration", "0.2"]
                               if option not in ("--amplitude", "--duration") else
                               [option, value, "--law", "pd"], out)
    _check(code, err, children, out)


@pytest.mark.slow
@pytest.mark.parametrize("stage, delay, sig", [
    ("start", 0.05, signal.SIGTERM), ("start", 0.05, signal.SIGINT), ("enable", 0.8, signal.SIGHUP),
    ("mid-run", 1.6, signal.SIGTERM), ("mid-run", 1.6, signal.SIGINT),
])
def test_a_signal_at_each_stage_of_a_run(tmp_path, stage, delay, sig):
    out = tmp_path / "out"
    code, err, children = _run(["--law", "pd", "--amplitude", "0.05", "--duration", "3", *PTY_MISSING], out, delay, sig)
    assert code == 128 + sig, (stage, code, err)
    _check(code, err, children, out)
