"""Hostile input files (issue 21): what is not a regular file, what is too large, too deep or
too long a name, for every loader (experiment file, sweep spec and the experiment it names,
actuator file, URDF, mesh): one line naming the file, exit status 2, no traceback, nothing
written; a 10,000-link chain no longer kills the process; and the misleading messages of the
issue (an actuator file not named, the mesh loader's 7 lines, an empty disturbances table).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import cli as _cli
from helpers import one_error as _one_error
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from armlaws.core import caps as limits
from armlaws.core.errors import ConfigError, URDFError
from armlaws.core.io import strict_json
from armlaws.core.io.toml_file import read_toml
from armlaws.sim.model import urdf_check
from armlaws.sim.model.urdf_check import check_urdf, library_message, shown_path

ROOT = Path(__file__).resolve().parents[2]
ED7220C = ROOT / "urdf" / "ed7220c.urdf"
QUIET = ["--joint-limits", "off", "--collisions", "off"]


def _kinds(tmp_path):
    """name -> (a path of that kind, what the line must say)."""
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * 300 + "\n")
    loop = tmp_path / "loop.toml"
    loop.symlink_to(loop)
    return {"a folder": (str(folder), "is a folder, not a regular file"),
            "a FIFO": (str(fifo), "is a FIFO (named pipe), not a regular file"),
            "/dev/zero": ("/dev/zero", "is a character device, not a regular file"),
            "too large": (str(big), "is larger than 200 bytes, the limit (ARMLAWS_MAX_INPUT_BYTES raises it)"),
            "a loop of links": (str(loop), "a loop of symbolic links"),
            "a name too long": (str(tmp_path / ("x" * 300 + ".toml")), "has a name too long for the file system")}


def _argv(loader, path, tmp_path):
    """The command line that makes ``loader`` read ``path``."""
    if loader == "--config":
        return ["simulate", "--config", path]
    if loader == "--actuators":
        return ["simulate", "--actuators", path, "--duration", "0.05", *QUIET]
    if loader == "--robot":
        return ["simulate", "--robot", path, "--duration", "0.05", *QUIET]
    if loader == "sweep spec":
        return ["sweep", path]
    spec = tmp_path / "spec.toml"  # a sweep spec's experiment = "..."
    spec.write_text(f"experiment = {str(path)!r}\n[base]\nduration = 0.05\n")
    return ["sweep", str(spec)]


LOADERS = ["--config", "--actuators", "--robot", "sweep spec", "experiment of a spec"]
KINDS = ["a folder", "a FIFO", "/dev/zero", "too large", "a loop of links", "a name too long"]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("loader", LOADERS)
def test_what_is_not_a_readable_regular_file_is_one_line(tmp_path, capsys, monkeypatch, loader, kind):
    """/dev/zero ended in MemoryError, a FIFO waited for a writer forever, a name of 300
    characters in OSError; now one line naming the file, before anything is written."""
    path, message = _kinds(tmp_path)[kind]
    if kind == "too large":
        monkeypatch.setenv("ARMLAWS_MAX_INPUT_BYTES", "200")
    argv = _argv(loader, path, tmp_path)
    command = argv[0]
    code, out, err = _cli(capsys, *argv, "--out", str(tmp_path / "o"))
    assert code == 2, err
    line = _one_error(err, command)
    assert message in line, line
    shown = path if len(path) <= 80 else path[:60]
    assert shown in line, line  # the file is named
    assert not (tmp_path / "o").exists()


def test_a_fifo_does_not_block_the_command(tmp_path):
    """Without a writer, open() of a FIFO waits forever: the command must answer at once."""
    fifo = tmp_path / "exp.toml"
    os.mkfifo(fifo)
    proc = subprocess.run([sys.executable, "-m", "armlaws.lab.cli", "simulate", "--config", str(fifo),
                           "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().endswith("is a FIFO (named pipe), not a regular file"), proc.stderr


# -- nesting and counts -------------------------------------------------------------------

NESTED = {
    "arrays 50,000 deep": "a = " + "[" * 50_000 + "]" * 50_000 + "\n",
    "inline tables 5,000 deep": "a = " + "{ b = " * 5_000 + "1" + " }" * 5_000 + "\n",
    "dotted keys 5,000 deep": "a" + ".a" * 5_000 + " = 1\n",
    "table headers 1,000 deep": "[" + ".".join(["t"] * 1_000) + "]\nx = 1\n",
}


@pytest.mark.parametrize("case", list(NESTED))
def test_deep_toml_is_one_line_not_a_recursion_error(tmp_path, capsys, case):
    exp = tmp_path / "deep.toml"
    exp.write_text(NESTED[case])
    code, _, err = _cli(capsys, "simulate", "--config", str(exp), "--out", str(tmp_path / "o"))
    assert code == 2
    line = _one_error(err, "simulate")
    assert re.search(r"nest deeper than 32 levels.*the limit is 32 \(ARMLAWS_MAX_NESTING raises it\)", line), line
    spec = tmp_path / "spec.toml"
    spec.write_text(NESTED[case])
    code, _, err = _cli(capsys, "sweep", str(spec), "--out", str(tmp_path / "o"))
    assert code == 2 and "nest deeper than 32 levels" in _one_error(err, "sweep")


def test_nesting_inside_strings_and_comments_is_not_counted(tmp_path, monkeypatch):
    monkeypatch.setenv("ARMLAWS_MAX_NESTING", "2")
    f = tmp_path / "ok.toml"
    f.write_text('a = "[[[[{{{{"\nb = \'\'\'[[[[\n]]]]\'\'\'  # [[[[[[[[\nc = [[1], [2]]\nd = """\n{{{{"""\n')
    assert read_toml(f) == {"a": "[[[[{{{{", "b": "[[[[\n]]]]", "c": [[1], [2]], "d": "{{{{"}
    f.write_text("c = [[[1]]]\n")
    with pytest.raises(ConfigError, match="nest deeper than 2 levels \\(line 1\\)"):
        read_toml(f)


def test_too_many_values_are_refused_before_parsing(tmp_path, monkeypatch):
    monkeypatch.setenv("ARMLAWS_MAX_TOML_VALUES", "10")
    f = tmp_path / "many.toml"
    f.write_text("a = [" + ", ".join(["1"] * 20) + "]\n")
    with pytest.raises(ConfigError, match="more than 10 values; the limit is 10 \\(ARMLAWS_MAX_TOML_VALUES"):
        read_toml(f)
    f.write_text("a = [1, 2, 3]\nb = 2\n")
    assert read_toml(f) == {"a": [1, 2, 3], "b": 2}


def _chain(n: int) -> str:
    inertial = ('<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" '
                'iyz="0"/></inertial>')
    links = "".join(f'<link name="l{i}">{inertial}</link>' for i in range(n + 1))
    joints = "".join(f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
                     f'<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>'
                     f'<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>' for i in range(n))
    return f'<robot name="chain">{links}{joints}</robot>'


@pytest.mark.slow
def test_a_10000_link_chain_is_one_line_not_a_segfault(tmp_path):
    """Pinocchio's parser overflowed its stack on it: SIGSEGV, no message at all (in a child
    process here, so that a crash fails the test instead of ending it)."""
    urdf = tmp_path / "chain.urdf"
    urdf.write_text(_chain(10_000))
    proc = subprocess.run([sys.executable, "-m", "armlaws.lab.cli", "simulate", "--robot", str(urdf),
                           "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr[-500:]
    assert proc.stderr == (f"armlaws simulate: error: {urdf}: 10,001 links; the limit is 1,000 "
                           "(ARMLAWS_MAX_URDF_LINKS raises it)\n")
    assert not (tmp_path / "o").exists()


def test_urdf_size_caps(tmp_path, monkeypatch):
    urdf = tmp_path / "chain.urdf"
    urdf.write_text(_chain(5))
    check_urdf(urdf)  # 6 links, 5 joints: fine
    monkeypatch.setenv("ARMLAWS_MAX_URDF_LINKS", "5")
    with pytest.raises(URDFError, match="6 links; the limit is 5"):
        check_urdf(urdf)
    monkeypatch.setenv("ARMLAWS_MAX_URDF_LINKS", "1000")
    deep = tmp_path / "deep.urdf"
    deep.write_text('<robot name="d"><link name="a">' + "<visual>" * 40 + "</visual>" * 40 + "</link></robot>")
    with pytest.raises(URDFError, match="elements nest deeper than 32 levels"):
        check_urdf(deep)


def test_a_model_too_large_for_the_memory_is_refused_before_its_data(tmp_path, capsys, monkeypatch):
    """A 500-joint chain loaded, then its eight Pinocchio Data (about 3.9 GB each) took 24 GB and
    the kernel killed the run; the estimate refuses it first (here with 1 GB free, 200 joints)."""
    urdf = tmp_path / "chain.urdf"
    urdf.write_text(_chain(200))
    monkeypatch.setattr(limits, "available_memory", lambda: 2 ** 30)
    code, _, err = _cli(capsys, "simulate", "--robot", str(urdf), "--out", str(tmp_path / "o"))
    assert code == 2
    line = _one_error(err, "simulate")
    assert line.endswith(f"{urdf}: a model of 200 joints (8 Pinocchio Data of it in a run) needs 1.9 GiB "
                         "of memory; 1.0 GiB is available"), line
    assert urdf_check.data_bytes(200) * urdf_check.DATA_COPIES == 2_048_000_000


# -- meshes -------------------------------------------------------------------------------


def _with_mesh(tmp_path, filename: str) -> Path:
    urdf = tmp_path / "meshy.urdf"
    urdf.write_text(ED7220C.read_text().replace('<box size="0.3 0.3 0.1"/>', f'<mesh filename="{filename}"/>'))
    return urdf


@pytest.mark.parametrize("command", ["view", "simulate"])
def test_a_mesh_that_is_not_a_file_is_refused_before_the_loader(tmp_path, capsys, command):
    os.mkfifo(tmp_path / "fifo.stl")
    for mesh, kind in (("/dev/zero", "a character device"), (str(tmp_path / "fifo.stl"), "a FIFO (named pipe)")):
        urdf = _with_mesh(tmp_path, mesh)
        argv = ["view", "--html", str(tmp_path / "v.html")] if command == "view" else \
            ["simulate", "--robot", str(urdf), "--duration", "0.05", "--out", str(tmp_path / "o")]
        if command == "view":
            argv += ["--robot", str(urdf)]
        code, _, err = _cli(capsys, *argv)
        assert code == 2
        line = _one_error(err, command)
        tag = "visual" if command == "view" else "collision"
        # a long path is shown shortened (urdf_check.shown_path): a test worker's temporary folder is long
        shown = shown_path(mesh)
        assert f"{urdf}: {tag} mesh {shown}: {shown} is {kind}, not a regular file" in line, line
        assert not (tmp_path / "v.html").exists()


def test_the_mesh_loaders_message_is_one_line(tmp_path, capsys):
    (tmp_path / "notamesh.stl").write_text("hello, I am not a mesh\n")
    urdf = _with_mesh(tmp_path, "notamesh.stl")
    code, _, err = _cli(capsys, "view", "--robot", str(urdf), "--html", str(tmp_path / "v.html"))
    assert code == 2
    line = _one_error(err, "view")  # 7 lines before: From file, in function, at line, message, ..., Hint
    assert "Could not load resource" in line and "notamesh.stl" in line and "Hint" not in line, line


def test_library_message_keeps_the_message_lines():
    text = ("From file: /project/src/mesh_loader/assimp.cpp\nin function: void load()\nat line: 91\n"
            "message: Could not load resource /m.stl\nFailed to determine STL storage representation for /m.stl.\n"
            "Hint: the mesh directory may be wrong.\n")
    assert library_message(RuntimeError(text)) == ("Could not load resource /m.stl; Failed to determine STL "
                                                   "storage representation for /m.stl")
    assert library_message(ValueError("one line\nsecond")) == "one line"


# -- misleading messages --------------------------------------------------------------------


def test_an_actuator_files_refusal_names_the_file(tmp_path, capsys):
    text = (ROOT / "urdf" / "ed7220c.toml").read_text()
    block = text[text.index("[actuators]"):]
    for old, new, message in (("gear_ratio = 446.0", "gear_ratio = -446.0",
                               "[actuators.joints.waist] actuator gear_ratio=-446.0 must be positive"),
                              ("voltage = 12.0", 'voltage = "12"', "voltage='12' must be a number")):
        f = tmp_path / "act.toml"
        f.write_text(block.replace(old, new, 1))
        code, _, err = _cli(capsys, "simulate", "--actuators", str(f), "--duration", "0.05", *QUIET,
                            "--out", str(tmp_path / "o"))
        assert code == 2
        line = _one_error(err, "simulate")
        assert f"error: {f}: " in line and message in line, line


def test_an_empty_disturbances_table_is_refused_not_a_default_pulse(tmp_path, capsys):
    """``[plant] disturbances = {}`` became one default 1 N m pulse on every joint."""
    exp = tmp_path / "exp.toml"
    exp.write_text("duration = 0.05\n[plant]\ndisturbances = {}\n")
    code, _, err = _cli(capsys, "simulate", "--config", str(exp), "--out", str(tmp_path / "o"))
    assert code == 2
    assert "[plant] disturbances = {} is an empty table" in _one_error(err, "simulate")
    exp.write_text("duration = 0.05\n[plant]\ndisturbances = []\njoint_limits = \"off\"\ncollisions = \"off\"\n"
                   "saturation = false\n")
    code, _, err = _cli(capsys, "simulate", "--config", str(exp), "--out", str(tmp_path / "o"))
    assert code == 0, err
    perturbations = strict_json.loads((tmp_path / "o" / "metrics.json").read_text())["perturbations"]
    assert perturbations["disturbances"] == [] and perturbations["active"] == []  # none, as written


# -- fuzz: file kinds and nesting ----------------------------------------------------------


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(KINDS + ["nested"]), loader=st.sampled_from(LOADERS),
       depth=st.integers(1, 3000), opener=st.sampled_from(["[", "{ a = ", "a."]))
def test_fuzz_file_kinds_and_nesting(tmp_path_factory, capsys, monkeypatch, kind, loader, depth, opener):
    tmp_path = tmp_path_factory.mktemp("fuzz")
    monkeypatch.setenv("ARMLAWS_MAX_INPUT_BYTES", "200" if kind == "too large" else str(2 ** 26))
    if kind == "nested":
        closer = {"[": "]", "{ a = ": " }", "a.": ""}[opener]
        body = ("x = " + opener * depth + "1" + closer * depth) if opener != "a." else ("a." * depth + "x = 1")
        path = tmp_path / "nested.toml"
        path.write_text(body + "\n")
        path = str(path)
    else:
        path, _ = _kinds(tmp_path)[kind]
    if loader == "--robot" and kind == "nested":
        loader = "--config"
    code, _, err = _cli(capsys, *_argv(loader, path, tmp_path), "--out", str(tmp_path / "o"))
    assert "Traceback" not in err, err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("text, command, message", [
    ('robot = "x\\u0000.urdf"\n', "simulate", "x\\x00.urdf: has a NUL character in its name"),
    ('reference = "line"\ntask = "t\\u0000.toml"\n', "simulate", "task file 't\\x00.toml' has a NUL character"),
    ('experiment = "e\\u0000.toml"\n', "sweep", "has a NUL character in its name"),
])
def test_a_nul_in_a_file_name_from_a_file_is_one_line(tmp_path, capsys, text, command, message):
    """A TOML string may hold NUL, which no file name can: ValueError("embedded null byte") before."""
    f = tmp_path / "f.toml"
    f.write_text(text)
    argv = ["simulate", "--config", str(f)] if command == "simulate" else ["sweep", str(f)]
    code, _, err = _cli(capsys, *argv, "--out", str(tmp_path / "o"))
    assert code == 2
    assert message in _one_error(err, command)


def _stl_box(path: Path, half: float = 0.15) -> None:
    """A binary STL of a 0.3 x 0.3 x 0.1 m box (the ED7220C base's collision box)."""
    import struct

    v = [(x, y, z) for x in (-half, half) for y in (-half, half) for z in (-0.05, 0.05)]
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6), (0, 2, 6),
             (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    data = b"\0" * 80 + struct.pack("<I", len(faces))
    for face in faces:
        data += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v[i]) for i in face) + b"\0\0"
    path.write_bytes(data)


def test_a_mesh_beside_the_urdf_is_found_by_the_collision_model_too(tmp_path, capsys, monkeypatch):
    """The viewer found a mesh named relative to its URDF; the collision model said it "could not
    be found" (it looked in the package folders only)."""
    _stl_box(tmp_path / "box.stl")
    urdf = _with_mesh(tmp_path, "box.stl")
    monkeypatch.chdir("/")
    code, _, err = _cli(capsys, "simulate", "--robot", str(urdf), "--duration", "0.05", "--joint-limits", "off",
                        "--out", str(tmp_path / "o"))
    assert code == 0, err
    metrics = strict_json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert len(metrics["collisions"]["checked_pairs"]) > 0
    # the table is the base's lowest collision point: the mesh box's bottom, z = 0.05 - 0.05 m (float32 mesh)
    assert metrics["collisions"]["table_z_m"] == pytest.approx(0.0, abs=1e-6)
