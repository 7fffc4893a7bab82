"""``armlaws robots``: the arms ``--robot`` can name, and what loading each locks."""

from __future__ import annotations

from armlaws.core import stops
from armlaws.sim.model.resolve import available, locate, resolve, split_spec


def run(args) -> int:
    if args.name:
        for line in resolve(args.name).notes():
            print(line)
        entry = locate(split_spec(args.name)[0])
        if entry is not None and entry.description:
            print(entry.description)
        return 0
    with stops.stage("loading the robots to list them"):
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
        if r["description"]:  # a bundled robot's help line
            print(f"{'':<{width}}  {r['description']}")
    if not args.all:
        print("(descriptions that cannot be loaded as an arm are hidden; --all shows why)")
    print("use: armlaws simulate --robot NAME; a branching robot takes NAME@TIP_LINK")
    return 0


def add_arguments(p) -> None:
    p.add_argument("name", nargs="?", default=None, help="show what loading this robot keeps and locks")
    p.add_argument("--all", action="store_true",
                   help="also list the descriptions that cannot be loaded, with the reason")
