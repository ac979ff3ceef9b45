"""The session loop of the HIL bridge over a byte link (:mod:`hil.links`: the SITL TCP
server, the HITL serial link).

:class:`SimulatorSession` runs one :class:`~hil.bridge.LockstepBridge` over a link: it
decodes MAVLink 2 with the project's :class:`~fw_offboard.mavlink.adapter.MavCodec`,
feeds HIL_ACTUATOR_CONTROLS to the bridge and writes out what each step returns, free-runs
while no PX4 drives it, sends HEARTBEAT at 1 Hz (wall time) and answers
MAV_CMD_SET_MESSAGE_INTERVAL for HIL_STATE_QUATERNION with a COMMAND_ACK.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from fw_offboard.mavlink.adapter import (
    MAV_AUTOPILOT_INVALID,
    MAV_TYPE_FIXED_WING,
    MavCmd,
    MavCodec,
    MavResult,
    MavState,
    Message,
    message_id,
)
from fw_offboard.records import EventRecord
from hil.bridge import LockstepBridge, StepOutput
from hil.links import (  # the byte links, re-exported
    DEFAULT_BAUD,
    DEFAULT_HOST,
    DEFAULT_PORT,
    EndpointError,
    Link,
    SerialEndpoint,
    SerialLink,
    TcpEndpoint,
    TcpLink,
    TcpServer,
    parse_serial,
    parse_tcpin,
)

_log = logging.getLogger("fw_hil")

#: The simulator's MAVLink ids (PX4's simulator_mavlink does not filter on them).
SIM_SYSTEM_ID = 1
SIM_COMPONENT_ID = 51

_CMD_SET_MESSAGE_INTERVAL = MavCmd.SET_MESSAGE_INTERVAL
_HIL_STATE_QUATERNION_ID = message_id("HIL_STATE_QUATERNION")
_RESULT_ACCEPTED = MavResult.ACCEPTED
_RESULT_UNSUPPORTED = MavResult.UNSUPPORTED


class SimulatorSession:
    """Serve a bridge over PX4 links until stopped.

    Parameters
    ----------
    bridge
        The lockstep core (its ``lockstep`` flag selects SITL or HITL behaviour).
    speed
        Sim seconds per wall second in lockstep (0: as fast as PX4 answers). PX4 SITL must
        run with the same ``PX4_SIM_SPEED_FACTOR``. Free-run and HITL always run in
        real time.
    on_step
        Called with every :class:`~hil.bridge.StepOutput` (logging).
    on_event
        Called with every event (connects, rejects, contacts); also logged.
    on_frame
        Called with every raw MAVLink frame sent or received (the .tlog).
    max_sim_s
        Stop after this much sim time (None: run until :meth:`stop`).
    stall_timeout_s
        In lockstep, if no actuator message comes for this long (wall), step once anyway
        and say so: a frame lost on the link would otherwise stall PX4 and the bridge
        forever, each waiting for the other.
    """

    def __init__(
        self,
        bridge: LockstepBridge,
        *,
        speed: float = 1.0,
        on_step: Callable[[StepOutput], None] | None = None,
        on_event: Callable[[EventRecord], None] | None = None,
        on_frame: Callable[[bytes], None] | None = None,
        max_sim_s: float | None = None,
        stall_timeout_s: float = 1.0,
    ) -> None:
        if speed < 0:
            raise ValueError(f"speed must be >= 0, got {speed}")
        self.bridge = bridge
        self.speed = speed
        # Lockstep: an actuator frame held up behind a false header would arrive after the
        # stall watchdog has already stepped for it, so such frames are dropped, not rescanned.
        self.codec = MavCodec(SIM_SYSTEM_ID, SIM_COMPONENT_ID, resync=False)
        self._on_step = on_step
        self._on_event = on_event
        self._on_frame = on_frame
        self.max_sim_s = max_sim_s
        self.stall_timeout_s = stall_timeout_s
        self._last_actuator_wall = 0.0
        self._stop = threading.Event()
        self._next_heartbeat = 0.0
        self._anchor: tuple[float, int] | None = None  # (wall s, sim us) of pacing

    def stop(self) -> None:
        """Ask the loop to end (thread-safe)."""
        self._stop.set()

    @property
    def stopped(self) -> bool:
        return self._stop.is_set() or (
            self.max_sim_s is not None and self.bridge.time_us >= self.max_sim_s * 1e6
        )

    # --- SITL ----------------------------------------------------------------------------

    def serve_tcp(self, server: TcpServer) -> None:
        """Accept PX4 (again and again) and serve it, free-running in between."""
        _log.info("listening for PX4 on %s:%d", server.host, server.port)
        next_tick = time.monotonic()
        while not self.stopped:
            link = server.accept(0.0)
            if link is None:
                # Nobody connected: keep the simulation alive (PX4 boots on our sensors
                # once it connects; the time base stays monotonic across reconnects).
                next_tick = self._free_run(None, next_tick, wait_s=0.05)
                continue
            self.bridge.on_connect(link.peer)
            self._flush_events()
            self._serve_link(link)
            link.close()
            self.bridge.on_disconnect()
            self._flush_events()
            self._anchor = None
            next_tick = time.monotonic()

    def _serve_link(self, link: Link) -> None:
        next_tick = time.monotonic()
        self._next_heartbeat = 0.0
        while not self.stopped:
            self._heartbeat(link)
            if not self.bridge.in_lockstep or not self.bridge.lockstep:
                next_tick = self._free_run(link, next_tick, wait_s=0.0)
                timeout = max(0.0, next_tick - time.monotonic())
            else:
                timeout = 0.2
                if time.monotonic() - self._last_actuator_wall > self.stall_timeout_s:
                    self._unstall(link)
            data = link.read(timeout)
            if data is None:
                return
            if data and not self._handle_bytes(data, link):
                return

    def _unstall(self, link: Link) -> None:
        self.bridge.stats.stall_steps += 1
        self._event(
            "WARNING",
            f"lockstep stalled: no HIL_ACTUATOR_CONTROLS for {self.stall_timeout_s:g} s; "
            f"stepping once (stalls so far: {self.bridge.stats.stall_steps})",
        )
        self._last_actuator_wall = time.monotonic()
        self._emit(self.bridge.free_run_tick(), link)

    def _free_run(self, link: Link | None, next_tick: float, wait_s: float) -> float:
        """Tick physics at the free-run rate; returns the next tick time."""
        period = self.bridge.dt_us * 1e-6  # real time: PX4 boots on it, HITL needs it
        now = time.monotonic()
        if now < next_tick:
            if wait_s > 0:
                time.sleep(min(wait_s, next_tick - now))
            return next_tick
        out = self.bridge.free_run_tick()
        self._emit(out, link)
        next_tick += period
        if now - next_tick > 0.5:  # fell far behind (e.g. suspended): do not burst
            next_tick = now + period
        return next_tick

    # --- HITL ----------------------------------------------------------------------------

    def serve_serial(self, open_link: Callable[[], SerialLink]) -> None:
        """Serve a HITL board in real time, reopening the port if it goes away."""
        while not self.stopped:
            try:
                link = open_link()
            except EndpointError as exc:
                self._event("WARNING", f"{exc}; retrying in 1 s")
                time.sleep(1.0)
                continue
            self.bridge.on_connect(link.peer)
            self._flush_events()
            self._serve_link(link)
            link.close()
            self.bridge.on_disconnect()
            self._flush_events()

    # --- messages ------------------------------------------------------------------------

    def _handle_bytes(self, data: bytes, link: Link) -> bool:
        bad_before = self.codec.stats.bad_frames
        for msg in self.codec.decode(data):
            if self._on_frame is not None:
                self._on_frame(msg.raw)
            if not self._handle(msg, link):
                return False
        bad = self.codec.stats.bad_frames - bad_before
        if bad:
            self._event(
                "WARNING",
                f"{bad} malformed frame(s) from PX4 skipped ({self.codec.stats.bad_frames} so far)",
            )
        return True

    def _handle(self, msg: Message, link: Link) -> bool:
        if msg.name == "HIL_ACTUATOR_CONTROLS":
            self._last_actuator_wall = time.monotonic()
            if self.bridge.lockstep:
                self._pace()
            out = self.bridge.on_actuator_controls(
                msg["controls"], int(msg["mode"]), int(msg["time_usec"])
            )
            if out is not None:
                return self._emit(out, link)
            self._flush_events()
        elif msg.name == "COMMAND_LONG":
            return self._command(msg, link)
        return True

    def _command(self, msg: Message, link: Link) -> bool:
        result = _RESULT_UNSUPPORTED
        if (
            msg["command"] == _CMD_SET_MESSAGE_INTERVAL
            and round(msg["param1"]) == _HIL_STATE_QUATERNION_ID
        ):
            self.bridge.set_state_quaternion_interval(msg["param2"])
            result = _RESULT_ACCEPTED
            self._event("INFO", f"HIL_STATE_QUATERNION interval set to {msg['param2']:.0f} us")
        ack = self.codec.encode(
            "COMMAND_ACK",
            command=msg["command"],
            result=result,
            progress=0,
            result_param2=0,
            target_system=msg.src_system,
            target_component=msg.src_component,
        )
        return self._send(ack, link)

    def _pace(self) -> None:
        """Hold sim time to ``speed`` x wall time (no wait when speed is 0)."""
        if self.speed <= 0:
            return
        now = time.monotonic()
        if self._anchor is None:
            self._anchor = (now, self.bridge.time_us)
            return
        wall0, sim0 = self._anchor
        target = wall0 + (self.bridge.time_us - sim0) * 1e-6 / self.speed
        if target > now:
            time.sleep(target - now)
        elif now - target > 1.0:  # PX4 is slower than asked: re-anchor, do not catch up
            self._anchor = (now, self.bridge.time_us)

    def _emit(self, out: StepOutput, link: Link | None) -> bool:
        if self._on_step is not None:
            self._on_step(out)
        for e in out.events:
            self._log_event(e)
        if link is None:
            return True
        frames = []
        if out.state_quaternion is not None:
            frames.append(
                self.codec.encode("HIL_STATE_QUATERNION", **out.state_quaternion.mavlink_fields())
            )
        if out.gps is not None:
            frames.append(self.codec.encode("HIL_GPS", **out.gps.mavlink_fields()))
        # The sensor goes last: it is what releases PX4's lockstep.
        frames.append(self.codec.encode("HIL_SENSOR", **out.sensor.mavlink_fields()))
        return self._send(b"".join(frames), link, frames)

    def _send(self, data: bytes, link: Link, frames: list[bytes] | None = None) -> bool:
        if self._on_frame is not None:
            for f in frames or [data]:
                self._on_frame(f)
        return link.write(data)

    def _heartbeat(self, link: Link) -> None:
        now = time.monotonic()
        if now < self._next_heartbeat:
            return
        self._next_heartbeat = now + 1.0
        hb = self.codec.encode(
            "HEARTBEAT",
            type=MAV_TYPE_FIXED_WING,
            autopilot=MAV_AUTOPILOT_INVALID,
            base_mode=0,
            custom_mode=0,
            system_status=int(MavState.ACTIVE),
            mavlink_version=3,
        )
        self._send(hb, link)

    def _event(self, level: str, text: str) -> None:
        self._log_event(EventRecord(self.bridge.time_us, level, text))

    def _flush_events(self) -> None:
        for e in self.bridge.drain_events():
            self._log_event(e)

    def _log_event(self, e: EventRecord) -> None:
        lvl = logging.WARNING if e.level in ("WARNING", "ERR", "ERROR") else logging.INFO
        _log.log(lvl, "[t=%.3f s] %s", e.timestamp * 1e-6, e.text)
        if self._on_event is not None:
            self._on_event(e)


__all__ = [
    "DEFAULT_BAUD",
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "EndpointError",
    "SerialEndpoint",
    "SerialLink",
    "TcpEndpoint",
    "TcpLink",
    "TcpServer",
    "parse_serial",
    "parse_tcpin",
    "SimulatorSession",
]
