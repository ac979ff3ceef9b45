"""The byte links of the HIL bridge: the SITL TCP server (PX4's ``simulator_mavlink`` is the
client: the bridge listens, 127.0.0.1:4560 by default, and accepts PX4 again whenever it
restarts; TCP_NODELAY on every connection, because lockstep makes each sensor/actuator
round trip latency-bound) and the HITL serial link (a Pixhawk's USB, 921600 baud by
default), with the parsing of their endpoints.
"""

from __future__ import annotations

import contextlib
import logging
import select
import socket
from dataclasses import dataclass

_log = logging.getLogger("fw_hil")

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 4560
DEFAULT_BAUD = 921600


class EndpointError(ValueError):
    """A ``--px4`` or ``--serial`` string that cannot be used; the message says why."""


@dataclass(frozen=True, slots=True)
class TcpEndpoint:
    """Where the SITL server listens."""

    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT


@dataclass(frozen=True, slots=True)
class SerialEndpoint:
    """A HITL serial device and baud rate."""

    device: str
    baud: int = DEFAULT_BAUD


def parse_tcpin(url: str) -> TcpEndpoint:
    """Parse ``tcpin:HOST:PORT`` (``tcpin::PORT`` or ``tcpin:PORT`` use 127.0.0.1)."""
    if not url.startswith("tcpin:"):
        raise EndpointError(f"--px4 {url}: expected tcpin:HOST:PORT (the bridge listens)")
    rest = url[len("tcpin:") :]
    host, sep, port_s = rest.rpartition(":")
    if not sep:
        host, port_s = "", rest
    try:
        port = int(port_s)
    except ValueError:
        raise EndpointError(f"--px4 {url}: port {port_s!r} is not a number") from None
    if not 0 <= port <= 65535:
        raise EndpointError(f"--px4 {url}: port {port} out of range 0..65535")
    return TcpEndpoint(host or DEFAULT_HOST, port)


def parse_serial(spec: str) -> SerialEndpoint:
    """Parse ``DEVICE[:BAUD]``, e.g. ``/dev/ttyACM0:921600`` (921600 if omitted)."""
    device, sep, baud_s = spec.rpartition(":")
    if not sep or not baud_s.isdigit():
        device, baud_s = spec, str(DEFAULT_BAUD)
    if not device:
        raise EndpointError(f"--serial {spec}: expected DEVICE:BAUD")
    baud = int(baud_s)
    if baud <= 0:
        raise EndpointError(f"--serial {spec}: baud must be > 0")
    return SerialEndpoint(device, baud)


# --- links ------------------------------------------------------------------------------


class TcpLink:
    """One accepted PX4 connection (TCP_NODELAY)."""

    def __init__(self, sock: socket.socket, peer: str) -> None:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
        self._sock = sock
        self.peer = peer
        self.closed = False

    def fileno(self) -> int:
        return self._sock.fileno()

    def read(self, timeout_s: float) -> bytes | None:
        """Bytes received within ``timeout_s`` (b"" if none); None once the peer is gone."""
        if self.closed:
            return None
        try:
            ready, _, _ = select.select([self._sock], [], [], max(timeout_s, 0.0))
            if not ready:
                return b""
            data = self._sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            data = b""
        if not data:
            self.close()
            return None
        return data

    def write(self, data: bytes) -> bool:
        """Send all of ``data``; False (and closed) if the peer is gone."""
        if self.closed:
            return False
        view = memoryview(data)
        try:
            while view:
                try:
                    n = self._sock.send(view)
                except BlockingIOError:
                    select.select([], [self._sock], [], 1.0)
                    continue
                view = view[n:]
        except OSError:
            self.close()
            return False
        return True

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            with contextlib.suppress(OSError):
                self._sock.close()


class TcpServer:
    """The listening socket PX4 SITL connects to (port 0 picks a free port).

    Raises
    ------
    EndpointError
        If the address cannot be bound (in use, or not an address of this host).
    """

    def __init__(self, endpoint: TcpEndpoint) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((endpoint.host, endpoint.port))
            sock.listen(1)
        except OSError as exc:
            sock.close()
            raise EndpointError(
                f"cannot listen on {endpoint.host}:{endpoint.port} ({exc.strerror or exc})"
            ) from None
        self._sock = sock
        self.host, self.port = sock.getsockname()[:2]

    def accept(self, timeout_s: float) -> TcpLink | None:
        """A new PX4 connection, or None within ``timeout_s``."""
        try:
            ready, _, _ = select.select([self._sock], [], [], timeout_s)
            if not ready:
                return None
            conn, addr = self._sock.accept()
        except OSError:
            return None
        return TcpLink(conn, f"{addr[0]}:{addr[1]}")

    def close(self) -> None:
        self._sock.close()


class SerialLink:
    """A HITL serial port through pyserial (opened on construction).

    Raises
    ------
    EndpointError
        If the device cannot be opened.
    """

    def __init__(self, endpoint: SerialEndpoint) -> None:
        import serial  # pyserial; imported here so SITL users need no serial port support

        try:
            self._port = serial.Serial(endpoint.device, endpoint.baud, timeout=0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise EndpointError(f"--serial {endpoint.device}: cannot open ({exc})") from None
        self.peer = f"{endpoint.device}@{endpoint.baud}"
        self.closed = False

    def fileno(self) -> int:
        return self._port.fileno()

    def read(self, timeout_s: float) -> bytes | None:
        if self.closed:
            return None
        try:
            ready, _, _ = select.select([self._port], [], [], max(timeout_s, 0.0))
            if not ready:
                return b""
            return bytes(self._port.read(self._port.in_waiting or 1))
        except (OSError, ValueError):
            self.close()
            return None

    def write(self, data: bytes) -> bool:
        if self.closed:
            return False
        try:
            self._port.write(data)
        except (OSError, ValueError):
            self.close()
            return False
        return True

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._port.close()


Link = TcpLink | SerialLink


# --- the session ------------------------------------------------------------------------
