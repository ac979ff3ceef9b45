"""Download logs from PX4 (or ``fw-sim``) over MAVLink: list, fetch, resume, verify.

The protocol is PX4's (``mavlink_log_handler.cpp``): LOG_REQUEST_LIST is answered by one
LOG_ENTRY per log (ids from 0); LOG_REQUEST_DATA(id, ofs, count) by a stream of LOG_DATA
messages of up to 90 bytes; LOG_REQUEST_END ends the session; LOG_ERASE deletes all logs.

Reliability, as in MAVSDK's LogFiles plugin and QGroundControl:

- The received byte ranges are tracked (`ByteRanges`). When a requested stream ends (its
  last byte arrived, a short message marked the end of the file, or nothing came for
  ``data_timeout_s``) the first hole is requested again, until none is left.
- The data goes to ``<name>.part`` and the ranges to a sidecar ``<name>.part.json`` (saved
  about once a second and on exit, after the data it describes is flushed), so a rerun after
  an interruption continues where it stopped instead of starting over.
- At the end the ranges must cover ``[0, size)`` and the file must have exactly the size the
  LOG_ENTRY announced; only then is ``.part`` renamed. A download that cannot be completed
  stays ``.part`` (with its sidecar) and is reported as incomplete.

Core and edge: `ByteRanges` and the sidecar format are pure; `LogClient` runs the protocol
over any `LogLink` (send a message, poll for received ones); `MavlinkLogLink` is the socket
edge over the project's MAVLink adapter.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import select
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TextIO

from fw_offboard.logs.atomic import atomic_write_text, part_path
from fw_offboard.mavlink.adapter import (
    MAV_AUTOPILOT_INVALID,
    MAV_TYPE_GCS,
    MavCodec,
    Message,
    Transport,
)
from fw_offboard.progress import ProgressBar, megabytes

#: Payload bytes per LOG_DATA message.
LOG_DATA_LEN = 90
#: The component PX4's autopilot answers as (MAV_COMP_ID_AUTOPILOT1).
AUTOPILOT_COMPONENT = 1
SIDECAR_SUFFIX = ".json"
SIDECAR_FORMAT = "fw-offboard-log-download/1"


class LogDownloadError(Exception):
    """No vehicle, no answer to a list request, or an unknown log id (one-line message)."""


# -- pure core -------------------------------------------------------------------------------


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


@dataclass(frozen=True, slots=True)
class LogEntry:
    """One log on the vehicle, as LOG_ENTRY describes it.

    Attributes
    ----------
    log_id : int
        Vehicle log id (PX4: 0-based).
    size_bytes : int
        Size in bytes.
    time_utc_s : int
        Log time, Unix seconds (0 if the vehicle has no clock).
    num_logs : int
        Number of logs on the vehicle when listed.
    """

    log_id: int
    size_bytes: int
    time_utc_s: int
    num_logs: int = 0

    @property
    def date_utc(self) -> str:
        """ISO 8601 date of the log (``1970-01-01T00:00:00Z`` if unknown)."""
        stamp = _dt.datetime.fromtimestamp(self.time_utc_s, tz=_dt.UTC)
        return stamp.strftime("%Y-%m-%dT%H:%M:%SZ")

    @property
    def file_name(self) -> str:
        """The name a download is saved under: ``log_<id>_<date>.ulg`` (as QGroundControl)."""
        stamp = _dt.datetime.fromtimestamp(self.time_utc_s, tz=_dt.UTC)
        return f"log_{self.log_id}_{stamp.strftime('%Y-%m-%d-%H-%M-%S')}.ulg"


@dataclass(frozen=True, slots=True)
class DownloadResult:
    """What one download achieved.

    Attributes
    ----------
    entry : LogEntry
        The log.
    path : Path
        The final file if complete, else the ``.part`` file.
    complete : bool
        True when every byte arrived and the size matched; the file has its final name.
    bytes_received : int
        Bytes held at the end (resumed ones included).
    resumed_from_bytes : int
        Bytes already held from an earlier, interrupted run (0: fresh start).
    re_requests : int
        LOG_REQUEST_DATA sent for holes (after losses or timeouts).
    elapsed_s : float
        Wall time of this run.
    reason : str
        Why it stopped incomplete ("" when complete).
    """

    entry: LogEntry
    path: Path
    complete: bool
    bytes_received: int
    resumed_from_bytes: int
    re_requests: int
    elapsed_s: float
    reason: str = ""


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


# -- edges -----------------------------------------------------------------------------------


class LogLink(Protocol):
    """What `LogClient` needs from a connection."""

    def send(self, name: str, fields: dict[str, Any]) -> None:
        """Encode and send one message."""

    def poll(self, timeout_s: float) -> list[Message]:
        """Messages received within `timeout_s` (returns as soon as some arrive)."""


def normalize_url(url: str) -> str:
    """Accept MAVSDK-style ``udpin://host:port`` as well as ``udpin:host:port``."""
    for scheme in ("udpin", "udpout", "udp", "tcpin", "tcp", "serial"):
        prefix = f"{scheme}://"
        if url.startswith(prefix):
            return f"{scheme}:{url[len(prefix) :]}"
    return url


