"""Registers the commands beyond ``simulate`` with the CLI (one import per command module)."""
import viz.cmd_constraints  # noqa: F401  (simulate --config EXP.toml, --solver, --effort-scale, perturbations)
import viz.cmd_reproduce  # noqa: F401  (armlaws reproduce)
import viz.cmd_robots  # noqa: F401  (armlaws robots; states how --robot was resolved)
import viz.cmd_robustness  # noqa: F401  (armlaws robustness)
import viz.cmd_sweep  # noqa: F401  (armlaws sweep)
import viz.cmd_task  # noqa: F401  (simulate --reference line|circle|waypoints, --config, --feedforward, --preview)
import viz.cmd_view  # noqa: F401  (armlaws view; --meshcat and --html of simulate)
