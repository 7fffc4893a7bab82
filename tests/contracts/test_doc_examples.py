"""Every Python block of README.md and of every page under docs/ runs as written and prints
what its comments show (docs/extending.md, "Examples are checked").

The convention: a line that calls ``print`` and ends with ``# -> VALUE`` shows what that print
writes. Words must match exactly (runs of spaces are one space), numbers to the digits shown:
``# -> 7.8`` accepts a printed number that rounds to 7.8 at one decimal. Pages added later are
picked up by the glob. Each block runs in a process of its own, in an empty folder, as ``python
-c`` runs it (forked from a clean interpreter that has imported numpy, Pinocchio and matplotlib
only: ``tests/forked.py``).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
FENCE = re.compile(r"^```python\n(.*?)^```", flags=re.S | re.M)
SHOWN = re.compile(r"^(\s*)print\((.*)\)\s*#\s*->\s*(.*?)\s*$")
NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
MARK = "@@doc-example-shown@@ "


def blocks() -> list:
    """(page, index, source) of every Python block of every page."""
    out = []
    for page in PAGES:
        for i, match in enumerate(FENCE.finditer(page.read_text())):
            out.append((page.relative_to(ROOT).as_posix(), i, match.group(1)))
    return out


BLOCKS = blocks()


def instrument(source: str) -> tuple:
    """The block with every shown print also writing a marked copy of its line to stderr, and
    the values shown, in order."""
    lines, shown = [], []
    for line in source.splitlines():
        m = SHOWN.match(line)
        if m:
            indent, args, value = m.groups()
            line = f"{indent}__shown__({len(shown)}, {args})"
            shown.append(value)
        lines.append(line)
    prelude = ("import sys as __sys\n"
               "def __shown__(__k, *args, **kwargs):\n"
               "    print(*args, **kwargs)\n"
               "    text = ' '.join(str(a) for a in args)\n"
               f"    __sys.stderr.write({MARK!r} + str(__k) + ' ' + text.replace(chr(10), ' ') + chr(10))\n")
    return prelude + "\n".join(lines) + "\n", shown


def _decimals(text: str) -> int:
    mantissa = re.split(r"[eE]", text)[0]
    return len(mantissa.split(".")[1]) if "." in mantissa else 0


def agrees(printed: str, shown: str) -> bool:
    """``printed`` is what ``shown`` shows: the same words, each number to the digits shown."""
    words_p, words_s = NUMBER.split(printed), NUMBER.split(shown)
    if [" ".join(w.split()) for w in words_p] != [" ".join(w.split()) for w in words_s]:
        return False
    for p, s in zip(NUMBER.findall(printed), NUMBER.findall(shown), strict=True):
        if re.search(r"[eE]", s):
            exponent = int(re.split(r"[eE]", s)[1])
            scale = 10.0 ** (exponent - _decimals(s))
            if abs(float(p) - float(s)) > scale / 2 * (1 + 1e-9):
                return False
        elif round(float(p), _decimals(s)) != float(s):
            return False
    return True


@pytest.mark.parametrize("printed, shown, ok", [
    ("7.81538676062834", "7.8", True),
    ("7.75", "7.8", True),
    ("7.86", "7.8", False),
    ("0.0", "0.0", True),
    ("-0.04", "0.0", True),
    ("paper 7.815", "paper 7.8", True),
    ("physical 7.815", "paper 7.8", False),
    ("7.8", "7.8 rad", False),
    ("1.23e-05", "1.2e-05", True),
    ("q = 0, the paper's zero", "q = 0, the paper's zero", True),
])
def test_the_comparison_follows_the_digits_shown(printed, shown, ok):
    assert agrees(printed, shown) is ok


def test_the_readme_and_the_docs_have_python_examples():
    pages = {page for page, _, _ in BLOCKS}
    assert "README.md" in pages
    assert len(BLOCKS) >= 3
    readme_shown = [v for page, _, src in BLOCKS if page == "README.md" for v in instrument(src)[1]]
    assert len(readme_shown) >= 2  # the two plants' figures


@pytest.mark.slow
@pytest.mark.parametrize("page, index, source", BLOCKS, ids=[f"{p}#{i}" for p, i, _ in BLOCKS])
def test_python_block_prints_what_its_comments_show(forked, tmp_path, page, index, source):
    code, shown = instrument(source)
    proc = forked.run(code, tmp_path, timeout=300)
    assert proc.returncode == 0, f"{page} block {index}:\n{proc.stderr}"
    printed = {}
    for line in proc.stderr.splitlines():
        if line.startswith(MARK):
            k, _, text = line[len(MARK):].partition(" ")
            printed.setdefault(int(k), text)
    for k, value in enumerate(shown):
        assert k in printed, f"{page} block {index}: the print showing {value!r} did not run"
        assert agrees(printed[k], value), f"{page} block {index}: printed {printed[k]!r}, the comment shows {value!r}"
