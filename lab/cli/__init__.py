"""The ``armlaws`` command line (``armlaws.lab.cli:main``); ``python -m armlaws.lab.cli`` too."""

from armlaws.lab.cli.app import build_parser, main

__all__ = ["build_parser", "main"]
