"""``armlaws twin --firmware`` and ``armlaws run --home``: bad input in one line, exit 2."""

from __future__ import annotations

import shutil

from helpers import cli, one_error


def test_a_missing_elf_is_refused_in_one_line(capsys, tmp_path):
    code, _, err = cli(capsys, "twin", "--firmware", str(tmp_path / "none.elf"), "--for", "1")
    assert code == 2
    assert "no such file" in one_error(err, "twin")


def test_an_elf_of_another_machine_is_refused_in_one_line(capsys, tmp_path, native_build):
    # the host's own ELF beside the shim's name: simavr would read it into the AVR's flash and crash
    shutil.copy(native_build / "frames", tmp_path / "bridge.elf")
    (tmp_path / "libfwsim.so").write_bytes(b"")
    code, _, err = cli(capsys, "twin", "--firmware", str(tmp_path / "bridge.elf"), "--for", "1")
    assert code == 2
    assert "is not an AVR ELF" in one_error(err, "twin")


def test_home_is_refused_on_a_twin(capsys, tmp_path):
    code, _, err = cli(capsys, "run", "--device", "twin", "--home", "--duration", "1", "--out", str(tmp_path / "o"))
    assert code == 2
    assert "--home is for the bridge firmware on serial:PORT" in one_error(err, "run")
