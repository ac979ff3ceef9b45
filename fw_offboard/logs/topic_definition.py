"""A PX4 topic's name and fields, as the flight log writes it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class TopicDefinition:
    """A topic's name and its ``(type, name)`` fields, without the timestamp."""

    name: str
    fields: tuple[tuple[str, str], ...]
