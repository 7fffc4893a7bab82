"""The flat figures' layout: ``viz.plots.tight_layout`` lays a figure out as matplotlib's
``Figure.tight_layout`` does, without the placeholder engine that makes ``savefig`` draw twice."""

from __future__ import annotations

import io

import numpy as np

from armlaws.sim.trajectory import Trajectory
from armlaws.viz import plots


def _trajectory():
    t = np.linspace(0.0, 2.0, 401)
    q = np.sin(t[:, None] * [1.0, 2.0, 3.0])
    return Trajectory(["waist", "shoulder", "elbow"], t, np.ones_like(q), q, np.cos(t[:, None] * [1.0, 2.0, 3.0]),
                      2.0 * q, q)


def _png_and_draws(fig):
    """The PNG ``save_figure`` would write, and how many times saving it drew the figure."""
    draws = []
    draw = fig.draw
    fig.draw = lambda renderer: (draws.append(renderer), draw(renderer))[1]
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plots.pyplot().close(fig)
    return buffer.getvalue(), len(draws)


def test_the_response_figure_is_laid_out_as_tight_layout_does_and_saved_in_one_draw(monkeypatch):
    ours, our_draws = _png_and_draws(plots.response_figure(_trajectory(), "a step"))
    monkeypatch.setattr(plots, "tight_layout", lambda fig, **kwargs: fig.tight_layout(**kwargs))
    matplotlibs, their_draws = _png_and_draws(plots.response_figure(_trajectory(), "a step"))
    assert ours == matplotlibs  # the same layout, to the byte
    assert (our_draws, their_draws) == (1, 2)  # Figure.tight_layout's placeholder engine: one draw more


def test_a_rect_is_passed_on_and_leaves_no_engine():
    plt = plots.pyplot()
    fig, ax = plt.subplots()
    ax.plot([0.0, 1.0], [0.0, 1.0])
    plots.tight_layout(fig, rect=(0.0, 0.2, 1.0, 1.0))
    assert fig.get_layout_engine() is None
    assert fig.subplotpars.bottom > 0.2  # the axes start above the rectangle's lower edge
    plt.close(fig)
