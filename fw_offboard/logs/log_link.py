"""The connection a log download runs over: the `LogLink` protocol and `MavlinkLogLink`,
the socket edge over the project's MAVLink adapter."""

from __future__ import annotations

import select
import time
from typing import Any, Protocol

from fw_offboard.mavlink.adapter import MavCodec, Message, Transport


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