class MavlinkLogLink:
    """A `LogLink` over a connection string (``udpin:``, ``udpout:``, ``tcp:``, ``serial:``).

    Parameters
    ----------
    url : str
        Connection string; ``udpin://HOST:PORT`` (MAVSDK style) is accepted too.
    system_id, component_id : int
        The ids this side sends as (a GCS: 255, 190 by default).
    """

    def __init__(self, url: str, system_id: int = 255, component_id: int = 190) -> None:
        self.url = url
        self.transport = Transport(normalize_url(url))
        self.codec = MavCodec(system_id, component_id)

    def send(self, name: str, fields: dict[str, Any]) -> None:
        self.transport.write(self.codec.encode(name, **fields))

    def poll(self, timeout_s: float) -> list[Message]:
        deadline = time.monotonic() + timeout_s
        fd = self.transport.fileno()
        while True:
            msgs = self.transport.read_messages(self.codec)
            if msgs:
                # drain what else is queued, so bursts are taken in one go
                for _ in range(256):
                    more = self.transport.read_messages(self.codec)
                    if not more:
                        break
                    msgs += more
                return msgs
            left = deadline - time.monotonic()
            if left <= 0:
                return []
            if fd is not None:
                select.select([fd], [], [], min(left, 0.05))
            else:
                time.sleep(min(left, 0.002))

    def close(self) -> None:
        """Close the connection."""
        self.transport.close()


def ByteProgress(stream: TextIO = sys.stderr, *, force: bool = False) -> ProgressBar:  # noqa: N802
    """``[####    ]  1.2 / 3.4 MB  log 3`` on stderr, only on a terminal (unless `force`)."""
    return ProgressBar(stream, amount=megabytes, delay_s=0.0, force=force)


Progress = Callable[[int, int, str], None]


