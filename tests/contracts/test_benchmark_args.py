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


def test_the_suite_benchmark_reads_pytests_durations_and_judges_only_the_whole_suite():
    """``bench_suite.py`` sums pytest's ``--durations=0`` lines per file and judges the 150 s goal
    on the whole suite only."""
    import bench_suite

    lines = ["12.50s call     tests/a/test_x.py::test_one[1]\n", "0.40s setup    tests/a/test_x.py::test_one[1]\n",
             "3.00s teardown tests/b/test_y.py::test_two\n", "(1200 durations < 0.005s hidden.  Use -vv to show)\n",
             "=== 3 passed, 1 skipped in 16.2s ===\n"]
    durations = bench_suite.parse_durations(lines)
    one = "tests/a/test_x.py::test_one[1]"
    assert durations == [(12.5, "call", one), (0.4, "setup", one), (3.0, "teardown", "tests/b/test_y.py::test_two")]
    assert bench_suite.by_file(durations) == [("tests/a/test_x.py", 12.9, 2), ("tests/b/test_y.py", 3.0, 1)]
    assert bench_suite.SUMMARY.match(lines[-1]).group(1) == "3 passed, 1 skipped"
    assert bench_suite.SUMMARY.match("1 failed, 1602 passed, 2 skipped in 206.57s").group(1).startswith("1 failed")
    assert bench_suite.verdict(149.9) == "met" and bench_suite.verdict(206.6) == "not met, by 56.6 s"


def test_the_suite_benchmark_prints_what_failed_not_the_durations_after_it():
    import bench_suite

    lines = [".F.\n", "=== FAILURES ===\n", "___ test_two ___\n", "E   assert 5 == 0\n",
             "=== slowest durations ===\n", "3.00s call     tests/b/test_y.py::test_two\n",
             "=== short test summary info ===\n", "FAILED tests/b/test_y.py::test_two\n",
             "=== 1 failed, 2 passed in 4.0s ===\n"]
    assert bench_suite.failures(lines) == [*lines[1:4], "FAILED tests/b/test_y.py::test_two\n"]
    # a pytest that stopped before its report: its last lines
    assert bench_suite.failures(["ImportError: no module\n"]) == ["ImportError: no module\n"]


def test_the_suite_benchmark_on_a_subset_prints_its_figures_and_no_verdict():
    done = subprocess.run([sys.executable, str(BENCHMARKS / "bench_suite.py"), "--top", "2", "--",
                           "tests/contracts/test_benchmark_args.py", "-k", "good_values", "-n", "0"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "pytest: 1 passed" in done.stdout
    assert "not judged on a subset" in done.stdout and "met" not in done.stdout.split("goal:")[1]
