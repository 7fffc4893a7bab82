"""Progress of long commands: a bar naming the stage on a terminal, nothing otherwise."""

from __future__ import annotations

import fcntl
import io
import os
import pty
import struct
import subprocess
import sys
import termios

from armlaws.core.progress import QUIET, Progress
from armlaws.lab.studies.registry import STUDIES
from armlaws.lab.studies.reproduce import STAGES, run_studies, stage_count
from armlaws.lab.studies.study import Context, Written


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_nothing_is_drawn_when_the_output_is_not_a_terminal():
    stream = io.StringIO()
    with Progress(3, "reproduce", stream=stream) as progress:
        progress.stage("Table III's steps")
        progress.advance()
    assert not progress.shown and stream.getvalue() == ""


def test_a_terminal_sees_what_runs_and_how_far():
    stream = Terminal()
    with Progress(4, "reproduce", stream=stream) as progress:
        assert progress.shown
        progress.stage("Figures 2-5")
        progress.advance(2)
        text = stream.getvalue()
    assert "reproduce" in text and "Figures 2-5" in text and "2/4" in text


class Recording:
    def __init__(self):
        self.calls = []

    def stage(self, text):
        self.calls.append(("stage", text))

    def advance(self, n=1):
        self.calls.append(("advance", n))


def test_reproduce_counts_a_stage_per_study(tmp_path):
    """Each registered study is a stage (named before it runs, counted after); the bar's total is
    reproduce's own stages and one per study."""
    assert stage_count() == len(STAGES) + len(STUDIES.names(loadable=True))
    ran = []
    STUDIES.add("tiny-progress", lambda ctx: ran.append(ctx.progress) or Written([], {}, "T", []),
                help="a study that only records its progress")
    try:
        progress = Recording()
        run_studies(Context(tmp_path, None, progress), names=["tiny-progress"], progress=progress)
    finally:
        STUDIES.remove("tiny-progress")
    assert progress.calls == [("stage", "study tiny-progress"), ("advance", 1)]
    assert ran == [progress]  # the study itself may name its sub-stages
    assert Context(tmp_path, None).progress is QUIET


def _excite(tmp_path, terminal: bool) -> tuple:
    out = tmp_path / ("tty" if terminal else "pipe")
    return _command(["identify", "--excite", "--iterations", "1", "--out", str(out)], terminal)


def _command(args, terminal: bool) -> tuple:
    """(exit status, stderr) of ``armlaws ARGS`` with stderr a 120-column terminal, or a pipe."""
    argv = [sys.executable, "-m", "armlaws.lab.cli", *args]
    if not terminal:
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=300)
        return proc.returncode, proc.stderr
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))  # a terminal 120 columns wide
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    data = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        data += chunk
    os.close(master)
    return proc.wait(timeout=300), data.decode("utf-8", "replace")


def test_identify_excite_shows_its_iterations_on_a_terminal_and_is_quiet_in_a_pipe(tmp_path):
    code, err = _excite(tmp_path, terminal=True)
    assert code == 0
    assert "identify --excite" in err and "1/1" in err and "SLSQP on the condition number" in err
    code, err = _excite(tmp_path, terminal=False)
    assert code == 0 and err == ""


def test_robustness_counts_its_runs_on_a_terminal_and_is_quiet_in_a_pipe(tmp_path):
    """Two scenarios x two laws: the PD's two cases as one batch, mpc-qp's two on their own, four
    runs counted as they end."""
    args = ["robustness", "--laws", "pd,mpc-qp", "--scenarios", "nominal,friction", "--duration", "0.1",
            "--no-plots"]
    code, err = _command([*args, "--out", str(tmp_path / "tty")], terminal=True)
    assert code == 0
    assert "robustness" in err and "4/4" in err and "mpc-qp on its own" in err
    code, err = _command([*args, "--out", str(tmp_path / "pipe")], terminal=False)
    assert code == 0 and err == ""
