"""Helpers for the fw-sim tests: a MAVLink client, an in-process sim, a real fw-sim process."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fw_offboard.config import Config
from fw_offboard.mavlink.adapter import MavCodec, Message
from sim_plant.server import ServerOptions, SimServer
from tests.ports import free_udp_port

ROOT = Path(__file__).resolve().parents[1]
OFFBOARD_MODE = 6 << 16
LOITER_MODE = (4 << 16) | (3 << 24)


class Client:
    """A GCS/offboard-like MAVLink client (system 255, component 190)."""

    def __init__(self, key: bytes | None = None, system: int = 255, component: int = 190) -> None:
        self.codec = MavCodec(system, component, key)

    def frame(self, name: str, **fields: Any) -> bytes:
        return self.codec.encode(name, **fields)

    def heartbeat(self) -> bytes:
        return self.frame(
            "HEARTBEAT",
            type=6,
            autopilot=8,
            base_mode=0,
            custom_mode=0,
            system_status=4,
            mavlink_version=3,
        )

    def command(self, command: int, *params: float, target: int = 1, comp: int = 1) -> bytes:
        p = list(params) + [0.0] * (7 - len(params))
        return self.frame(
            "COMMAND_LONG",
            target_system=target,
            target_component=comp,
            command=command,
            confirmation=0,
            **{f"param{i + 1}": float(p[i]) for i in range(7)},
        )

    def arm(self, arm: bool = True, force: bool = False) -> bytes:
        return self.command(400, 1.0 if arm else 0.0, 21196.0 if force else 0.0)

    def set_mode(self, main: int, sub: int = 0) -> bytes:
        return self.command(176, 1.0, float(main), float(sub))

    def attitude_target(
        self,
        pitch_rad: float | None = None,
        pitch_rate_radps: float | None = None,
        throttle: float = 0.5,
        *,
        type_mask: int | None = None,
        q: list[float] | None = None,
        target: int = 1,
    ) -> bytes:
        if q is None:
            p = pitch_rad or 0.0
            q = [math.cos(p / 2), 0.0, math.sin(p / 2), 0.0]
        if type_mask is None:
            # rates: attitude ignored (128), roll and pitch rates used; attitude: rates ignored
            type_mask = 128 if pitch_rad is None and pitch_rate_radps is not None else 7
        return self.frame(
            "SET_ATTITUDE_TARGET",
            time_boot_ms=0,
            target_system=target,
            target_component=1,
            type_mask=type_mask,
            q=q,
            body_roll_rate=0.0,
            body_pitch_rate=pitch_rate_radps or 0.0,
            body_yaw_rate=0.0,
            thrust=throttle,
        )

    def decode(self, data: bytes) -> list[Message]:
        return self.codec.decode(data)


@dataclass
class InProcessSim:
    """A SimServer without sockets; frames it sends are kept in ``sent``."""

    options: ServerOptions = field(default_factory=ServerOptions)
    cfg: Config = field(default_factory=Config)
    client: Client = field(default_factory=Client)

    def __post_init__(self) -> None:
        self.sent: list[bytes] = []
        self.server = SimServer(self.cfg, self.options, send=self._capture)
        self.addr = ("127.0.0.1", 40000)

    def _capture(self, frame: bytes, addr: tuple[str, int]) -> None:
        if addr == self.addr:
            self.sent.append(frame)

    @property
    def shell(self):
        return self.server.shell

    def push(self, frame: bytes) -> list[Message]:
        """Deliver one datagram; returns the messages the sim sent back."""
        self.sent.clear()
        self.server.handle_datagram(frame, self.addr)
        return self.drain()

    def drain(self) -> list[Message]:
        out = [m for f in self.sent for m in self.client.decode(f)]
        self.sent.clear()
        return out

    def run(self, seconds: float, setpoint: bytes | None = None, rate_hz: float = 50.0) -> None:
        """Advance sim time, optionally streaming ``setpoint`` at ``rate_hz``."""
        steps = round(seconds / self.cfg.sim.physics_dt_s)
        every = max(1, round(1.0 / rate_hz / self.cfg.sim.physics_dt_s))
        for i in range(steps):
            if setpoint is not None and i % every == 0:
                self.server.handle_datagram(setpoint, self.addr)
            self.server.step()
            if len(self.sent) > 10000:
                self.sent.clear()


def acks(messages: list[Message], command: int) -> list[int]:
    """Results of the COMMAND_ACKs for ``command``."""
    return [m["result"] for m in messages if m.name == "COMMAND_ACK" and m["command"] == command]


@contextlib.contextmanager
def fw_sim_process(*args: str, speed: float = 10.0) -> Iterator[tuple[subprocess.Popen, int, int]]:
    """Start ``fw-sim`` on free ports; yields (process, sim port, client port). Always killed."""
    sim_port, client_port = free_udp_port(), free_udp_port()
    cmd = [
        sys.executable,
        "-m",
        "sim_plant.cli",
        "--listen",
        f"127.0.0.1:{sim_port}",
        "--target",
        f"127.0.0.1:{client_port}",
        "--speed",
        str(speed),
        *args,
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT
    )
    try:
        yield proc, sim_port, client_port
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)


class UdpClient:
    """A UDP socket on ``client_port`` talking to fw-sim on ``sim_port``."""

    def __init__(self, sim_port: int, client_port: int, key: bytes | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # fw-sim at x10 sends thousands of datagrams a second: do not drop while not reading
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        self.sock.bind(("127.0.0.1", client_port))
        self.sock.settimeout(0.05)
        self.sim = ("127.0.0.1", sim_port)
        self.mav = Client(key)

    def send(self, frame: bytes) -> None:
        self.sock.sendto(frame, self.sim)

    def recv_all(self, duration_s: float) -> list[Message]:
        out: list[Message] = []
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            try:
                data, _ = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            out += self.mav.decode(data)
        return out

    def wait_for(self, pred, timeout_s: float = 5.0) -> Message | None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                data, _ = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            for m in self.mav.decode(data):
                if pred(m):
                    return m
        return None

    def close(self) -> None:
        self.sock.close()


def test_support_free_port_is_free() -> None:
    port = free_udp_port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))
