"""Output folders and files: checked before a run starts, and the files of a finished run.

``prepare_folder`` and ``prepare_file`` run before any simulation time is spent: a path that
exists as a file, lies under a file, cannot be created or written (a read-only file system,
``/proc``, ``/dev/null``) or whose name is too long is refused in one line (``OutputError``,
exit status 2). Every file is then written atomically (``armlaws.core.io.atomic``), so a full
disk or a kill never leaves a truncated file under its final name, and the files already
complete stay.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from pathlib import Path

from armlaws.core.errors import OutputError
from armlaws.core.io import strict_json
from armlaws.core.io.atomic import write_text
from armlaws.sim.references.registry import task_references
from armlaws.viz.plots import save_response


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ENAMETOOLONG:
        return "the name is too long"
    return exc.strerror or type(exc).__name__


def prepare_folder(path, option: str = "--out") -> Path:
    """Create the output folder ``path`` if needed and check that files can be written in it."""
    text = str(path)
    if not text.strip():
        raise OutputError(f"{option} is empty; expected a folder")
    try:
        return _prepare_folder(Path(path), text, option)
    except OSError as exc:  # stat() itself fails on a name too long, a loop of links, ...
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"{option} {text[:80]}{'...' if len(text) > 80 else ''}: {_reason(exc)}") from None


def _prepare_folder(path: Path, text: str, option: str) -> Path:
    """Check, creating nothing: a refused run leaves no trace (the folder is made when written)."""
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {text}: exists and is not a folder")
    existing = path if path.exists() else next((p for p in path.parents if p.exists()), Path("."))
    if not existing.is_dir():
        raise OutputError(f"{option} {text}: {existing} is a file, not a folder")
    try:
        # a probe file where the first missing folder would be made (or in the folder itself)
        with tempfile.TemporaryFile(dir=existing):
            pass
        if existing != path:  # the folders to create: a name too long, /proc, ...
            probe = tempfile.mkdtemp(dir=existing)
            try:
                (Path(probe) / path.relative_to(existing)).mkdir(parents=True)
            finally:
                shutil.rmtree(probe, ignore_errors=True)
    except OSError as exc:
        raise OutputError(f"{option} {text}: cannot write there: {_reason(exc)}") from None
    return path


def prepare_file(path, option: str = "--html") -> Path:
    """Check that the file ``path`` can be written (its folder is created if needed)."""
    text = str(path)
    if not text.strip():
        raise OutputError(f"{option} is empty; expected a file name")
    path = Path(path)
    if len(path.name.encode()) > os.pathconf("/", "PC_NAME_MAX"):
        raise OutputError(f"{option} {text[:80]}...: the name is too long")
    if path.is_dir():
        raise OutputError(f"{option} {text}: is a folder; expected a file name")
    if path.exists() and not path.is_file():
        raise OutputError(f"{option} {text}: exists and is not a regular file")
    prepare_folder(path.parent if str(path.parent) else ".", option=f"{option}'s folder")
    return path



def write_run(result, out, title: str = "") -> list:
    """Write a result's log, metrics and plot into the folder ``out``; returns the files."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [result.trajectory.to_csv(out / "trajectory.csv"),
             write_text(out / "metrics.json", strict_json.dumps(result.metrics, indent=2) + "\n")]
    if len(result.trajectory):
        # a task-space reference adds the tool-path panel (c)
        task = result.experiment.reference in task_references()
        files.append(save_response(result.trajectory, out / "response.png", title,
                                   tool_path=result.tool_path if task else None))
    return files
