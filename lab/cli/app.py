"""The ``armlaws`` command line: parse, call the packages, write files.

Every ``ArmlawsError`` (bad input, a refused design, a diverged run) becomes one line on
stderr and its exit status (2 for bad input, refused designs and diverged runs); a diverged
run still writes what it logged. Usage errors are one line too. Only the command being run
is imported: ``armlaws --help`` reads the command registry alone.
"""

from __future__ import annotations

import argparse
import sys

from armlaws.core import stepper_choice
from armlaws.core.errors import ArmlawsError
from armlaws.lab.cli.commands import COMMANDS

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class OneLineErrors(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (and exit status 2), like ours."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command (``only``: just that command's options are added; the
    others are listed by name and help)."""
    # No abbreviations: ``options.given`` matches option strings exactly.
    parser = OneLineErrors(prog="armlaws", description="Control laws on articulated arms", allow_abbrev=False)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineErrors)
    for entry in COMMANDS.entries():
        p = sub.add_parser(entry.name, help=entry.help, description=entry.help, allow_abbrev=False)
        if only is None or only == entry.name:
            module = COMMANDS.load(entry.name)
            module.add_arguments(p)
            p.set_defaults(run=module.run, parser=p, module=module)
    return parser


def _report_plugins(module) -> None:
    """One line per plug-in that could not be loaded, for the registries a command reads."""
    for registry in getattr(module, "REGISTRIES", ()):
        for message in registry.broken.values():
            print(f"armlaws: warning: {message}", file=sys.stderr)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = argv[0] if argv and argv[0] in COMMANDS else ""
    parser = build_parser(only=command)
    if command:
        _report_plugins(COMMANDS.load(command))
    args = parser.parse_args(argv)
    args.argv = argv
    try:
        stepper_choice.choice()  # ARMLAWS_COMPILED_STEP, before a command writes or starts anything
        return args.run(args)
    except ArmlawsError as exc:
        print(f"armlaws {args.command}: error: {exc}", file=sys.stderr)
        return getattr(exc, "exit_status", EXIT_BAD_INPUT)
    except KeyboardInterrupt:
        print(f"armlaws {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
