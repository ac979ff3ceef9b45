"""Drawing helpers the figures share: the figure itself, the phase strip, the air/ground
shading with its legend, the lift-off and touchdown marks, and the atomic save."""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fw_offboard.records import Phase

AIR_COLOUR = "#ffd6d6"
GROUND_COLOUR = "#cfe2ff"
LIFTOFF_COLOUR = "#2a9d38"
TOUCHDOWN_COLOUR = "#c0392b"


#: Resolution of the figures (dots per inch), used from the start so that saving does not
#: lay the figure out again at another resolution.
DPI = 110


def load_matplotlib() -> None:
    """Import what the figures use (the figure and the Agg canvas; not pyplot)."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401


def figure(width_in: float, height_in: float) -> Any:
    """A figure on its own Agg canvas: no pyplot (cheaper to import, no global state, no
    display needed), closed by being dropped.

    Parameters
    ----------
    width_in, height_in
        The figure's size in inches.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def can_fork() -> bool:
    """Whether figures may be drawn in processes forked from this one now: on Linux, with
    more than one CPU, and no other thread (whose locks a child would inherit held)."""
    return (
        sys.platform.startswith("linux")
        and len(os.sched_getaffinity(0)) > 1
        and threading.active_count() == 1
    )


def times_s(cols: dict[str, np.ndarray]) -> np.ndarray:
    """Seconds since the first sample."""
    ts = cols["timestamp"]
    return (ts - ts[0]) * 1e-6 if len(ts) else ts


def spans(t: np.ndarray, flag: np.ndarray) -> Iterator[tuple[float, float, float]]:
    """(start, end, value) runs of a piecewise-constant signal; a run ends where the next
    begins (the last at the last sample)."""
    if not len(t):
        return
    flag = np.asarray(flag)
    # NaN != NaN, as in a sample-by-sample comparison: each NaN sample is a run of its own
    starts = [0, *(np.nonzero(flag[1:] != flag[:-1])[0] + 1).tolist()]
    ends = [*starts[1:], len(t) - 1]
    for a, b in zip(starts, ends, strict=True):
        yield float(t[a]), float(t[b]), float(flag[a])


def has(cols: dict[str, np.ndarray], key: str) -> bool:
    """The column exists and holds at least one number."""
    v = cols.get(key)
    return v is not None and len(v) > 0 and not np.all(np.isnan(v))


@dataclass(frozen=True, slots=True)
class Contacts:
    """Indices of the first lift-off and of the landing touchdown (None: none)."""

    liftoff: int | None
    touchdown: int | None


def contacts(cols: dict[str, np.ndarray]) -> Contacts:
    """The first ground-to-air sample, and the first air-to-ground sample after the approach
    began (after the last lift-off when there is no phase column)."""
    if not has(cols, "on_ground") or len(cols["on_ground"]) < 2:
        return Contacts(None, None)
    g = np.nan_to_num(cols["on_ground"]) > 0.5
    up = np.nonzero(g[:-1] & ~g[1:])[0] + 1
    down = np.nonzero(~g[:-1] & g[1:])[0] + 1
    liftoff = int(up[0]) if len(up) else None
    td = None
    if has(cols, "phase"):
        approach = np.nonzero(cols["phase"] == int(Phase.APPROACH))[0]
        if len(approach):
            later = down[down >= approach[0]]
            td = int(later[0]) if len(later) else None
    elif len(down):
        later = down[down > up[-1]] if len(up) else down
        td = int(later[0]) if len(later) else None
    return Contacts(liftoff, td)


def phase_colour(p: int) -> Any:
    """A stable colour per phase number (tab20)."""
    import matplotlib

    return matplotlib.colormaps["tab20"](int(p) % 20)


def phase_name(p: float) -> str:
    """The phase's name in lower case (its number if the Phase enum has no such member)."""
    try:
        return Phase(int(p)).name.lower()
    except ValueError:
        return str(int(p))


