"""Output folders and files: checked before a run starts, and the files of a finished run.

``prepare_folder`` and ``prepare_file`` run before any simulation time is spent: a path that
exists as a file, lies under a file, cannot be created or written (a read-only file system,
``/proc``, ``/dev/null``) or whose name is too long is refused in one line (``OutputError``,
exit status 2). Symbolic links are resolved once (``resolve_output``) and the place they lead
to is checked like any other path and returned: the command writes there (a link to nothing
or a loop of links is refused). Every file is then written atomically (``armlaws.core.io.atomic``), so a full
disk or a kill never leaves a truncated file under its final name, and the files already
complete stay.

One run per folder (``claim_folder``): a command that writes a folder (``simulate``, ``run``,
``identify``, ``sweep``, ``reproduce``, ``robustness``) records the files it wrote in
``OUT/armlaws-outputs.json`` (``MANIFEST``: the command line, the package version, the exit
status and the files). A folder that holds another run's files (those the manifest lists, or, in
a folder written before manifests, the names armlaws writes: ``KNOWN``) is refused in one line
unless ``--overwrite`` (the earlier run's files that this run does not rewrite are removed when it
ends; a user's other files in the folder are never touched) or, for a sweep, ``--resume``. So a
``simulate`` after a twin ``run`` cannot leave the old ``timing.json`` and ``twin.log`` beside
its new ``metrics.json``.
"""

from __future__ import annotations

import errno
import fnmatch
import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from armlaws.core.errors import OutputError
from armlaws.core.io import strict_json
from armlaws.core.io.atomic import make_folder, write_text
from armlaws.core.io.input_file import NAME_MAX, PATH_MAX
from armlaws.sim.references.registry import task_references
from armlaws.viz.plots import save_response


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ENAMETOOLONG:
        return "the name is too long"
    return exc.strerror or type(exc).__name__


def _shown(text: str) -> str:
    return f"{text[:80]}{'...' if len(text) > 80 else ''}"


def resolve_output(path, option: str) -> Path:
    """``path`` with its symbolic links resolved, once: the outputs are checked and written
    where they land. OutputError for a name the file system refuses (before asking it), and
    for a link to nothing or a loop of links at the end of the path (the path itself would
    report "does not exist" then fail when written)."""
    text = str(path)
    if "\x00" in text:
        raise OutputError(f"{option} {_shown(text)!r}: has a NUL character in its name")
    encoded = os.fsencode(text)
    if len(encoded) >= PATH_MAX or any(len(part) > NAME_MAX for part in encoded.split(b"/")):
        raise OutputError(f"{option} {_shown(text)}: the name is too long")
    if os.path.islink(text):
        try:
            target = os.path.realpath(text, strict=True)
        except OSError as exc:
            why = "a loop of symbolic links" if exc.errno == errno.ELOOP else \
                f"a symbolic link to {os.readlink(text)!r}, which does not exist"
            raise OutputError(f"{option} {_shown(text)}: is {why}") from None
        return Path(target)
    resolved = os.path.realpath(text)  # links along the way; the end may not exist yet
    return Path(text) if resolved == os.path.abspath(text) else Path(resolved)  # no link: as given


def prepare_folder(path, option: str = "--out") -> Path:
    """Check that the output folder ``path`` can be created and written; returns it, symbolic
    links resolved (``resolve_output``): write there."""
    text = str(path)
    if not text.strip():
        raise OutputError(f"{option} is empty; expected a folder")
    try:
        return _prepare_folder(resolve_output(path, option), text, option)
    except OSError as exc:  # stat() itself fails on a name too long, a loop of links, ...
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"{option} {_shown(text)}: {_reason(exc)}") from None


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
    path = resolve_output(path, option)
    if path.is_dir():
        raise OutputError(f"{option} {text}: is a folder; expected a file name")
    if path.exists() and not path.is_file():
        raise OutputError(f"{option} {text}: exists and is not a regular file")
    prepare_folder(path.parent, option=f"{option}'s folder")
    return path


def write_run(result, out, title: str = "") -> list:
    """Write a result's log, metrics and plot into the folder ``out``; returns the files."""
    out = Path(out)
    make_folder(out)
    files = [result.trajectory.to_csv(out / "trajectory.csv"),
             write_text(out / "metrics.json", strict_json.dumps(result.metrics, indent=2) + "\n")]
    if len(result.trajectory):
        # a task-space reference adds the tool-path panel (c)
        task = result.experiment.reference in task_references()
        files.append(save_response(result.trajectory, out / "response.png", title,
                                   tool_path=result.tool_path if task else None))
    return files


MANIFEST = "armlaws-outputs.json"  # the files of the run that wrote the folder
LOCKS = ("sweep.lock", "run.lock")  # armlaws.lab.folder_lock: removed when their command ends
# What armlaws writes into an output folder, for folders written before manifests: simulate's
# and run's files, identify's, a sweep's (its two folders are its own), reproduce's and robustness's.
KNOWN = ("trajectory.csv", "metrics.json", "response.png", "timing.json", "twin.log",
         "parameters.toml", "identification.json", "excitation.toml", "identification.md",
         "identification.png", "table.csv", "table.parquet", "points/*.json", "plots/*.png", "table3.md",
         "summary.md", "summary.json", "robustness.md", "robustness.csv")


