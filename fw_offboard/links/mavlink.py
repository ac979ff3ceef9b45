"""The MAVLink link: the runner flies PX4 (SITL, HITL, a vehicle) or ``fw-sim`` over MAVLink 2.

Pure cores first (setpoint encoding, telemetry -> :class:`~fw_offboard.state.VehicleState`,
contact detection, PX4 mode names), then the edge, :class:`MavlinkLink`, which owns the
transport and the autopilot's clock. pymavlink is reached only through
:mod:`fw_offboard.mavlink.adapter`.

Lifecycle (what ``fw-offboard fly`` does)::

    link = MavlinkLink(cfg, "udpin:127.0.0.1:14540")
    link.connect()     # autopilot HEARTBEAT within heartbeat_timeout_s, fixed wing only
    link.start()       # message rates, arm, stream setpoints, OFFBOARD, confirm from HEARTBEAT
    run(cfg, link, log)  # the one runner loop: receive() -> controller -> send()
    link.finish()      # clean end: disarm after the stop, or AUTO_LOITER in the air
    link.close()

Setpoint mapping (``docs/law.md``, "Reaching PX4"). PX4 takes no torque over MAVLink, so
the law's (T, tau) reaches it through SET_ATTITUDE_TARGET, thrust always sent as
``Command.throttle = T / T_max`` clamped to [0, 1] (PX4 ``fill_thrust``: forward throttle for
MAV_TYPE_FIXED_WING):

- ``rates`` (default): body rates (roll 0, pitch ``Command.pitch_rate_sp_radps``, yaw 0) +
  thrust; type_mask = ATTITUDE_IGNORE (128) only, since PX4 takes the rate branch only when
  bits 1 and 2 are both clear; the (ignored) quaternion is the unit quaternion (1, 0, 0, 0).
- ``attitude``: quaternion from ``Command.pitch_sp_rad`` (w, x, y, z = cos(t/2), 0,
  sin(t/2), 0: pitch t about body y, wings level, heading north = along the runway) +
  thrust; type_mask = 1 | 2 | 4 (all body rates ignored).

The autopilot's clock. :meth:`MavlinkLink.receive` returns a state each time the
autopilot's time (``time_boot_ms`` of ATTITUDE and LOCAL_POSITION_NED) has advanced by one
control period (``1 / rate_hz``, less a small tolerance for millisecond rounding), so a run
is the same at ``fw-sim --speed N`` or PX4's speed factor. Wall time is used only for the
staleness and command timeouts, scaled by the measured speed factor (autopilot seconds per
wall second) with floors.

Contact. ``on_ground`` is ``alt_m <= ground_alt_threshold_m`` (2 cm by default) from
LOCAL_POSITION_NED. EXTENDED_SYS_STATE.landed_state is recorded but not used for the law:
PX4's fixed-wing land detector needs its conditions for LNDFW_TRIG_TIME (2 s) and requires
airspeed < LNDFW_AIRSPD_MAX (6 m/s), which this airframe (V_stall 4.4 m/s) meets in flight,
so it would report ON_GROUND while flying. Lift-off, touchdown and stop events are the
transitions of that contact flag (touchdown sink from the last airborne sample).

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
import select
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Protocol

from fw_offboard import px4
from fw_offboard.airframe import estimate_of, lift_drag_n
from fw_offboard.config import Config
from fw_offboard.links import LinkLost
from fw_offboard.mavlink.adapter import (
    MAV_AUTOPILOT_INVALID,
    MAV_TYPE_FIXED_WING,
    MAV_TYPE_GCS,
    MavCodec,
    Message,
    Transport,
    message_id,
)
from fw_offboard.records import ContactEvent, EventRecord, PlantRecord
from fw_offboard.state import Command, VehicleState

DEFAULT_URL = "udpin:127.0.0.1:14540"

# SET_ATTITUDE_TARGET type_mask bits (common.xml ATTITUDE_TARGET_TYPEMASK)
ROLL_RATE_IGNORE = 1
PITCH_RATE_IGNORE = 2
YAW_RATE_IGNORE = 4
THRUST_BODY_SET = 32
THROTTLE_IGNORE = 64
ATTITUDE_IGNORE = 128

#: type_mask of the default body-rate setpoint, and of the attitude setpoint.
RATES_TYPE_MASK = ATTITUDE_IGNORE
ATTITUDE_TYPE_MASK = ROLL_RATE_IGNORE | PITCH_RATE_IGNORE | YAW_RATE_IGNORE

PX4_MAIN_AUTO = px4.MAIN_AUTO
PX4_MAIN_OFFBOARD = px4.MAIN_OFFBOARD
PX4_SUB_AUTO_LOITER = px4.SUB_AUTO_LOITER
OFFBOARD_CUSTOM_MODE = px4.OFFBOARD_CUSTOM_MODE  # 393216

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_LANDED_STATE_ON_GROUND = 1

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5
_RESULT_NAMES = {
    0: "ACCEPTED",
    1: "TEMPORARILY_REJECTED",
    2: "DENIED",
    3: "UNSUPPORTED",
    4: "FAILED",
    5: "IN_PROGRESS",
    6: "CANCELLED",
}

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_SET_MESSAGE_INTERVAL = 511

#: Setpoints with thrust 0 sent before stopping when a loss happens on the ground.
SAFE_BURST = 3

_SEVERITY_LEVELS = ("EMERG", "ALERT", "CRIT", "ERR", "WARNING", "NOTICE", "INFO", "DEBUG")


class MavlinkError(RuntimeError):
    """Setting up or ending a flight failed (no heartbeat, not a fixed wing, a refused command).

    The message is a one-line reason naming what was tried.
    """


# --- pure cores ---------------------------------------------------------------------------


px4_custom_mode = px4.custom_mode
px4_mode_name = px4.mode_name


def result_name(result: int) -> str:
    """The MAV_RESULT name of a COMMAND_ACK result."""
    return _RESULT_NAMES.get(result, f"RESULT_{result}")


@dataclass(frozen=True, slots=True)
class AttitudeTarget:
    """The fields of one SET_ATTITUDE_TARGET (without time and target ids).

    ``q`` is (w, x, y, z), body FRD to NED; rates in rad/s; ``thrust`` normalised 0..1.
    """

    type_mask: int
    q: tuple[float, float, float, float]
    body_roll_rate_radps: float
    body_pitch_rate_radps: float
    body_yaw_rate_radps: float
    thrust: float


def _finite(x: float, default: float = 0.0) -> float:
    return x if math.isfinite(x) else default


def attitude_target(command: Command, mode: Literal["rates", "attitude"]) -> AttitudeTarget:
    """Map a runner :class:`~fw_offboard.state.Command` to SET_ATTITUDE_TARGET fields.

    Parameters
    ----------
    command
        The controller's output; ``throttle`` (T / T_max) is clamped to [0, 1] and a
        non-finite value becomes 0 (a setpoint PX4 would reject is never sent).
    mode
        ``"rates"``: body pitch rate + thrust (roll and yaw rate 0, attitude ignored);
        ``"attitude"``: pitch attitude + thrust (all rates ignored).

    Returns
    -------
    AttitudeTarget
    """
    thrust = min(max(_finite(command.throttle), 0.0), 1.0)
    if mode == "attitude":
        q = px4.quaternion_from_pitch(_finite(command.pitch_sp_rad))
        return AttitudeTarget(ATTITUDE_TYPE_MASK, q, 0.0, 0.0, 0.0, thrust)
    if mode != "rates":
        raise ValueError(f"setpoint mode must be 'rates' or 'attitude', got {mode!r}")
    rate = _finite(command.pitch_rate_sp_radps)
    return AttitudeTarget(RATES_TYPE_MASK, (1.0, 0.0, 0.0, 0.0), 0.0, rate, 0.0, thrust)


def px4_check_attitude_target(
    type_mask: int,
    q: tuple[float, ...] | list[float],
    rates: tuple[float, float, float],
    thrust: float,
) -> str | None:
    """Why PX4 (fixed wing) would not take a SET_ATTITUDE_TARGET as an offboard setpoint.

    The rules of ``mavlink_receiver.cpp handle_message_set_attitude_target`` plus the
    validity checks the project's shell applies: the message must give an attitude
    (bit 128 clear) or body rates (bits 1 and 2 clear); a used quaternion must be finite and
    unit; used rates finite; thrust must be sent (bit 64 clear) and in [0, 1].

    Returns
    -------
    str or None
        None when accepted, else the reason.
    """
    attitude = not type_mask & ATTITUDE_IGNORE
    body_rates = not type_mask & ROLL_RATE_IGNORE and not type_mask & PITCH_RATE_IGNORE
    if not attitude and not body_rates:
        return "neither attitude nor body rates given"
    if attitude:
        if len(q) != 4 or not all(math.isfinite(v) for v in q):
            return "quaternion not finite"
        if abs(math.sqrt(sum(v * v for v in q)) - 1.0) > 1e-3:
            return "quaternion not unit"
    bits = (ROLL_RATE_IGNORE, PITCH_RATE_IGNORE, YAW_RATE_IGNORE)
    for bit, rate in zip(bits, rates, strict=True):
        if not type_mask & bit and not math.isfinite(rate):
            return "body rate not finite"
    if type_mask & THROTTLE_IGNORE:
        return "thrust ignored (PX4 needs thrust with every setpoint)"
    if not math.isfinite(thrust) or not 0.0 <= thrust <= 1.0:
        return "thrust outside [0, 1]"
    return None


@dataclass(frozen=True, slots=True)
class Telemetry:
    """The latest telemetry samples the state is built from (SI units, NED as sent).

    ``x_m, z_m, vx_mps, vz_mps`` from LOCAL_POSITION_NED (runway along north); pitch and its
    rate from ATTITUDE; airspeed from VFR_HUD; ``landed_state`` from EXTENDED_SYS_STATE.
    """

    time_ms: int
    x_m: float
    z_m: float
    vx_mps: float
    vz_mps: float
    pitch_rad: float
    pitch_rate_radps: float
    airspeed_mps: float
    landed_state: int = 0
    armed: bool = True
    offboard: bool = True


def body_velocity(
    ground_speed_mps: float, climb_rate_mps: float, pitch_rad: float
) -> tuple[float, float]:
    """Body (u, w) in FRD from the along-runway speed, the climb rate (up) and pitch.

    ``u = vx cos th + vz_up sin th`` and ``w = vx sin th - vz_up cos th`` (the inverse of
    the model's dx/dt, dh/dt).
    """
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    return ground_speed_mps * c + climb_rate_mps * s, ground_speed_mps * s - climb_rate_mps * c


def vehicle_state(tel: Telemetry, ground_alt_threshold_m: float = 0.02) -> VehicleState:
    """The runner's :class:`~fw_offboard.state.VehicleState` from telemetry samples.

    Parameters
    ----------
    tel
        The samples.
    ground_alt_threshold_m
        ``on_ground`` when the altitude (-z) is at or below this (see the module notes on
        why PX4's landed_state is not used).
    """
    alt = -tel.z_m
    climb = -tel.vz_mps
    u, w = body_velocity(tel.vx_mps, climb, tel.pitch_rad)
    alpha = math.atan2(w, u) if math.hypot(u, w) > 1e-3 else 0.0
    return VehicleState(
        timestamp_us=tel.time_ms * 1000,
        x_m=tel.x_m,
        alt_m=alt,
        ground_speed_mps=tel.vx_mps,
        climb_rate_mps=climb,
        u_mps=u,
        w_mps=w,
        pitch_rad=tel.pitch_rad,
        q_radps=tel.pitch_rate_radps,
        airspeed_mps=tel.airspeed_mps,
        alpha_rad=alpha,
        on_ground=alt <= ground_alt_threshold_m,
        armed=tel.armed,
        offboard=tel.offboard,
    )


class ContactTracker:
    """Lift-off, touchdown and stop events from successive states' ``on_ground`` flag.

    Parameters
    ----------
    stop_speed_mps
        After a touchdown, the first state at or below this ground speed on the ground is
        "stopped" (once).
    """

    def __init__(self, stop_speed_mps: float) -> None:
        self.stop_speed_mps = stop_speed_mps
        self.prev: VehicleState | None = None
        self.touched_down = False
        self.stopped = False

    def update(self, st: VehicleState) -> list[ContactEvent]:
        """The events between the previous state and ``st``."""
        prev, self.prev = self.prev, st
        out: list[ContactEvent] = []
        if prev is None:
            return out
        if prev.on_ground and not st.on_ground:
            out.append(
                ContactEvent("liftoff", st.timestamp_us, st.x_m, st.airspeed_mps, st.pitch_rad, 0.0)
            )
        elif not prev.on_ground and st.on_ground:
            self.touched_down, self.stopped = True, False
            sink = max(-prev.climb_rate_mps, -st.climb_rate_mps, 0.0)
            out.append(
                ContactEvent(
                    "touchdown", st.timestamp_us, st.x_m, st.airspeed_mps, st.pitch_rad, sink
                )
            )
        if (
            self.touched_down
            and not self.stopped
            and st.on_ground
            and st.ground_speed_mps <= self.stop_speed_mps
        ):
            self.stopped = True
            out.append(
                ContactEvent("stopped", st.timestamp_us, st.x_m, st.airspeed_mps, st.pitch_rad, 0.0)
            )
        return out


@dataclass(frozen=True, slots=True)
class AutopilotInfo:
    """The autopilot found by :meth:`MavlinkLink.connect` (from its HEARTBEAT)."""

    system_id: int
    component_id: int
    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int


@dataclass(frozen=True, slots=True)
class LinkOptions:
    """Tunables of :class:`MavlinkLink`; times are autopilot seconds unless named ``wall``.

    Attributes
    ----------
    setpoint_mode : {"rates", "attitude"}
        SET_ATTITUDE_TARGET form (None: ``cfg.setpoint.mode``).
    rate_hz : float or None
        Control and telemetry rate on the autopilot clock (None: ``cfg.setpoint.rate_hz``).
    heartbeat_timeout_wall_s : float
        How long :meth:`MavlinkLink.connect` waits for an autopilot HEARTBEAT.
    telemetry_timeout_s : float
        No new state for this long -> LinkLost("telemetry stale ..."); converted to wall time
        with the measured speed factor, never below ``min_wall_timeout_s``.
    stream_before_switch_s : float
        Setpoints streamed before DO_SET_MODE OFFBOARD.
    confirm_timeout_s : float
        Wait for OFFBOARD (or the end mode / disarmed) to show in a HEARTBEAT.
    ack_timeout_s, ack_retries
        COMMAND_ACK wait per try, and tries.
    ground_alt_threshold_m : float
        ``on_ground`` threshold on altitude.
    sensor_rate_hz : float
        EXTENDED_SYS_STATE rate.
    system_id, component_id : int
        This side's ids (an onboard computer: 245/191 by default).
    """

    setpoint_mode: Literal["rates", "attitude"] | None = None
    rate_hz: float | None = None
    heartbeat_timeout_wall_s: float = 10.0
    telemetry_timeout_s: float = 0.5
    min_wall_timeout_s: float = 0.5
    stream_before_switch_s: float = 1.0
    confirm_timeout_s: float = 3.0
    ack_timeout_s: float = 1.0
    ack_retries: int = 3
    ground_alt_threshold_m: float = 0.02
    sensor_rate_hz: float = 10.0
    system_id: int = 245
    component_id: int = 191


@dataclass(slots=True)
class LinkStats:
    """Counters of one link (mutable, read after a run)."""

    states: int = 0
    setpoints_sent: int = 0
    first_setpoint_time_ms: int | None = None
    last_setpoint_time_ms: int | None = None
    last_setpoint_wall_s: float | None = None
    messages_received: int = 0
    speed_factor: float = 1.0


@dataclass
class LatencyRecorder:
    """Telemetry -> setpoint latency samples (ns), off unless given to the link.

    A sample is the wall time from decoding the telemetry message that completed a state to
    having written the SET_ATTITUDE_TARGET computed from it.
    """

    samples_ns: list[int] = field(default_factory=list)

    def add(self, ns: int) -> None:
        """Record one sample."""
        self.samples_ns.append(ns)

    def percentile_ms(self, p: float) -> float:
        """The ``p``-th percentile (0..100) in milliseconds (nearest rank); NaN if empty."""
        if not self.samples_ns:
            return math.nan
        s = sorted(self.samples_ns)
        k = min(len(s) - 1, max(0, math.ceil(p / 100 * len(s)) - 1))
        return s[k] * 1e-6


class TlogSink(Protocol):
    """Where every frame sent and received goes (a :class:`~fw_offboard.logs.tlog.TlogWriter`)."""

    def write(self, raw_frame: bytes, time_us: int) -> None: ...


# --- the edge -----------------------------------------------------------------------------


class MavlinkLink:
    """The runner's link to a PX4-like autopilot over MAVLink 2 (see the module notes).

    Parameters
    ----------
    cfg
        The run's configuration (setpoint mode and rate, airframe estimate for the trim
        thrust of the hold setpoints, stop speed).
    url
        Connection string: ``udpin:HOST:PORT``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT``,
        ``serial:DEVICE:BAUD``.
    options
        :class:`LinkOptions`.
    signing_key
        32-byte MAVLink 2 secret: everything sent is signed, unsigned input is dropped.
    tlog
        A sink for every frame sent and received (``.tlog``), or None.
    latency
        A :class:`LatencyRecorder`, or None (off).
    transport
        An already open transport (tests); by default ``Transport(url)``.
    wall_clock
        Monotonic wall clock in seconds (injectable for tests).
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
        transport: Transport | None = None,
        wall_clock: Callable[[], float] = time.monotonic,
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
        self._wall = wall_clock
        self._wall0 = wall_clock()
        self.codec = MavCodec(opts.system_id, opts.component_id, signing_key)
        self.transport = transport or Transport(url)
        self._fd = self.transport.fileno()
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
        self._landed_state = 0
        self._base_mode = 0
        self._custom_mode = 0
        self._acks: dict[int, int] = {}
        self._last_state_ms: int | None = None
        self._last_state: VehicleState | None = None
        self._completed_ns = 0
        self._last_progress_wall = self._wall()
        self._ap_now_ms = 0
        self._speed_anchor: tuple[float, int] | None = None
        self._last_gcs_hb_wall = -math.inf
        self._last_gcs_hb_ap_ms = -(10**12)
        self._monitor = False  # raise LinkLost on leaving OFFBOARD
        self._commanding = True
        self.lost_reason: str | None = None
        self._contacts = ContactTracker(cfg.phases.stop_speed_mps)
        self._pending_contacts: list[ContactEvent] = []
        self._events: list[EventRecord] = []
        self.safe_action: str | None = None
        self._stale_ok = False  # after an accepted disarm the autopilot may go quiet

    # --- time -----------------------------------------------------------------------------

    def _time_boot_ms(self) -> int:
        return int((self._wall() - self._wall0) * 1000) & 0xFFFFFFFF

    def wall_timeout_s(self, autopilot_s: float) -> float:
        """Wall seconds for ``autopilot_s`` at the measured speed factor (with the floor)."""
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

    # --- I/O ------------------------------------------------------------------------------

    def _send(self, name: str, **values: object) -> None:
        frame = self.codec.encode(name, **values)
        self.transport.write(frame)
        if self.tlog is not None:
            self.tlog.write(frame, time.time_ns() // 1000)

    def _command_long(self, command: int, *params: float) -> None:
        assert self.info is not None
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        self._send(
            "COMMAND_LONG",
            target_system=self.info.system_id,
            target_component=self.info.component_id,
            command=command,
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
                system_status=4,
                mavlink_version=3,
            )
            self._last_gcs_hb_wall, self._last_gcs_hb_ap_ms = now, self._ap_now_ms

    def _read(self, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for bytes and queue the decoded messages."""
        if self._fd is not None and timeout_s > 0:
            try:
                select.select([self._fd], [], [], timeout_s)
            except (OSError, ValueError):
                time.sleep(min(timeout_s, 0.001))
        msgs = self.transport.read_messages(self.codec)
        if not msgs and self._fd is None and timeout_s > 0:
            time.sleep(min(timeout_s, 0.0005))
        for _ in range(4096):  # drain what is queued, bounded against a flood
            if not msgs:
                break
            if self.tlog is not None:
                t_us = time.time_ns() // 1000
                for m in msgs:
                    self.tlog.write(m.raw, t_us)
            self._queue.extend(msgs)
            msgs = self.transport.read_messages(self.codec)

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
        elif name == "EXTENDED_SYS_STATE":
            self._landed_state = int(m["landed_state"])
        elif name == "HEARTBEAT":
            if m.src_component != info.component_id:
                return False
            self._base_mode, self._custom_mode = int(m["base_mode"]), int(m["custom_mode"])
            if self._monitor and self._custom_mode != OFFBOARD_CUSTOM_MODE:
                self._lose(f"autopilot left OFFBOARD: now {px4_mode_name(self._custom_mode)}")
            if self._monitor and not self._base_mode & MAV_MODE_FLAG_SAFETY_ARMED:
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
        self._completed_ns = time.perf_counter_ns()
        return True

    def _build_state(self) -> VehicleState:
        assert self._att is not None and self._pos is not None
        t_att, pitch, q = self._att
        t_pos, x, z, vx, vz = self._pos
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
            armed=bool(self._base_mode & MAV_MODE_FLAG_SAFETY_ARMED),
            offboard=self._custom_mode == OFFBOARD_CUSTOM_MODE,
        )
        st = vehicle_state(tel, self.options.ground_alt_threshold_m)
        self._last_state_ms = tel.time_ms
        self._last_state = st
        self.stats.states += 1
        self._last_progress_wall = self._wall()
        for c in self._contacts.update(st):
            self._pending_contacts.append(c)
            self._events.append(EventRecord(c.timestamp, "INFO", _describe(c)))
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
        """A holding setpoint: pitch rate 0 at the current pitch, thrust 0 on the ground and
        the level-flight trim (drag / T_max) in the air."""
        af = self._airframe
        if thrust_override is not None:
            thrust = thrust_override
        elif st.on_ground:
            thrust = 0.0
        else:
            _, drag = lift_drag_n(st.airspeed_mps, st.alpha_rad, af, self.cfg.environment)
            thrust = min(max(drag, 0.0), af.thrust_max_n)
        return Command(
            timestamp_us=st.timestamp_us,
            thrust_n=thrust,
            throttle=thrust / af.thrust_max_n,
            pitch_accel_radps2=0.0,
            pitch_rate_sp_radps=0.0,
            pitch_sp_rad=st.pitch_rad,
        )

    # --- lifecycle ------------------------------------------------------------------------

    def connect(self) -> AutopilotInfo:
        """Wait for an autopilot HEARTBEAT (a vehicle, not a GCS) and check it is a fixed wing.

        Raises
        ------
        MavlinkError
            No heartbeat within ``heartbeat_timeout_wall_s``, or the vehicle's MAV_TYPE is
            not fixed wing (1).
        """
        timeout = self.options.heartbeat_timeout_wall_s
        deadline = self._wall() + timeout
        self._gcs_heartbeat(force=True)
        while True:
            while self._queue:
                m = self._queue.popleft()
                if m.name != "HEARTBEAT":
                    continue
                if m["autopilot"] == MAV_AUTOPILOT_INVALID or m["type"] == MAV_TYPE_GCS:
                    continue
                info = AutopilotInfo(
                    m.src_system,
                    m.src_component,
                    int(m["type"]),
                    int(m["autopilot"]),
                    int(m["base_mode"]),
                    int(m["custom_mode"]),
                )
                if info.mav_type != MAV_TYPE_FIXED_WING:
                    raise MavlinkError(
                        f"{self.url}: system {info.system_id} is MAV_TYPE {info.mav_type}, "
                        f"not a fixed wing ({MAV_TYPE_FIXED_WING}); refusing to fly it"
                    )
                self.info = info
                self._base_mode, self._custom_mode = info.base_mode, info.custom_mode
                self._last_progress_wall = self._wall()
                return info
            now = self._wall()
            if now >= deadline:
                raise MavlinkError(
                    f"no autopilot HEARTBEAT on {self.url} within {timeout:g} s"
                    + (" (signed link: is the key right?)" if self.codec.signing else "")
                )
            if now - self._last_gcs_hb_wall >= 1.0:
                self._gcs_heartbeat(force=True)
            self._read(min(0.05, deadline - now))

    def _wait_ack(self, command: int, what: str, *params: float) -> int:
        """Send a COMMAND_LONG until it is acked (streaming holds); returns the result."""
        opts = self.options
        for _ in range(max(1, opts.ack_retries)):
            self._acks.pop(command, None)
            self._command_long(command, *params)
            deadline = self._wall() + self.wall_timeout_s(opts.ack_timeout_s)
            while self._wall() < deadline:
                st = self._next_state(deadline)
                if st is not None and self._streaming:
                    self._send_setpoint(self._hold_command(st))
                result = self._acks.get(command)
                if result is not None and result != MAV_RESULT_IN_PROGRESS:
                    return result
        raise MavlinkError(f"{what}: no COMMAND_ACK from {self.url} after {opts.ack_retries} tries")

    def _wait_for(self, pred: Callable[[], bool], autopilot_s: float) -> bool:
        """Pump (streaming holds if streaming) until ``pred()`` or the timeout."""
        start = self._wall()
        deadline = start + self.wall_timeout_s(autopilot_s)
        hard_deadline = start + 3 * self.wall_timeout_s(autopilot_s) + 1.0
        t_end = self._ap_now_ms + autopilot_s * 1000
        while not pred():
            now = self._wall()
            if now >= deadline and (self._ap_now_ms >= t_end or now >= hard_deadline):
                return False
            st = self._next_state(self._wall() + 0.05)
            if st is not None and self._streaming:
                self._send_setpoint(self._hold_command(st))
        return True

    _streaming = False

    def start(self) -> None:
        """Set message rates, arm, stream setpoints, switch to OFFBOARD and confirm it.

        Raises
        ------
        MavlinkError
            A command refused or not acked, or OFFBOARD not confirmed in time.
        LinkLost
            Telemetry stale while starting.
        """
        if self.info is None:
            self.connect()
        period_us = 1e6 / self.rate_hz
        slow_us = 1e6 / self.options.sensor_rate_hz
        for name, interval in (
            ("ATTITUDE", period_us),
            ("LOCAL_POSITION_NED", period_us),
            ("VFR_HUD", period_us),
            ("EXTENDED_SYS_STATE", slow_us),
        ):
            result = self._wait_ack(
                MAV_CMD_SET_MESSAGE_INTERVAL,
                f"SET_MESSAGE_INTERVAL {name}",
                message_id(name),
                interval,
            )
            if result != MAV_RESULT_ACCEPTED:
                text = f"SET_MESSAGE_INTERVAL {name}: {result_name(result)}"
                self._events.append(EventRecord(self._ap_now_ms * 1000, "WARNING", text))
        # telemetry must flow before anything else
        if not self._wait_for(lambda: self._last_state is not None, self.options.confirm_timeout_s):
            raise MavlinkError(f"no ATTITUDE/LOCAL_POSITION_NED telemetry from {self.url}")
        self._streaming = True
        if not self._base_mode & MAV_MODE_FLAG_SAFETY_ARMED:
            result = self._wait_ack(MAV_CMD_COMPONENT_ARM_DISARM, "arm", 1.0)
            if result != MAV_RESULT_ACCEPTED:
                raise MavlinkError(f"arming refused by the autopilot: {result_name(result)}")
        t_stream_end = self._ap_now_ms + self.options.stream_before_switch_s * 1000
        self._wait_for(
            lambda: self._ap_now_ms >= t_stream_end, self.options.stream_before_switch_s + 1.0
        )
        result = self._wait_ack(
            MAV_CMD_DO_SET_MODE,
            "DO_SET_MODE OFFBOARD",
            MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            PX4_MAIN_OFFBOARD,
            0,
        )
        if result != MAV_RESULT_ACCEPTED:
            self._abandon_start()
            raise MavlinkError(f"OFFBOARD refused by the autopilot: {result_name(result)}")
        ok = self._wait_for(
            lambda: self._custom_mode == OFFBOARD_CUSTOM_MODE, self.options.confirm_timeout_s
        )
        if not ok:
            self._abandon_start()
            raise MavlinkError(
                f"OFFBOARD not confirmed by HEARTBEAT within {self.options.confirm_timeout_s:g} s "
                f"(mode {px4_mode_name(self._custom_mode)})"
            )
        if not self._base_mode & MAV_MODE_FLAG_SAFETY_ARMED:
            raise MavlinkError("autopilot disarmed during the OFFBOARD switch")
        self._streaming = False
        self._monitor = True
        self._events.append(
            EventRecord(
                self._ap_now_ms * 1000,
                "INFO",
                f"OFFBOARD confirmed, {self.mode} setpoints at {self.rate_hz:g} Hz",
            )
        )

    def _abandon_start(self) -> None:
        """After a refused switch on the ground: disarm (best effort)."""
        self._streaming = False
        st = self._last_state
        if st is not None and st.on_ground:
            with contextlib.suppress(MavlinkError, LinkLost):
                self._wait_ack(MAV_CMD_COMPONENT_ARM_DISARM, "disarm", 0.0)

    def finish(self) -> str:
        """The clean end after the runner returns: leave OFFBOARD.

        On the ground (after the stop): disarm and check the ACK, streaming thrust-0
        setpoints until it is accepted (PX4 may refuse until its land detector agrees).
        In the air: DO_SET_MODE AUTO_LOITER, streaming trim holds until a HEARTBEAT shows it.

        Returns
        -------
        str
            What was done.

        Raises
        ------
        MavlinkError
            When the autopilot did not accept the end within ``confirm_timeout_s`` (x3 for
            disarming).
        """
        if self.lost_reason is not None or self.info is None:
            return "no clean end: link lost"
        self._monitor = False
        self._streaming = True
        st = self._last_state
        try:
            if st is not None and st.on_ground:
                t_end = self._ap_now_ms + 3000 * self.options.confirm_timeout_s
                last = "no ACK"
                while self._ap_now_ms < t_end:
                    result = self._wait_ack(MAV_CMD_COMPONENT_ARM_DISARM, "disarm", 0.0)
                    if result == MAV_RESULT_ACCEPTED:
                        # disarmed: no more setpoints; the autopilot (fw-sim
                        # --exit-after-stop) may go quiet now, which is not a loss
                        self._streaming, self._stale_ok = False, True
                        ok = self._wait_for(
                            lambda: not self._base_mode & MAV_MODE_FLAG_SAFETY_ARMED,
                            self.options.confirm_timeout_s,
                        )
                        seen = "HEARTBEAT confirmed" if ok else "no HEARTBEAT after"
                        return f"disarmed on the runway (ACK ACCEPTED, {seen})"
                    last = result_name(result)
                    self._wait_for(lambda: False, 0.5)
                raise MavlinkError(f"disarm not accepted after the stop ({last})")
            result = self._wait_ack(
                MAV_CMD_DO_SET_MODE,
                "DO_SET_MODE AUTO_LOITER",
                MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                PX4_MAIN_AUTO,
                PX4_SUB_AUTO_LOITER,
            )
            if result != MAV_RESULT_ACCEPTED:
                raise MavlinkError(f"AUTO_LOITER refused by the autopilot: {result_name(result)}")
            loiter = px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER)
            if not self._wait_for(
                lambda: self._custom_mode == loiter, self.options.confirm_timeout_s
            ):
                raise MavlinkError(
                    f"AUTO_LOITER not confirmed (mode {px4_mode_name(self._custom_mode)})"
                )
            self._streaming = False
            return "switched to AUTO_LOITER"
        finally:
            self._streaming = False
            self._commanding = False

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
        if self.latency is not None and self._completed_ns:
            self.latency.add(time.perf_counter_ns() - self._completed_ns)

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


def _describe(c: ContactEvent) -> str:
    if c.kind == "touchdown":
        return (
            f"touchdown (telemetry) at x={c.x_m:.2f} m, sink {c.sink_mps:.3f} m/s, "
            f"pitch {c.pitch_rad:.3f} rad"
        )
    if c.kind == "liftoff":
        return f"lift-off (telemetry) at x={c.x_m:.2f} m, airspeed {c.airspeed_mps:.2f} m/s"
    return f"stopped (telemetry) at x={c.x_m:.2f} m"


__all__ = [
    "ATTITUDE_TYPE_MASK",
    "DEFAULT_URL",
    "OFFBOARD_CUSTOM_MODE",
    "RATES_TYPE_MASK",
    "AttitudeTarget",
    "AutopilotInfo",
    "ContactTracker",
    "LatencyRecorder",
    "LinkOptions",
    "LinkStats",
    "MavlinkError",
    "MavlinkLink",
    "Telemetry",
    "attitude_target",
    "body_velocity",
    "px4_check_attitude_target",
    "px4_custom_mode",
    "px4_mode_name",
    "vehicle_state",
]
