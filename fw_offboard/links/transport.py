"""The link's byte pipe, and its real-time defaults (the only place the link meets the OS).

:class:`~fw_offboard.links.session.MavlinkSession` talks to a :class:`ByteTransport` and
reads a monotonic clock, both injected; :class:`UrlTransport` (the sockets and serial ports
of a connection string, waiting with ``select``) and :func:`monotonic_s` are what
``fw-offboard fly`` uses. A test passes a transport and a clock of its own (``tests/harness.py``
steps fw-sim's server in the same process on a simulated clock).
"""

from __future__ import annotations

import select
import time
from typing import Protocol

from fw_offboard.mavlink.adapter import Transport

#: Datagrams (or stream chunks) taken in one receive at most, bounded against a flood.
MAX_CHUNKS_PER_RECEIVE = 4096


class ByteTransport(Protocol):
    """Bytes out, bytes in with a timeout.

    ``datagram`` is True when every chunk :meth:`receive` returns holds whole frames (UDP):
    the decoder then restarts for each, so a truncated datagram cannot swallow the next.
    """

    datagram: bool

    def write(self, data: bytes) -> None:
        """Send ``data`` (dropped silently when the peer is not known yet)."""
        ...

    def receive(self, timeout_s: float) -> list[bytes]:
        """Wait up to ``timeout_s`` (on the link's clock) for input; every chunk available.

        Returns at once when input is already there, and may return empty.
        """
        ...

    def close(self) -> None:
        """Release the transport."""
        ...


def monotonic_s() -> float:
    """The default clock of the link: monotonic wall seconds."""
    return time.monotonic()


def epoch_s() -> float:
    """Wall-clock (Unix epoch) seconds, for the .tlog stamps."""
    return time.time()


class UrlTransport:
    """A :class:`ByteTransport` on a connection string (udpin, udpout, tcp, serial).

    Parameters
    ----------
    url
        As :class:`fw_offboard.mavlink.adapter.Transport` takes it.

    Raises
    ------
    ConnectionError
        The connection cannot be opened.
    """

    def __init__(self, url: str) -> None:
        self._t = Transport(url)
        self.url = url
        self.datagram = self._t.datagram
        self._fd = self._t.fileno()

    def write(self, data: bytes) -> None:
        """Send ``data``."""
        self._t.write(data)

    def receive(self, timeout_s: float) -> list[bytes]:
        """Wait with ``select`` up to ``timeout_s`` wall seconds, then read what is there."""
        if self._fd is not None and timeout_s > 0:
            try:
                select.select([self._fd], [], [], timeout_s)
            except (OSError, ValueError):
                time.sleep(min(timeout_s, 0.001))
        out: list[bytes] = []
        for _ in range(MAX_CHUNKS_PER_RECEIVE):
            data = self._t.read()
            if not data:
                break
            out.append(data)
        if not out and self._fd is None and timeout_s > 0:
            time.sleep(min(timeout_s, 0.0005))  # no descriptor to wait on: do not spin
        return out

    def close(self) -> None:
        """Close the connection."""
        self._t.close()


__all__ = ["MAX_CHUNKS_PER_RECEIVE", "ByteTransport", "UrlTransport", "epoch_s", "monotonic_s"]
