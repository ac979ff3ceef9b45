"""Figures of a run, drawn from its columns (``flight.csv``, a project ULog, or a
:class:`~fw_offboard.api.Flight`).

``states`` (the whole run) and ``takeoff`` (to 20 s after lift-off) are time series
(`fw_offboard.plots.timeseries`); ``landing`` is the landing page
(`fw_offboard.plots.landing`). Every figure has the phase strip above its axes, the air
(light red) / ground (light blue) shading with its legend, lift-off and touchdown marked,
and a title naming the scenario and the run.
"""

from __future__ import annotations

import csv
import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from fw_offboard.plots.context import PlotContext, context_for, run_context
from fw_offboard.plots.draw import can_fork, contacts, load_matplotlib, times_s
from fw_offboard.plots.landing import draw_landing
from fw_offboard.plots.timeseries import draw_series

__all__ = ["PlotContext", "context_for", "plot_columns", "plot_run", "read_columns", "run_context"]

#: A figure to draw: the function and its arguments; it returns the path it wrote.
_Job = tuple[Callable[..., Path], tuple[Any, ...]]


def read_columns(csv_path: Path) -> dict[str, np.ndarray]:
    """All numeric columns of a flight CSV as float arrays (empty cells as NaN; text
    columns such as ``phase_name`` are left out).

    Parameters
    ----------
    csv_path
        The CSV file (a header row, then one row per sample).
    """
    with open(csv_path, newline="", encoding="utf-8") as fh:
        lines = fh.read().splitlines()
    header = next(csv.reader(lines[:1]), [])
    first = next(csv.reader(lines[1:2]), None)
    if first is not None and len(first) == len(header):
        # numpy's C parser, on the columns the first row says are numbers; an empty cell
        # or a text cell further down makes it give up and the cell-by-cell reading decide
        numeric = [i for i, cell in enumerate(first) if _is_number(cell)]
        try:
            table = np.loadtxt(
                lines[1:],
                delimiter=",",
                quotechar='"',
                comments=None,
                usecols=numeric,
                dtype=float,
                ndmin=2,
            )
        except ValueError:
            pass
        else:
            return {header[i]: table[:, k] for k, i in enumerate(numeric)}
    rows = list(csv.reader(lines[1:]))
    out: dict[str, np.ndarray] = {}
    for i, name in enumerate(header):
        try:
            out[name] = np.array([float(r[i]) if r[i] != "" else np.nan for r in rows], float)
        except ValueError:
            continue
    return out


def _is_number(cell: str) -> bool:
    """The cell is a float or empty (an empty cell can be a column of numbers' NaN)."""
    try:
        float(cell or "nan")
    except ValueError:
        return False
    return True


def plot_columns(
    cols: dict[str, np.ndarray],
    out_dir: Path,
    title: str | None = None,
    ctx: PlotContext | None = None,
    **options: Any,
) -> list[Path]:
    """Draw the figures of a run's columns into ``out_dir``; returns the paths written.

    ``states`` covers the whole run; with a lift-off ``takeoff`` covers up to 20 s after it;
    with a landing touchdown ``landing`` is the landing page.

    Parameters
    ----------
    cols
        Columns as in ``flight.csv`` (``timestamp`` in microseconds, the ``fw_plant_state``
        and ``fw_unified_law`` fields), e.g. from :func:`read_columns`.
    out_dir
        Folder to write into.
    title
        Title of the whole-run figure (default: from `ctx`).
    ctx
        The run's context (`PlotContext`: name, scenario, limits); default an empty one.
    **options
        ``degrees`` (bool) and ``fmt`` (``"png"`` or ``"svg"``).
    """
    ctx = (ctx or PlotContext()).with_options(**options)
    out_dir = Path(out_dir)
    ext = ctx.fmt
    states = out_dir / f"states.{ext}"
    jobs: list[_Job] = [
        (draw_series, (cols, ctx, title or ctx.title("States and control inputs"), states))
    ]
    t = times_s(cols)
    cs = contacts(cols)
    if cs.liftoff is not None:
        window = (0.0, float(t[cs.liftoff]) + 20.0)
        jobs.append(
            (draw_series, (cols, ctx, ctx.title("Take-off"), out_dir / f"takeoff.{ext}", window))
        )
    if cs.touchdown is not None:
        jobs.append((draw_landing, (cols, ctx, cs.touchdown, out_dir / f"landing.{ext}")))
    return _draw_all(jobs)


def _draw_all(jobs: list[_Job]) -> list[Path]:
    """Draw the figures, side by side in forked processes when that is safe and cheap.

    A figure is about a second of single-threaded matplotlib; a forked child starts in
    milliseconds with everything already imported (a spawned one would import matplotlib
    again). Forking is done only on Linux, with more than one CPU, from a process with a
    single thread (no lock another thread holds can be copied into the child). The first
    figure is drawn here meanwhile; a child's exception is raised here.

    Parameters
    ----------
    jobs
        The figures, in the order of the paths returned.
    """
    if len(jobs) < 2 or not can_fork():
        return [draw(*args) for draw, args in jobs]
    load_matplotlib()  # once, here, for the children to inherit
    (draw, args), rest = jobs[0], jobs[1:]
    fork = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(len(rest), mp_context=fork) as pool:
        futures = [pool.submit(d, *a) for d, a in rest]
        first = draw(*args)
        return [first, *(f.result() for f in futures)]


def plot_run(out_dir: Path, **options: Any) -> list[Path]:
    """Draw the figures of the run in ``out_dir`` from its ``flight.csv``, with its
    ``summary.json`` and ULog parameters for the context (see :func:`plot_columns`).

    Parameters
    ----------
    out_dir
        The run's folder.
    **options
        ``degrees`` and ``fmt``.
    """
    out_dir = Path(out_dir)
    ctx = run_context(out_dir, **options)
    return plot_columns(read_columns(out_dir / "flight.csv"), out_dir, ctx=ctx)
