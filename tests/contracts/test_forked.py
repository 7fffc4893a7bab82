"""tests/forked.py runs a source as ``python -c`` does: the same exit status, output, folder,
empty stdin, ``__main__`` and ``atexit`` functions, checked against ``python -c`` itself."""

from __future__ import annotations

import os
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


MODULE = '''
import os, sys
print(__name__, os.path.basename(sys.argv[0]), sys.argv[1:], sys.path[0] == os.getcwd())
print(os.environ.get("FORKED_PROBE"), os.path.basename(sys.path[1]))
import probe_site_module
raise SystemExit(int(sys.argv[1]))
'''


def test_a_module_runs_as_python_m_runs_it_with_its_arguments_and_environment(forked, tmp_path):
    site = tmp_path / "site"  # a folder only the environment's PYTHONPATH puts on sys.path
    site.mkdir()
    (site / "probe_site_module.py").write_text("print('imported from the site')\n")
    (tmp_path / "probe_main.py").write_text(MODULE)
    env = {**os.environ, "FORKED_PROBE": "set", "PYTHONPATH": str(site)}
    real = subprocess.run([sys.executable, "-m", "probe_main", "3", "x y"], capture_output=True, text=True,
                          cwd=tmp_path, stdin=subprocess.DEVNULL, env=env)
    got = forked.run_module("probe_main", ["3", "x y"], tmp_path, env=env)
    assert (got.returncode, got.stdout, got.stderr) == (real.returncode, real.stdout, real.stderr) == \
        (3, "__main__ probe_main.py ['3', 'x y'] True\nset site\nimported from the site\n", "")
    # the next child has the parent's environment again: neither the variable nor the site
    probe = "import os, sys; print(os.environ.get('FORKED_PROBE'), any(p.endswith('site') for p in sys.path))"
    after = forked.run(probe, tmp_path)
    assert after.stdout == "None False\n"


def test_a_source_gets_its_arguments_as_python_c_does(forked, tmp_path):
    code = "import sys; print(sys.argv)"
    real = subprocess.run([sys.executable, "-c", code, "a", "--b"], capture_output=True, text=True, cwd=tmp_path)
    assert forked.run(code, tmp_path, argv=["a", "--b"]).stdout == real.stdout == "['-c', 'a', '--b']\n"


def test_a_script_runs_as_python_script_runs_it(forked, tmp_path):
    folder = tmp_path / "scripts"
    folder.mkdir()
    (folder / "helper_beside.py").write_text("WHERE = 'beside the script'\n")
    script = folder / "probe_script.py"
    script.write_text("import os, sys\nimport helper_beside\n"
                      "print(__name__, os.path.basename(sys.argv[0]), sys.argv[1:], helper_beside.WHERE)\n"
                      "raise SystemExit(4)\n")
    real = subprocess.run([sys.executable, str(script), "a"], capture_output=True, text=True, cwd=tmp_path,
                          stdin=subprocess.DEVNULL)
    got = forked.run_path(script, ["a"], tmp_path)
    assert (got.returncode, got.stdout, got.stderr) == (real.returncode, real.stdout, real.stderr) == \
        (4, "__main__ probe_script.py ['a'] beside the script\n", "")
