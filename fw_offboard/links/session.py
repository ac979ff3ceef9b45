"""The MAVLink link's session: transport, the autopilot's clock, telemetry, loss, setpoints.

:class:`MavlinkSession` is everything of the link but its lifecycle (connect, start, finish:
:mod:`fw_offboard.links.lifecycle`). It owns an injected :class:`ByteTransport` and an
injected monotonic ``clock``; no OS call is made here.

The autopilot's clock. :meth:`MavlinkSession.receive` returns a state each time the
autopilot's time (``time_boot_ms`` of ATTITUDE and LOCAL_POSITION_NED) has advanced by one
control period (``1 / rate_hz``, less a small tolerance for millisecond rounding), so a run
is the same at ``fw-sim --speed N`` or PX4's speed factor. The link's own clock is used only
for the staleness and command timeouts, scaled by the measured speed factor (autopilot
seconds per clock second) with floors.

Safe actions on loss (:class:`~fw_offboard.links.LinkLost`). On telemetry staleness or the
autopilot leaving OFFBOARD the link stops commanding for good. If the last state was on the
ground (take-off roll before lift-off = rejected take-off, or the roll-out) it first sends
:data:`SAFE_BURST` setpoints with thrust 0 and pitch rate 0 (attitude: the current pitch),
so a PX4 still in OFFBOARD cuts the throttle; PX4 then runs its offboard-loss failsafe
(COM_OBL_RC_ACT) after COM_OF_LOSS_T. In the air it sends nothing more: PX4's failsafe
holds or climbs as configured, rather than a last setpoint flying on.
"""

from __future__ import annotations

import contextlib
import math
from collections import deque
from collections.abc import Callable
from typing import Literal

from fw_offboard import px4
from fw_offboard.airframe import estimate_of
from fw_offboard.config import Config
from fw_offboard.links import LinkLost
from fw_offboard.links.link_types import (
    AutopilotInfo,
    LatencyRecorder,
    LinkOptions,
    LinkStats,
    TlogSink,
)
from fw_offboard.links.setpoint import attitude_target, hold_command, px4_check_attitude_target
from fw_offboard.links.telemetry import ContactTracker, Telemetry, vehicle_state
from fw_offboard.links.transport import ByteTransport, UrlTransport, epoch_s, monotonic_s
from fw_offboard.mavlink.adapter import (
    MAV_AUTOPILOT_INVALID,
    MAV_TYPE_GCS,
    MAVLINK_VERSION,
    MavCodec,
    MavModeFlag,
    MavState,
    Message,
)
from fw_offboard.records import ContactEvent, EventRecord, PlantRecord, describe_contact
from fw_offboard.state import Command, VehicleState

DEFAULT_URL = "udpin:127.0.0.1:14540"
OFFBOARD_CUSTOM_MODE = px4.OFFBOARD_CUSTOM_MODE  # 393216

#: Setpoints with thrust 0 sent before stopping when a loss happens on the ground.
SAFE_BURST = 3

_SEVERITY_LEVELS = ("EMERG", "ALERT", "CRIT", "ERR", "WARNING", "NOTICE", "INFO", "DEBUG")
_ARMED = MavModeFlag.SAFETY_ARMED


