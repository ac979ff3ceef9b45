"""One log on a vehicle, as PX4's LOG_ENTRY describes it."""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass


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
