"""Download logs from PX4 (or ``fw-sim``) over MAVLink: list, fetch, resume, verify.

The protocol is PX4's (``mavlink_log_handler.cpp``): LOG_REQUEST_LIST is answered by one
LOG_ENTRY per log (ids from 0); LOG_REQUEST_DATA(id, ofs, count) by a stream of LOG_DATA
messages of up to 90 bytes; LOG_REQUEST_END ends the session; LOG_ERASE deletes all logs.

Reliability, as in MAVSDK's LogFiles plugin and QGroundControl:

- The received byte ranges are tracked (`ByteRanges`). When a requested stream ends (its
  last byte arrived, a short message marked the end of the file, or nothing came for
  ``data_timeout_s``) the first hole is requested again, until none is left.
- The data goes to ``<name>.part`` and the ranges to a sidecar ``<name>.part.json``, so a
  rerun after an interruption continues where it stopped; only a complete file of the
  announced size gets its final name (`fw_offboard.logs.resumable`).

This module is the protocol's client state machine, `LogClient`, over any `LogLink` (send
a message, poll for received ones; `MavlinkLogLink` in `fw_offboard.logs.log_link` is the
socket edge). The names of those modules are re-exported here.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from fw_offboard.logs.log_entry import LogEntry
from fw_offboard.logs.log_link import LogLink, MavlinkLogLink, normalize_url
from fw_offboard.logs.resumable import (
    SIDECAR_FORMAT,
    SIDECAR_SUFFIX,
    ByteRanges,
    ResumableFile,
    parse_sidecar,
    sidecar_path,
    sidecar_text,
)
from fw_offboard.mavlink.adapter import MAV_AUTOPILOT_INVALID, MAV_TYPE_GCS, Message

__all__ = [
    "AUTOPILOT_COMPONENT",
    "LOG_DATA_LEN",
    "SIDECAR_FORMAT",
    "SIDECAR_SUFFIX",
    "ByteRanges",
    "DownloadResult",
    "LogClient",
    "LogDownloadError",
    "LogEntry",
    "LogLink",
    "MavlinkLogLink",
    "ResumableFile",
    "Progress",
    "normalize_url",
    "parse_sidecar",
    "sidecar_path",
    "sidecar_text",
]

#: Payload bytes per LOG_DATA message.
LOG_DATA_LEN = 90
#: The component PX4's autopilot answers as (MAV_COMP_ID_AUTOPILOT1).
AUTOPILOT_COMPONENT = 1

Progress = Callable[[int, int, str], None]


class LogDownloadError(Exception):
    """No vehicle, no answer to a list request, or an unknown log id (one-line message)."""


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
        t0 = self.clock()
        label = f"log {entry.log_id}"
        re_requests = 0
        reason = ""
        with contextlib.closing(ResumableFile(final, entry, self.clock)) as part:
            ranges = part.ranges
            try:
                part.save()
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
                    self._receive_stream(entry, part, end, progress, label)
                    part.save_now_and_then()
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
                part.save()
            except KeyboardInterrupt:
                with contextlib.suppress(OSError):
                    part.save()
                raise
        if progress is not None:
            progress(ranges.total(), entry.size_bytes, label)
        path, complete, size_reason = part.finish()
        return DownloadResult(
            entry,
            path,
            complete,
            ranges.total(),
            part.resumed_bytes,
            re_requests,
            self.clock() - t0,
            "" if complete else (reason or size_reason),
        )

    def _receive_stream(
        self,
        entry: LogEntry,
        part: ResumableFile,
        req_end: int,
        progress: Progress | None,
        label: str,
    ) -> None:
        """Take LOG_DATA into `part` until the requested range ends or the link goes quiet.

        After each batch of messages the sidecar is saved if it is a second old.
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
                    part.write(ofs, bytes(m["data"][:count]))
                if ofs + count >= req_end or count < LOG_DATA_LEN:
                    done = True
            if progress is not None:
                progress(part.ranges.total(), size, label)
            part.save_now_and_then()
            if done:
                return

    def end(self) -> None:
        """Send LOG_REQUEST_END (PX4 then stops streaming and leaves log mode)."""
        self.link.send("LOG_REQUEST_END", self._target())

    def erase_all(self) -> None:
        """Send LOG_ERASE: the vehicle deletes all its logs (PX4 sends no answer)."""
        self.link.send("LOG_ERASE", self._target())
