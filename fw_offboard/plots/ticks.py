"""matplotlib's default ticks, less the locations outside the view.

A default locator gives a location or two beyond each end of the view; matplotlib makes a
tick for each (five artists, with a grid line and a label) and only then leaves it undrawn.
Ticks are a good part of a figure's drawing time, so the figures drop those locations first:
the same ticks are drawn.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.ticker import AutoLocator


class InViewLocator(AutoLocator):
    """`~matplotlib.ticker.AutoLocator`'s locations within the axis's view interval."""

    def __call__(self) -> Any:
        """The locations (an array), as matplotlib calls a locator when drawing."""
        if self.axis is None:  # not on an axis: nothing to be in the view of
            return super().__call__()
        lo, hi = sorted(self.axis.get_view_interval())
        locs = np.asarray(self.tick_values(lo, hi))
        # wider than matplotlib's own in-view test (1e-10 of the span): drop nothing it draws
        slack = 1e-6 * (hi - lo)
        return locs[(locs >= lo - slack) & (locs <= hi + slack)]


def ticks_in_view(fig: Any) -> None:
    """Give every axis of `fig` on the default locator an `InViewLocator` (shared axes share
    their locator: it is replaced once).

    Parameters
    ----------
    fig
        A matplotlib figure, before it is drawn.
    """
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if type(axis.get_major_locator()) is AutoLocator:
                axis.set_major_locator(InViewLocator())
