"""The benchmark scripts refuse bad arguments in argparse's one line, exit 2, before any run."""

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))
import argtypes  # noqa: E402  (a script folder, not a package)


@pytest.mark.parametrize("parse, text, message", [
    (argtypes.count(1, 1000), "0", r"'0' must be an integer from 1 to 1,000"),
    (argtypes.count(1, 1000), "2.5", r"'2.5' must be an integer"),
    (argtypes.count(0, 100_000), "1e9", r"'1e9' must be an integer from 0 to 100,000"),
    (argtypes.counts(1, 65536, "runs"), "1,x",
     r"'1,x' must be integers from 1 to 65,536, separated by commas \[runs\]"),
    (argtypes.counts(1, 65536, "runs"), "16,99999", r"must be integers from 1 to 65,536"),
    (argtypes.number("s", positive=True, hi=600), "nan", r"'nan' must be a finite number > 0 and at most 600 \[s\]"),
    (argtypes.number("s", positive=True, hi=600), "0", r"'0' must be a finite number > 0"),
    (argtypes.number("s", positive=True, hi=600), "1e9", r"at most 600"),
    (argtypes.numbers("1", positive=True), "1,inf", r"'1,inf' must be finite numbers > 0"),
    (argtypes.span("log10 W_u"), "3:1", r"'3:1' must be FROM:TO, finite numbers, FROM <= TO"),
    (argtypes.span("log10 W_u"), "1", r"must be FROM:TO"),
    (argtypes.span("log10 W_u"), "a:b:c", r"must be FROM:TO"),
])
def test_bad_values_are_refused(parse, text, message):
    with pytest.raises(argparse.ArgumentTypeError, match=message):
        parse(text)


def test_good_values_are_read():
    assert argtypes.count(0, 10)("0") == 0
    assert argtypes.counts(1, 65536)("1,16,256,4096") == [1, 16, 256, 4096]
    assert argtypes.number("s", positive=True)("2.5") == 2.5
    assert argtypes.numbers("1")("0.001,1e6") == [0.001, 1e6]
    assert argtypes.span("log10 W_u")("-12:16") == (-12.0, 16.0)


def test_an_output_that_is_a_folder_is_refused(tmp_path):
    with pytest.raises(argparse.ArgumentTypeError, match=r"--out .*: is a folder; expected a file name"):
        argtypes.output_file("--out")(str(tmp_path))
    assert argtypes.output_file("--out")(str(tmp_path / "new" / "x.md")) == tmp_path / "new" / "x.md"


def test_a_script_stops_before_its_run_with_exit_2():
    done = subprocess.run([sys.executable, str(BENCHMARKS / "bench_core.py"), "--repeats", "0"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.splitlines()[-1] == ("bench_core.py: error: argument --repeats: "
                                           "'0' must be an integer from 1 to 1,000")