def phase_strip(ax: Any, t: np.ndarray, phase: np.ndarray, xlim: tuple[float, float]) -> None:
    """Coloured phase spans with horizontal names; names that do not fit go in a legend."""
    ax.set_xlim(*xlim)
    ax.set_ylim(0, 1)
    ax.set_yticks([])
    ax.tick_params(axis="x", labelbottom=False, bottom=False)
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    ax.set_ylabel("phase", rotation=0, ha="right", va="center", fontsize=8)
    width = xlim[1] - xlim[0]
    seen: dict[int, bool] = {}
    for a, b, p in spans(t, np.nan_to_num(phase, nan=-1)):
        if p < 0:
            continue
        a, b = max(a, xlim[0]), min(b, xlim[1])
        if b <= a:
            continue
        ax.axvspan(a, b, color=phase_colour(int(p)), lw=0)
        name = phase_name(p)
        fits = (b - a) / width > 0.012 * (len(name) + 1)
        if fits:
            ax.text((a + b) / 2, 0.5, name, ha="center", va="center", fontsize=8, clip_on=True)
        seen[int(p)] = seen.get(int(p), False) or fits
    hidden = [p for p, shown in seen.items() if not shown]
    if hidden:
        from matplotlib.patches import Patch

        handles = [Patch(color=phase_colour(p), label=phase_name(p)) for p in hidden]
        ax.legend(
            handles=handles,
            loc="lower center",
            bbox_to_anchor=(0.5, 1.0),
            ncol=len(handles),
            fontsize=7,
            frameon=False,
            borderaxespad=0.1,
        )


def shade_ground(ax: Any, t: np.ndarray, cols: dict[str, np.ndarray]) -> None:
    """Light red in the air, light blue on the ground."""
    if not has(cols, "on_ground"):
        return
    for a, b, v in spans(t, np.nan_to_num(cols["on_ground"])):
        ax.axvspan(a, b, color=GROUND_COLOUR if v > 0.5 else AIR_COLOUR, lw=0, zorder=0)


def shading_legend(fig: Any, extra: list[Any] | None = None) -> None:
    """The figure-level legend of the shading and the contact marks."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [
        Patch(color=AIR_COLOUR, label="in the air"),
        Patch(color=GROUND_COLOUR, label="on the ground"),
        Line2D([], [], color=LIFTOFF_COLOUR, lw=1.4, ls="--", label="lift-off"),
        Line2D([], [], color=TOUCHDOWN_COLOUR, lw=1.4, ls="--", label="touchdown"),
        *(extra or []),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)


def mark_contacts(ax: Any, t: np.ndarray, c: Contacts) -> None:
    """Vertical dashed lines at the lift-off and the touchdown."""
    if c.liftoff is not None:
        ax.axvline(t[c.liftoff], color=LIFTOFF_COLOUR, lw=1.2, ls="--", zorder=3)
    if c.touchdown is not None:
        ax.axvline(t[c.touchdown], color=TOUCHDOWN_COLOUR, lw=1.2, ls="--", zorder=3)


def sink_rate_mps(cols: dict[str, np.ndarray]) -> np.ndarray:
    """Sink rate (positive down) from the body velocities: ``-(u sin(theta) - w cos(theta))``."""
    th = cols["pitch_rad"]
    return -(cols["u_mps"] * np.sin(th) - cols["w_mps"] * np.cos(th))


def save(fig: Any, path: Path, fmt: str) -> Path:
    """Write the figure atomically (``<name>.part`` then renamed).

    The default tick locators are first replaced by ones without the locations outside the
    view (`fw_offboard.plots.ticks`). A PNG is compressed at zlib level 1: the same pixels,
    a somewhat larger file, in less time than at the default level.
    """
    from fw_offboard.plots.ticks import ticks_in_view

    ticks_in_view(fig)
    tmp = path.with_name(path.name + ".part")
    extra: dict[str, Any] = {"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}
    fig.savefig(tmp, dpi=DPI, format=fmt, **extra)
    os.replace(tmp, path)
    return path
