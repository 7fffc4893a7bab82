"""Fixtures of the simulation tests."""

from __future__ import annotations

import pytest

from armlaws.sim import compiled


@pytest.fixture
def calls(monkeypatch):
    """The numbers of compiled calls made during a test, {"samples": n, "advance": n}: the whole
    samples call and the physics period's (``compiled.samples_function``, ``advance_function``)."""
    count = {"samples": 0, "advance": 0}

    def counted(real, key):
        def function():
            step = real()
            if step is None:
                return None

            def call(*args):
                count[key] += 1
                return step(*args)
            return call
        return function

    monkeypatch.setattr(compiled, "samples_function", counted(compiled.samples_function, "samples"))
    monkeypatch.setattr(compiled, "advance_function", counted(compiled.advance_function, "advance"))
    return count
