"""``fw-offboard log ...``: list, download, export, merge and plot flight logs.

- ``log list --connect URL`` and ``log download [ID|--latest|--all] --connect URL --out DIR
  [--erase]``: PX4's MAVLink log protocol (see `fw_offboard.logs.download`), against PX4 or
  ``fw-sim``.
- ``log export FILE --format csv|json --out DIR [--topics a,b]``: a ULog (the project's or
  PX4's) to one file per topic instance, ``<topic>_<multi_id>.csv``; a .tlog to one file per
  message type, ``<MESSAGE>.csv``. The first column is ``timestamp`` in microseconds (ULog:
  the log's own clock; .tlog: Unix time of reception); arrays are flattened to ``name[i]``
  columns, as pyulog's ulog2csv and MAVExplorer do. JSON files hold pandas' "split" layout
  (``{"columns": [...], "data": [[...], ...]}``; ``pandas.read_json(f, orient="split")``).
- ``log merge OFFBOARD.ulg PLANT.ulg --out DIR``: law (offboard side) and truth (plant side)
  of one flight on one time base, see `merge_columns`.
- ``log plot FILE [--out DIR]``: the paper-style figures of `fw_offboard.plots` from a
  project ULog, and ``summary.png`` (phases, altitude, airspeed, sink rate at touchdown).

Reading ULogs uses pyulog (PX4's own reader). Errors are one line on stderr with exit
status 2 (bad input) or 1 (an incomplete download).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import struct
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fw_offboard.logs.atomic import atomic_write_text, part_path
from fw_offboard.logs.flight_log import CSV_COLUMNS, LAW_TOPIC, PLANT_TOPIC, record_topic_fields
from fw_offboard.records import LawRecord, Phase, PlantRecord, field_names

EXIT_OK = 0
EXIT_INCOMPLETE = 1
EXIT_USAGE = 2

_PLANT_FIELDS = field_names(PlantRecord)[1:]
_LAW_FIELDS = field_names(LawRecord)[1:]


class LogToolError(Exception):
    """A user-facing error of the log tools (printed as one line)."""


# -- table values ----------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Table:
    """One exported table: a topic instance of a ULog or a message type of a .tlog.

    Attributes
    ----------
    name : str
        File stem (``<topic>_<multi_id>`` or the MAVLink message name).
    columns : tuple of str
        Column names, ``timestamp`` (microseconds) first.
    rows : list of tuple
        One row per sample, one value per column.
    """

    name: str
    columns: tuple[str, ...]
    rows: list[tuple[Any, ...]]


def _py(value: Any) -> Any:
    """A numpy scalar as a plain Python value."""
    return value.item() if hasattr(value, "item") else value


def _read_ulog(path: Path, topics: Sequence[str] | None = None) -> Any:
    try:
        from pyulog import ULog
    except ImportError:  # pragma: no cover - pyulog is installed with the test extras
        raise LogToolError("reading ULog files needs pyulog (pip install pyulog)") from None
    try:
        return ULog(str(path), list(topics) if topics else None)
    except Exception as exc:  # pyulog raises assorted errors on bad files
        raise LogToolError(f"{path}: not a readable ULog ({exc})") from None


def ulog_tables(path: Path, topics: Sequence[str] | None = None) -> list[Table]:
    """The topic instances of a ULog as tables (``timestamp`` first, arrays flattened).

    Parameters
    ----------
    path : Path
        A ULog file (the project's or PX4's, ``.part`` included).
    topics : sequence of str, optional
        Topic names to keep (default: all).
    """
    ulog = _read_ulog(path, topics)
    out = []
    for d in sorted(ulog.data_list, key=lambda d: (d.name, d.multi_id)):
        names = [f.field_name for f in d.field_data if f.field_name != "timestamp"]
        columns = ("timestamp", *names)
        arrays = [d.data[c] for c in columns]
        rows = [tuple(_py(a[i]) for a in arrays) for i in range(len(arrays[0]))]
        out.append(Table(f"{d.name}_{d.multi_id}", columns, rows))
    return out


_V1_MAGIC, _V2_MAGIC = 0xFE, 0xFD
_TLOG_TIME = struct.Struct(">Q")


def tlog_frames(data: bytes) -> Iterator[tuple[int, bytes]]:
    """(time_us, frame) records of .tlog bytes; stops at a truncated last record.

    A record is an 8-byte big-endian Unix time in microseconds and one MAVLink frame;
    bytes that do not start a frame are skipped one at a time (resynchronisation).
    """
    i, n = 0, len(data)
    while i + 8 < n:
        magic = data[i + 8]
        if magic == _V2_MAGIC and i + 10 < n:
            length = 12 + data[i + 9] + (13 if data[i + 10] & 0x01 else 0)
        elif magic == _V1_MAGIC and i + 9 < n:
            length = 8 + data[i + 9]
        else:
            i += 1
            continue
        if i + 8 + length > n:
            return
        yield _TLOG_TIME.unpack_from(data, i)[0], data[i + 8 : i + 8 + length]
        i += 8 + length


def tlog_tables(path: Path, messages: Sequence[str] | None = None) -> list[Table]:
    """The message types of a .tlog as tables (``timestamp`` in Unix microseconds first).

    Frames that fail to decode (CRC, unknown id) are skipped, as mavlogdump does.
    """
    from fw_offboard.mavlink.adapter import MavCodec

    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise LogToolError(f"{path}: cannot read ({exc.strerror or exc})") from None
    want = {m.upper() for m in messages} if messages else None
    codec = MavCodec(255, 190)
    columns: dict[str, tuple[str, ...]] = {}
    rows: dict[str, list[tuple[Any, ...]]] = {}
    for time_us, frame in tlog_frames(data):
        for msg in codec.decode(frame):
            if want is not None and msg.name not in want:
                continue
            flat = _flatten(msg.fields)
            if msg.name not in columns:
                columns[msg.name] = ("timestamp", *flat)
                rows[msg.name] = []
            rows[msg.name].append((time_us, *flat.values()))
    return [Table(name, columns[name], rows[name]) for name in sorted(columns)]


def _flatten(fields: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in fields.items():
        if isinstance(v, list | tuple):
            for i, x in enumerate(v):
                out[f"{k}[{i}]"] = x
        else:
            out[k] = v
    return out


def is_tlog(path: Path) -> bool:
    """Whether `path` is a .tlog (by name; ``.part`` ignored), else treated as a ULog."""
    name = path.name.removesuffix(".part")
    return name.endswith(".tlog")


def _cell(v: Any) -> Any:
    if isinstance(v, float):
        return repr(v)
    return v


def _json_value(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    return v


def write_table(table: Table, out_dir: Path, fmt: str) -> Path:
    """Write one table as ``<name>.csv`` or ``<name>.json`` (atomically); returns the path."""
    path = out_dir / f"{table.name}.{fmt}"
    if fmt == "csv":
        tmp = part_path(path)
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(table.columns)
            for row in table.rows:
                w.writerow([_cell(v) for v in row])
        os.replace(tmp, path)
    else:
        doc = {
            "columns": list(table.columns),
            "data": [[_json_value(v) for v in row] for row in table.rows],
        }
        atomic_write_text(path, json.dumps(doc, allow_nan=False))
    return path


def export_log(
    path: Path, out_dir: Path, fmt: str = "csv", topics: Sequence[str] | None = None
) -> list[Path]:
    """Export a ULog or .tlog to one CSV/JSON file per topic instance or message type.

    Raises
    ------
    LogToolError
        On an unreadable file, an unknown format or when nothing matched `topics`.
    """
    path = Path(path)
    if fmt not in ("csv", "json"):
        raise LogToolError(f"unknown format {fmt!r} (csv or json)")
    if not path.is_file():
        raise LogToolError(f"{path}: no such file")
    tables = tlog_tables(path, topics) if is_tlog(path) else ulog_tables(path, topics)
    if not tables:
        what = f" matching {','.join(topics)}" if topics else ""
        raise LogToolError(f"{path}: no topics or messages{what}")
    out_dir.mkdir(parents=True, exist_ok=True)
    return [write_table(t, out_dir, fmt) for t in tables]


# -- merge and plot --------------------------------------------------------------------------


def _topic_arrays(ulog: Any, name: str) -> dict[str, np.ndarray] | None:
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0:
            return {k: np.asarray(v) for k, v in d.data.items()}
    return None


def asof_join(
    t_rows: np.ndarray, t_src: np.ndarray, max_gap_us: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """Index of the latest source sample at or before each row time, and a validity mask.

    A row is valid when such a sample exists and (if `max_gap_us`) is at most that old.
    """
    idx = np.searchsorted(t_src, t_rows, side="right") - 1
    ok = idx >= 0
    if max_gap_us is not None:
        ok &= (t_rows - t_src[np.clip(idx, 0, None)]) <= max_gap_us
    return np.clip(idx, 0, None), ok


def merge_columns(
    law: dict[str, np.ndarray] | None,
    plant: dict[str, np.ndarray] | None,
    *,
    plant_offset_us: int = 0,
    max_gap_us: int | None = 100_000,
) -> dict[str, np.ndarray]:
    """``flight.csv``-layout columns from fw_unified_law and fw_plant_state samples.

    Time base: both sides stamp their records with the autopilot clock (``fw-sim``'s sim
    time, which the offboard side reads from the telemetry), so the timestamps are already
    common; `plant_offset_us` is added to the plant's if they are not. The rows are the law's
    samples (the control steps); each takes the latest plant sample at or before it (an
    "as-of" join), left empty (NaN) when that sample is older than `max_gap_us`. With only
    one topic, its own samples are the rows.
    """
    if law is None and plant is None:
        raise LogToolError(f"neither {LAW_TOPIC} nor {PLANT_TOPIC} in the log(s)")
    if law is not None:
        t = law["timestamp"].astype(np.int64)
    else:
        assert plant is not None
        t = plant["timestamp"].astype(np.int64) + plant_offset_us
    cols: dict[str, np.ndarray] = {"timestamp": t.astype(float)}
    if plant is not None:
        tp = plant["timestamp"].astype(np.int64) + plant_offset_us
        idx, ok = asof_join(t, tp, max_gap_us)
        for f in _PLANT_FIELDS:
            v = plant[f].astype(float)[idx] if len(tp) else np.full(len(t), np.nan)
            cols[f] = np.where(ok, v, np.nan)
    else:
        for f in _PLANT_FIELDS:
            cols[f] = np.full(len(t), np.nan)
    for f in _LAW_FIELDS:
        cols[f] = law[f].astype(float) if law is not None else np.full(len(t), np.nan)
    return cols


def ulog_columns(path: Path) -> dict[str, np.ndarray]:
    """``flight.csv``-layout columns of one project ULog (law and plant topics joined)."""
    ulog = _read_ulog(path, [LAW_TOPIC, PLANT_TOPIC])
    return merge_columns(_topic_arrays(ulog, LAW_TOPIC), _topic_arrays(ulog, PLANT_TOPIC))


def write_columns_csv(cols: dict[str, np.ndarray], path: Path) -> Path:
    """Write columns in `CSV_COLUMNS` order (NaN as empty cells), atomically."""
    tmp = part_path(path)
    data = [cols[c] for c in CSV_COLUMNS]
    ints = {"timestamp", "on_ground", "phase", "thrust_saturated"}
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        for i in range(len(data[0])):
            w.writerow(
                [
                    "" if math.isnan(v := float(a[i])) else (int(v) if name in ints else repr(v))
                    for name, a in zip(CSV_COLUMNS, data, strict=True)
                ]
            )
    os.replace(tmp, path)
    return path


def merge_logs(
    offboard: Path, plant: Path, out_dir: Path, *, plant_offset_us: int = 0
) -> list[Path]:
    """Merge the offboard-side and plant-side ULogs of one flight.

    Writes ``merged.csv`` (the ``flight.csv`` layout: law rows with the plant truth joined,
    see `merge_columns`) and ``merged.ulg`` (fw_unified_law from the offboard log and
    fw_plant_state from the plant log, each at its own samples, plant stamps shifted by
    `plant_offset_us`), so law and truth plot together in PlotJuggler or `plot_log`.
    """
    from fw_offboard.logs.ulog import ULogWriter

    law = _topic_arrays(_read_ulog(offboard, [LAW_TOPIC]), LAW_TOPIC)
    truth = _topic_arrays(_read_ulog(plant, [PLANT_TOPIC]), PLANT_TOPIC)
    if law is None:
        raise LogToolError(f"{offboard}: no {LAW_TOPIC} topic (is it the offboard-side log?)")
    if truth is None:
        raise LogToolError(f"{plant}: no {PLANT_TOPIC} topic (is it the plant-side log?)")
    tl, tp = law["timestamp"], truth["timestamp"] + plant_offset_us
    if len(tl) and len(tp) and (tl[-1] < tp[0] or tp[-1] < tl[0]):
        raise LogToolError(
            "the two logs do not overlap in time "
            f"(law {tl[0]}..{tl[-1]} us, plant {tp[0]}..{tp[-1]} us); try --plant-offset-us"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [
        write_columns_csv(
            merge_columns(law, truth, plant_offset_us=plant_offset_us), out_dir / "merged.csv"
        )
    ]
    start = int(min(tl[0] if len(tl) else 0, tp[0] if len(tp) else 0))
    w = ULogWriter(
        out_dir / "merged.ulg",
        start_timestamp_us=max(start, 0),
        info={"fw_side": "merged", "fw_merged_from": f"{Path(offboard).name}+{Path(plant).name}"},
    )
    try:
        pid = w.add_topic(PLANT_TOPIC, record_topic_fields(PlantRecord))
        lid = w.add_topic(LAW_TOPIC, record_topic_fields(LawRecord))
        w.begin_data()
        merged = sorted(
            [(int(t), 0, i) for i, t in enumerate(tp)] + [(int(t), 1, i) for i, t in enumerate(tl)]
        )
        for ts, kind, i in merged:
            if kind == 0:
                w.write(pid, ts, tuple(_py(truth[f][i]) for f in _PLANT_FIELDS))
            else:
                w.write(lid, ts, tuple(_py(law[f][i]) for f in _LAW_FIELDS))
        written.append(w.close())
    except BaseException:
        w.abort()
        raise
    return written


@dataclass(frozen=True, slots=True)
class TouchdownFacts:
    """The first touchdown of a run (None fields when there is none).

    Attributes
    ----------
    time_s : float or None
        Time since the log start.
    sink_mps : float or None
        Sink rate (positive down) of the last airborne sample, from the body velocities:
        ``-(u sin(theta) - w cos(theta))``.
    """

    time_s: float | None
    sink_mps: float | None


def touchdown(cols: dict[str, np.ndarray]) -> TouchdownFacts:
    """Find the first air-to-ground transition in ``on_ground`` and its sink rate."""
    g = np.nan_to_num(cols["on_ground"])
    t = (cols["timestamp"] - cols["timestamp"][0]) * 1e-6
    down = np.nonzero((g[:-1] < 0.5) & (g[1:] > 0.5))[0]
    if not len(down):
        return TouchdownFacts(None, None)
    i = int(down[0])
    u, w, th = cols["u_mps"][i], cols["w_mps"][i], cols["pitch_rad"][i]
    return TouchdownFacts(float(t[i + 1]), float(-(u * math.sin(th) - w * math.cos(th))))


def plot_summary(cols: dict[str, np.ndarray], path: Path, title: str) -> Path:
    """One page: phases, altitude, airspeed against time, with the touchdown sink rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = (cols["timestamp"] - cols["timestamp"][0]) * 1e-6
    td = touchdown(cols)
    fig, axes = plt.subplots(3, 1, figsize=(8.4, 8.0), sharex=True)
    phase = cols["phase"]
    axes[0].step(t, phase, where="post", lw=1.2)
    axes[0].set_yticks([p.value for p in Phase], [p.name.lower() for p in Phase], fontsize=7)
    axes[0].set_ylabel("phase")
    if np.all(np.isnan(phase)):  # a plant-side log has no law topic
        axes[0].text(
            0.5,
            0.5,
            "no fw_unified_law in this log: `fw-offboard log merge` it with the offboard side",
            transform=axes[0].transAxes,
            ha="center",
            fontsize=8,
            color="0.4",
        )
    axes[1].plot(t, cols["alt_m"], lw=1.2)
    axes[1].set_ylabel("altitude [m]")
    axes[2].plot(t, cols["airspeed_mps"], lw=1.2, label="airspeed")
    axes[2].plot(t, cols["u_d_mps"], "--", lw=1.0, label="u_d")
    axes[2].set_ylabel("airspeed [m/s]")
    axes[2].legend(loc="upper right", fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
        if td.time_s is not None:
            ax.axvline(td.time_s, color="C3", lw=0.8, ls=":")
    if td.time_s is not None and td.sink_mps is not None:
        axes[1].annotate(
            f"touchdown: sink {td.sink_mps:.3f} m/s",
            (td.time_s, 0.0),
            xytext=(-190, 30),
            textcoords="offset points",
            fontsize=8,
            color="C3",
            arrowprops={"arrowstyle": "->", "color": "C3"},
        )
        title += f"  (touchdown sink {td.sink_mps:.3f} m/s)"
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title, fontsize=10)
    fig.tight_layout()
    tmp = part_path(path)
    fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    os.replace(tmp, path)
    return path


