"""Python sources run each in a process of its own, forked from a clean interpreter that has
already imported the heavy libraries (numpy, Pinocchio, matplotlib on Agg), so that a test
running many short sources or commands (the docs' examples, the plug-ins' commands) does not
pay their import in every process.

A source runs as ``python -c`` runs it (``run``), a module as ``python -m`` runs it
(``run_module``) and a script as ``python SCRIPT`` runs it (``run_path``): in a new process, as
``__main__``, in the folder given, with the arguments given and the first ``sys.path`` entry of
that form, its stdin empty, its stdout and stderr captured, its exit status that of ``python``
(0, the code of a ``SystemExit``, 1 after an uncaught exception, whose traceback goes to
stderr), and the ``atexit`` functions it registered run at its end. The parent interpreter has
imported no armlaws module and holds no state of any test; a child only inherits the imported
libraries. An ``env`` given to a run is the child's ``os.environ``, and its ``PYTHONPATH`` the
entries after the first of ``sys.path``, as at a start; what the interpreter and the preloaded
libraries read when they start (``PYTHONHASHSEED``, ``OPENBLAS_*``, ``MPLBACKEND``) is the
parent's, so a test of those starts a process of its own.

Run as a script, this file is that parent: it reads one request a line on stdin (JSON: the
code, module or script, its arguments and environment, the folder, the two capture files),
forks, answers the child's pid, then its status.
"""

from __future__ import annotations

import json
import os
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PRELOAD = ("numpy", "pinocchio", "matplotlib", "matplotlib.pyplot")


class Result:
    """What ``subprocess.run(..., capture_output=True, text=True)`` gives: returncode, stdout, stderr."""

    def __init__(self, returncode: int, stdout: str, stderr: str):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


class Forked:
    """The parent interpreter, started once (``close()`` ends it); ``run(code, cwd)`` a source in a
    child of it. ``env`` is the environment of the parent and so of every child."""

    def __init__(self, env: dict | None = None):
        env = {**os.environ, "MPLBACKEND": "Agg", **(env or {})}
        self._proc = subprocess.Popen([sys.executable, __file__], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True, env=env, bufsize=1)
        # its answers are read from the pipe's descriptor, never through a buffered stream: a
        # stream may already hold the next line (a child that ended at once), and a select on the
        # descriptor would then wait for a line that has come
        self._fd, self._pending = self._proc.stdout.fileno(), b""
        ready = self._line(60.0)
        if ready != "ready":
            raise RuntimeError(f"the forking interpreter did not start: {ready!r}")

    def run(self, code: str, cwd, timeout: float = 300.0, *, argv=(), env: dict | None = None) -> Result:
        """``python -c CODE ARGV...`` in ``cwd``, its environment ``env`` (the parent's if None)."""
        return self._request({"code": code}, argv, cwd, timeout, env)

    def run_module(self, module: str, argv, cwd, timeout: float = 300.0, *, env: dict | None = None) -> Result:
        """``python -m MODULE ARGV...`` in ``cwd``, its environment ``env`` (the parent's if None)."""
        return self._request({"module": module}, argv, cwd, timeout, env)

    def run_path(self, script, argv, cwd, timeout: float = 300.0, *, env: dict | None = None) -> Result:
        """``python SCRIPT ARGV...`` in ``cwd``, its environment ``env`` (the parent's if None)."""
        return self._request({"path": str(Path(script).resolve())}, argv, cwd, timeout, env)

    def _request(self, what: dict, argv, cwd, timeout: float, env: dict | None) -> Result:
        with tempfile.TemporaryDirectory() as tmp:
            out, err = Path(tmp, "stdout"), Path(tmp, "stderr")
            request = {**what, "argv": [str(a) for a in argv], "env": None if env is None else dict(env),
                       "cwd": str(cwd), "out": str(out), "err": str(err)}
            self._proc.stdin.write(json.dumps(request) + "\n")
            self._proc.stdin.flush()
            pid = int(self._line(60.0))
            status = self._line(timeout)
            if status is None:  # still running: killed, and its status read, so the next answer is the next run's
                os.kill(pid, signal.SIGKILL)
                self._line(60.0)
                raise subprocess.TimeoutExpired(f"forked child {pid}", timeout)
            return Result(int(status), out.read_text(errors="replace"), err.read_text(errors="replace"))

    def _line(self, timeout: float) -> str | None:
        """The parent's next answer line, or None when none is complete within ``timeout`` [s]."""
        end = time.monotonic() + timeout
        with selectors.DefaultSelector() as sel:
            sel.register(self._fd, selectors.EVENT_READ)
            while b"\n" not in self._pending:
                left = end - time.monotonic()
                if left <= 0 or not sel.select(left):
                    return None
                chunk = os.read(self._fd, 4096)
                if not chunk:
                    raise RuntimeError("the forking interpreter ended")
                self._pending += chunk
        line, self._pending = self._pending.split(b"\n", 1)
        return line.decode().strip()

    def close(self) -> None:
        if self._proc.poll() is None:
            self._proc.stdin.close()
            try:
                self._proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()