def _signatures(folder: Path) -> dict:
    """relative name -> (inode, mtime [ns]) of every regular file under ``folder`` but the
    manifest, the locks and the temporary files of atomic writes: a file written anew changes one."""
    out = {}
    if not folder.is_dir():
        return out
    for root, dirs, names in os.walk(folder):
        dirs[:] = [d for d in dirs if not os.path.islink(os.path.join(root, d))]
        for name in names:
            if name in (MANIFEST, *LOCKS) or (name.startswith(".") and name.endswith(".tmp")):
                continue
            path = os.path.join(root, name)
            try:
                st = os.lstat(path)
            except OSError:
                continue
            out[os.path.relpath(path, folder)] = (st.st_ino, st.st_mtime_ns)
    return out


def _manifest(folder: Path) -> dict | None:
    try:
        data = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("files"), list) else None


def previous_files(folder: Path) -> tuple:
    """(the command that wrote ``folder``, or None if unknown; the relative names of its files
    still there): those ``MANIFEST`` lists and the ``KNOWN`` names present (a sweep's ``points``
    records and ``plots``' figures)."""
    folder = Path(folder)
    if not folder.is_dir():
        return None, []
    manifest = _manifest(folder)
    present = _signatures(folder)
    names = set()
    if manifest is not None:
        names |= {n for n in manifest["files"] if isinstance(n, str) and n in present}
    names |= {name for name in present if any(fnmatch.fnmatchcase(name, known) for known in KNOWN)}
    return (manifest or {}).get("command"), sorted(names)


def _package_version() -> str | None:
    try:
        return metadata.version("armlaws")
    except metadata.PackageNotFoundError:
        return None


@dataclass
class Claim:
    """An output folder a command writes (``claim_folder``): ``finish`` records its files."""

    path: Path
    command: str  # "simulate", "sweep", ...
    argv: list
    overwrite: bool = False
    resume: bool = False
    previous: list = field(default_factory=list)  # the earlier run's files (relative names)
    before: dict = field(default_factory=dict)  # _signatures when claimed
    cleared: bool = False

    def clear(self) -> list:
        """Remove the earlier run's files now (``--overwrite``; a sweep, whose records would
        otherwise be read as finished points); returns them. Empty folders they leave go too."""
        removed = []
        for name in self.previous:
            path = self.path / name
            try:
                path.unlink()
                removed.append(name)
            except FileNotFoundError:
                pass
            except OSError as exc:
                raise OutputError(f"--overwrite: cannot remove {path}: {exc.strerror or exc}") from None
        for name in sorted({os.path.dirname(n) for n in removed if os.path.dirname(n)}, reverse=True):
            try:
                (self.path / name).rmdir()  # only if empty: a user's file in it stays
            except OSError:
                pass
        self.previous, self.cleared = [], True
        return removed

    def finish(self, status) -> list:
        """After the command: if it wrote anything, remove the earlier run's files it did not
        rewrite (``--overwrite``) and write ``MANIFEST``; returns the files recorded. ``status``
        None (the command raised: a full disk, a diverged run, a stop) writes no manifest, so
        the command's own error stays its one line; its files are found by their ``KNOWN`` names."""
        written = sorted(name for name, sig in _signatures(self.path).items() if self.before.get(name) != sig)
        if not written and not self.cleared:
            return []  # refused or nothing written: the folder is as it was
        if self.overwrite:
            self.previous = [n for n in self.previous if n not in written]
            try:
                self.clear()
            except OutputError:
                if status is not None:
                    raise
        if status is None:
            return written
        files = sorted(set(written) | set(self.previous))  # --resume keeps the earlier records
        record = {"command": self.command, "argv": list(self.argv), "armlaws_version": _package_version(),
                  "exit_status": status, "files": files}
        write_text(self.path / MANIFEST, json.dumps(record, indent=1) + "\n")
        return files


def claim_folder(path, command: str, argv=(), overwrite: bool = False, resume=None,
                 option: str = "--out") -> Claim:
    """The output folder ``path`` of ``command``, checked (``prepare_folder``) and refused in one
    line (``OutputError``) when it holds another run's files, unless ``overwrite`` or ``resume``
    (None: the command has no ``--resume``)."""
    folder = prepare_folder(path, option)
    wrote, previous = previous_files(folder)
    if previous and resume and not overwrite and wrote not in (None, command):
        raise OutputError(f"--resume: {option} {path} holds the files of an earlier armlaws {wrote}, not of a "
                          f"{command}: pass --overwrite to replace them, or choose another {option}")
    if previous and not (overwrite or resume):
        shown = ", ".join(previous[:4]) + (f" and {len(previous) - 4} more" if len(previous) > 4 else "")
        who = f"an earlier armlaws {wrote}" if wrote else "an earlier run"
        resume_too = ", --resume to continue it" if resume is not None and wrote in (None, command) else ""
        raise OutputError(f"{option} {path} holds the files of {who} ({shown}): pass --overwrite to replace "
                          f"them (only those files are removed){resume_too}, or choose another {option}")
    return Claim(folder, command, list(argv), bool(overwrite), bool(resume), previous, _signatures(folder))
