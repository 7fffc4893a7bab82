"""docs/hardware.md: its Python blocks run as written and print what their comments say."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "hardware.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_hardware_doc_block_prints_its_comments(forked, tmp_path, index):
    block = BLOCKS[index]
    proc = forked.run(block, tmp_path, timeout=120)  # as python -c runs it (tests/forked.py)
    assert proc.returncode == 0, proc.stderr
    expected = [line.split("  # ", 1)[1] for line in block.splitlines() if line.startswith("print(") and "  # " in line]
    assert proc.stdout.splitlines() == expected


def test_the_doc_lists_every_exit_status():
    from armlaws.hw.runtime import EXIT_STATUSES

    text = DOC.read_text()
    for status in EXIT_STATUSES:
        assert re.search(rf"^\| {status} \|", text, flags=re.M), status
