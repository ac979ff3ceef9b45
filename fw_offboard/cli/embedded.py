"""``fw-offboard demo`` and ``fw-offboard sim SCENARIO``: fly in-process (the embedded plant).

Both write ``flight.ulg``, ``flight.csv``, ``summary.json`` and the figures to ``--out``.
Exit status from the verdict (`fw_offboard.cli.runs.exit_status`, the README's table):
0 success, 1 incomplete, 2 bad input (nothing written), 3 success but logging degraded,
6 aborted, 7 unsafe, 130 interrupted (logs closed properly).
"""

from __future__ import annotations

import argparse
import sys
from contextlib import ExitStack, closing
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fw_offboard.cli.options import HelpFormatter, add_scenario_help
from fw_offboard.cli.runs import (
    EXIT_DEGRADED,
    EXIT_INTERRUPTED,
    SCENARIOS,
    Scenario,
    add_run_options,
    check_out_dir,
    default_out_dir,
    exit_status,
    resolve_config,
    summary_table,
)
from fw_offboard.config import Config, as_parameters

if TYPE_CHECKING:
    from fw_offboard.summary import RunSummary

__all__ = ["EXIT_DEGRADED", "EXIT_INTERRUPTED", "add_parsers", "fly_embedded", "run"]


def add_parsers(sub: Any) -> None:
    """Add ``demo`` and ``sim`` to the ``fw-offboard`` sub-parsers.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    demo = sub.add_parser(
        "demo",
        help="fly the whole mission in-process and write everything",
        description="The whole mission (take-off to a stop) in-process, embedded plant.",
        formatter_class=HelpFormatter,
    )
    add_run_options(demo)
    demo.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    sim = sub.add_parser(
        "sim",
        help="fly one scenario in-process (embedded plant)",
        description="One scenario in-process, on the embedded plant. "
        "`sim SCENARIO --help` says what SCENARIO flies.",
        formatter_class=HelpFormatter,
        add_help=False,
    )
    add_scenario_help(sim)
    sim.add_argument(
        "scenario",
        choices=SCENARIOS,
        help="takeoff (from rest on the runway), landing (from the air) or mission (both)",
    )
    add_run_options(sim)
    sim.add_argument("--no-plots", action="store_true", help="skip the PNG figures")


def fly_embedded(cfg: Config, out: Path, plots: bool) -> tuple[RunSummary, str | None]:
    """One embedded run with logs, summary and plots in ``out``.

    Parameters
    ----------
    cfg
        The configuration, with the scenario to fly.
    out
        The output folder (created).
    plots
        Whether to draw the figures.

    Returns
    -------
    tuple
        The judged summary and, if logging degraded (unwritable folder, full disk), why: the
        flight itself goes on without its logs.
    """
    from fw_offboard.cli.progress import ProgressBar, note_compile
    from fw_offboard.links.embedded import EmbeddedLink
    from fw_offboard.links.faults import with_faults
    from fw_offboard.logs.atomic import LogWriteError
    from fw_offboard.logs.flight_log import FlightLogWriter
    from fw_offboard.plots.worker import FigureWorker
    from fw_offboard.runner import run

    degraded: str | None = None
    log: FlightLogWriter | None
    try:
        # flushes reach the OS (enough for a killed process); fsync when files are closed
        log = FlightLogWriter(out, side="embedded", parameters=as_parameters(cfg), fsync=False)
    except LogWriteError as exc:
        log, degraded = None, str(exc)
        print(f"fw-offboard: warning: logging degraded: {exc}; flying on", file=sys.stderr)
    with ExitStack() as stack:
        # forked before the flight, so matplotlib loads on another core while it flies
        figures = (
            stack.enter_context(closing(FigureWorker())) if plots and log is not None else None
        )
        note_compile("controller_core.controller_step_values")
        bar = ProgressBar()
        try:
            result = run(cfg, with_faults(EmbeddedLink(cfg), cfg), log, progress=bar)
        except BaseException:
            if log is not None:
                log.abort("run failed")
            raise
        finally:
            bar.close()
        if log is not None:
            if log.degraded:
                degraded = log.degraded_reason
            log.finish(result.summary)
        if figures is not None and degraded is None:
            figures.plot_run(out)
    return result.summary, degraded


def run(args: argparse.Namespace) -> int:
    """Run ``demo`` or ``sim`` as parsed; returns the exit status.

    Parameters
    ----------
    args
        The parsed ``demo`` or ``sim`` arguments.

    Raises
    ------
    ConfigError, UsageError, OSError
        Bad input (the caller prints the one line and exits 2).
    """
    scenario: Scenario = "mission" if args.command == "demo" else args.scenario
    cfg = resolve_config(args, scenario)
    out = args.out or default_out_dir(scenario)
    check_out_dir(out)
    summary, degraded = fly_embedded(cfg, out, plots=not args.no_plots)
    print(summary_table(summary))
    print(f"  {'output':<22} {out}")
    interrupted = summary.end_reason == "interrupted"
    if interrupted:
        print("fw-offboard: interrupted; logs closed", file=sys.stderr)
    if degraded is not None:
        print(f"fw-offboard: warning: logging degraded: {degraded}", file=sys.stderr)
    return exit_status(summary, interrupted=interrupted, degraded=degraded is not None)