class LogClient:
    """PX4's log protocol, client side, over a `LogLink`.

    Parameters
    ----------
    link : LogLink
        The connection.
    target_system : int or None
        The vehicle's system id; None: taken from the first autopilot HEARTBEAT
        (`wait_vehicle`).
    target_component : int
        The autopilot component (1).
    data_timeout_s : float
        Silence after which a stream counts as ended and its holes are requested again.
    max_retries : int
        Consecutive re-requests without any new byte before a download is given up.
    window_bytes : int
        Largest range asked for in one LOG_REQUEST_DATA.
    clock : callable
        Monotonic clock in seconds (injectable for tests).
    """

    def __init__(
        self,
        link: LogLink,
        *,
        target_system: int | None = None,
        target_component: int = AUTOPILOT_COMPONENT,
        data_timeout_s: float = 0.3,
        max_retries: int = 20,
        window_bytes: int = LOG_DATA_LEN * 4096,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.link = link
        self.target_system = target_system
        self.target_component = target_component
        self.data_timeout_s = data_timeout_s
        self.max_retries = max_retries
        self.window_bytes = max(LOG_DATA_LEN, window_bytes - window_bytes % LOG_DATA_LEN)
        self.clock = clock
        self._last_heartbeat = -1e9

    # -- session ------------------------------------------------------------------------

    def _heartbeat(self, force: bool = False) -> None:
        """A GCS heartbeat about once a second (lets udpout peers and PX4 see us)."""
        now = self.clock()
        if force or now - self._last_heartbeat >= 1.0:
            self._last_heartbeat = now
            self.link.send(
                "HEARTBEAT",
                {
                    "type": MAV_TYPE_GCS,
                    "autopilot": MAV_AUTOPILOT_INVALID,
                    "base_mode": 0,
                    "custom_mode": 0,
                    "system_status": 0,
                    "mavlink_version": 3,
                },
            )

    def _poll(self, timeout_s: float) -> list[Message]:
        self._heartbeat()
        msgs = self.link.poll(timeout_s)
        if self.target_system is None:
            return msgs
        return [m for m in msgs if m.src_system == self.target_system]

    def wait_vehicle(self, timeout_s: float = 5.0) -> int:
        """Wait for an autopilot HEARTBEAT; returns (and targets) its system id.

        Raises
        ------
        LogDownloadError
            If none arrives within `timeout_s`.
        """
        if self.target_system is not None:
            return self.target_system
        deadline = self.clock() + timeout_s
        self._heartbeat(force=True)
        while self.clock() < deadline:
            for m in self.link.poll(0.1):
                if m.name == "HEARTBEAT" and m["autopilot"] != MAV_AUTOPILOT_INVALID:
                    self.target_system = m.src_system
                    self.target_component = m.src_component or AUTOPILOT_COMPONENT
                    return m.src_system
            self._heartbeat()
        raise LogDownloadError(f"no autopilot heartbeat within {timeout_s:g} s")

    def _target(self) -> dict[str, int]:
        return {
            "target_system": self.target_system or 1,
            "target_component": self.target_component,
        }

    # -- list ---------------------------------------------------------------------------

    def list_entries(self, timeout_s: float = 3.0) -> list[LogEntry]:
        """All logs on the vehicle, by id (missing entries are asked for again).

        Raises
        ------
        LogDownloadError
            If the vehicle does not answer, or the list stays incomplete.
        """
        got: dict[int, LogEntry] = {}
        num_logs: int | None = None
        deadline = self.clock() + timeout_s
        self.link.send("LOG_REQUEST_LIST", {**self._target(), "start": 0, "end": 0xFFFF})
        last_rx = self.clock()
        while self.clock() < deadline:
            for m in self._poll(0.1):
                if m.name != "LOG_ENTRY":
                    continue
                last_rx = self.clock()
                if m["num_logs"] == 0:
                    return []
                num_logs = int(m["num_logs"])
                got[int(m["id"])] = LogEntry(
                    int(m["id"]), int(m["size"]), int(m["time_utc"]), num_logs
                )
            if num_logs is not None and len(got) >= num_logs:
                return [got[k] for k in sorted(got)]
            if self.clock() - last_rx > 0.5:
                # re-request: the missing ids (PX4 0-based; ArduPilot 1-based: use what we saw)
                base = min(got) if got else 0
                missing = [i for i in range(base, base + (num_logs or 0)) if i not in got]
                start, end = (missing[0], missing[-1]) if missing else (0, 0xFFFF)
                self.link.send("LOG_REQUEST_LIST", {**self._target(), "start": start, "end": end})
                last_rx = self.clock()
        if num_logs is None:
            raise LogDownloadError(f"no LOG_ENTRY answer within {timeout_s:g} s")
        raise LogDownloadError(f"log list incomplete: {len(got)} of {num_logs} entries")

    # -- download -----------------------------------------------------------------------

    def download(
        self,
        entry: LogEntry,
        out_dir: Path,
        *,
        progress: Progress | None = None,
        deadline_s: float | None = None,
        file_name: str | None = None,
    ) -> DownloadResult:
        """Download one log into `out_dir` (resuming a ``.part`` left by an earlier run).

        Parameters
        ----------
        entry : LogEntry
            From `list_entries`.
        out_dir : Path
            Destination folder (created if missing).
        progress : callable, optional
            Called as ``progress(bytes_done, bytes_total, label)``.
        deadline_s : float, optional
            Give up (incomplete) after this much wall time.
        file_name : str, optional
            Final file name (default `LogEntry.file_name`).

        Returns
        -------
        DownloadResult
            ``complete`` only if every byte arrived and the size matched.

        Notes
        -----
        Never leaves a file that looks complete unless it is: the data is in ``.part``
        until the final check passes. KeyboardInterrupt saves the sidecar and re-raises.
        """
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        final = out_dir / (file_name or entry.file_name)
        part, side = part_path(final), sidecar_path(final)
        t0 = self.clock()
        ranges: ByteRanges | None = None
        if part.exists() and side.exists():
            with contextlib.suppress(OSError):
                ranges = parse_sidecar(side.read_text(encoding="utf-8"), entry)
        if ranges is None or part.stat().st_size < (ranges.ranges[-1][1] if ranges.ranges else 0):
            ranges = ByteRanges()
            mode = "w+b"
        else:
            mode = "r+b"
        resumed = ranges.total()
        label = f"log {entry.log_id}"
        re_requests = 0
        reason = ""
        with open(part, mode) as fh:
            saved_at = self.clock()

            def save() -> None:
                fh.flush()
                os.fsync(fh.fileno())
                atomic_write_text(side, sidecar_text(entry, ranges))

            def save_now_and_then() -> None:
                nonlocal saved_at
                if self.clock() - saved_at > 1.0:
                    save()
                    saved_at = self.clock()

            try:
                save()
                retries = 0
                asked_up_to = 0
                while True:
                    holes = ranges.holes(entry.size_bytes)
                    if not holes:
                        break
                    if deadline_s is not None and self.clock() - t0 > deadline_s:
                        reason = f"gave up after {deadline_s:g} s"
                        break
                    start = holes[0][0]
                    end = min(holes[0][1], start + self.window_bytes)
                    self.link.send(
                        "LOG_REQUEST_DATA",
                        {**self._target(), "id": entry.log_id, "ofs": start, "count": end - start},
                    )
                    if start < asked_up_to:
                        re_requests += 1
                    asked_up_to = max(asked_up_to, end)
                    before = ranges.total()
                    self._receive_stream(entry, fh, ranges, end, progress, label, save_now_and_then)
                    save_now_and_then()
                    if ranges.total() > before:
                        retries = 0
                    else:
                        retries += 1
                        if retries > self.max_retries:
                            reason = (
                                f"no data after {self.max_retries} re-requests "
                                f"({ranges.total()} of {entry.size_bytes} bytes)"
                            )
                            break
                save()
            except KeyboardInterrupt:
                with contextlib.suppress(OSError):
                    save()
                raise
        if progress is not None:
            progress(ranges.total(), entry.size_bytes, label)
        complete = ranges.covers(entry.size_bytes) and part.stat().st_size == entry.size_bytes
        if complete:
            os.replace(part, final)
            side.unlink(missing_ok=True)
            path = final
        else:
            path = part
            if not reason:
                reason = (
                    f"size check failed: file {part.stat().st_size} bytes, "
                    f"log {entry.size_bytes} bytes"
                )
        return DownloadResult(
            entry,
            path,
            complete,
            ranges.total(),
            resumed,
            re_requests,
            self.clock() - t0,
            "" if complete else reason,
        )

    def _receive_stream(
        self,
        entry: LogEntry,
        fh: Any,
        ranges: ByteRanges,
        req_end: int,
        progress: Progress | None,
        label: str,
        tick: Callable[[], None] | None = None,
    ) -> None:
        """Take LOG_DATA until the requested range ends or the link goes quiet.

        `tick` is called after each batch of messages (the caller saves its sidecar there).
        """
        last_rx = self.clock()
        size = entry.size_bytes
        while self.clock() - last_rx < self.data_timeout_s:
            done = False
            for m in self._poll(self.data_timeout_s / 3):
                if m.name != "LOG_DATA" or m["id"] != entry.log_id:
                    continue
                ofs, count = int(m["ofs"]), int(m["count"])
                if count > LOG_DATA_LEN or ofs + count > size:
                    continue
                last_rx = self.clock()
                if count:
                    fh.seek(ofs)
                    fh.write(bytes(m["data"][:count]))
                    ranges.add(ofs, ofs + count)
                if ofs + count >= req_end or count < LOG_DATA_LEN:
                    done = True
            if progress is not None:
                progress(ranges.total(), size, label)
            if tick is not None:
                tick()
            if done:
                return

    def end(self) -> None:
        """Send LOG_REQUEST_END (PX4 then stops streaming and leaves log mode)."""
        self.link.send("LOG_REQUEST_END", self._target())

    def erase_all(self) -> None:
        """Send LOG_ERASE: the vehicle deletes all its logs (PX4 sends no answer)."""
        self.link.send("LOG_ERASE", self._target())