class MavlinkSession:
    """The runner's link to a PX4-like autopilot, without its lifecycle (see the module notes).

    Parameters
    ----------
    cfg
        The run's configuration (setpoint mode and rate, airframe estimate for the trim
        thrust of the hold setpoints, stop speed).
    url
        Connection string: ``udpin:HOST:PORT``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT``,
        ``serial:DEVICE:BAUD``.
    options
        :class:`~fw_offboard.links.link_types.LinkOptions`.
    signing_key
        32-byte MAVLink 2 secret: everything sent is signed, unsigned input is dropped.
    tlog
        A sink for every frame sent and received (``.tlog``), or None.
    latency
        A :class:`~fw_offboard.links.link_types.LatencyRecorder`, or None (off).
    transport
        A :class:`~fw_offboard.links.transport.ByteTransport`; by default
        ``UrlTransport(url)`` (raises ConnectionError when it cannot be opened).
    clock
        Monotonic seconds; by default the wall clock. Every timeout, the speed factor,
        ``time_boot_ms`` sent and the latency samples are read from it.
    wall_clock
        The former name of ``clock`` (kept for callers that pass it).
    epoch
        Unix-epoch seconds, read once: the .tlog stamps are ``epoch() + clock`` elapsed.
    """

    def __init__(
        self,
        cfg: Config,
        url: str = DEFAULT_URL,
        *,
        options: LinkOptions | None = None,
        signing_key: bytes | None = None,
        tlog: TlogSink | None = None,
        latency: LatencyRecorder | None = None,
        transport: ByteTransport | None = None,
        clock: Callable[[], float] = monotonic_s,
        wall_clock: Callable[[], float] | None = None,
        epoch: Callable[[], float] = epoch_s,
    ) -> None:
        self.cfg = cfg
        self.url = url
        self.options = opts = options or LinkOptions()
        self.mode: Literal["rates", "attitude"] = opts.setpoint_mode or cfg.setpoint.mode
        if self.mode not in ("rates", "attitude"):
            raise ValueError(f"setpoint mode must be 'rates' or 'attitude', got {self.mode!r}")
        self.rate_hz = float(opts.rate_hz or cfg.setpoint.rate_hz)
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {self.rate_hz}")
        self.period_ms = 1000.0 / self.rate_hz
        self._tol_ms = min(1.5, 0.25 * self.period_ms)
        self._wall = wall_clock or clock
        self._wall0 = self._wall()
        self._epoch0_us = round(epoch() * 1e6)
        self.codec = MavCodec(opts.system_id, opts.component_id, signing_key)
        self.transport: ByteTransport = transport or UrlTransport(url)
        self.tlog = tlog
        self.latency = latency
        self.stats = LinkStats()
        self.info: AutopilotInfo | None = None
        self._airframe = estimate_of(cfg.airframe, cfg.estimate)
        self._queue: deque[Message] = deque()
        # latest telemetry
        self._att: tuple[int, float, float] | None = None  # time_ms, pitch, q
        self._pos: tuple[int, float, float, float, float] | None = None  # time_ms, x, z, vx, vz
        self._airspeed = 0.0
        self._wind: tuple[float, float] | None = None  # north, down (WIND_COV)
        self._landed_state = 0
        self._base_mode = 0
        self._custom_mode = 0
        self._acks: dict[int, int] = {}
        self._last_state_ms: int | None = None
        self._last_state: VehicleState | None = None
        self._completed_s: float | None = None
        self._last_progress_wall = self._wall()
        self._ap_now_ms = 0
        self._speed_anchor: tuple[float, int] | None = None
        self._last_gcs_hb_wall = -math.inf
        self._last_gcs_hb_ap_ms = -(10**12)
        self._monitor = False  # raise LinkLost on leaving OFFBOARD
        self._commanding = True
        self._streaming = False  # hold setpoints while waiting (lifecycle)
        self.lost_reason: str | None = None
        self._contacts = ContactTracker(cfg.phases.stop_speed_mps)
        self._pending_contacts: list[ContactEvent] = []
        self._events: list[EventRecord] = []
        self.safe_action: str | None = None
        self._stale_ok = False  # after an accepted disarm the autopilot may go quiet

    # --- time -----------------------------------------------------------------------------

    def _time_boot_ms(self) -> int:
        return int((self._wall() - self._wall0) * 1000) & 0xFFFFFFFF

    def _tlog_us(self) -> int:
        return self._epoch0_us + round((self._wall() - self._wall0) * 1e6)

    def wall_timeout_s(self, autopilot_s: float) -> float:
        """Clock seconds for ``autopilot_s`` at the measured speed factor (with the floor)."""
        return max(self.options.min_wall_timeout_s, autopilot_s / self.stats.speed_factor)

    def _note_autopilot_time(self, t_ms: int) -> None:
        if t_ms + 5000 < self._ap_now_ms:
            self._lose(f"telemetry time went back from {self._ap_now_ms} to {t_ms} ms (reboot?)")
        self._ap_now_ms = max(self._ap_now_ms, t_ms)
        now = self._wall()
        if self._speed_anchor is None:
            self._speed_anchor = (now, t_ms)
            return
        w0, t0 = self._speed_anchor
        if now - w0 >= 0.25:
            speed = (t_ms - t0) * 1e-3 / (now - w0)
            if speed > 0:
                self.stats.speed_factor = min(max(speed, 0.05), 1000.0)
            self._speed_anchor = (now, t_ms)

    def _event(self, level: str, text: str) -> EventRecord:
        """An event stamped with the autopilot's time."""
        return EventRecord(self._ap_now_ms * 1000, level, text)

    # --- I/O ------------------------------------------------------------------------------

    def _send(self, name: str, **values: object) -> None:
        frame = self.codec.encode(name, **values)
        self.transport.write(frame)
        if self.tlog is not None:
            self.tlog.write(frame, self._tlog_us())

    def _command_long(self, command: int, *params: float) -> None:
        assert self.info is not None
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self._send(
            "COMMAND_LONG",
            target_system=self.info.system_id,
            target_component=self.info.component_id,
            command=int(command),
            confirmation=0,
            param1=p[0],
            param2=p[1],
            param3=p[2],
            param4=p[3],
            param5=p[4],
            param6=p[5],
            param7=p[6],
        )

    def _gcs_heartbeat(self, force: bool = False) -> None:
        now = self._wall()
        due_ap = self._ap_now_ms - self._last_gcs_hb_ap_ms >= 1000
        due_wall = now - self._last_gcs_hb_wall >= 1.0
        if force or due_ap or due_wall:
            self._send(
                "HEARTBEAT",
                type=MAV_TYPE_GCS,
                autopilot=MAV_AUTOPILOT_INVALID,
                base_mode=0,
                custom_mode=0,
                system_status=int(MavState.ACTIVE),
                mavlink_version=MAVLINK_VERSION,
            )
            self._last_gcs_hb_wall, self._last_gcs_hb_ap_ms = now, self._ap_now_ms

    def _read(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for bytes and queue the decoded messages."""
        chunks = self.transport.receive(timeout_s)
        if not chunks:
            return
        t_us = self._tlog_us() if self.tlog is not None else 0
        for data in chunks:
            if self.transport.datagram:
                self.codec.reset_parser()
            msgs = self.codec.decode(data)
            if self.tlog is not None:
                for m in msgs:
                    self.tlog.write(m.raw, t_us)
            self._queue.extend(msgs)

    def _handle(self, m: Message) -> bool:
        """Take one message; True when it completed a state."""
        self.stats.messages_received += 1
        info = self.info
        if info is None or m.src_system != info.system_id:
            return False
        name = m.name
        if name == "ATTITUDE":
            t = int(m["time_boot_ms"])
            self._att = (t, float(m["pitch"]), float(m["pitchspeed"]))
            self._note_autopilot_time(t)
            return self._complete()
        if name == "LOCAL_POSITION_NED":
            t = int(m["time_boot_ms"])
            self._pos = (t, float(m["x"]), float(m["z"]), float(m["vx"]), float(m["vz"]))
            self._note_autopilot_time(t)
            return self._complete()
        if name == "VFR_HUD":
            self._airspeed = float(m["airspeed"])
        elif name == "WIND_COV":
            wind_d = float(m["wind_z"])
            self._wind = (float(m["wind_x"]), wind_d if math.isfinite(wind_d) else 0.0)
        elif name == "EXTENDED_SYS_STATE":
            self._landed_state = int(m["landed_state"])
        elif name == "HEARTBEAT":
            if m.src_component != info.component_id:
                return False
            self._base_mode, self._custom_mode = int(m["base_mode"]), int(m["custom_mode"])
            if self._monitor and self._custom_mode != OFFBOARD_CUSTOM_MODE:
                self._lose(f"autopilot left OFFBOARD: now {px4.mode_name(self._custom_mode)}")
            if self._monitor and not self._base_mode & _ARMED:
                self._lose("autopilot disarmed in OFFBOARD")
        elif name == "COMMAND_ACK":
            self._acks[int(m["command"])] = int(m["result"])
        elif name == "STATUSTEXT":
            sev = int(m["severity"])
            level = _SEVERITY_LEVELS[sev] if 0 <= sev < len(_SEVERITY_LEVELS) else "INFO"
            text = f"autopilot: {m['text']}"
            self._events.append(EventRecord(self._ap_now_ms * 1000, level, text))
        return False

    def _complete(self) -> bool:
        if self._att is None or self._pos is None:
            return False
        t = min(self._att[0], self._pos[0])
        last = self._last_state_ms
        if last is not None and t < last + self.period_ms - self._tol_ms:
            return False
        self._completed_s = self._wall()
        return True

    def _build_state(self) -> VehicleState:
        assert self._att is not None and self._pos is not None
        t_att, pitch, q = self._att
        t_pos, x, z, vx, vz = self._pos
        wind_n, wind_d = self._wind if self._wind is not None else (None, 0.0)
        tel = Telemetry(
            time_ms=min(t_att, t_pos),
            x_m=x,
            z_m=z,
            vx_mps=vx,
            vz_mps=vz,
            pitch_rad=pitch,
            pitch_rate_radps=q,
            airspeed_mps=self._airspeed,
            landed_state=self._landed_state,
            armed=bool(self._base_mode & _ARMED),
            offboard=self._custom_mode == OFFBOARD_CUSTOM_MODE,
            wind_n_mps=wind_n,
            wind_d_mps=wind_d,
        )
        st = vehicle_state(tel, self.options.ground_alt_threshold_m)
        self._last_state_ms = tel.time_ms
        self._last_state = st
        self.stats.states += 1
        self._last_progress_wall = self._wall()
        for c in self._contacts.update(st):
            self._pending_contacts.append(c)
            self._events.append(EventRecord(c.timestamp, "INFO", describe_contact(c, "telemetry")))
        return st

    def _next_state(self, wall_deadline: float | None = None) -> VehicleState | None:
        """Pump the link until the next state (None at ``wall_deadline``).

        Raises LinkLost on staleness or leaving OFFBOARD (after the safe action).
        """
        while True:
            while self._queue:
                if self._handle(self._queue.popleft()):
                    return self._build_state()
            self._gcs_heartbeat()
            now = self._wall()
            stale_after = self.wall_timeout_s(self.options.telemetry_timeout_s)
            stale = now - self._last_progress_wall > stale_after
            if stale and self._last_state is not None and not self._stale_ok:
                self._lose(
                    f"telemetry stale: no new state for {now - self._last_progress_wall:.2f} s "
                    f"(timeout {stale_after:.2f} s wall)"
                )
            if wall_deadline is not None and now >= wall_deadline:
                return None
            wait = min(stale_after, 0.05)
            if wall_deadline is not None:
                wait = min(wait, max(wall_deadline - now, 0.0))
            self._read(wait)

    def _lose(self, reason: str) -> None:
        """Take the safe action for the phase, stop commanding, raise LinkLost."""
        if self.lost_reason is None:
            self.lost_reason = reason
            st = self._last_state
            if self._commanding and st is not None and st.on_ground and self.info is not None:
                cut = self._hold_command(st, thrust_override=0.0)
                for _ in range(SAFE_BURST):
                    self._send_setpoint(cut)
                action = "on the ground: throttle 0 sent, commanding stopped"
            else:
                action = "in the air: commanding stopped, autopilot failsafe in charge"
            self._commanding = False
            self._monitor = False
            ts = self._ap_now_ms * 1000
            self._events.append(EventRecord(ts, "ERR", f"link lost: {reason}"))
            self._events.append(EventRecord(ts, "WARNING", f"safe action: {action}"))
            self.safe_action = action
        raise LinkLost(self.lost_reason)

    # --- setpoints ------------------------------------------------------------------------

    def _send_setpoint(self, command: Command) -> None:
        assert self.info is not None
        sp = attitude_target(command, self.mode)
        rates = (sp.body_roll_rate_radps, sp.body_pitch_rate_radps, sp.body_yaw_rate_radps)
        if px4_check_attitude_target(sp.type_mask, sp.q, rates, sp.thrust) is not None:
            self.stats.setpoints_not_sent += 1  # attitude_target() makes none of these
            return
        self._send(
            "SET_ATTITUDE_TARGET",
            time_boot_ms=self._time_boot_ms(),
            target_system=self.info.system_id,
            target_component=self.info.component_id,
            type_mask=sp.type_mask,
            q=list(sp.q),
            body_roll_rate=sp.body_roll_rate_radps,
            body_pitch_rate=sp.body_pitch_rate_radps,
            body_yaw_rate=sp.body_yaw_rate_radps,
            thrust=sp.thrust,
        )
        s = self.stats
        s.setpoints_sent += 1
        s.last_setpoint_wall_s = self._wall()
        t_ms = command.timestamp_us // 1000
        if s.first_setpoint_time_ms is None:
            s.first_setpoint_time_ms = t_ms
        s.last_setpoint_time_ms = t_ms

    def _hold_command(self, st: VehicleState, thrust_override: float | None = None) -> Command:
        return hold_command(st, self._airframe, self.cfg.environment, thrust_override)

    # --- the Link protocol ----------------------------------------------------------------

    def receive(self) -> VehicleState:
        """The next state, one control period of autopilot time after the last.

        Raises
        ------
        LinkLost
            Telemetry stale, or the autopilot left OFFBOARD (or disarmed), after the safe
            action (module notes).
        """
        if self.lost_reason is not None:
            raise LinkLost(self.lost_reason)
        st = self._next_state()
        assert st is not None
        return st

    def send(self, command: Command) -> None:
        """Send ``command`` as one SET_ATTITUDE_TARGET (nothing once commanding stopped)."""
        if not self._commanding or self.info is None:
            return
        self._send_setpoint(command)
        if self.latency is not None and self._completed_s is not None:
            self.latency.add(round((self._wall() - self._completed_s) * 1e9))

    def plant_record(self) -> PlantRecord | None:
        """None: a MAVLink autopilot gives no plant truth."""
        return None

    def drain_contacts(self) -> list[ContactEvent]:
        """Lift-off, touchdown and stop events seen in the telemetry since the last call."""
        out, self._pending_contacts = self._pending_contacts, []
        return out

    def drain_events(self) -> list[EventRecord]:
        """Events (autopilot STATUSTEXT, contacts, loss, safe action) since the last call."""
        out, self._events = self._events, []
        return out

    def close(self) -> None:
        """Close the transport."""
        with contextlib.suppress(OSError):
            self.transport.close()


__all__ = ["DEFAULT_URL", "OFFBOARD_CUSTOM_MODE", "SAFE_BURST", "MavlinkSession"]
