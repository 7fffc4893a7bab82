"""The ``armlaws`` command line (``armlaws.lab.cli:main``); ``python -m armlaws.lab.cli`` too."""

import sys

from armlaws.core import stops

try:
    with stops.held():  # a Ctrl-C inside an import's module-lock callback would be ignored and lost
        from armlaws.lab.cli.app import build_parser, main
except KeyboardInterrupt:  # Ctrl-C while the command's modules load: nothing was read or written yet
    print("armlaws: interrupted while starting; nothing was read or written", file=sys.stderr)
    raise SystemExit(130) from None

__all__ = ["build_parser", "main"]