def plot_log(path: Path, out_dir: Path) -> list[Path]:
    """The figures of `fw_offboard.plots` and ``summary.png`` from a project ULog.

    ``states.png`` (whole run), ``takeoff.png`` / ``landing.png`` (when there is a lift-off /
    touchdown) and ``summary.png``; returns the paths written.
    """
    from fw_offboard.plots import plot_columns

    if not Path(path).is_file():
        raise LogToolError(f"{path}: no such file")
    cols = ulog_columns(path)
    if len(cols["timestamp"]) < 2:
        raise LogToolError(f"{path}: too few samples to plot")
    if np.all(np.isnan(cols["alt_m"])):
        raise LogToolError(f"{path}: no {PLANT_TOPIC} data to plot (use log merge first)")
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = Path(path).name.removesuffix(".part").removesuffix(".ulg")
    written = plot_columns(cols, out_dir, f"States and control inputs ({stem})")
    written.append(plot_summary(cols, out_dir / "summary.png", f"Flight summary ({stem})"))
    return written


# -- command line ----------------------------------------------------------------------------


def add_subparser(sub: Any) -> None:
    """Add ``log`` and its sub-commands to the ``fw-offboard`` sub-parsers."""
    log = sub.add_parser("log", help="list, download, export, merge and plot flight logs")
    cmds = log.add_subparsers(dest="log_command", required=True)

    def connect(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--connect",
            required=True,
            metavar="URL",
            help="MAVLink connection: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
            "serial:DEV:BAUD (udpin://HOST:PORT accepted)",
        )
        p.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for answers")

    ls = cmds.add_parser("list", help="list the logs on the vehicle")
    connect(ls)
    dl = cmds.add_parser("download", help="download logs (resumes an interrupted download)")
    which = dl.add_mutually_exclusive_group(required=True)
    which.add_argument("id", nargs="?", type=int, help="log id (as `log list` shows)")
    which.add_argument("--latest", action="store_true", help="the newest log")
    which.add_argument("--all", action="store_true", help="every log")
    connect(dl)
    dl.add_argument("--out", type=Path, required=True, metavar="DIR", help="destination folder")
    dl.add_argument("--erase", action="store_true", help="erase all logs after a full success")
    dl.add_argument(
        "--give-up", type=float, default=None, metavar="S", help="stop after S seconds per log"
    )
    ex = cmds.add_parser("export", help="ULog or .tlog to per-topic CSV or JSON")
    ex.add_argument("file", type=Path)
    ex.add_argument("--format", choices=("csv", "json"), default="csv")
    ex.add_argument("--out", type=Path, required=True, metavar="DIR")
    ex.add_argument("--topics", default=None, help="comma-separated topics or messages")
    mg = cmds.add_parser("merge", help="offboard-side + plant-side ULogs on one time base")
    mg.add_argument("offboard", type=Path)
    mg.add_argument("plant", type=Path)
    mg.add_argument("--out", type=Path, required=True, metavar="DIR")
    mg.add_argument("--plant-offset-us", type=int, default=0, help="added to plant timestamps")
    pl = cmds.add_parser("plot", help="paper-style figures and a summary page from a ULog")
    pl.add_argument("file", type=Path)
    pl.add_argument("--out", type=Path, default=None, metavar="DIR", help="default: next to FILE")


