"""A tiny test autopilot for the log tools: HEARTBEAT as a PX4 fixed wing, and a log folder.

It sends HEARTBEAT (MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_PX4) at 1 Hz from system 1,
component 1, answers COMMAND_LONG with COMMAND_ACK (unsupported), and serves a folder
through `sim_plant.log_server.LogServer`, streaming LOG_DATA at ``rate_msgs_per_s``. It
sends to ``target`` (if given) and to whoever sent it a frame last.

Fault injection: ``drop(fields)`` may drop chosen LOG_DATA messages; ``stall_after_bytes``
silently drops all LOG_DATA once that many bytes have been sent (a link that dies).

Run as a process: ``python tests/log_autopilot.py --listen 127.0.0.1:P --log-dir DIR
[--target 127.0.0.1:Q] [--rate N]``.
"""

from __future__ import annotations

import argparse
import contextlib
import select
import socket
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from fw_offboard.mavlink.adapter import (  # noqa: E402
    MAV_AUTOPILOT_PX4,
    MAV_TYPE_FIXED_WING,
    MavCodec,
)
from sim_plant.log_server import LogServer  # noqa: E402
from tests.ports import free_udp_port as free_port  # noqa: E402, F401 - re-exported

Address = tuple[str, int]


class LogAutopilot:
    """The test autopilot; `start` runs it in a thread, `stop` ends it."""

    def __init__(
        self,
        log_dir: Path,
        *,
        listen: Address = ("127.0.0.1", 0),
        target: Address | None = None,
        rate_msgs_per_s: float = 8000.0,
        drop: Callable[[dict[str, Any]], bool] | None = None,
        stall_after_bytes: int | None = None,
    ) -> None:
        self.server = LogServer(log_dir)
        self.codec = MavCodec(1, 1)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        self.sock.bind(listen)
        self.sock.setblocking(False)
        self.address: Address = self.sock.getsockname()
        self.target = target
        self.peer: Address | None = None
        self.rate = rate_msgs_per_s
        self.drop = drop
        self.stall_after_bytes = stall_after_bytes
        self.dropped = 0
        self.data_sent_bytes = 0
        self.requests: list[dict[str, Any]] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> LogAutopilot:
        """Run the loop in a daemon thread."""
        self._thread = threading.Thread(target=self.run, name="log-autopilot", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """End the loop and close the socket."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self.server.close()
        self.sock.close()

    def _send(self, name: str, fields: dict[str, Any]) -> None:
        if name == "LOG_DATA":
            if (
                self.stall_after_bytes is not None
                and self.data_sent_bytes >= self.stall_after_bytes
            ):
                self.dropped += 1
                return
            if self.drop is not None and self.drop(fields):
                self.dropped += 1
                return
            self.data_sent_bytes += int(fields["count"])
        frame = self.codec.encode(name, **fields)
        for addr in {a for a in (self.target, self.peer) if a is not None}:
            with contextlib.suppress(OSError):
                self.sock.sendto(frame, addr)

    def run(self) -> None:
        """The loop: heartbeat at 1 Hz, replies, LOG_DATA at the set rate."""
        next_hb = 0.0
        tick = 0.005
        carry = 0.0
        last = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + 1.0
                self._send(
                    "HEARTBEAT",
                    {
                        "type": MAV_TYPE_FIXED_WING,
                        "autopilot": MAV_AUTOPILOT_PX4,
                        "base_mode": 1,
                        "custom_mode": 0,
                        "system_status": 3,
                        "mavlink_version": 3,
                    },
                )
            ready, _, _ = select.select([self.sock], [], [], tick)
            if ready:
                for _ in range(64):
                    try:
                        data, addr = self.sock.recvfrom(65535)
                    except (BlockingIOError, OSError):
                        break
                    if addr != self.peer:
                        next_hb = 0.0  # greet a new peer at once
                    self.peer = addr
                    for msg in self.codec.decode(data):
                        if msg.name.startswith("LOG_"):
                            self.requests.append({"name": msg.name, **msg.fields})
                        if msg.name == "COMMAND_LONG":
                            self._send(
                                "COMMAND_ACK",
                                {
                                    "command": msg["command"],
                                    "result": 3,
                                    "progress": 0,
                                    "result_param2": 0,
                                    "target_system": msg.src_system,
                                    "target_component": msg.src_component,
                                },
                            )
                        for name, fields in self.server.handle(msg):
                            self._send(name, fields)
            now = time.monotonic()
            carry += (now - last) * self.rate
            last = now
            n = int(carry)
            if n and self.server.streaming:
                carry -= n
                for name, fields in self.server.pending(n):
                    self._send(name, fields)
            elif not self.server.streaming:
                carry = 0.0


def _address(text: str) -> Address:
    host, port = text.rsplit(":", 1)
    return host, int(port)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--listen", type=_address, required=True)
    p.add_argument("--target", type=_address, default=None)
    p.add_argument("--log-dir", type=Path, required=True)
    p.add_argument("--rate", type=float, default=8000.0)
    args = p.parse_args()
    ap = LogAutopilot(
        args.log_dir, listen=args.listen, target=args.target, rate_msgs_per_s=args.rate
    )
    with contextlib.suppress(KeyboardInterrupt):
        ap.run()


if __name__ == "__main__":
    main()
