"""The process edge of ``fw-sim``: one UDP socket, the sim clock, logs.

:class:`SimServer` owns the plant state, the :class:`~sim_plant.px4_shell.Px4Shell`, one
:class:`~fw_offboard.mavlink.adapter.MavCodec` and the log writers. It has no socket of
its own: :meth:`SimServer.handle_datagram` takes bytes from a peer, :meth:`SimServer.step`
advances physics by one fixed step, and what it sends goes through the ``send`` callable
it was given. That keeps everything callable in-process (tests push tens of thousands of
datagrams through ``handle_datagram`` without sockets); :func:`serve` adds the UDP socket
and the pacing.

Peers. Like PX4 SITL's API link, the server sends to ``--target`` (default 127.0.0.1:14540)
and also answers whoever sent it a valid (and, with a key, validly signed) frame, so a
client that answers the sender reaches it; at most :data:`MAX_PEERS` such peers are kept,
the least recently heard dropped first. An optional ``--gcs`` address gets the same stream.

Clock. Physics advances in fixed steps of ``sim.physics_dt_s``; :func:`serve` paces them at
``speed`` times real time (PX4_SIM_SPEED_FACTOR), and all protocol timing (proof of life,
stream rates, the land detector) is in sim time. If the host cannot keep up, the sim runs
slower than asked rather than skipping steps.

Held start. In the landing scenario the plant starts airborne at Table IV's condition
(50 m, 5.16 m/s, level), armed, in AUTO_LOITER, and *frozen*: its state is not integrated
(the telemetry repeats the same state) until the first accepted mode change, arm/disarm or
the switch to OFFBOARD. The offboard side's landing thus begins exactly at Table IV.
"""

from __future__ import annotations

import math
import select
import socket
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from fw_offboard.config import Config, ScenarioName, as_parameters
from fw_offboard.logs.flight_log import FlightLogWriter
from fw_offboard.logs.tlog import TlogWriter
from fw_offboard.mavlink.adapter import MavCodec
from fw_offboard.records import EventRecord
from fw_offboard.state import Command
from fw_offboard.summary import PlantSideFigures, RunSummary, SummaryBuilder
from sim_plant.dynamics import Forces, PlantState
from sim_plant.log_server import LogServer
from sim_plant.observe import initial_plant_state, vehicle_state
from sim_plant.plant import Plant
from sim_plant.px4_shell import PARAMS, SEV_WARNING, Outgoing, Px4Shell

Address = tuple[str, int]
MAX_PEERS = 8
#: Datagrams read per pacing slice at most, so a flood cannot stall the physics.
MAX_READS_PER_SLICE = 2000


@dataclass(frozen=True, slots=True)
class ServerOptions:
    """How ``fw-sim`` runs (the CLI's options, parsed).

    Attributes
    ----------
    scenario : {"takeoff", "landing"}
        Start at rest on the runway, or airborne and held at Table IV's landing condition.
    target : tuple of (str, int)
        Where telemetry goes (PX4 SITL's API port, 14540).
    gcs : tuple of (str, int) or None
        A second output (a GCS on 14550).
    speed : float
        Sim time per wall time.
    signing_key : bytes or None
        32-byte MAVLink 2 secret: sign outgoing, ignore unsigned or wrongly signed incoming.
    out_dir : Path or None
        Where the plant-side logs go.
    duration_s : float or None
        Stop after this much sim time.
    max_sim_time_s : float
        Safety limit on sim time.
    exit_after_stop : bool
        Stop once the aircraft has stopped after a touchdown and is disarmed.
    params : dict of str to float
        Initial shell parameters (PX4 names).
    log_dir : Path or None
        Folder whose finished ``*.ulg`` files are served over PX4's MAVLink log protocol
        (default: the parent of ``out_dir``, where earlier runs' folders sit).
    """

    scenario: ScenarioName = "takeoff"
    target: Address = ("127.0.0.1", 14540)
    gcs: Address | None = None
    speed: float = 1.0
    signing_key: bytes | None = None
    out_dir: Path | None = None
    duration_s: float | None = None
    max_sim_time_s: float = 3600.0
    exit_after_stop: bool = False
    params: dict[str, float] = field(default_factory=dict)
    log_dir: Path | None = None


#: LOG_DATA messages sent per physics step while a log download streams (90 bytes each):
#: 20 per 10 ms step is 180 kB/s of sim time.
LOG_DATA_PER_STEP = 20


