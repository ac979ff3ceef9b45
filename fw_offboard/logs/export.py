"""``fw-offboard log export``: a ULog or .tlog to one CSV or JSON file per table.

A ULog (the project's or PX4's) gives one file per topic instance, ``<topic>_<multi_id>.csv``;
a .tlog one file per message type, ``<MESSAGE>.csv``. The first column is ``timestamp`` in
microseconds (ULog: the log's own clock; .tlog: Unix time of reception); arrays are
flattened to ``name[i]`` columns, as pyulog's ulog2csv and MAVExplorer do. JSON files hold
pandas' "split" layout (``{"columns": [...], "data": [[...], ...]}``;
``pandas.read_json(f, orient="split")``).
"""

from __future__ import annotations

import csv
import json
import math
import os
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fw_offboard.logs.atomic import atomic_write_text, part_path
from fw_offboard.logs.ulog_read import LogToolError, plain, read_ulog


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


def ulog_tables(path: Path, topics: Sequence[str] | None = None) -> list[Table]:
    """The topic instances of a ULog as tables (``timestamp`` first, arrays flattened).

    Parameters
    ----------
    path : Path
        A ULog file (the project's or PX4's, ``.part`` included).
    topics : sequence of str, optional
        Topic names to keep (default: all).
    """
    ulog = read_ulog(path, topics)
    out = []
    for d in sorted(ulog.data_list, key=lambda d: (d.name, d.multi_id)):
        names = [f.field_name for f in d.field_data if f.field_name != "timestamp"]
        columns = ("timestamp", *names)
        arrays = [d.data[c] for c in columns]
        rows = [tuple(plain(a[i]) for a in arrays) for i in range(len(arrays[0]))]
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
