"""The ``armlaws`` commands by name: one table (``COMMANDS``) for the parser and ``armlaws --help``.

Each entry names the module of a command, which has ``add_arguments(parser)`` and
``run(args) -> int`` (exit status). The help line is here, so ``armlaws --help`` lists the
commands without importing any of them. Adding a command is one module in ``lab/cli/`` and
one line below.
"""

from __future__ import annotations

from armlaws.core.registry import Registry

COMMANDS = Registry("command")
COMMANDS.add("simulate", "armlaws.lab.cli.simulate",
             help="simulate one closed loop and write its log, metrics and plot")
COMMANDS.add("reproduce", "armlaws.lab.cli.reproduce", help="reproduce the paper's Table III and Figures 2-5")
COMMANDS.add("robustness", "armlaws.lab.cli.robustness",
             help="every law under payload, mass error, friction, a torque pulse, encoder noise and "
                  "tight effort limits")
COMMANDS.add("sweep", "armlaws.lab.cli.sweep",
             help="run a parameter sweep from a TOML spec (process pool or Dask), table + plots")
COMMANDS.add("robots", "armlaws.lab.cli.robots",
             help="list the arms --robot can name (example-robot-data and the bundled ED7220C)")
COMMANDS.add("view", "armlaws.lab.cli.view", help="show a robot model at a configuration (meshcat)")
