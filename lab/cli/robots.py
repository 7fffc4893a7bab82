"""``armlaws robots``: the arms ``--robot`` can name, and what loading each locks."""

from __future__ import annotations


def cmd_robots(args) -> int:
    from armlaws.sim.model.resolve import available, resolve

    if args.name:
        for line in resolve(args.name).notes():
            print(line)
        return 0
    rows = available(include_failures=args.all)
    width = max(len(r["name"]) for r in rows)
    print(f"{'name':<{width}}  {'short forms':<12} {'joints':>6}  locked automatically")
    for r in rows:
        aliases = ", ".join(r["aliases"])
        if r["error"]:
            print(f"{r['name']:<{width}}  {aliases:<12} {'-':>6}  cannot load: {r['error']}")
            continue
        reasons = {}
        for joint, why in r["locked"].items():
            reasons.setdefault(why, []).append(joint)
        locked = "; ".join(f"{len(js)} {why}" if len(js) > 2 else f"{', '.join(js)} ({why})"
                           for why, js in reasons.items()) or "-"
        print(f"{r['name']:<{width}}  {aliases:<12} {r['nv']:>6}  {locked}")
    if not args.all:
        print("(descriptions that cannot be loaded as an arm are hidden; --all shows why)")
    print("use: armlaws simulate --robot NAME; a branching robot takes NAME@TIP_LINK")
    return 0


def extend(subparsers, parsers) -> None:
    p = subparsers.add_parser("robots", help="list the arms --robot can name (example-robot-data "
                                             "and the bundled ED7220C)")
    p.add_argument("name", nargs="?", default=None,
                   help="show what loading this robot keeps and locks")
    p.add_argument("--all", action="store_true",
                   help="also list the descriptions that cannot be loaded, with the reason")
    p.set_defaults(func=cmd_robots)
    simulate = parsers.get("simulate")
    if simulate is not None:
        _state_the_robot(simulate)


def _state_the_robot(parser) -> None:
    """Print how --robot was resolved (locks, default limits) before a run starts."""
    run = parser.get_default("func")

    def func(args):
        if getattr(args, "robot", None) is not None:
            from armlaws.sim.model.resolve import resolve

            for line in resolve(args.robot, lock=args.lock).notes():
                print(line)
        return run(args)

    parser.set_defaults(func=func)


def _state_the_config_robot(args, result) -> None:
    """After a run whose robot came from an experiment file (--config), say how it resolved."""
    exp = getattr(result, "experiment", None)
    if getattr(args, "robot", None) is None and exp is not None and exp.robot is not None:
        from armlaws.sim.model.resolve import resolve

        for line in resolve(exp.robot, lock=exp.locked).notes():
            print(line)


def register() -> None:
    from armlaws.lab.cli import core as cli

    if extend not in cli.PARSER_EXTENSIONS:
        cli.PARSER_EXTENSIONS.append(extend)
    if _state_the_config_robot not in cli.SIMULATE_HOOKS:
        cli.SIMULATE_HOOKS.append(_state_the_config_robot)


register()
