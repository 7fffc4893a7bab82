"""``armlaws reproduce --out DIR``: the paper's Table III and Figures 2-5, beside the paper."""

from __future__ import annotations

from pathlib import Path

from armlaws.lab.cli import core as cli


def cmd_reproduce(args) -> int:
    from armlaws.lab.studies.reproduce import reproduce

    summary = reproduce(Path(args.out))
    print(f"wrote {args.out}/: table3.md, table3.csv, fig2-5.png, studies, summary.md "
          f"({summary['wall_time_s']:.1f} s)")
    print((Path(args.out) / "table3.md").read_text())
    return 0


def extend(subparsers, parsers) -> None:
    p = subparsers.add_parser("reproduce", help="reproduce the paper's Table III and Figures 2-5")
    p.add_argument("--out", default="results", help="output folder (default ./results)")
    p.set_defaults(func=cmd_reproduce)


cli.PARSER_EXTENSIONS.append(extend)
