"""A meshcat page shown in a notebook cell: an iframe holding the whole page, escaped."""

from __future__ import annotations

import html

import numpy as np
import pytest

from armlaws.core.errors import ConfigError
from armlaws.viz.html_export import view_html
from armlaws.viz.notebook import inline


def test_the_cell_holds_the_whole_page_escaped(ed7220c):
    page = view_html(ed7220c, np.zeros(4), caption='a "quoted" <caption>')
    shown = inline(page, height=300)._repr_html_()
    assert shown.startswith('<iframe srcdoc="') and shown.endswith("</iframe>")
    assert "height: 300px" in shown
    source = shown[len('<iframe srcdoc="'):shown.index('" style=')]
    assert '"' not in source and "<" not in source  # nothing of the page leaks into the notebook's
    assert html.unescape(source) == page


@pytest.mark.parametrize("page, height, match", [
    ("not a page", 400, r"page must be the text of an HTML page"),
    (None, 400, r"page must be the text of an HTML page"),
    ("<html></html>", 10, r"height=10 must be a whole number of pixels from 50 to 4000 \[px\]"),
    ("<html></html>", 400.0, r"height=400.0 must be a whole number of pixels"),
])
def test_bad_input_is_one_config_error(page, height, match):
    with pytest.raises(ConfigError, match=match):
        inline(page, height)
