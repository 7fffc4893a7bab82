"""The ``armlaws`` commands by name: one table (``CLI_COMMANDS``) for the parser and ``armlaws --help``.

Each entry names the module of a command, which has ``add_arguments(parser)`` and
``run(args) -> int`` (exit status). The help line is here, so ``armlaws --help`` lists the
commands without importing any of them. Adding a command is one module in ``lab/cli/`` and
one line below.
"""

from __future__ import annotations

from armlaws.core.registry import Registry

CLI_COMMANDS = Registry("command")
CLI_COMMANDS.add("simulate", "armlaws.lab.cli.simulate",
             help="simulate one closed loop and write its log, metrics and plot")
CLI_COMMANDS.add("reproduce", "armlaws.lab.cli.reproduce", help="reproduce the paper's Table III and Figures 2-5")
CLI_COMMANDS.add("compare", "armlaws.lab.cli.compare",
             help="print the step figures of several runs (their RUN_DIRs) side by side")
CLI_COMMANDS.add("robustness", "armlaws.lab.cli.robustness",
             help="every law under payload, mass error, friction, a torque pulse, encoder noise and "
                  "tight effort limits")
CLI_COMMANDS.add("sweep", "armlaws.lab.cli.sweep",
             help="run a parameter sweep from a TOML spec (process pool or Dask), table + plots")
CLI_COMMANDS.add("identify", "armlaws.lab.cli.identify",
             help="identify the arm's dynamic, friction and armature parameters from a run's log")
CLI_COMMANDS.add("robots", "armlaws.lab.cli.robots",
             help="list the arms --robot can name (example-robot-data and the bundled ED7220C)")
CLI_COMMANDS.add("view", "armlaws.lab.cli.view", help="show a robot model at a configuration (meshcat)")
CLI_COMMANDS.add("run", "armlaws.lab.cli.run",
             help="run a law on a device in wall-clock time: a twin, a serial bridge or an ED-MK4")
CLI_COMMANDS.add("twin", "armlaws.lab.cli.twin", help="start a software arm on a pseudo-terminal and print its port")