def _entries(pythonpath: str) -> list:
    """sys.path's entries from a PYTHONPATH value, as the interpreter adds them at its start."""
    return [os.path.abspath(p) for p in pythonpath.split(os.pathsep) if p]


# this interpreter's sys.path after its first entry, without its own PYTHONPATH's entries (_serve)
BASE_PATH: list = []


def _child(request: dict) -> None:
    """In the forked child: run the request's code as ``python -c`` would, its module as
    ``python -m`` would or its script as ``python SCRIPT`` would, then leave."""
    import atexit
    import builtins
    import importlib
    import runpy
    import traceback
    import types

    os.chdir(request["cwd"])
    if request["env"] is not None:
        os.environ.clear()
        os.environ.update(request["env"])
        sys.path[1:] = _entries(os.environ.get("PYTHONPATH", "")) + BASE_PATH
        importlib.invalidate_caches()
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    for fd, path in ((1, request["out"]), (2, request["err"])):
        os.dup2(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600), fd)
    sys.stdin = open(0, closefd=False)  # noqa: SIM115 (the process's own stdin, /dev/null now)
    status = 0
    try:
        if "module" in request:
            sys.argv = [request["module"], *request["argv"]]  # runpy puts the module's file first
            sys.path[0] = os.getcwd()  # python -m's first entry: the current folder
            runpy.run_module(request["module"], run_name="__main__", alter_sys=True)
        elif "path" in request:
            sys.argv = [request["path"], *request["argv"]]
            sys.path[0] = os.path.dirname(request["path"])  # python SCRIPT's first entry: the script's folder
            runpy.run_path(request["path"], run_name="__main__")
        else:
            sys.argv = ["-c", *request["argv"]]
            sys.path[0] = ""  # python -c's first entry: the current folder, not this file's
            module = types.ModuleType("__main__")  # a new __main__, as python -c has: not this file's
            module.__builtins__ = builtins
            module.__spec__ = None
            sys.modules["__main__"] = module
            exec(compile(request["code"], "<string>", "exec"), module.__dict__)
    except SystemExit as exc:
        code = exc.code
        if code is None:
            status = 0
        elif isinstance(code, int):
            status = code
        else:
            print(code, file=sys.stderr)
            status = 1
    except BaseException:  # noqa: BLE001 (python -c prints any uncaught exception and exits 1)
        traceback.print_exc()
        status = 1
    finally:
        try:
            atexit._run_exitfuncs()
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(status & 0xFF)


def _serve() -> None:
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)
    own = set(_entries(os.environ.get("PYTHONPATH", "")))
    BASE_PATH[:] = [p for p in sys.path[1:] if p not in own]
    print("ready", flush=True)
    for line in sys.stdin:
        request = json.loads(line)
        sys.stdout.flush()
        pid = os.fork()
        if pid == 0:
            _child(request)
        print(pid, flush=True)
        _, status = os.waitpid(pid, 0)
        print(os.waitstatus_to_exitcode(status), flush=True)


if __name__ == "__main__":
    _serve()
