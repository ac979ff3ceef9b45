"""What the shell puts out besides the plant inputs: messages, log events and counts.

Every STATUSTEXT the shell sends is also an event for the flight log, stamped with the sim
time of the call that produced it (:class:`EventLog`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from fw_offboard.mavlink.adapter import MavSeverity
from fw_offboard.records import EventRecord

# The shell's severities by their old names (``server.py`` imports SEV_WARNING).
SEV_CRITICAL = MavSeverity.CRITICAL
SEV_WARNING = MavSeverity.WARNING
SEV_NOTICE = MavSeverity.NOTICE
SEV_INFO = MavSeverity.INFO

#: Log level of a STATUSTEXT severity (anything else logs as INFO).
_LEVELS: dict[int, str] = {SEV_CRITICAL: "ERR", SEV_WARNING: "WARNING", SEV_NOTICE: "NOTICE"}


@dataclass(frozen=True, slots=True)
class Outgoing:
    """One message for the server to encode and send: a name and its field values."""

    name: str
    fields: dict[str, Any]


@dataclass(slots=True)
class ShellCounters:
    """What the shell refused or ignored, for reports and tests."""

    setpoints_accepted: int = 0
    setpoints_rejected: int = 0
    setpoints_other_target: int = 0
    setpoints_no_thrust: int = 0
    commands: int = 0
    commands_wrong_target: int = 0
    offboard_losses: int = 0


class EventLog:
    """STATUSTEXT messages, each also kept as a log event at the shell's current sim time.

    Attributes
    ----------
    now_us : int
        Sim time the next events are stamped with (the shell sets it on every call).
    events : list of EventRecord
        The events since the last :meth:`drain`.
    """

    def __init__(self) -> None:
        self.now_us = 0
        self.events: list[EventRecord] = []

    def text(self, text: str, severity: int = SEV_INFO) -> Outgoing:
        """A STATUSTEXT (at most 50 characters), also kept in :attr:`events`.

        Parameters
        ----------
        text : str
            The message; the log keeps it whole, the STATUSTEXT its first 50 characters.
        severity : int
            MAV_SEVERITY.

        Returns
        -------
        Outgoing
            The STATUSTEXT to send.
        """
        self.events.append(EventRecord(self.now_us, _LEVELS.get(severity, "INFO"), text))
        return Outgoing(
            "STATUSTEXT",
            {"severity": int(severity), "text": text[:50], "id": 0, "chunk_seq": 0},
        )

    def drain(self) -> list[EventRecord]:
        """The events since the last call, oldest first; forgets them."""
        out, self.events = self.events, []
        return out
