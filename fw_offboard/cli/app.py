"""The ``fw-offboard`` parser and dispatch: ``demo``, ``sim``, ``fly``, ``log``, ``campaign``
and ``config``.

Thin edge: argument parsing, files and messages live here and in the command modules; the
work is the runner's. Every bad input is a one-line error on stderr and a non-zero exit,
with nothing written.
"""

from __future__ import annotations

import argparse
import signal
import sys

from fw_offboard import __version__
from fw_offboard.cli import campaign, config_show, embedded, fly, log
from fw_offboard.cli.options import (
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    HelpFormatter,
    UsageError,
    usage_error,
)
from fw_offboard.cli.runs import resolve_config
from fw_offboard.config import ConfigError

PROG = "fw-offboard"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``fw-offboard``."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Runway take-off and landing with the unified controller.",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"fw-offboard {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    embedded.add_parsers(sub)
    fly.add_parser(sub)
    log.add_subparser(sub)
    campaign.add_parser(sub)
    config_show.add_subparser(sub)
    return parser


def _sigterm_as_interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``fw-offboard``; returns the exit status.

    Parameters
    ----------
    argv
        The arguments (default: the process's).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    try:
        return _dispatch(parser, args)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _dispatch(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    try:
        if args.command in ("demo", "sim"):
            return embedded.run(args)
        if args.command == "fly":
            return fly.run_fly(args, resolve_config(args, args.scenario))
        if args.command == "log":
            return log.run(args)
        if args.command == "campaign":
            return campaign.run(args)
        if args.command == "config":
            return config_show.run(args)
    except (ConfigError, UsageError, OSError) as exc:
        return usage_error(PROG, exc)
    except KeyboardInterrupt:
        print("fw-offboard: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    parser.error(f"unknown command {args.command}")  # pragma: no cover
    return EXIT_USAGE
