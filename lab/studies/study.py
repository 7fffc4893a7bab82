"""What a study of ``armlaws reproduce`` is: a function of a ``Context`` that writes its files and
returns a ``Written`` (the files, its facts for ``summary.json``, its lines of ``summary.md``).

Studies are listed in ``armlaws.lab.studies.registry.STUDIES``; ``reproduce`` runs Table III,
the MPC readings and Figures 2-5, then every registered study in registry order, and composes
``summary.json`` and ``summary.md`` from what they return. A new study is one file with such a
function and one line in the registry (docs/extending.md, "A study").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from armlaws.core.progress import QUIET

LAW_TITLES = {"mpc": "MPC", "hinf": "H-infinity"}
CLAIMS = "The paper's qualitative claims"  # the summary.md section of the claims' checks


@dataclass(frozen=True)
class Context:
    """What a study is handed.

    Attributes
    ----------
    out : Path
        The folder to write into (it exists).
    step : callable
        ``step(law, **changes) -> Experiment``: Table III's step for ``law`` (1 rad on every
        joint, on the paper's plant, for as long as the law needs to settle), with
        ``Experiment`` fields changed.
    progress : armlaws.core.progress.Progress
        Where a long study says what it is doing (``stage(text)``); quiet by default.
    cache : dict
        What the runs of one ``reproduce`` share, only read: ``armlaws.lab.experiment.run``'s
        ``cache`` (the loaded robots, one design per law setting: an H-infinity design is a
        synthesis in a child process).
    """

    out: Path
    step: Callable
    progress: object = QUIET
    cache: dict = field(default_factory=dict)


@dataclass
class Written:
    """What a study wrote and found.

    Attributes
    ----------
    files : list of str
        The files it wrote, relative to ``Context.out``.
    facts : dict
        Keys merged into ``summary.json`` (JSON values).
    section : str
        The heading of ``summary.md`` its lines go under (studies sharing one share the section).
    lines : list of str
        Its lines of ``summary.md`` (Markdown).
    """

    files: list
    facts: dict = field(default_factory=dict)
    section: str = ""
    lines: list = field(default_factory=list)
