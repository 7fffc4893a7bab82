"""Signals at every stage of every command (issue 21): SIGTERM, SIGHUP and Ctrl-C end in the
documented status (143, 129, 130) and one line saying where the command stopped; the files
already complete stay, no temporary file is left.

Each case makes one stage of a command signal its own process (the handler then raises in the
main thread, inside that stage, as a signal from outside would); one case sends SIGTERM from
outside to a real ``armlaws simulate``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from helpers import cli as _cli

import armlaws.lab.cli.reproduce as reproduce_cli
import armlaws.lab.cli.robustness as robustness_cli
import armlaws.lab.cli.sweep as sweep_cli
import armlaws.lab.cli.view as view_cli
import armlaws.lab.cli.views as views
import armlaws.lab.experiment as experiment
import armlaws.lab.outputs as outputs
import armlaws.lab.sweep.run as sweep_run
from armlaws.sim import compiled

QUIET = ["--joint-limits", "off", "--collisions", "off"]
SPEC = "[base]\nduration = 0.05\n[grid]\namplitude = [0.5, 1.0]\n"


def _signal_in(monkeypatch, module, name, sig):
    """Replace ``module.name`` by a function that signals this process once, then does the real work."""
    real = getattr(module, name)
    sent = []

    def signalling(*args, **kwargs):
        if not sent:
            sent.append(sig)
            if sig == signal.SIGINT:
                raise KeyboardInterrupt
            os.kill(os.getpid(), sig)
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, signalling)


def _last_line(err: str) -> str:
    assert "Traceback" not in err, err
    lines = [ln for ln in err.replace("\r", "\n").splitlines() if ln.strip() and not ln.startswith("sweep:")]
    return lines[-1]


def _no_temporaries(folder):
    assert not [p for p in folder.rglob("*") if p.name.endswith(".tmp")] if folder.exists() else True


SIMULATE = [
    (experiment, "run", "running the experiment (nothing written yet)", None),
    (outputs, "save_response", "writing the run's files into {out}", ["metrics.json", "trajectory.csv"]),
    (views, "export_html", "showing the run (its files in {out} are written)",
     ["metrics.json", "response.png", "trajectory.csv"]),
]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
@pytest.mark.parametrize("module, name, stage, kept", SIMULATE, ids=[c[1] for c in SIMULATE])
def test_simulate_stopped_at_each_stage(tmp_path, capsys, monkeypatch, sig, module, name, stage, kept):
    _signal_in(monkeypatch, module, name, sig)
    out = tmp_path / "o"
    code, _, err = _cli(capsys, "simulate", "--duration", "0.05", *QUIET, "--out", str(out),
                        "--html", str(tmp_path / "r.html"))
    assert code == 128 + sig
    how = "interrupted" if sig == signal.SIGINT else f"stopped by {sig.name}"
    assert _last_line(err) == (f"armlaws simulate: {how} while {stage.format(out=out)}; the files already "
                               "complete are kept")
    assert (sorted(p.name for p in out.iterdir()) if out.exists() else None) == kept
    assert not (tmp_path / "r.html").exists()
    _no_temporaries(tmp_path)


@pytest.mark.slow
def test_a_sweep_stopped_while_plotting_says_so(tmp_path, capsys, monkeypatch):
    """SIGTERM while a sweep wrote its plots exited 143 with no message."""
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    _signal_in(monkeypatch, sweep_cli, "save_summary_plots", signal.SIGTERM)
    out = tmp_path / "sw"
    code, _, err = _cli(capsys, "sweep", str(spec), "--out", str(out), "--workers", "1")
    assert code == 143
    assert _last_line(err) == (f"armlaws sweep: stopped by SIGTERM while plotting into {out / 'plots'} (the table "
                               "and every record are written); the files already complete are kept")
    assert (out / "table.csv").is_file() and len(list((out / "points").iterdir())) == 2
    assert not (out / "sweep.lock").exists()
    _no_temporaries(out)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_a_sweep_stopped_while_resuming_keeps_its_records(tmp_path, capsys, monkeypatch, sig):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    out = tmp_path / "sw"
    code, _, err = _cli(capsys, "sweep", str(spec), "--out", str(out), "--workers", "1")
    assert code == 0, err
    records = {p.name: p.read_bytes() for p in (out / "points").iterdir()}
    _signal_in(monkeypatch, sweep_run, "finished", sig)  # the first thing --resume does
    code, _, err = _cli(capsys, "sweep", str(spec), "--out", str(out), "--workers", "1", "--resume")
    assert code == 128 + sig
    assert _last_line(err) == (f"armlaws sweep: stopped by {sig.name}: 2 of 2 points are recorded in "
                               f"{out / 'points'}; run the same command with --resume to continue")
    assert {p.name: p.read_bytes() for p in (out / "points").iterdir()} == records
    assert not (out / "sweep.lock").exists()


ROBUSTNESS = [("batched_study", "running the cases (nothing written yet)", []),
              ("write_table", "writing the table into {out}", []),
              pytest.param("save_plots", "plotting into {out} (the table is written)",
                           ["robustness.csv", "robustness.md"], marks=pytest.mark.slow)]


@pytest.mark.parametrize("name, stage, kept", ROBUSTNESS, ids=["batched_study", "write_table", "save_plots"])
def test_robustness_stopped_at_each_stage(tmp_path, capsys, monkeypatch, name, stage, kept):
    _signal_in(monkeypatch, robustness_cli, name, signal.SIGTERM)
    out = tmp_path / "rb"
    code, _, err = _cli(capsys, "robustness", "--laws", "pd", "--scenarios", "nominal", "--duration", "0.1",
                        "--out", str(out))
    assert code == 143
    assert _last_line(err) == (f"armlaws robustness: stopped by SIGTERM while {stage.format(out=out)}; the files "
                               "already complete are kept")
    assert (sorted(p.name for p in out.iterdir()) if out.exists() else []) == kept
    _no_temporaries(tmp_path)


def test_reproduce_and_view_stopped(tmp_path, capsys, monkeypatch):
    _signal_in(monkeypatch, reproduce_cli, "reproduce", signal.SIGHUP)
    code, _, err = _cli(capsys, "reproduce", "--out", str(tmp_path / "r"))
    assert code == 129
    assert _last_line(err) == (f"armlaws reproduce: stopped by SIGHUP while reproducing the paper into "
                               f"{tmp_path / 'r'} (the files already written stay); the files already complete "
                               "are kept")
    _signal_in(monkeypatch, view_cli, "view_html", signal.SIGTERM)
    html = tmp_path / "v.html"
    code, _, err = _cli(capsys, "view", "--html", str(html))
    assert code == 143
    assert _last_line(err) == (f"armlaws view: stopped by SIGTERM while writing {html}; the files already "
                               "complete are kept")
    assert not html.exists()
    _no_temporaries(tmp_path)


@pytest.mark.slow
def test_sigterm_from_outside_stops_a_running_simulate(tmp_path):
    """On the Python stepper, slow enough that 3000 s of the paper's loop are still running 6 s in
    (the whole sample compiled runs them in about 5 s: its own test is below)."""
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "armlaws.lab.cli", "simulate", "--law", "mpc", "--duration",
                             "3000", *QUIET, "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "ARMLAWS_COMPILED_STEP": "off"})
    time.sleep(6)  # imports, the design, then the loop
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.strip().splitlines() == ["armlaws simulate: stopped by SIGTERM while running the experiment "
                                        "(nothing written yet); the files already complete are kept"]
    assert not out.exists()


class _Alarm(Exception):
    pass


def test_a_stop_signal_interrupts_the_compiled_call_not_the_end_of_the_run(monkeypatch):
    """A run's samples in one compiled call (``armlaws.sim._advance.samples``) look at pending signals
    between blocks of samples: a handler raising (as a stop does) leaves the call within a block,
    tens of milliseconds, not once 3000 s of the paper's loop (about 5 s here) are done."""
    import armlaws.sim.loop as loop
    from armlaws.ctrl import FeedbackLinearization, laws
    from armlaws.sim.model.robot import Robot
    from armlaws.sim.references.joint import Step

    if compiled.samples_function() is None:
        pytest.skip("the compiled physics step is not built here")
    real, raised = loop.sample_stepper, {}

    def with_an_alarm(*args, **kwargs):
        samples = real(*args, **kwargs)
        assert samples is not None  # the whole run in compiled calls

        def alarmed(k):
            raised["call"] = time.monotonic()
            signal.setitimer(signal.ITIMER_REAL, 0.05)
            return samples(k)
        return alarmed

    def handler(signum, frame):
        raised["signal"] = time.monotonic()
        raise _Alarm

    monkeypatch.setattr(loop, "sample_stepper", with_an_alarm)
    previous = signal.signal(signal.SIGALRM, handler)
    try:
        robot = Robot.from_urdf()
        with pytest.raises(_Alarm):
            loop.simulate(robot, FeedbackLinearization(robot, laws.make("mpc")), Step(amplitude=1.0), 3000.0)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
    # raised well inside the call: the whole run would take seconds (a bound with a wide margin, not a speed)
    assert raised["signal"] - raised["call"] < 1.0, raised


def test_a_stop_while_the_command_loads(tmp_path, capsys, monkeypatch):
    """The handlers are installed on main's first line: a signal while the command's modules
    load (a second or more) was the default action, 143 and no line."""
    import armlaws.lab.cli.app as app

    _signal_in(monkeypatch, app, "build_parser", signal.SIGTERM)
    code, out, err = _cli(capsys, "simulate", "--out", str(tmp_path / "o"))
    assert code == 143 and out == ""
    assert _last_line(err) == ("armlaws simulate: stopped by SIGTERM while starting (nothing read or written "
                               "yet); the files already complete are kept")
