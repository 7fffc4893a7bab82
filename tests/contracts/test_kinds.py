"""A kind is a registry entry, never a string switch: no module outside the command kinds' and
the devices' registries compares a value with a command kind's or a device kind's name.

Command kinds (``armlaws.ctrl.commands.registry.COMMAND_KINDS``) carry their unit, wire code,
safe action, bounds and plant input; device kinds (``armlaws.lab.device.registry.DEVICES``) how a
run opens one. Code that needs to know something of a kind asks its entry. The source of every
module is read with ``ast``, so the rule covers code paths no test executes.
"""

from __future__ import annotations

import ast

import pytest
from helpers import ROOT, modules

from armlaws.ctrl.commands.registry import COMMAND_KINDS
from armlaws.lab.device.registry import DEVICES

MODULES = modules()

NAMES = set(COMMAND_KINDS.names()) | set(DEVICES.names())
REGISTRIES = {"armlaws.ctrl.commands", "armlaws.lab.device.registry"}  # where kinds are defined


def _constants(node) -> set:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return {node.value}
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return set().union(*(_constants(e) for e in node.elts)) if node.elts else set()
    return set()


def string_switches(source: str, where: str) -> list:
    """``where:line: == 'name'`` for every comparison of a value with a kind's name in ``source``."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            named = set().union(*(_constants(n) for n in [node.left, *node.comparators])) & NAMES
            if named:
                out.append(f"{where}:{node.lineno}: compares with {', '.join(sorted(named))}")
    return out


def test_no_module_switches_on_a_kind_name_outside_its_registry():
    problems = []
    for module, path in MODULES.items():
        if any(module == r or module.startswith(r + ".") for r in REGISTRIES):
            continue
        problems += string_switches(path.read_text(), str(path.relative_to(ROOT)))
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("source", ['if kind == "voltage":\n    pass\n', 'x = spec[0] != "twin"\n',
                                    'ok = name in ("serial", "mk4")\n'])
def test_the_rule_catches_a_planted_switch(source):
    assert string_switches(source, "planted.py")
