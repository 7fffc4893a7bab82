"""Registers the commands beyond ``simulate`` with the CLI (one import per command module)."""
import armlaws.lab.cli.constraints  # noqa: F401  (simulate --config EXP.toml, --solver, --effort-scale, perturbations)
import armlaws.lab.cli.reproduce  # noqa: F401  (armlaws reproduce)
import armlaws.lab.cli.robots  # noqa: F401  (armlaws robots; states how --robot was resolved)
import armlaws.lab.cli.robustness  # noqa: F401  (armlaws robustness)
import armlaws.lab.cli.sweep  # noqa: F401  (armlaws sweep)
import armlaws.lab.cli.task  # noqa: F401  (simulate --reference line|circle|waypoints, --config, --feedforward, --preview)
import armlaws.lab.cli.view  # noqa: F401  (armlaws view; --meshcat and --html of simulate)
