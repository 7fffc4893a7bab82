"""The ``armlaws`` command line (``armlaws.lab.cli:main``)."""

from armlaws.lab.cli.core import build_parser, main

__all__ = ["build_parser", "main"]
