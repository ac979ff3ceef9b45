"""Links: what the runner talks to (the in-process plant, or a MAVLink autopilot)."""

from __future__ import annotations

from typing import Protocol

from fw_offboard.records import ContactEvent, EventRecord, PlantRecord
from fw_offboard.state import Command, VehicleState


class LinkLost(RuntimeError):
    """The link can no longer fly the vehicle; the message is the one-line reason."""


class Link(Protocol):
    """The runner's only view of a vehicle.

    ``receive`` blocks until the next state sample is due (the embedded plant returns at
    once; a MAVLink link waits for telemetry on the autopilot's clock) and raises
    :class:`LinkLost` when it cannot go on. ``send`` delivers one command.
    """

    def receive(self) -> VehicleState: ...

    def send(self, command: Command) -> None: ...

    def plant_record(self) -> PlantRecord | None: ...

    def drain_contacts(self) -> list[ContactEvent]: ...

    def drain_events(self) -> list[EventRecord]: ...

    def close(self) -> None: ...