@dataclass(slots=True)
class ServerStats:
    """Counts for the exit report and the tests."""

    datagrams: int = 0
    messages: int = 0
    sent: int = 0
    send_errors: int = 0
    encode_errors: int = 0
    handler_errors: int = 0


class SimServer:
    """The plant, its PX4-like shell and its MAVLink face, without sockets.

    Parameters
    ----------
    cfg : Config
        Airframe, environment and sim steps.
    options : ServerOptions
        Scenario, signing, logs, exit conditions.
    send : callable, optional
        ``send(frame, address)`` for each outgoing frame and address; None drops them.
    """

    def __init__(
        self,
        cfg: Config,
        options: ServerOptions,
        send: Callable[[bytes, Address], None] | None = None,
    ) -> None:
        cfg = replace(cfg, scenario=replace(cfg.scenario, name=options.scenario))
        self.cfg = cfg
        self.options = options
        self._send_fn = send
        airborne = options.scenario == "landing"
        self.shell = Px4Shell(
            cfg, airborne=airborne, params=dict(options.params), speed_factor=options.speed
        )
        self.codec = MavCodec(1, 1, options.signing_key)
        self.plant = Plant.for_config(
            cfg,
            cfg.sim.physics_dt_s,
            initial_plant_state(cfg),
            held=self.shell.frozen,
        )
        if airborne:
            f = self.forces
            self.shell.land_detector.prime(f.airspeed_mps, f.ground_speed_mps, -f.climb_rate_mps)
        self.shell.observe_plant(self.state, self.forces)
        self.dt_us = self.plant.dt_us
        self.control_every = cfg.sim.substeps
        self.steps = 0
        self.peers: OrderedDict[Address, int] = OrderedDict()
        self.stats = ServerStats()
        self.summary = SummaryBuilder(cfg)
        self.touched_down = False
        self.stopped_after_touchdown = False
        self.finished_reason: str | None = None
        self._signing_reported = 0
        self._next_signing_report_us = 0
        self.log: FlightLogWriter | None = None
        self.tlog: TlogWriter | None = None
        if options.out_dir is not None:
            self._open_logs(options.out_dir)
        log_dir = options.log_dir or (
            Path(options.out_dir).resolve().parent if options.out_dir else None
        )
        self.log_server = LogServer(log_dir) if log_dir is not None else None

    # --- logs ----------------------------------------------------------------------------

    def _open_logs(self, out_dir: Path) -> None:
        params: dict[str, float | int] = dict(as_parameters(self.cfg))
        for name, value in self.shell.params.items():  # PX4's own names, as PX4 logs them
            params[name] = int(value) if PARAMS[name].kind == "i" else float(value)
        self.log = FlightLogWriter(
            out_dir,
            side="plant",
            parameters=params,
            info={"fw_scenario": self.options.scenario, "fw_tool": "fw-sim"},
            overwrite=True,
        )
        self.tlog = TlogWriter(Path(out_dir) / "flight.tlog")

    def _tlog(self, frame: bytes) -> None:
        if self.tlog is not None:
            try:
                self.tlog.write(frame, time.time_ns() // 1000)
            except (OSError, ValueError):
                self.tlog.abort()
                self.tlog = None

    def flush_logs(self) -> None:
        """Make the logs durable so far (called about once a second of wall time)."""
        if self.log is not None:
            self.log.flush()
        if self.tlog is not None:
            try:
                self.tlog.flush()
            except OSError:
                self.tlog.abort()
                self.tlog = None

    def run_summary(self, wall_time_s: float) -> RunSummary:
        """``summary.json``: SummaryBuilder's figures from the plant truth, plus the shell's,
        judged; the plant side's flight is complete once it stopped after a touchdown."""
        c, cs = self.shell.counters, self.codec.stats
        figures = PlantSideFigures(
            stopped=self.stopped_after_touchdown,
            offboard_losses=c.offboard_losses,
            setpoints_accepted=c.setpoints_accepted,
            setpoints_rejected=c.setpoints_rejected,
            setpoints_other_target=c.setpoints_other_target,
            signing_rejected=cs.bad_signature,
            bad_frames=cs.bad_frames,
            datagrams=self.stats.datagrams,
        )
        return self.summary.result(
            wall_time_s,
            completed=self.stopped_after_touchdown,
            end_reason=self.finished_reason,
            plant=figures,
        )

    def summary_dict(self, wall_time_s: float) -> dict[str, object]:
        """`run_summary` as ``summary.json``'s dict."""
        return self.run_summary(wall_time_s).as_dict()

    def close(self, wall_time_s: float) -> list[Path]:
        """Finish the logs; returns the files written."""
        files: list[Path] = []
        if self.log_server is not None:
            self.log_server.close()
        if self.log is not None:
            for e in self.shell.drain_events():
                self.log.event(replace(e, timestamp=self.time_us))
            self.log.event(
                EventRecord(
                    self.time_us,
                    "INFO",
                    f"signing: {self.codec.stats.bad_signature} unsigned/badly signed ignored",
                )
            )
            res = self.log.finish(self.run_summary(wall_time_s))
            files += list(res.files)
            self.log = None
        if self.tlog is not None:
            try:
                files.append(self.tlog.close())
            except OSError:
                self.tlog.abort()
            self.tlog = None
        return files

    # --- network -------------------------------------------------------------------------

    def destinations(self) -> list[Address]:
        """Where every outgoing frame goes: the target, the GCS and the known peers."""
        out = [self.options.target]
        if self.options.gcs is not None and self.options.gcs not in out:
            out.append(self.options.gcs)
        out += [p for p in self.peers if p not in out]
        return out

    def send(self, messages: list[Outgoing]) -> None:
        """Encode and send messages to every destination (and the .tlog)."""
        if not messages:
            return
        dests = self.destinations()
        for m in messages:
            try:
                values = {
                    k: v.encode("ascii", "replace") if isinstance(v, str) else v
                    for k, v in m.fields.items()
                }  # pymavlink packs char arrays from bytes
                frame = self.codec.encode(m.name, **values)
            except Exception:  # a field out of range: drop the message, keep flying
                self.stats.encode_errors += 1
                continue
            if m.name != "LOG_DATA":  # a download would copy whole logs into the .tlog
                self._tlog(frame)
            if self._send_fn is None:
                continue
            for addr in dests:
                try:
                    self._send_fn(frame, addr)
                    self.stats.sent += 1
                except OSError:
                    self.stats.send_errors += 1

    def handle_datagram(self, data: bytes, addr: Address) -> None:
        """Take one datagram from ``addr``: decode, hand to the shell, send the replies.

        Never raises: malformed frames are counted by the codec, and a handler error on a
        well-formed but absurd message is counted in :attr:`stats`.
        """
        self.stats.datagrams += 1
        try:
            self.codec.reset_parser()  # UDP: a frame never spans datagrams
            messages = self.codec.decode(bytes(data))
        except Exception:  # the codec should not raise; belt and braces
            self.stats.handler_errors += 1
            return
        for msg in messages:
            self.stats.messages += 1
            self._tlog(msg.raw)
            self._note_peer(addr)
            try:
                replies = self.shell.handle(msg, self.time_us)
                if self.log_server is not None:
                    replies += [Outgoing(n, f) for n, f in self.log_server.handle(msg)]
            except Exception:
                self.stats.handler_errors += 1
                continue
            self.send(replies)

    def _note_peer(self, addr: Address) -> None:
        if not (isinstance(addr, tuple) and len(addr) >= 2):
            return
        addr = (str(addr[0]), int(addr[1]))
        self.peers[addr] = self.time_us
        self.peers.move_to_end(addr)
        while len(self.peers) > MAX_PEERS:
            self.peers.popitem(last=False)

    # --- physics -------------------------------------------------------------------------

    @property
    def state(self) -> PlantState:
        """The plant's truth state now."""
        return self.plant.state

    @property
    def forces(self) -> Forces:
        """What acts on the plant now."""
        return self.plant.forces

    @property
    def thrust_n(self) -> float:
        """The thrust applied over the last physics step."""
        return self.plant.thrust_n

    @property
    def time_us(self) -> int:
        """Sim time (the plant's)."""
        return self.plant.time_us

    def step(self) -> None:
        """Advance the sim by one physics step, and send what is due."""
        now = self.time_us
        inputs, out = self.shell.step(now, self.state, self.forces)
        self.send(out)
        if self.log_server is not None and self.log_server.streaming:
            self.send([Outgoing(n, f) for n, f in self.log_server.pending(LOG_DATA_PER_STEP)])
        self.plant.held = self.shell.frozen
        self.plant.step(inputs)
        for e in self.plant.drain_contacts():
            self.summary.contact(e)
            if e.kind == "touchdown":
                self.touched_down = True
            if e.kind == "stopped" and self.touched_down:
                self.stopped_after_touchdown = True
            self.send(self.shell.on_contact(e.kind, e.x_m, e.airspeed_mps, e.pitch_rad, e.sink_mps))
        self.plant.drain_events()  # the shell reports contacts in its own words
        self.steps += 1
        self.shell.observe_plant(self.state, self.forces)
        self.send(self.shell.telemetry(self.time_us))
        if self.steps % self.control_every == 0:
            self._control_period()
        self._signing_report()

    def _control_period(self) -> None:
        t = self.time_us
        sh = self.shell
        st = vehicle_state(
            self.state, self.forces, t, sh.armed, sh.offboard, sh.custom_mode, bool(sh.failsafe)
        )
        rec = self.plant.record()
        self.summary.observe(st, None, rec)
        if self.touched_down and self.state.on_ground and abs(self.forces.ground_speed_mps) < 1e-3:
            self.stopped_after_touchdown = True
        if self.log is not None:
            c = self.shell.control
            cmd = Command(
                timestamp_us=t,
                thrust_n=c.thrust_n,
                throttle=c.throttle,
                pitch_accel_radps2=c.pitch_accel_radps2,
                pitch_rate_sp_radps=c.pitch_rate_sp_radps
                if math.isfinite(c.pitch_rate_sp_radps)
                else 0.0,
                pitch_sp_rad=c.pitch_sp_rad if math.isfinite(c.pitch_sp_rad) else 0.0,
            )
            self.log.write_step(st, cmd, rec, None)
            for e in self.shell.drain_events():
                self.log.event(e)
        else:
            self.shell.drain_events()

    def _signing_report(self) -> None:
        n = self.codec.stats.bad_signature
        if n != self._signing_reported and self.time_us >= self._next_signing_report_us:
            self._signing_reported = n
            self._next_signing_report_us = self.time_us + 5_000_000
            self.send(
                [self.shell.statustext(f"Signing: {n} unsigned/bad msgs ignored", SEV_WARNING)]
            )

    def run_sim(self, seconds: float) -> None:
        """Advance ``seconds`` of sim time at once (no pacing; for tests)."""
        for _ in range(max(0, round(seconds * 1e6 / self.dt_us))):
            self.step()

    def should_stop(self) -> str | None:
        """Why the run should end now, if it should."""
        t_s = self.time_us * 1e-6
        o = self.options
        if o.duration_s is not None and t_s >= o.duration_s:
            return "duration"
        if t_s >= o.max_sim_time_s:
            return "max-sim-time"
        if o.exit_after_stop and self.stopped_after_touchdown and not self.shell.armed:
            return "stopped"
        return None


def serve(server: SimServer, sock: socket.socket, stop: Callable[[], bool]) -> str:
    """Run ``server`` on ``sock`` in real time x speed until ``stop()`` or an exit condition.

    Returns the reason it ended ("signal", "duration", "max-sim-time" or "stopped").
    """
    sock.setblocking(False)
    speed = server.options.speed
    wall0 = time.monotonic() - server.time_us * 1e-6 / speed
    next_flush = time.monotonic() + 1.0
    fd = sock.fileno()
    while True:
        if stop():
            return "signal"
        reason = server.should_stop()
        if reason:
            return reason
        due = wall0 + (server.time_us + server.dt_us) * 1e-6 / speed
        now = time.monotonic()
        timeout = max(0.0, due - now)
        try:
            ready, _, _ = select.select([fd], [], [], timeout)
        except InterruptedError:
            ready = []
        if ready:
            _drain(server, sock)
        now = time.monotonic()
        if now >= due:
            server.step()
            if now - due > 0.5:  # far behind: run slower instead of bursting
                wall0 = now - server.time_us * 1e-6 / speed
        if now >= next_flush:
            server.flush_logs()
            next_flush = now + 1.0


def _drain(server: SimServer, sock: socket.socket) -> None:
    for _ in range(MAX_READS_PER_SLICE):
        try:
            data, addr = sock.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:  # e.g. ICMP port unreachable from a peer that went away
            continue
        server.handle_datagram(data, addr)
