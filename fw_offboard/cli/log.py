"""``fw-offboard log ...``: list, download, export, merge and plot flight logs.

- ``log list --connect URL`` and ``log download [ID|--latest|--all] --connect URL --out DIR
  [--erase]``: PX4's MAVLink log protocol (`fw_offboard.logs.download`), against PX4 or
  ``fw-sim``.
- ``log export FILE --format csv|json --out DIR [--topics a,b]``: one file per topic
  instance or message type (`fw_offboard.logs.export`).
- ``log merge OFFBOARD.ulg PLANT.ulg --out DIR``: law (offboard side) and truth (plant side)
  of one flight on one time base (`fw_offboard.logs.merge`).
- ``log plot FILE [PLANT_FILE] [--out DIR] [--degrees] [--format svg]``: the figures and
  ``summary.png``; two files (offboard and plant side) are merged on their time base
  (`fw_offboard.logs.plot`).

Reading ULogs uses pyulog (PX4's own reader). Errors are one line on stderr with exit
status 2 (bad input) or 1 (an incomplete download).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, TextIO

from fw_offboard.cli.options import (
    EXIT_USAGE,
    HelpFormatter,
    UsageError,
    add_connect_option,
    add_out_option,
    check_url,
)
from fw_offboard.cli.progress import ProgressBar, megabytes
from fw_offboard.links.session import DEFAULT_URL
from fw_offboard.logs.download import LogClient, LogDownloadError, MavlinkLogLink
from fw_offboard.logs.export import export_log
from fw_offboard.logs.merge import merge_logs
from fw_offboard.logs.plot import plot_log
from fw_offboard.logs.ulog_read import LogToolError

EXIT_OK = 0
EXIT_INCOMPLETE = 1


def ByteProgress(stream: TextIO = sys.stderr, *, force: bool = False) -> ProgressBar:  # noqa: N802
    """``[####    ]  1.2 / 3.4 MB  log 3`` on stderr, only on a terminal (unless `force`)."""
    return ProgressBar(stream, amount=megabytes, delay_s=0.0, force=force)


def add_subparser(sub: Any) -> None:
    """Add ``log`` and its sub-commands to the ``fw-offboard`` sub-parsers.

    Parameters
    ----------
    sub
        What ``ArgumentParser.add_subparsers`` returned.
    """
    log = sub.add_parser(
        "log",
        help="list, download, export, merge and plot flight logs",
        formatter_class=HelpFormatter,
    )
    cmds = log.add_subparsers(dest="log_command", required=True)

    def connect(p: argparse.ArgumentParser) -> None:
        add_connect_option(p, default=DEFAULT_URL)  # the same default as `fly`
        p.add_argument(
            "--timeout",
            type=float,
            default=5.0,
            metavar="S",
            help="seconds to wait for answers (default 5)",
        )

    ls = cmds.add_parser("list", help="list the logs on the vehicle", formatter_class=HelpFormatter)
    connect(ls)
    dl = cmds.add_parser(
        "download",
        help="download logs (resumes an interrupted download)",
        formatter_class=HelpFormatter,
    )
    which = dl.add_mutually_exclusive_group(required=True)
    which.add_argument("id", nargs="?", type=int, help="log id (as `log list` shows)")
    which.add_argument("--latest", action="store_true", help="the newest log")
    which.add_argument("--all", action="store_true", help="every log")
    connect(dl)
    add_out_option(dl, "destination folder", required=True)
    dl.add_argument("--erase", action="store_true", help="erase all logs after a full success")
    dl.add_argument(
        "--give-up",
        type=float,
        default=None,
        metavar="S",
        help="stop after S seconds per log (default: never)",
    )
    ex = cmds.add_parser(
        "export", help="ULog or .tlog to per-topic CSV or JSON", formatter_class=HelpFormatter
    )
    ex.add_argument("file", type=Path, help="the .ulg or .tlog to export")
    ex.add_argument(
        "--format", choices=("csv", "json"), default="csv", help="file format (default csv)"
    )
    add_out_option(ex, "folder for the files", required=True)
    ex.add_argument(
        "--topics", default=None, help="comma-separated topics or messages (default: all)"
    )
    mg = cmds.add_parser(
        "merge",
        help="offboard-side + plant-side ULogs on one time base",
        formatter_class=HelpFormatter,
    )
    mg.add_argument("offboard", type=Path, help="the offboard-side flight.ulg (fw-offboard fly)")
    mg.add_argument("plant", type=Path, help="the plant-side flight.ulg (fw-sim or fw-hil)")
    add_out_option(mg, "folder for merged.csv and merged.ulg", required=True)
    mg.add_argument(
        "--plant-offset-us",
        type=int,
        default=0,
        metavar="US",
        help="added to plant timestamps (default 0)",
    )
    pl = cmds.add_parser(
        "plot",
        help="paper-style figures and a summary page from a ULog",
        formatter_class=HelpFormatter,
    )
    pl.add_argument(
        "file",
        type=Path,
        nargs="+",
        help="a project ULog, or the offboard-side and plant-side ULogs of one flight",
    )
    add_out_option(pl, "default: next to FILE")
    pl.add_argument("--degrees", action="store_true", help="angles in degrees (default rad)")
    pl.add_argument("--format", choices=("png", "svg"), default="png", help="figure format")


def _client(args: argparse.Namespace) -> tuple[LogClient, MavlinkLogLink]:
    url = check_url(args.connect)  # a bad URL is one line before anything opens
    try:
        link = MavlinkLogLink(url)
    except (ConnectionError, OSError, ValueError) as exc:
        raise LogToolError(str(exc)) from None
    client = LogClient(link)
    client.wait_vehicle(args.timeout)
    return client, link


def _run_list(args: argparse.Namespace) -> int:
    client, link = _client(args)
    try:
        entries = client.list_entries(args.timeout)
        client.end()
    finally:
        link.close()
    if not entries:
        print("no logs on the vehicle")
    for e in entries:
        print(f"{e.log_id:4d}  {e.date_utc}  {e.size_bytes:>10d} bytes")
    return EXIT_OK


def _run_download(args: argparse.Namespace) -> int:
    client, link = _client(args)
    status = EXIT_OK
    try:
        entries = client.list_entries(args.timeout)
        if not entries:
            raise LogToolError("no logs on the vehicle")
        if args.all:
            chosen = entries
        elif args.latest:
            chosen = [max(entries, key=lambda e: (e.time_utc_s, e.log_id))]
        else:
            chosen = [e for e in entries if e.log_id == args.id]
            if not chosen:
                ids = ", ".join(str(e.log_id) for e in entries)
                raise LogToolError(f"no log {args.id} on the vehicle (ids: {ids})")
        for entry in chosen:
            bar = ByteProgress()
            try:
                r = client.download(entry, args.out, progress=bar, deadline_s=args.give_up)
            finally:
                bar.close()
            resumed = f", resumed at {r.resumed_from_bytes} bytes" if r.resumed_from_bytes else ""
            if r.complete:
                print(
                    f"log {entry.log_id}: {r.bytes_received} bytes in {r.elapsed_s:.1f} s "
                    f"({r.re_requests} re-requests{resumed}) -> {r.path}"
                )
            else:
                status = EXIT_INCOMPLETE
                print(
                    f"fw-offboard: error: log {entry.log_id} incomplete: {r.bytes_received} of "
                    f"{entry.size_bytes} bytes ({r.reason}); kept as {r.path}, rerun to resume",
                    file=sys.stderr,
                )
        client.end()
        if args.erase:
            if status == EXIT_OK:
                client.erase_all()
                print("erased all logs on the vehicle")
            else:
                print("fw-offboard: not erasing: a download is incomplete", file=sys.stderr)
    finally:
        link.close()
    return status


def run(args: argparse.Namespace) -> int:
    """Run ``fw-offboard log <command>``; returns the exit status.

    Parameters
    ----------
    args
        The parsed ``log`` arguments.
    """
    try:
        cmd = args.log_command
        if cmd == "list":
            return _run_list(args)
        if cmd == "download":
            return _run_download(args)
        if cmd == "export":
            topics = [t for t in (args.topics or "").split(",") if t] or None
            paths = export_log(args.file, args.out, args.format, topics)
            print(f"{len(paths)} files in {args.out}")
            return EXIT_OK
        if cmd == "merge":
            paths = merge_logs(
                args.offboard, args.plant, args.out, plant_offset_us=args.plant_offset_us
            )
            print("\n".join(str(p) for p in paths))
            return EXIT_OK
        if cmd == "plot":
            out = args.out or Path(args.file[0]).parent
            paths = plot_log(args.file, out, degrees=args.degrees, fmt=args.format)
            print("\n".join(str(p) for p in paths))
            return EXIT_OK
    except (LogToolError, LogDownloadError, UsageError) as exc:
        print(f"fw-offboard: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    raise LogToolError(f"unknown log command {args.log_command}")  # pragma: no cover
