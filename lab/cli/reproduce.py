"""``armlaws reproduce --out DIR``: the paper's Table III and Figures 2-5, beside the paper."""

from __future__ import annotations

from pathlib import Path

from armlaws.core import stops
from armlaws.core.progress import Progress
from armlaws.lab.cli import options
from armlaws.lab.outputs import prepare_folder
from armlaws.lab.studies.reproduce import reproduce, stage_count


def run(args) -> int:
    out = prepare_folder(args.out)
    with stops.stage(f"reproducing the paper into {out} (the files already written stay)"), \
            Progress(stage_count(), "reproduce") as progress:  # a bar on a terminal only
        summary = reproduce(out, progress)
    print(f"wrote {args.out}/: {', '.join(summary['files'])} ({summary['wall_time_s']:.1f} s)")
    print((Path(args.out) / "table3.md").read_text())
    return 0


def add_arguments(p) -> None:
    options.add_out(p, "results")
