"""Progress of long work on a terminal: what is being done and how far, silent otherwise.

``Progress(total, desc)`` draws a tqdm bar on stderr when stderr is a terminal (as ``armlaws
sweep`` does) and does nothing when it is not (a pipe, a file, CI), so that logs and captured
output stay as they were. ``stage(text)`` names what runs now; ``advance()`` counts one unit
done. The library functions take a ``progress`` argument (None: quiet); the commands pass one.
"""

from __future__ import annotations

import sys


def is_terminal(stream) -> bool:
    """Whether ``stream`` is an interactive terminal."""
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except (ValueError, OSError):  # a closed stream
        return False


class Progress:
    """A bar over ``total`` units of work on ``stream`` (default stderr), or nothing when
    ``stream`` is not a terminal (module docstring).

    Parameters
    ----------
    total : int
        Units of work (stages, runs, points).
    initial : int
        Units already done (a resumed sweep's points).
    desc : str
        What the work is, the bar's label.
    unit : str
        What one unit is called.
    stream : file, optional
        Where the bar goes; default ``sys.stderr``.
    """

    def __init__(self, total: int, desc: str, unit: str = "stage", stream=None, initial: int = 0):
        stream = sys.stderr if stream is None else stream
        self.bar = None
        if is_terminal(stream):
            from tqdm import tqdm  # the bar, only on a terminal (its import is not free)

            self.bar = tqdm(total=total, initial=initial, desc=desc, unit=unit, file=stream, dynamic_ncols=True)

    @property
    def shown(self) -> bool:
        """Whether a bar is drawn."""
        return self.bar is not None

    def stage(self, text: str) -> None:
        """Say what runs now (after the bar)."""
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=True)

    def advance(self, n: int = 1) -> None:
        """Count ``n`` units done."""
        if self.bar is not None:
            self.bar.update(n)
            self.bar.refresh()  # stages are seconds apart: each is shown, not throttled away

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class Quiet:
    """The progress of a library call nobody watches: every method does nothing."""

    shown = False

    def stage(self, text: str) -> None:
        pass

    def advance(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


QUIET = Quiet()
