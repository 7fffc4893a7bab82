"""A meshcat page inside a notebook cell, offline.

``inline(page)`` wraps a self-contained page (``armlaws.viz.html_export.view_html`` or
``replay_html``: meshcat's viewer script and the scene inline, nothing fetched) for a notebook:
Jupyter draws it through its ``_repr_html_``, an ``<iframe srcdoc=...>``, so the arm shows in
the cell and the page's script runs apart from the notebook's own (Jupyter, a hosted service,
or the docs site's rendering of the notebook). No IPython import is needed.
"""

from __future__ import annotations

import html as _html

from armlaws.core.errors import ConfigError


class Inline:
    """A page shown in a notebook cell (``inline``)."""

    def __init__(self, page: str, height: int):
        self.page = page
        self.height = height

    def _repr_html_(self) -> str:
        return (f'<iframe srcdoc="{_html.escape(self.page, quote=True)}" style="width: 100%; '
                f'height: {self.height}px; border: none"></iframe>')

    def __repr__(self) -> str:
        return f"<armlaws page, {len(self.page):,} characters, shown inline in a notebook>"


def inline(page: str, height: int = 420) -> Inline:
    """The HTML page ``page`` for a notebook cell, ``height`` [px] tall (display it, or end a
    cell with it)."""
    if not isinstance(page, str) or not page.lstrip().startswith("<"):
        raise ConfigError("page must be the text of an HTML page (view_html or replay_html)")
    if isinstance(height, bool) or not isinstance(height, int) or not 50 <= height <= 4000:
        raise ConfigError(f"height={height!r} must be a whole number of pixels from 50 to 4000 [px]")
    return Inline(page, height)
