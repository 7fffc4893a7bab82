"""The files of a finished run: ``trajectory.csv``, ``metrics.json`` and ``response.png``."""

from __future__ import annotations

import json
from pathlib import Path

from armlaws.sim.io.atomic import write_text
from armlaws.sim.references.registry import task_references
from armlaws.viz.plots import save_response


def write_run(result, out, title: str = "") -> list:
    """Write a result's log, metrics and plot into the folder ``out``; returns the files."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [result.trajectory.to_csv(out / "trajectory.csv"),
             write_text(out / "metrics.json", json.dumps(result.metrics, indent=2) + "\n")]
    if len(result.trajectory):
        # a task-space reference adds the tool-path panel (c)
        task = result.experiment.reference in task_references()
        files.append(save_response(result.trajectory, out / "response.png", title,
                                   tool_path=result.tool_path if task else None))
    return files
