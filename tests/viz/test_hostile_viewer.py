"""The meshcat server child ends when the ``armlaws`` process that started it ends, however it
ends: it used to keep listening on 127.0.0.1 after SIGKILL, SIGTERM or SIGHUP of
``armlaws view --meshcat-hold`` (it has its own session and was stopped by atexit only)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

CLI = [sys.executable, "-c", "import sys; from armlaws.lab.cli import main; sys.exit(main())"]


def _serving(tmp_path, *args):
    """Start a CLI command that serves the view; return it and its server, once serving."""
    proc = subprocess.Popen(CLI + list(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    for line in proc.stdout:
        if "view at http://127.0.0.1:" in line:
            break
    else:
        pytest.fail(f"no view served: {proc.communicate()[1][-2000:]}")
    (server,) = psutil.Process(proc.pid).children()
    assert any(c.status == psutil.CONN_LISTEN for c in server.net_connections("inet"))
    return proc, server


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_view_server_ends_with_the_cli(tmp_path, still_running, sig):
    proc, server = _serving(tmp_path, "view", "--meshcat-hold", "120")
    proc.send_signal(sig)
    proc.wait(timeout=30)
    left = still_running([server], 3.0)
    for p in left:
        p.kill()
    assert not left, f"the meshcat server still runs 3 s after {sig.name}"


@pytest.mark.slow
def test_simulate_server_ends_with_the_cli(tmp_path, still_running):
    proc, server = _serving(tmp_path, "simulate", "--duration", "0.2", "--meshcat-hold", "120",
                            "--out", str(tmp_path / "o"))
    proc.kill()
    proc.wait()
    left = still_running([server], 3.0)
    for p in left:
        p.kill()
    assert not left


def test_exit_with_parent_ends_an_orphan(tmp_path, still_running):
    """The mechanism alone: a grandchild whose parent is SIGKILLed ends within the poll."""
    code = ("import os, subprocess, sys, time\n"
            "child = subprocess.Popen([sys.executable, '-c', 'import os, sys, time; "
            "from armlaws.core.orphans import exit_with_parent; exit_with_parent(int(sys.argv[1])); "
            "print(\"ready\", flush=True); time.sleep(600)', str(os.getpid())], stdout=subprocess.PIPE, text=True)\n"
            "assert child.stdout.readline() == 'ready\\n'\n"
            "print(child.pid, flush=True); time.sleep(600)\n")
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    grandchild = psutil.Process(int(parent.stdout.readline()))
    start = time.monotonic()
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    left = still_running([grandchild], 3.0)
    for p in left:
        p.kill()
    assert not left, f"the orphan still ran {time.monotonic() - start:.1f} s after its parent's SIGKILL"


def test_exit_with_parent_of_an_already_dead_parent(tmp_path):
    """Started after its parent died (pid given, but no longer the parent): ends at once."""
    code = "import os; from armlaws.core.orphans import exit_with_parent; exit_with_parent(1); print('alive')"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 1 and proc.stdout == ""
