"""A download's resumable file: the bytes in ``<name>.part``, the ranges received in a
sidecar ``<name>.part.json``, the final name only once every byte is there.

The sidecar is saved about once a second and on exit, after the data it describes is
flushed, so a rerun after an interruption continues where it stopped. At the end the
ranges must cover ``[0, size)`` and the file must have exactly the size the LOG_ENTRY
announced; only then is ``.part`` renamed. `ByteRanges` and the sidecar format are pure.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path

from fw_offboard.logs.atomic import atomic_write_text, part_path
from fw_offboard.logs.log_entry import LogEntry

SIDECAR_SUFFIX = ".json"
SIDECAR_FORMAT = "fw-offboard-log-download/1"


class ByteRanges:
    """A set of half-open byte ranges ``[start, end)``, kept merged and sorted.

    Parameters
    ----------
    ranges : iterable of (int, int), optional
        Initial ranges (any order, may overlap).
    """

    __slots__ = ("_ranges",)

    def __init__(self, ranges: Iterable[tuple[int, int]] = ()) -> None:
        self._ranges: list[tuple[int, int]] = []
        for start, end in ranges:
            self.add(int(start), int(end))

    def add(self, start: int, end: int) -> None:
        """Mark ``[start, end)`` as received (empty ranges are ignored)."""
        if end <= start:
            return
        r = self._ranges
        # fast path: the common in-order append
        if not r or start > r[-1][1]:
            r.append((start, end))
            return
        if start >= r[-1][0]:
            r[-1] = (r[-1][0], max(r[-1][1], end))
            return
        out: list[tuple[int, int]] = []
        placed = False
        for a, b in r:
            if b < start:
                out.append((a, b))
            elif a > end:
                if not placed:
                    out.append((start, end))
                    placed = True
                out.append((a, b))
            else:
                start, end = min(a, start), max(b, end)
        if not placed:
            out.append((start, end))
        self._ranges = out

    @property
    def ranges(self) -> tuple[tuple[int, int], ...]:
        """The merged ranges, ascending."""
        return tuple(self._ranges)

    def total(self) -> int:
        """Number of bytes covered."""
        return sum(b - a for a, b in self._ranges)

    def holes(self, size: int) -> list[tuple[int, int]]:
        """The ranges of ``[0, size)`` not covered, ascending."""
        out, pos = [], 0
        for a, b in self._ranges:
            if a >= size:
                break
            if a > pos:
                out.append((pos, a))
            pos = max(pos, b)
        if pos < size:
            out.append((pos, size))
        return out

    def covers(self, size: int) -> bool:
        """Whether ``[0, size)`` is fully covered."""
        return not self.holes(size)


def sidecar_path(final_path: Path) -> Path:
    """The sidecar of a download: ``<name>.part.json`` next to ``<name>.part``."""
    p = part_path(final_path)
    return p.with_name(p.name + SIDECAR_SUFFIX)


def sidecar_text(entry: LogEntry, ranges: ByteRanges) -> str:
    """The sidecar content (JSON) for `entry` with `ranges` received."""
    return json.dumps(
        {
            "format": SIDECAR_FORMAT,
            "log_id": entry.log_id,
            "size_bytes": entry.size_bytes,
            "time_utc_s": entry.time_utc_s,
            "ranges": [list(r) for r in ranges.ranges],
        }
    )


def parse_sidecar(text: str, entry: LogEntry) -> ByteRanges | None:
    """The ranges of a sidecar if it describes the same log as `entry`, else None.

    The same log means same size and time (ids can shift after an erase); an unreadable
    or foreign sidecar gives None (the download starts over).
    """
    try:
        data = json.loads(text)
        if data.get("format") != SIDECAR_FORMAT:
            return None
        if data["size_bytes"] != entry.size_bytes or data["time_utc_s"] != entry.time_utc_s:
            return None
        ranges = ByteRanges((int(a), int(b)) for a, b in data["ranges"])
    except (ValueError, KeyError, TypeError, AttributeError):
        return None
    if ranges.ranges and ranges.ranges[-1][1] > entry.size_bytes:
        return None
    return ranges


class ResumableFile:
    """The ``.part`` file of one download and its sidecar, resumed when they match `entry`.

    Parameters
    ----------
    final : Path
        The name the complete file gets.
    entry : LogEntry
        The log being downloaded (a sidecar of another log is ignored: fresh start).
    clock : callable
        Monotonic clock in seconds (paces `save_now_and_then`).

    Notes
    -----
    `close` it (``contextlib.closing``), then `finish` checks and renames.
    """

    def __init__(self, final: Path, entry: LogEntry, clock: Callable[[], float]) -> None:
        self.final = final
        self.part, self.sidecar = part_path(final), sidecar_path(final)
        self.entry = entry
        self.clock = clock
        ranges: ByteRanges | None = None
        if self.part.exists() and self.sidecar.exists():
            with contextlib.suppress(OSError):
                ranges = parse_sidecar(self.sidecar.read_text(encoding="utf-8"), entry)
        held = ranges.ranges[-1][1] if ranges is not None and ranges.ranges else 0
        if ranges is None or self.part.stat().st_size < held:
            ranges, mode = ByteRanges(), "w+b"
        else:
            mode = "r+b"
        self.ranges = ranges
        #: Bytes already held from an earlier, interrupted run (0: fresh start).
        self.resumed_bytes = ranges.total()
        self._fh = open(self.part, mode)  # noqa: SIM115 - closed by the caller
        self._saved_at = self.clock()

    def close(self) -> None:
        """Close the ``.part`` file (then `finish`)."""
        self._fh.close()

    def write(self, ofs: int, data: bytes) -> None:
        """Write `data` at byte `ofs` and mark it received.

        Parameters
        ----------
        ofs
            Byte offset in the log.
        data
            The bytes.
        """
        self._fh.seek(ofs)
        self._fh.write(data)
        self.ranges.add(ofs, ofs + len(data))

    def save(self) -> None:
        """Flush the data to disk, then the sidecar that describes it."""
        self._fh.flush()
        os.fsync(self._fh.fileno())
        atomic_write_text(self.sidecar, sidecar_text(self.entry, self.ranges))

    def save_now_and_then(self) -> None:
        """`save`, if the last save is more than a second old."""
        if self.clock() - self._saved_at > 1.0:
            self.save()
            self._saved_at = self.clock()

    def finish(self) -> tuple[Path, bool, str]:
        """After closing: rename to the final name if complete.

        Returns
        -------
        tuple
            The file's path (final or ``.part``), whether it is complete, and if not why
            (a size check that failed; "" otherwise).
        """
        size = self.entry.size_bytes
        if self.ranges.covers(size) and self.part.stat().st_size == size:
            os.replace(self.part, self.final)
            self.sidecar.unlink(missing_ok=True)
            return self.final, True, ""
        return (
            self.part,
            False,
            f"size check failed: file {self.part.stat().st_size} bytes, log {size} bytes",
        )
