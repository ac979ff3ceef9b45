"""The vehicle side of PX4's MAVLink log protocol, as a pure message handler.

`LogServer` serves the ``*.ulg`` files under one folder the way PX4's
``src/modules/mavlink/mavlink_log_handler.cpp`` serves ``log/<date>/*.ulg`` from its SD card:

- LOG_REQUEST_LIST(start, end) rescans the folder and lists entries ``start..end``
  (``end = 0xFFFF``: to the last) as LOG_ENTRY(id, num_logs, last_log_num, time_utc, size).
  Ids are 0-based positions in the list (PX4 numbers logs from 0; ArduPilot from 1), and
  the list is sorted by modification time, oldest first, then by path. With no logs,
  one LOG_ENTRY(id 0, num_logs 0) is sent, which MAVSDK and QGroundControl read as "no logs".
- LOG_REQUEST_DATA(id, ofs, count) streams LOG_DATA(id, ofs, count, data[90]) from ``ofs``
  for ``count`` bytes (``0xFFFFFFFF``: to the end of the file), 90 bytes per message, the
  last one shorter. A new request replaces the one being streamed.
- LOG_REQUEST_END stops a stream; LOG_ERASE deletes every served log (and stops streams).

A request for data is answered over several calls of `pending`, as PX4 streams data at a
rate (its ``send()`` runs at the stream rate): the sim loop calls ``pending(n)`` each tick and
sends what it returns. `handle` itself only returns the (few) LOG_ENTRY replies of a listing.

Files still being written (``*.ulg.part``, see `fw_offboard.logs.atomic.PartFile`) are not
served: only complete logs have their final name.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from fw_offboard.mavlink.adapter import Message

#: Payload bytes per LOG_DATA message (MAVLink ``data[90]``).
LOG_DATA_LEN = 90
#: ``count`` of LOG_REQUEST_DATA meaning "to the end of the log".
TO_END = 0xFFFFFFFF
#: ``end`` of LOG_REQUEST_LIST meaning "to the last log".
LAST_LOG = 0xFFFF

Reply = tuple[str, dict[str, Any]]

_LOG_MESSAGES = frozenset({"LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_REQUEST_END", "LOG_ERASE"})


@dataclass(frozen=True, slots=True)
class LogFileEntry:
    """One served log.

    Attributes
    ----------
    log_id : int
        PX4 log id (0-based position in the list).
    path : Path
        The file.
    size_bytes : int
        Size when the list was made.
    time_utc_s : int
        Modification time, Unix seconds.
    """

    log_id: int
    path: Path
    size_bytes: int
    time_utc_s: int


@dataclass(frozen=True, slots=True)
class _Stream:
    """The LOG_DATA range being streamed: bytes ``[next_ofs, end_ofs)`` of one log."""

    entry: LogFileEntry
    next_ofs: int
    end_ofs: int


def scan_logs(log_dir: Path) -> tuple[LogFileEntry, ...]:
    """The ``*.ulg`` files under `log_dir` (recursively), oldest first, with their ids.

    Missing folders give an empty list; files that vanish while scanning are skipped.
    """
    found: list[tuple[int, str, Path, int]] = []
    root = Path(log_dir)
    if not root.is_dir():
        return ()
    for path in root.rglob("*.ulg"):
        try:
            st = path.stat()
        except OSError:
            continue
        if path.is_file():
            found.append((st.st_mtime_ns, str(path), path, st.st_size))
    found.sort()
    return tuple(
        LogFileEntry(i, path, size, mtime_ns // 1_000_000_000)
        for i, (mtime_ns, _, path, size) in enumerate(found)
    )


class LogServer:
    """PX4's log protocol over the ``*.ulg`` files of one folder.

    Parameters
    ----------
    log_dir : Path
        Folder served, recursively (PX4 serves ``<storage>/log/<session>/``).

    Notes
    -----
    The handler is pure apart from reading (and, on LOG_ERASE, deleting) the files: it
    takes decoded messages and returns ``(message name, fields)`` pairs for the caller to
    encode and send, so it runs in-process in tests and inside any socket loop.
    """

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = Path(log_dir)
        self._entries: tuple[LogFileEntry, ...] = ()
        self._listed = False
        self._stream: _Stream | None = None
        self._file: BinaryIO | None = None
        self._file_path: Path | None = None
        self.bytes_sent = 0

    @property
    def entries(self) -> tuple[LogFileEntry, ...]:
        """The list made by the last LOG_REQUEST_LIST (or `refresh`)."""
        return self._entries

    @property
    def streaming(self) -> bool:
        """Whether a LOG_DATA stream is in progress."""
        return self._stream is not None

    def refresh(self) -> tuple[LogFileEntry, ...]:
        """Rescan the folder (as every LOG_REQUEST_LIST does); returns the new list."""
        self._entries = scan_logs(self.log_dir)
        self._listed = True
        return self._entries

    def handle(self, msg: Message) -> list[Reply]:
        """Take one received message; returns the replies to send now.

        Messages that are not part of the log protocol are ignored (empty list), so every
        received message can be passed in.
        """
        if msg.name not in _LOG_MESSAGES:
            return []
        if msg.name == "LOG_REQUEST_LIST":
            return self._list(int(msg["start"]), int(msg["end"]))
        if msg.name == "LOG_REQUEST_DATA":
            self._request_data(int(msg["id"]), int(msg["ofs"]), int(msg["count"]))
            return []
        if msg.name == "LOG_REQUEST_END":
            self._stop()
            return []
        self._erase()
        return []

    def pending(self, max_messages: int) -> list[Reply]:
        """Up to `max_messages` LOG_DATA replies of the stream in progress.

        Call once per loop tick; the number per tick sets the data rate
        (``max_messages * 90`` bytes per tick).
        """
        out: list[Reply] = []
        stream = self._stream
        while stream is not None and len(out) < max_messages:
            want = min(LOG_DATA_LEN, stream.end_ofs - stream.next_ofs)
            data = self._read(stream.entry, stream.next_ofs, want) if want > 0 else b""
            out.append(
                (
                    "LOG_DATA",
                    {
                        "id": stream.entry.log_id,
                        "ofs": stream.next_ofs,
                        "count": len(data),
                        "data": list(data.ljust(LOG_DATA_LEN, b"\x00")),
                    },
                )
            )
            self.bytes_sent += len(data)
            nxt = stream.next_ofs + len(data)
            if len(data) < LOG_DATA_LEN or nxt >= stream.end_ofs:
                self._stop()
                stream = None
            else:
                stream = _Stream(stream.entry, nxt, stream.end_ofs)
                self._stream = stream
        return out

    def close(self) -> None:
        """Stop streaming and close the open file. Idempotent."""
        self._stop()
        self._close_file()

    # -- protocol ------------------------------------------------------------------------

    def _list(self, start: int, end: int) -> list[Reply]:
        self._stop()
        entries = self.refresh()
        n = len(entries)
        if n == 0:
            return [("LOG_ENTRY", _entry_fields(0, 0, 0, 0, 0))]
        last = n - 1 if end == LAST_LOG or end >= n else end
        first = min(start, n - 1)
        return [
            ("LOG_ENTRY", _entry_fields(e.log_id, n, last, e.time_utc_s, e.size_bytes))
            for e in entries[first : last + 1]
        ]

    def _request_data(self, log_id: int, ofs: int, count: int) -> None:
        if not self._listed:
            self.refresh()  # PX4 needs a prior list; be lenient: the ids are the same
        if not 0 <= log_id < len(self._entries):
            self._stop()
            return
        entry = self._entries[log_id]
        end = entry.size_bytes if count == TO_END else min(entry.size_bytes, ofs + count)
        if ofs >= entry.size_bytes or end <= ofs:
            self._stop()
            return
        self._stream = _Stream(entry, ofs, end)

    def _stop(self) -> None:
        self._stream = None

    def _erase(self) -> None:
        self.close()
        for entry in scan_logs(self.log_dir):
            try:
                os.unlink(entry.path)
            except OSError:
                continue
        self._entries = ()

    def _read(self, entry: LogFileEntry, ofs: int, count: int) -> bytes:
        if self._file_path != entry.path:
            self._close_file()
            try:
                self._file = open(entry.path, "rb")  # noqa: SIM115 - kept open while streaming
            except OSError:
                return b""
            self._file_path = entry.path
        assert self._file is not None
        try:
            self._file.seek(ofs)
            return self._file.read(count)
        except OSError:
            return b""

    def _close_file(self) -> None:
        if self._file is not None:
            self._file.close()
        self._file = None
        self._file_path = None


def _entry_fields(log_id: int, num: int, last: int, time_utc: int, size: int) -> dict[str, Any]:
    return {
        "id": log_id,
        "num_logs": num,
        "last_log_num": last,
        "time_utc": time_utc,
        "size": size,
    }