def _client(args: argparse.Namespace) -> Any:
    from fw_offboard.logs.download import LogClient, MavlinkLogLink

    try:
        link = MavlinkLogLink(args.connect)
    except (ConnectionError, OSError, ValueError) as exc:
        raise LogToolError(str(exc)) from None
    client = LogClient(link)
    client.wait_vehicle(args.timeout)
    return client


def _run_list(args: argparse.Namespace) -> int:
    client = _client(args)
    try:
        entries = client.list_entries(args.timeout)
        client.end()
    finally:
        client.link.close()
    if not entries:
        print("no logs on the vehicle")
    for e in entries:
        print(f"{e.log_id:4d}  {e.date_utc}  {e.size_bytes:>10d} bytes")
    return EXIT_OK


def _run_download(args: argparse.Namespace) -> int:
    from fw_offboard.logs.download import ByteProgress

    client = _client(args)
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
        client.link.close()
    return status


def run(args: argparse.Namespace) -> int:
    """Run ``fw-offboard log <command>``; returns the exit status."""
    from fw_offboard.logs.download import LogDownloadError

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
            out = args.out or Path(args.file).parent
            paths = plot_log(args.file, out)
            print("\n".join(str(p) for p in paths))
            return EXIT_OK
    except (LogToolError, LogDownloadError) as exc:
        print(f"fw-offboard: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    raise LogToolError(f"unknown log command {args.log_command}")  # pragma: no cover
