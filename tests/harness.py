"""One process, one simulated clock: a :class:`MavlinkLink` flying fw-sim's :class:`SimServer`.

The link's transport hands what it writes straight to ``SimServer.handle_datagram`` and, on
``receive(timeout_s)``, steps the server (``SimServer.step``) until a frame for the link
comes out or ``timeout_s`` of sim time has passed; the link's clock reads that sim clock.
So a flight, its timeouts and PX4's failsafe timing are exact and deterministic, and cost
only the CPU time of the physics and the codec: no sockets, no sleeping, no wall clock.

Typical use::

    h = Harness(cfg)
    h.link.connect(); h.link.start()
    result = run(cfg, h.link)
    h.link.finish()

``fly(args, cfg, harness)`` runs ``fw_offboard.cli.fly.run_fly`` (summary.json, logs and all) on
the harness instead of a socket.
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from fw_offboard.config import Config
from fw_offboard.links.mavlink import LinkOptions, MavlinkLink
from fw_offboard.mavlink.adapter import MavCodec, Message
from sim_plant.server import ServerOptions, SimServer

#: Where the link "listens" (fw-sim's default target, PX4's API port).
LINK_ADDR = ("127.0.0.1", 14540)
#: Where frames for a second observer (fw-sim's ``gcs`` output) go.
GCS_ADDR = ("127.0.0.1", 14550)
#: Epoch of the harness's .tlog stamps (2024-01-01), so logs are reproducible.
EPOCH_S = 1_704_067_200.0


class SimClock:
    """The one clock of a harness: seconds of sim time (the server's, and the link's)."""

    def __init__(self) -> None:
        self.t_s = 0.0

    def __call__(self) -> float:
        return self.t_s


@dataclass
class Harness:
    """A fw-sim server and a MAVLink link on one simulated clock.

    Parameters
    ----------
    cfg
        The configuration of both sides (the server takes its scenario from ``options``).
    options
        The server's options (default: the take-off scenario, target :data:`LINK_ADDR`).
    link_options
        The link's options.
    link_key
        The link's signing key (None: unsigned).
    deliver
        A filter on frames from the server to the link, ``deliver(frame, t_s) -> bool``
        (False drops it: a muted or lossy link).
    """

    cfg: Config
    options: ServerOptions = field(default_factory=lambda: ServerOptions(target=LINK_ADDR))
    link_options: LinkOptions | None = None
    link_key: bytes | None = None
    deliver: Callable[[bytes, float], bool] | None = None
    clock: SimClock = field(default_factory=SimClock)
    inbox: list[bytes] = field(default_factory=list)
    gcs: list[bytes] = field(default_factory=list)
    link_up: bool = True  # False: the link process is "dead" (nothing read or written)

    def __post_init__(self) -> None:
        self.server = SimServer(self.cfg, self.options, send=self._from_server)
        self.transport = SimTransport(self)
        self.link = self.make_link()

    def make_link(self, **kw: object) -> MavlinkLink:
        """A link on this harness's transport and clock (keywords as MavlinkLink takes)."""
        kw.setdefault("options", self.link_options)
        kw.setdefault("signing_key", self.link_key)
        return MavlinkLink(
            self.cfg,
            "harness:fw-sim",
            transport=self.transport,
            clock=self.clock,
            epoch=lambda: EPOCH_S,
            **kw,  # type: ignore[arg-type]
        )

    # --- the server side -------------------------------------------------------------------

    def _from_server(self, frame: bytes, addr: tuple[str, int]) -> None:
        if addr == GCS_ADDR:
            self.gcs.append(frame)
        if addr != LINK_ADDR or not self.link_up:
            return
        if self.deliver is None or self.deliver(frame, self.clock.t_s):
            self.inbox.append(frame)

    @property
    def next_step_s(self) -> float:
        """Sim time at which the server's next physics step completes."""
        return (self.server.time_us + self.server.dt_us) * 1e-6

    def step(self) -> None:
        """One physics step of the server, the clock moved to its end."""
        self.clock.t_s = max(self.clock.t_s, self.next_step_s)
        self.server.step()

    def run_sim(self, seconds: float) -> None:
        """Advance ``seconds`` of sim time with the link not reading (its input is dropped)."""
        end = self.clock.t_s + seconds
        while self.next_step_s <= end + 1e-9:
            self.step()
            self.inbox.clear()
        self.clock.t_s = max(self.clock.t_s, end)

    def run_until(self, pred: Callable[[], bool], max_s: float) -> bool:
        """Step the server (link not reading) until ``pred()``; False after ``max_s``."""
        end = self.clock.t_s + max_s
        while not pred():
            if self.next_step_s > end + 1e-9:
                return False
            self.step()
            self.inbox.clear()
        return True

    def kill_link(self) -> None:
        """The link process dies: from now on nothing reaches it and it sends nothing."""
        self.link_up = False
        self.inbox.clear()


class SimTransport:
    """The link's :class:`~fw_offboard.links.transport.ByteTransport` into a harness."""

    datagram = True

    def __init__(self, harness: Harness) -> None:
        self.h = harness
        self.written: int = 0

    def write(self, data: bytes) -> None:
        """Deliver one datagram to the server at the current sim time."""
        if not self.h.link_up:
            return
        self.written += 1
        self.h.server.handle_datagram(data, LINK_ADDR)

    def receive(self, timeout_s: float) -> list[bytes]:
        """Step the server until a frame for the link is out, or ``timeout_s`` of sim time."""
        h = self.h
        end = h.clock.t_s + max(timeout_s, 0.0)
        while not h.inbox:
            if h.next_step_s > end + 1e-9:
                h.clock.t_s = max(h.clock.t_s, end)
                break
            h.step()
        out, h.inbox = h.inbox, []
        return out

    def close(self) -> None:
        """Nothing to release."""


def fly(args: argparse.Namespace, cfg: Config, harness: Harness, **kw: object) -> int:
    """``fw_offboard.cli.fly.run_fly(args, cfg)`` with its link on ``harness`` (no socket)."""
    import fw_offboard.cli.fly as fly_mod

    made: list[MavlinkLink] = []

    def factory(_cfg: Config, _url: str, **link_kw: object) -> MavlinkLink:
        link = harness.make_link(**link_kw)
        made.append(link)
        harness.link = link
        return link

    with _patched(fly_mod, "MavlinkLink", factory):
        return fly_mod.run_fly(args, cfg, **kw)  # type: ignore[arg-type]


@contextlib.contextmanager
def _patched(module: object, name: str, value: object) -> Iterator[None]:
    old = getattr(module, name)
    setattr(module, name, value)
    try:
        yield
    finally:
        setattr(module, name, old)


def decode_all(frames: list[bytes], codec: MavCodec | None = None) -> list[Message]:
    """Every message in ``frames`` (one datagram each)."""
    codec = codec or MavCodec(250, 190)
    out: list[Message] = []
    for f in frames:
        codec.reset_parser()
        out += codec.decode(f)
    return out
