"""Helpers several test modules share (fixtures live in conftest.py)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor


class CountingExecutor(ThreadPoolExecutor):
    """A thread pool that counts what it is asked to run (sweeps: which points were resubmitted)."""

    def __init__(self, max_workers: int = 2):
        super().__init__(max_workers=max_workers)
        self.submitted = 0

    def submit(self, fn, *args, **kwargs):
        self.submitted += 1
        return super().submit(fn, *args, **kwargs)
