"""The ``armlaws`` command line: parse, call the packages, write files.

Every ``ArmlawsError`` (bad input, a refused design, a diverged run) becomes one line on
stderr and its exit status (2 for bad input, refused designs and diverged runs); a diverged
run still writes what it logged. Usage errors are one line too. Only the command being run
is imported: ``armlaws --help`` reads the command registry alone.

Before the command runs, every environment variable armlaws reads is checked
(``armlaws.core.environment``). SIGTERM, SIGHUP and Ctrl-C stop any command at any stage with one
line saying where (``armlaws.lab.cli.stops``) and exit status 128 + the signal. numpy's
floating-point warnings (overflow, invalid value) are not printed: a run that produces them
diverges, and its one line says when and why.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from armlaws.core import exits, stops
from armlaws.core.errors import ArmlawsError, did_you_mean
from armlaws.lab import numeric_warnings
from armlaws.lab.cli.commands import CLI_COMMANDS

EXIT_BAD_INPUT = exits.BAD_INPUT
EXIT_INTERRUPTED = exits.INTERRUPTED  # SIGTERM and SIGHUP: armlaws.core.stops.exit_status


class OneLineErrors(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (and exit status 2), like ours."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}{self._close_flag(message)}\n")

    def _close_flag(self, message: str) -> str:
        """" (did you mean '--np'?)" for a misspelled option of an unrecognized-arguments error."""
        if not message.startswith("unrecognized arguments: "):
            return ""
        typed = next((t.split("=", 1)[0] for t in message.split()[2:] if t.startswith("--")), None)
        parsers = [self, *(p for a in self._actions if isinstance(a, argparse._SubParsersAction)
                           for p in a.choices.values())]
        flags = {f for p in parsers for f in p._option_string_actions if f.startswith("--")}
        flags |= {f for p in parsers for f in p.get_default("flag_hints") or ()}  # plug-ins not imported
        return did_you_mean(typed, sorted(flags)) if typed else ""


def build_parser(only: str | None = None, argv=None) -> argparse.ArgumentParser:
    """The parser of every command (``only``: just that command's options are added; the
    others are listed by name and help). A command's plug-in options (its module's
    ``add_plugin_arguments(p, argv)``) are those ``argv`` names (all when ``argv`` is None):
    a plug-in is imported only when named."""
    # No abbreviations: ``options.given`` matches option strings exactly.
    parser = OneLineErrors(prog="armlaws", description="Control laws on articulated arms", allow_abbrev=False)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineErrors)
    for entry in CLI_COMMANDS.entries():
        p = sub.add_parser(entry.name, help=entry.help, description=entry.help, allow_abbrev=False)
        if only is None or only == entry.name:
            module = CLI_COMMANDS.load(entry.name)
            module.add_arguments(p)
            if hasattr(module, "add_plugin_arguments"):
                module.add_plugin_arguments(p, argv)
            p.set_defaults(run=module.run, parser=p, module=module)
    return parser


def _report_plugins(module, argv) -> None:
    """One line per plug-in that could not be loaded, for the registries a command reads; not for
    the law the command line names (``module.law_named``): the command refuses it in its one line."""
    named = getattr(module, "law_named", lambda a: None)(argv)
    for registry in getattr(module, "REGISTRIES", ()):
        for name, message in registry.broken.items():
            if name != named:
                print(f"armlaws: warning: {message}", file=sys.stderr)


def _claim(args, command: str):
    """The output folder of a command that writes one (it has ``--overwrite``:
    ``options.add_out``), refused before the command runs when it holds another run's files
    (``armlaws.lab.outputs.claim_folder``); None for the others, and for a run that writes nothing
    (its module's ``writes_out(args)`` is false, e.g. ``run --dry-run``)."""
    if getattr(args, "overwrite", None) is None or not getattr(args.module, "writes_out", lambda a: True)(args):
        return None
    # loaded by name, as the commands' modules (which load it too): `armlaws --help` stays light
    outputs = importlib.import_module("armlaws.lab.outputs")
    claim = outputs.claim_folder(args.out, command, args.argv, args.overwrite, getattr(args, "resume", None))
    args.claim = claim
    return claim


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = argv[0] if argv and argv[0] in CLI_COMMANDS else ""
    who = f"armlaws {command}" if command else "armlaws"
    args = None
    try:
        # From the first line: a signal while the command's modules load is a stop like any other.
        with stops.on_signals(), warnings.catch_warnings():
            with stops.stage("starting (nothing read or written yet)"):
                # held while the command's modules load: a KeyboardInterrupt or Stopped raised inside
                # an import's module-lock callback is printed as "Exception ignored" and lost (the run
                # then completed with 0); it is acted on once they are loaded
                with stops.held():
                    parser = build_parser(only=command, argv=argv)
                    if command:
                        _report_plugins(CLI_COMMANDS.load(command), argv)
                args = parser.parse_args(argv)  # usage errors and --help exit here (SystemExit)
            args.argv = argv
            numeric_warnings.quiet()  # a diverging run says so in one line
            # Every ARMLAWS_* variable, before a command writes or starts anything. Their typed fields
            # need numpy, which `armlaws --help` must not load: the module is loaded by name once a
            # command runs, as the registries load their entries.
            with stops.held():
                environment = importlib.import_module("armlaws.core.environment")
            environment.check()
            claim = _claim(args, command)
            status = None
            try:
                status = args.run(args)
            finally:
                if claim is not None:  # the run's files recorded, the earlier run's left over removed
                    claim.finish(status)
            return status
    except ArmlawsError as exc:
        # a settings check's ``kp=-5.0 ...`` as the option typed, ``--kp -5: ...`` (loaded by name: see above)
        text = str(exc) if args is None else importlib.import_module("armlaws.lab.cli.options").name_the_flag(
            args, str(exc))
        print(f"{who}: error: {text}", file=sys.stderr)
        return getattr(exc, "exit_status", EXIT_BAD_INPUT)
    except stops.Stopped as exc:
        print(f"{who}: stopped by {exc}{stops.where(exc)}; the files already complete are kept", file=sys.stderr)
        return stops.exit_status(exc)
    except KeyboardInterrupt as exc:
        print(f"{who}: interrupted{stops.where(exc)}; the files already complete are kept", file=sys.stderr)
        return EXIT_INTERRUPTED
