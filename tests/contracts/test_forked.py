"""tests/forked.py runs a source as ``python -c`` does: the same exit status, output, folder,
empty stdin, ``__main__`` and ``atexit`` functions, checked against ``python -c`` itself."""

from __future__ import annotations

import subprocess
import sys

import pytest
from forked import Forked

SOURCES = {
    "prints": "print('out'); import sys; print('err', file=sys.stderr)",
    "exit 3": "raise SystemExit(3)",
    "exit text": "raise SystemExit('bye')",
    "exception": "def f():\n    raise ValueError('boom')\nf()",
    "folder and stdin": "import os, sys; print(os.path.basename(os.getcwd()), repr(sys.stdin.read()))",
    "main": "import sys\nprint(__name__, sys.argv)\nclass A: pass\nprint(A.__module__)",
    "atexit": "import atexit; atexit.register(lambda: print('at exit'))",
    "fresh globals": "print(sorted(k for k in globals() if not k.startswith('__')))",
    "import path": "import sys; print(repr(sys.path[0]))",
}


@pytest.fixture(scope="module")
def forked():
    parent = Forked()
    yield parent
    parent.close()


@pytest.mark.parametrize("name", SOURCES)
def test_a_source_runs_as_python_c_runs_it(forked, tmp_path, name):
    code = SOURCES[name]
    real = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                          stdin=subprocess.DEVNULL)
    got = forked.run(code, tmp_path)
    assert got.returncode == real.returncode
    assert got.stdout == real.stdout
    if name == "exception":  # the same last line; the frames' file names differ (<string> in both)
        assert got.stderr.splitlines()[-1] == real.stderr.splitlines()[-1] == "ValueError: boom"
    else:
        assert got.stderr == real.stderr


def test_a_child_that_outlives_its_timeout_is_killed(forked, tmp_path):
    with pytest.raises(subprocess.TimeoutExpired):
        forked.run("import time; time.sleep(60)", tmp_path, timeout=0.5)
    assert forked.run("print(1)", tmp_path).stdout == "1\n"  # the parent serves on



def test_two_answers_in_the_pipe_at_once_are_read_one_each_and_none_waits():
    # a child that ends at once puts the parent's two answers (its pid, its status) in the pipe
    # together; the second must be read as soon as asked, not after a select's timeout
    import os
    import time

    read, write = os.pipe()
    reader = object.__new__(Forked)
    reader._fd, reader._pending = read, b""
    try:
        os.write(write, b"123\n0\n")
        start = time.monotonic()
        assert (reader._line(5.0), reader._line(5.0)) == ("123", "0")
        assert time.monotonic() - start < 1.0
        assert reader._line(0.2) is None  # nothing more: None after the timeout
    finally:
        os.close(read)
        os.close(write)
