"""The PX4-like autopilot shell around the plant, as a pure state machine.

No sockets and no clock: every method takes the sim time (``now_us``, microseconds since
boot) and returns the messages to send as :class:`Outgoing` values. The server turns
datagrams into :class:`~fw_offboard.mavlink.adapter.Message` values, hands them to
:meth:`Px4Shell.handle`, calls :meth:`Px4Shell.step` every physics step for the plant inputs,
and :meth:`Px4Shell.telemetry` for the streams that are due.

What it implements, after PX4 (``px4-facts.md`` sections 1 to 3):

Modes
    ``custom_mode = main << 16 | sub << 24``. Implemented: OFFBOARD (6), AUTO_LOITER (4/3,
    "Hold") and AUTO_LAND (4/6). The manual modes (MANUAL, ALTCTL, POSCTL, ACRO, STABILIZED)
    need RC, which the sim has not, and AUTO_TAKEOFF/MISSION/RTL are not implemented: a switch
    to any of them is TEMPORARILY_REJECTED, as PX4 rejects a mode whose requirements fail.
    Boot mode is AUTO_LOITER.
Mode switch
    DO_SET_MODE (param1 base_mode, acted on only with CUSTOM_MODE_ENABLED; param2 main;
    param3 sub) over COMMAND_LONG or COMMAND_INT, and SET_MODE (custom_mode unpacked the same
    way, acked as DO_SET_MODE like PX4 does). OFFBOARD is refused (TEMPORARILY_REJECTED and a
    STATUSTEXT) without a setpoint received within COM_OF_LOSS_T.
Arming (COMPONENT_ARM_DISARM)
    Preflight checks, each refusal TEMPORARILY_REJECTED with a STATUSTEXT: the vehicle must
    be on the runway at rest (ground speed < 0.2 m/s; PX4's land detector alone would not do,
    it says landed whenever disarmed), no failsafe may be active, the mode must
    allow arming (not AUTO_LAND; OFFBOARD only with a live setpoint stream). Arming when
    armed is ACCEPTED. Disarming in the air needs param2 = 21196 (forced), as PX4. param1
    other than 0 or 1 is TEMPORARILY_REJECTED. No auto-disarm on the ground (PX4's
    COM_DISARM_PRFLT/COM_DISARM_LAND would disarm this slow airframe during its take-off roll,
    since its lift-off speed is below LNDFW_AIRSPD_MAX); AUTO_LAND disarms once landed.
Command results
    FAILED for a wrong target (target_system not ours, or target_component neither ours nor
    0; REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES and REQUEST_PROTOCOL_VERSION also take
    target_system 0), UNSUPPORTED for a command not implemented, DENIED for REQUEST_MESSAGE of
    a message it cannot send (as PX4), FAILED for SET_MESSAGE_INTERVAL of a message it cannot
    stream. Commands from our own system and component are ignored.
Offboard
    Every accepted SET_ATTITUDE_TARGET refreshes proof of life in any mode (PX4 publishes
    offboard_control_mode whatever the mode); the setpoint is flown only in OFFBOARD. In
    OFFBOARD, no accepted setpoint for more than COM_OF_LOSS_T s triggers the COM_OBL_RC_ACT
    failsafe: 0 Position, 1 Altitude, 2 Stabilized, 3 Return and 5 Hold all fly the shell's
    hold (level at the altitude where the failsafe began, at FW_AIRSPD_TRIM; on the runway:
    throttle idle, nose down, roll to a stop), shown as AUTO_LOITER; 4 Land flies AUTO_LAND (a
    shallow descent, a flare and a disarm once landed); 6 Terminate cuts the throttle and
    damps the pitch rate (system_status FLIGHT_TERMINATION); 7 Disarm disarms. A failsafe
    shows system_status CRITICAL while armed and is announced in STATUSTEXT; it clears on a
    mode change or disarm (PX4 does not return to OFFBOARD by itself).
SET_ATTITUDE_TARGET
    Dropped unless MAV_FWDEXTSP is 1. Setpoints for another system or component (target not
    ours and not 0) are ignored (counted). type_mask: attitude used when ``!(mask & 128)``,
    body rates when ``!(mask & 1) && !(mask & 2)``, thrust unless ``mask & 64`` (with
    ``mask & 32`` thrust_body[0] is the throttle); attitude wins when both are given. A
    quaternion the mask says to use that is NaN/inf or not unit (``|norm - 1| > 1e-3``), a
    non-finite used rate, or a thrust outside [0, 1] or non-finite rejects the whole message
    without touching the vehicle (counted). A message ignoring thrust keeps the last throttle
    and does not refresh proof of life (PX4 PR #27627).
Parameters
    PARAM_REQUEST_LIST, PARAM_REQUEST_READ (by id or index) and PARAM_SET, each answered by
    PARAM_VALUE; INT32 values use PX4's bytewise encoding. A rejected set (out of range,
    non-finite, read-only) answers with the unchanged value. See :data:`PARAMS`.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

from fw_offboard.airframe import lift_drag_n, stall_speed_mps, trim_alpha_rad
from fw_offboard.config import Config
from fw_offboard.mavlink.adapter import Message

# --- MAVLink numbers (common.xml), as PX4 uses them ------------------------------------
from fw_offboard.px4 import (  # PX4 mode numbers, kept in one place
    MAIN_ACRO,
    MAIN_ALTCTL,
    MAIN_AUTO,
    MAIN_MANUAL,
    MAIN_OFFBOARD,
    MAIN_POSCTL,
    MAIN_STABILIZED,
    SUB_AUTO_LAND,
    SUB_AUTO_LOITER,
    custom_mode,
    unpack_custom_mode,
)
from sim_plant.attitude_loop import (
    AttitudeLoopGains,
    AttitudeTarget,
    pitch_accel_from_attitude,
    pitch_accel_from_rate,
)
from sim_plant.dynamics import Forces, PlantInputs, PlantState
from sim_plant.telemetry import (
    MAV_LANDED_STATE_IN_AIR,
    MAV_LANDED_STATE_ON_GROUND,
    Home,
    LandDetector,
    LandDetectorParams,
    StreamRates,
    TelemetryInput,
    builders,
)

MODE_FLAG_CUSTOM = 1
MODE_FLAG_AUTO = 4
MODE_FLAG_GUIDED = 8
MODE_FLAG_STABILIZE = 16
MODE_FLAG_ARMED = 128

STATUS_STANDBY, STATUS_ACTIVE, STATUS_CRITICAL, STATUS_TERMINATION = 3, 4, 5, 8

RESULT_ACCEPTED = 0
RESULT_TEMPORARILY_REJECTED = 1
RESULT_DENIED = 2
RESULT_UNSUPPORTED = 3
RESULT_FAILED = 4

CMD_DO_SET_MODE = 176
CMD_ARM_DISARM = 400
CMD_GET_MESSAGE_INTERVAL = 510
CMD_SET_MESSAGE_INTERVAL = 511
CMD_REQUEST_MESSAGE = 512
CMD_REQUEST_PROTOCOL_VERSION = 519
CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520
_BROADCAST_OK = {
    CMD_REQUEST_MESSAGE,
    CMD_REQUEST_PROTOCOL_VERSION,
    CMD_REQUEST_AUTOPILOT_CAPABILITIES,
}
FORCE_MAGIC = 21196

SEV_CRITICAL, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 4, 5, 6

PARAM_TYPE_INT32 = 6
PARAM_TYPE_REAL32 = 9

# MAV_PROTOCOL_CAPABILITY bits
CAP_MISSION_FLOAT = 1
CAP_PARAM_FLOAT = 2
CAP_MISSION_INT = 4
CAP_COMMAND_INT = 8
CAP_PARAM_ENCODE_BYTEWISE = 16
CAP_SET_ATTITUDE_TARGET = 128
CAP_MAVLINK2 = 8192
CAPABILITIES = (
    CAP_MISSION_FLOAT
    | CAP_PARAM_FLOAT
    | CAP_MISSION_INT
    | CAP_COMMAND_INT
    | CAP_PARAM_ENCODE_BYTEWISE
    | CAP_SET_ATTITUDE_TARGET
    | CAP_MAVLINK2
)

# Message ids the shell answers REQUEST_MESSAGE for, besides the streams.
_MSG_AUTOPILOT_VERSION = 148
_MSG_MESSAGE_INTERVAL = 244


OFFBOARD = (MAIN_OFFBOARD, 0)
AUTO_LOITER = (MAIN_AUTO, SUB_AUTO_LOITER)
AUTO_LAND = (MAIN_AUTO, SUB_AUTO_LAND)
MANUAL = (MAIN_MANUAL, 0)


@dataclass(frozen=True, slots=True)
class Outgoing:
    """One message for the server to encode and send: a name and its field values."""

    name: str
    fields: dict[str, Any]


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """A parameter: default, MAVLink type ("f" REAL32 or "i" INT32), range, writability."""

    default: float
    kind: str = "f"
    min_value: float = -math.inf
    max_value: float = math.inf
    read_only: bool = False
    doc: str = ""


#: The shell's parameters: PX4's that shape offboard behaviour, its own loop gains
#: (FW_* names where PX4 has one, SIM_* otherwise), and the plant's own (read-only).
PARAMS: dict[str, ParamSpec] = {
    "COM_OF_LOSS_T": ParamSpec(1.0, "f", 0.0, 60.0, doc="offboard proof-of-life timeout, s"),
    "COM_OBL_RC_ACT": ParamSpec(0, "i", 0, 7, doc="offboard-loss failsafe action"),
    "COM_DL_LOSS_T": ParamSpec(10, "i", 5, 300, doc="datalink loss time, s (stored only)"),
    "NAV_DLL_ACT": ParamSpec(0, "i", 0, 6, doc="datalink-loss action (stored only)"),
    "MAV_TYPE": ParamSpec(1, "i", 0, 100, doc="HEARTBEAT type (1 fixed wing)"),
    "MAV_SYS_ID": ParamSpec(1, "i", 1, 250, read_only=True, doc="system id (fixed)"),
    "MAV_COMP_ID": ParamSpec(1, "i", 1, 250, read_only=True, doc="component id (fixed)"),
    "MAV_FWDEXTSP": ParamSpec(1, "i", 0, 1, doc="accept external setpoints"),
    "FW_P_TC": ParamSpec(0.4, "f", 0.2, 1.0, doc="attitude time constant, s"),
    "FW_P_RMAX_POS": ParamSpec(60.0, "f", 0.0, 180.0, doc="max nose-up rate, deg/s"),
    "FW_P_RMAX_NEG": ParamSpec(60.0, "f", 0.0, 180.0, doc="max nose-down rate, deg/s"),
    "SIM_PR_TC": ParamSpec(0.1, "f", 0.01, 1.0, doc="pitch-rate loop time constant, s"),
    "SIM_TAU_MAX": ParamSpec(20.0, "f", 0.1, 200.0, doc="pitch acceleration limit, rad/s^2"),
    "FW_AIRSPD_TRIM": ParamSpec(0.0, "f", 0.0, 40.0, doc="hold airspeed, m/s (0: 1.3 V_stall)"),
    "SIM_HOLD_KH": ParamSpec(0.15, "f", 0.0, 2.0, doc="hold: flight-path rad per m of alt error"),
    "SIM_LND_GAMMA": ParamSpec(-0.06, "f", -0.3, 0.0, doc="AUTO_LAND glide angle, rad"),
    "LNDFW_AIRSPD_MAX": ParamSpec(6.0, "f", 2.0, 30.0),
    "LNDFW_VEL_XY_MAX": ParamSpec(5.0, "f", 0.5, 10.0),
    "LNDFW_VEL_Z_MAX": ParamSpec(1.0, "f", 0.1, 20.0),
    "LNDFW_TRIG_TIME": ParamSpec(2.0, "f", 0.1, 10.0),
    "SIM_LND_ALT_MAX": ParamSpec(0.5, "f", -1.0, 100.0, doc="landed needs alt below, m (<0 off)"),
    "SIM_SPEED": ParamSpec(1.0, "f", 0.0, 1000.0, read_only=True, doc="speed factor"),
    "SIM_PHYS_DT": ParamSpec(0.005, "f", read_only=True, doc="physics step, s"),
    "SIM_MASS": ParamSpec(3.0, "f", read_only=True, doc="airframe mass, kg"),
    "SIM_T_MAX": ParamSpec(15.0, "f", read_only=True, doc="max thrust, N"),
    "SIM_WING_AREA": ParamSpec(2.0, "f", read_only=True, doc="wing area, m^2"),
    "SIM_CL_MAX": ParamSpec(1.25, "f", read_only=True, doc="max lift coefficient"),
    "SIM_MU_ROLL": ParamSpec(0.02, "f", read_only=True, doc="rolling friction"),
    "SIM_V_STALL": ParamSpec(4.39, "f", read_only=True, doc="stall speed, m/s"),
}


def _f2i_bits(value: float) -> int:
    """PX4's bytewise INT32 decoding of a PARAM_SET float."""
    try:
        return struct.unpack("<i", struct.pack("<f", value))[0]
    except (OverflowError, struct.error):
        return 0


def _i2f_bits(value: int) -> float:
    """PX4's bytewise INT32 encoding into PARAM_VALUE's float."""
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def _round(x: Any, default: int = -1) -> int:
    """PX4's ``(int)roundf(param)``, with NaN/inf/garbage mapped to ``default``."""
    try:
        if not math.isfinite(x):
            return default
        return int(round(x))
    except (TypeError, ValueError, OverflowError):
        return default


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


@dataclass(frozen=True, slots=True)
class Control:
    """What the shell applied in the last physics step (for logs and telemetry)."""

    thrust_n: float = 0.0
    throttle: float = 0.0
    pitch_accel_radps2: float = 0.0
    pitch_rate_sp_radps: float = 0.0
    pitch_sp_rad: float = 0.0


@dataclass(slots=True)
class ShellCounters:
    """What the shell refused or ignored, for reports and tests."""

    setpoints_accepted: int = 0
    setpoints_rejected: int = 0
    setpoints_other_target: int = 0
    setpoints_no_thrust: int = 0
    commands: int = 0
    commands_wrong_target: int = 0
    offboard_losses: int = 0


class Px4Shell:
    """The PX4-like autopilot shell (see the module docstring for the behaviour).

    Parameters
    ----------
    cfg : Config
        Airframe, environment and sim steps (the plant's truth; the hold controller uses it
        as its model).
    airborne : bool
        Start armed in the air (the landing scenario), held frozen until a mode change.
    system_id, component_id : int
        Our MAVLink ids (PX4: 1, 1).
    home : Home
        Home position for the global telemetry.
    params : dict of str to float, optional
        Initial values overriding :data:`PARAMS` defaults.
    """

    def __init__(
        self,
        cfg: Config,
        *,
        airborne: bool = False,
        system_id: int = 1,
        component_id: int = 1,
        home: Home | None = None,
        params: dict[str, float] | None = None,
        speed_factor: float = 1.0,
    ) -> None:
        self.cfg = cfg
        self.system_id = system_id
        self.component_id = component_id
        self.home = home or Home()
        af, env = cfg.airframe, cfg.environment
        self.v_stall_mps = stall_speed_mps(af, env)
        self.params: dict[str, float] = {n: s.default for n, s in PARAMS.items()}
        self.params.update(
            {
                "MAV_SYS_ID": system_id,
                "MAV_COMP_ID": component_id,
                "SIM_SPEED": speed_factor,
                "SIM_PHYS_DT": cfg.sim.physics_dt_s,
                "SIM_MASS": af.mass_kg,
                "SIM_T_MAX": af.thrust_max_n,
                "SIM_WING_AREA": af.wing_area_m2,
                "SIM_CL_MAX": af.cl_max,
                "SIM_MU_ROLL": af.mu_roll,
                "SIM_V_STALL": round(self.v_stall_mps, 4),
            }
        )
        for name, value in (params or {}).items():
            if name not in PARAMS:
                raise KeyError(f"unknown parameter {name}")
            self.params[name] = value
        self._param_names = sorted(PARAMS)
        self.gains = self._gains()
        self.land_params = self._land_params()
        self.rates = StreamRates()
        self._builders = builders(self.home)

        self.armed = airborne
        self.mode: tuple[int, int] = AUTO_LOITER
        self.frozen = airborne
        self.failsafe: str | None = None
        self.terminated = False
        self.setpoint: AttitudeTarget | None = None
        self.last_setpoint_us: int | None = None
        self._throttle_sp = 0.0
        self.hold_alt_m = 0.0
        self.counters = ShellCounters()
        self.control = Control()
        self.land_detector = LandDetector(landed=not airborne)
        self._next_land_us = 0
        self._plant = PlantState()
        self._forces: Forces | None = None
        self._now_us = 0
        self.events: list[tuple[int, str, str]] = []  # (time_us, level, text) for the log

    # --- parameters ----------------------------------------------------------------------

    def _gains(self) -> AttitudeLoopGains:
        p = self.params
        return AttitudeLoopGains(
            attitude_time_constant_s=p["FW_P_TC"],
            rate_time_constant_s=p["SIM_PR_TC"],
            pitch_rate_max_pos_radps=math.radians(p["FW_P_RMAX_POS"]),
            pitch_rate_max_neg_radps=math.radians(p["FW_P_RMAX_NEG"]),
            tau_max_radps2=p["SIM_TAU_MAX"],
        )

    def _land_params(self) -> LandDetectorParams:
        p = self.params
        return LandDetectorParams(
            p["LNDFW_AIRSPD_MAX"],
            p["LNDFW_VEL_XY_MAX"],
            p["LNDFW_VEL_Z_MAX"],
            p["LNDFW_TRIG_TIME"],
            p["SIM_LND_ALT_MAX"],
        )

    def _param_value(self, name: str) -> Outgoing:
        spec = PARAMS[name]
        value = self.params[name]
        if spec.kind == "i":
            wire, ptype = _i2f_bits(int(value)), PARAM_TYPE_INT32
        else:
            wire, ptype = float(value), PARAM_TYPE_REAL32
        return Outgoing(
            "PARAM_VALUE",
            {
                "param_id": name,
                "param_value": wire,
                "param_type": ptype,
                "param_count": len(self._param_names),
                "param_index": self._param_names.index(name),
            },
        )

    def set_param(self, name: str, value: float) -> bool:
        """Set a parameter in-process (as PARAM_SET would); False if refused."""
        spec = PARAMS.get(name)
        if spec is None or spec.read_only or not math.isfinite(value):
            return False
        if spec.kind == "i":
            value = int(value)
        if not spec.min_value <= value <= spec.max_value:
            return False
        self.params[name] = value
        self.gains = self._gains()
        self.land_params = self._land_params()
        return True

    # --- status --------------------------------------------------------------------------

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT custom_mode of the current mode."""
        return custom_mode(*self.mode)

    @property
    def base_mode(self) -> int:
        """HEARTBEAT base_mode: CUSTOM_MODE_ENABLED, and the control flags of the mode."""
        bm = MODE_FLAG_CUSTOM
        if self.mode[0] == MAIN_AUTO:
            bm |= MODE_FLAG_AUTO | MODE_FLAG_GUIDED | MODE_FLAG_STABILIZE
        elif self.mode[0] == MAIN_OFFBOARD:
            bm |= MODE_FLAG_STABILIZE
        if self.armed:
            bm |= MODE_FLAG_ARMED
        return bm

    @property
    def system_status(self) -> int:
        """STANDBY disarmed, ACTIVE armed, CRITICAL armed with a failsafe, or TERMINATION."""
        if self.terminated:
            return STATUS_TERMINATION
        if not self.armed:
            return STATUS_STANDBY
        return STATUS_CRITICAL if self.failsafe else STATUS_ACTIVE

    @property
    def landed(self) -> bool:
        """The land detector's verdict."""
        return self.land_detector.landed

    @property
    def offboard(self) -> bool:
        """Whether the vehicle is in OFFBOARD."""
        return self.mode == OFFBOARD

    def offboard_signal_ok(self, now_us: int) -> bool:
        """Proof of life: an accepted setpoint within COM_OF_LOSS_T."""
        if self.last_setpoint_us is None:
            return False
        return now_us - self.last_setpoint_us <= self.params["COM_OF_LOSS_T"] * 1e6

    def _text(self, text: str, severity: int = SEV_INFO) -> Outgoing:
        level = {SEV_CRITICAL: "ERR", SEV_WARNING: "WARNING", SEV_NOTICE: "NOTICE"}.get(
            severity, "INFO"
        )
        self.events.append((self._now_us, level, text))
        return Outgoing(
            "STATUSTEXT",
            {"severity": severity, "text": text[:50], "id": 0, "chunk_seq": 0},
        )

    def statustext(self, text: str, severity: int = SEV_INFO) -> Outgoing:
        """A STATUSTEXT (at most 50 characters), also kept in :attr:`events`."""
        return self._text(text, severity)

    def drain_events(self) -> list[tuple[int, str, str]]:
        """Events (time_us, level, text) since the last call, for the log."""
        out, self.events = self.events, []
        return out

    # --- incoming messages ---------------------------------------------------------------

    def handle(self, msg: Message, now_us: int) -> list[Outgoing]:
        """React to one decoded message; returns the replies.

        Never raises on field values (NaN, out of range, garbage ids are refused).
        """
        self._now_us = now_us
        if msg.src_system == self.system_id and msg.src_component == self.component_id:
            return []  # our own messages echoed back
        handler = _HANDLERS.get(msg.name)
        if handler is None:
            return []
        return handler(self, msg, now_us)

    def _on_command(self, msg: Message, now_us: int) -> list[Outgoing]:
        f = msg.fields
        command = _round(f.get("command"), 0)
        if msg.name == "COMMAND_INT":
            p = [f.get("param1"), f.get("param2"), f.get("param3"), f.get("param4")]
            p += [f.get("x"), f.get("y"), f.get("z")]
        else:
            p = [f.get(f"param{i}") for i in range(1, 8)]
        p = [float(v) if isinstance(v, int | float) else math.nan for v in p]
        self.counters.commands += 1
        ts, tc = f.get("target_system", 0), f.get("target_component", 0)
        if command in _BROADCAST_OK:
            target_ok = ts in (0, self.system_id)
        else:
            target_ok = ts == self.system_id and tc in (0, self.component_id)
        if not target_ok:
            self.counters.commands_wrong_target += 1
            return [self._ack(msg, command, RESULT_FAILED)]
        out: list[Outgoing] = []
        result = self._command(command, p, now_us, out)
        return [self._ack(msg, command, result), *out]

    def _ack(self, msg: Message, command: int, result: int) -> Outgoing:
        return Outgoing(
            "COMMAND_ACK",
            {
                "command": command & 0xFFFF,
                "result": result,
                "progress": 0,
                "result_param2": 0,
                "target_system": msg.src_system,
                "target_component": msg.src_component,
            },
        )

    def _command(self, command: int, p: list[float], now_us: int, out: list[Outgoing]) -> int:
        if command == CMD_ARM_DISARM:
            return self._arm_disarm(p, now_us, out)
        if command == CMD_DO_SET_MODE:
            return self._set_mode(_round(p[0], 0), _round(p[1], 0), _round(p[2], 0), now_us, out)
        if command == CMD_SET_MESSAGE_INTERVAL:
            name = _MSG_NAMES.get(_round(p[0], -1))
            interval = _round(p[1], -2)
            if name is None or interval < -1:
                return RESULT_FAILED
            return (
                RESULT_ACCEPTED
                if self.rates.set_interval(name, interval, now_us)
                else (RESULT_FAILED)
            )
        if command == CMD_GET_MESSAGE_INTERVAL:
            out.append(self._message_interval(_round(p[0], -1)))
            return RESULT_ACCEPTED
        if command == CMD_REQUEST_MESSAGE:
            return self._request_message(_round(p[0], -1), now_us, out)
        if command == CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            out.append(self.autopilot_version())
            return RESULT_ACCEPTED
        return RESULT_UNSUPPORTED

    def _message_interval(self, msg_id: int) -> Outgoing:
        name = _MSG_NAMES.get(msg_id)
        interval = self.rates.interval_us(name) if name else -1
        return Outgoing(
            "MESSAGE_INTERVAL",
            {"message_id": msg_id & 0xFFFF if msg_id >= 0 else 0, "interval_us": interval},
        )

    def _request_message(self, msg_id: int, now_us: int, out: list[Outgoing]) -> int:
        if msg_id == _MSG_AUTOPILOT_VERSION:
            out.append(self.autopilot_version())
            return RESULT_ACCEPTED
        if msg_id == _MSG_MESSAGE_INTERVAL:
            return RESULT_DENIED  # needs param2 = the message id; handled via GET_MESSAGE_INTERVAL
        name = _MSG_NAMES.get(msg_id)
        if name is not None and name in self._builders and self._forces is not None:
            out.append(Outgoing(name, self._builders[name](self._telemetry_input(now_us))))
            return RESULT_ACCEPTED
        return RESULT_DENIED

    def autopilot_version(self) -> Outgoing:
        """AUTOPILOT_VERSION with PX4's capability bits (the ones this shell honours)."""
        return Outgoing(
            "AUTOPILOT_VERSION",
            {
                "capabilities": CAPABILITIES,
                "flight_sw_version": (1 << 24) | (14 << 16) | (0 << 8) | 255,  # "v1.14.0"
                "middleware_sw_version": 0,
                "os_sw_version": 0,
                "board_version": 0,
                "flight_custom_version": list(b"fwsim\0\0\0"),
                "middleware_custom_version": [0] * 8,
                "os_custom_version": [0] * 8,
                "vendor_id": 0,
                "product_id": 0,
                "uid": 0x4657534D,  # "FWSM"
                "uid2": [0] * 18,
            },
        )

    def _arm_disarm(self, p: list[float], now_us: int, out: list[Outgoing]) -> int:
        action = _round(p[0], -1)
        forced = _round(p[1], 0) == FORCE_MAGIC
        if action == 1:
            if self.armed:
                return RESULT_ACCEPTED
            reason = self._arm_refusal(now_us)
            if reason:
                out.append(self._text(f"Arming denied: {reason}", SEV_CRITICAL))
                return RESULT_TEMPORARILY_REJECTED
            self.armed = True
            self.frozen = False
            self.terminated = False
            out.append(self._text("Armed by external command"))
            return RESULT_ACCEPTED
        if action == 0:
            if not self.armed:
                return RESULT_ACCEPTED
            if not self.landed and not forced:
                out.append(self._text("Disarming denied: not landed", SEV_CRITICAL))
                return RESULT_TEMPORARILY_REJECTED
            self._disarm(out, "Disarmed by external command")
            return RESULT_ACCEPTED
        return RESULT_TEMPORARILY_REJECTED

    def _arm_refusal(self, now_us: int) -> str | None:
        # PX4's land detector says "landed" whenever disarmed, so the preflight check looks
        # at the vehicle itself: on the runway and not rolling.
        at_rest = self._plant.on_ground and (
            self._forces is None or abs(self._forces.ground_speed_mps) < 0.2
        )
        if not at_rest:
            return "not landed (on the runway, at rest)"
        if self.failsafe:
            return f"failsafe active ({self.failsafe})"
        if self.mode == AUTO_LAND:
            return "not in a mode that allows arming"
        if self.mode == OFFBOARD and not self.offboard_signal_ok(now_us):
            return "offboard signal lost"
        return None

    def _disarm(self, out: list[Outgoing], text: str) -> None:
        self.armed = False
        self.frozen = False
        self.failsafe = None
        out.append(self._text(text))

    def _set_mode(
        self, base_mode: int, main: int, sub: int, now_us: int, out: list[Outgoing]
    ) -> int:
        if not base_mode & MODE_FLAG_CUSTOM:
            return RESULT_TEMPORARILY_REJECTED
        if main == MAIN_AUTO and sub == 0:
            sub = SUB_AUTO_LOITER  # PX4 reads AUTO without a sub-mode as the default (Hold)
        wanted = (main, sub if main == MAIN_AUTO else 0)
        if wanted == OFFBOARD:
            if not self.offboard_signal_ok(now_us):
                out.append(
                    self._text("Switching to Offboard is currently not available", SEV_CRITICAL)
                )
                return RESULT_TEMPORARILY_REJECTED
        elif wanted == AUTO_LOITER:
            self.hold_alt_m = self._plant.alt_m
        elif wanted == AUTO_LAND:
            pass
        elif main in (MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_ACRO, MAIN_STABILIZED):
            out.append(self._text("Mode not available: no manual control (RC)", SEV_CRITICAL))
            return RESULT_TEMPORARILY_REJECTED
        else:
            out.append(self._text("Mode not available in fw-sim", SEV_CRITICAL))
            return RESULT_TEMPORARILY_REJECTED
        if wanted != self.mode:
            self.mode = wanted
            self.failsafe = None  # a mode change clears a failsafe, as PX4's clear condition
        self.frozen = False
        return RESULT_ACCEPTED

    def _on_set_mode(self, msg: Message, now_us: int) -> list[Outgoing]:
        if msg.get("target_system") != self.system_id:
            return []
        main, sub = unpack_custom_mode(_round(msg.get("custom_mode"), 0) & 0xFFFFFFFF)
        out: list[Outgoing] = []
        result = self._set_mode(_round(msg.get("base_mode"), 0), main, sub, now_us, out)
        return [self._ack(msg, CMD_DO_SET_MODE, result), *out]

    def _on_attitude_target(self, msg: Message, now_us: int) -> list[Outgoing]:
        if _round(self.params["MAV_FWDEXTSP"], 0) != 1:
            return []
        f = msg.fields
        ts, tc = f.get("target_system", 0), f.get("target_component", 0)
        if ts not in (0, self.system_id) or tc not in (0, self.component_id):
            self.counters.setpoints_other_target += 1
            return []
        mask = _round(f.get("type_mask"), 0) & 0xFF
        use_att = not mask & 128
        use_rates = not mask & 1 and not mask & 2
        if not (use_att or use_rates):
            return []  # neither attitude nor rates: PX4 publishes nothing
        q = tuple(f.get("q") or ())
        rates = (f.get("body_roll_rate"), f.get("body_pitch_rate"), f.get("body_yaw_rate"))
        if mask & 32:
            tb = f.get("thrust_body") or [math.nan]
            thrust = tb[0] if tb else math.nan
        else:
            thrust = f.get("thrust")
        use_thrust = not mask & 64 or bool(mask & 32)
        try:
            if use_att:
                if len(q) != 4 or not all(math.isfinite(v) for v in q):
                    raise ValueError("quaternion not finite")
                if abs(math.sqrt(sum(v * v for v in q)) - 1.0) > 1e-3:
                    raise ValueError("quaternion not unit")
            if use_rates:
                used = [r for bit, r in zip((1, 2, 4), rates, strict=True) if not mask & bit]
                if not all(isinstance(r, float | int) and math.isfinite(r) for r in used):
                    raise ValueError("rate not finite")
            if use_thrust and not (
                isinstance(thrust, float | int) and math.isfinite(thrust) and 0.0 <= thrust <= 1.0
            ):
                raise ValueError("thrust outside [0, 1]")
        except ValueError:
            self.counters.setpoints_rejected += 1
            return []
        if use_thrust:
            self._throttle_sp = float(thrust)
            self.last_setpoint_us = now_us  # proof of life (offboard_control_mode)
        else:
            self.counters.setpoints_no_thrust += 1
        body_rates = tuple(
            float(r) if not mask & bit else math.nan
            for bit, r in zip((1, 2, 4), rates, strict=True)
        )
        self.setpoint = AttitudeTarget(
            time_us=now_us,
            type_mask=mask,
            q_wxyz=tuple(float(v) for v in q) if use_att else (1.0, 0.0, 0.0, 0.0),
            body_rates_radps=body_rates,
            throttle=self._throttle_sp,
            use_attitude=use_att,
            use_rates=use_rates,
        )
        self.counters.setpoints_accepted += 1
        return []

    def _on_param_request_list(self, msg: Message, now_us: int) -> list[Outgoing]:
        if not self._for_us(msg):
            return []
        return [self._param_value(n) for n in self._param_names]

    def _on_param_request_read(self, msg: Message, now_us: int) -> list[Outgoing]:
        if not self._for_us(msg):
            return []
        index = _round(msg.get("param_index"), -1)
        if index == -1:
            name = str(msg.get("param_id") or "")
            return [self._param_value(name)] if name in PARAMS else []
        if 0 <= index < len(self._param_names):
            return [self._param_value(self._param_names[index])]
        return []

    def _on_param_set(self, msg: Message, now_us: int) -> list[Outgoing]:
        if not self._for_us(msg):
            return []
        name = str(msg.get("param_id") or "")
        spec = PARAMS.get(name)
        if spec is None:
            return []
        raw = msg.get("param_value")
        if not isinstance(raw, float | int):
            return [self._param_value(name)]
        if _round(msg.get("param_type"), 0) == PARAM_TYPE_INT32:
            value: float = _f2i_bits(raw)
        else:
            value = float(raw)
        self.set_param(name, value)
        return [self._param_value(name)]

    def _for_us(self, msg: Message) -> bool:
        return msg.get("target_system") == self.system_id and msg.get("target_component") in (
            0,
            self.component_id,
        )

    def _on_timesync(self, msg: Message, now_us: int) -> list[Outgoing]:
        tc1 = msg.get("tc1")
        ts1 = msg.get("ts1")
        if tc1 != 0 or not isinstance(ts1, int):
            return []  # an answer to our own request, or garbage
        return [Outgoing("TIMESYNC", {"tc1": now_us * 1000, "ts1": ts1})]

    def _on_mission_request_list(self, msg: Message, now_us: int) -> list[Outgoing]:
        if not self._for_us(msg):
            return []
        mtype = _round(msg.get("mission_type"), 0)
        return [
            Outgoing(
                "MISSION_COUNT",
                {
                    "target_system": msg.src_system,
                    "target_component": msg.src_component,
                    "count": 0,
                    "mission_type": mtype if 0 <= mtype <= 255 else 0,
                },
            )
        ]

    # --- stepping ------------------------------------------------------------------------

    def observe_plant(self, state: PlantState, forces: Forces) -> None:
        """Take the plant's state and forces now (what telemetry and the land detector see)."""
        self._plant, self._forces = state, forces

    def step(
        self, now_us: int, plant: PlantState, forces: Forces
    ) -> tuple[PlantInputs, list[Outgoing]]:
        """One physics step: failsafe checks, land detector, and the plant inputs to apply."""
        self._now_us = now_us
        self._plant, self._forces = plant, forces
        out: list[Outgoing] = []
        if self.mode == OFFBOARD and not self.offboard_signal_ok(now_us):
            self._offboard_lost(now_us, out)
        if now_us >= self._next_land_us:
            self._next_land_us = now_us + 20_000  # PX4's land detector runs at 50 Hz
            was = self.landed
            self.land_detector.update(
                now_us,
                forces.airspeed_mps,
                forces.ground_speed_mps,
                -forces.climb_rate_mps,
                self.armed,
                self.land_params,
                plant.alt_m,
            )
            if self.landed != was and self.armed:
                out.append(self._text("Landing detected" if self.landed else "Takeoff detected"))
            stopped = plant.on_ground and abs(forces.ground_speed_mps) < 0.1
            if self.mode == AUTO_LAND and self.armed and self.landed and stopped:
                self._disarm(out, "Landed: disarmed")
        self.control = self._control(plant, forces)
        return PlantInputs(self.control.thrust_n, self.control.pitch_accel_radps2), out

    def _offboard_lost(self, now_us: int, out: list[Outgoing]) -> None:
        self.counters.offboard_losses += 1
        action = _round(self.params["COM_OBL_RC_ACT"], 0)
        if action == 4:
            self.mode, name = AUTO_LAND, "Land"
        elif action == 6:
            self.mode, name = MANUAL, "Terminate"
            self.terminated = True
        elif action == 7:
            self.mode, name = AUTO_LOITER, "Disarm"
        else:
            self.mode, name = AUTO_LOITER, "Hold"
            self.hold_alt_m = self._plant.alt_m
        self.failsafe = "offboard signal lost"
        out.append(
            self._text(f"Failsafe: offboard lost, {name} (COM_OBL_RC_ACT={action})", SEV_CRITICAL)
        )
        if action == 7:
            self.armed = False
            self.failsafe = None

    def _control(self, plant: PlantState, forces: Forces) -> Control:
        g, af = self.gains, self.cfg.airframe
        if not self.armed or self.terminated:
            # Outputs off: no thrust, elevator neutral (modelled as the rate loop to q = 0).
            tau = pitch_accel_from_rate(0.0, plant.q_radps, g)
            return Control(0.0, 0.0, tau, 0.0, plant.pitch_rad)
        if self.mode == OFFBOARD and self.setpoint is not None:
            sp = self.setpoint
            throttle = _clamp(sp.throttle, 0.0, 1.0)
            if sp.use_attitude:
                pitch_sp = sp.pitch_sp_rad
                tau = pitch_accel_from_attitude(pitch_sp, plant.pitch_rad, plant.q_radps, g)
                q_sp = math.nan
            else:
                q_sp = sp.body_rates_radps[1]
                tau = pitch_accel_from_rate(q_sp, plant.q_radps, g)
                pitch_sp = math.nan
            return Control(throttle * af.thrust_max_n, throttle, tau, q_sp, pitch_sp)
        if self.mode == OFFBOARD:
            pitch_sp, throttle = plant.pitch_rad, 0.0
        else:
            pitch_sp, throttle = self._hold(plant, forces, landing=self.mode == AUTO_LAND)
        tau = pitch_accel_from_attitude(pitch_sp, plant.pitch_rad, plant.q_radps, g)
        return Control(throttle * af.thrust_max_n, throttle, tau, math.nan, pitch_sp)

    def _hold(self, plant: PlantState, forces: Forces, landing: bool) -> tuple[float, float]:
        """The shell's own hold (AUTO_LOITER) and land (AUTO_LAND): (pitch_sp, throttle).

        A small TECS stand-in on the plant's model: flight-path setpoint from the altitude
        error (hold) or a fixed glide with a flare (land); pitch = trim alpha + flight path
        (+ a damping term on the flight-path error); thrust = drag + weight component + a
        speed-error term. On the runway: throttle idle, nose down.
        """
        if plant.on_ground:
            return 0.0, 0.0
        af, env, p = self.cfg.airframe, self.cfg.environment, self.params
        v = max(forces.airspeed_mps, 1.0)
        v_ref = p["FW_AIRSPD_TRIM"] or 1.3 * self.v_stall_mps
        gamma = forces.climb_rate_mps / v
        if landing:
            # glide, then below 1 m flare to about 0.2 m/s sink
            gamma_sp = p["SIM_LND_GAMMA"] if plant.alt_m > 1.0 else -0.2 / v
            v_ref = 1.15 * self.v_stall_mps
        else:
            gamma_sp = _clamp(p["SIM_HOLD_KH"] * (self.hold_alt_m - plant.alt_m), -0.1, 0.1)
        mg = af.mass_kg * env.g_mps2
        alpha_trim = _clamp(trim_alpha_rad(v, mg * math.cos(gamma_sp), af, env), -0.1, 0.16)
        pitch_sp = _clamp(alpha_trim + gamma_sp + 0.5 * (gamma_sp - gamma), -0.3, 0.3)
        _lift, drag = lift_drag_n(v, alpha_trim, af, env)
        thrust = drag + mg * math.sin(gamma_sp) + af.mass_kg * 0.5 * (v_ref - v)
        if landing and plant.alt_m <= 1.0:
            thrust = min(thrust, drag)
        return pitch_sp, _clamp(thrust / af.thrust_max_n, 0.0, 1.0)

    def on_contact(
        self, kind: str, x_m: float, airspeed_mps: float, pitch_rad: float, sink_mps: float
    ) -> list[Outgoing]:
        """STATUSTEXT for a plant contact event (lift-off, touchdown, stop)."""
        if kind == "liftoff":
            return [self._text(f"Lift-off at x={x_m:.1f} m, {airspeed_mps:.2f} m/s")]
        if kind == "touchdown":
            return [self._text(f"Touchdown: sink {sink_mps:.2f} m/s, pitch {pitch_rad:.3f} rad")]
        if kind == "stopped":
            return [self._text(f"Stopped at x={x_m:.1f} m")]
        return []

    # --- telemetry -----------------------------------------------------------------------

    def _telemetry_input(self, now_us: int) -> TelemetryInput:
        c = self.control
        return TelemetryInput(
            time_us=now_us,
            plant=self._plant,
            forces=self._forces,  # type: ignore[arg-type]
            thrust_n=c.thrust_n,
            throttle=c.throttle,
            base_mode=self.base_mode,
            custom_mode=self.custom_mode,
            system_status=self.system_status,
            landed_state=MAV_LANDED_STATE_ON_GROUND if self.landed else MAV_LANDED_STATE_IN_AIR,
            target=self.setpoint if self.mode == OFFBOARD else None,
            mass_kg=self.cfg.airframe.mass_kg,
            mav_type=_round(self.params["MAV_TYPE"], 1),
        )

    def telemetry(self, now_us: int) -> list[Outgoing]:
        """The streams due at ``now_us`` (call after :meth:`step`)."""
        if self._forces is None:
            return []
        due = self.rates.due(now_us)
        if not due:
            return []
        t = self._telemetry_input(now_us)
        return [Outgoing(name, self._builders[name](t)) for name in due]


_HANDLERS = {
    "COMMAND_LONG": Px4Shell._on_command,
    "COMMAND_INT": Px4Shell._on_command,
    "SET_MODE": Px4Shell._on_set_mode,
    "SET_ATTITUDE_TARGET": Px4Shell._on_attitude_target,
    "PARAM_REQUEST_LIST": Px4Shell._on_param_request_list,
    "PARAM_REQUEST_READ": Px4Shell._on_param_request_read,
    "PARAM_SET": Px4Shell._on_param_set,
    "TIMESYNC": Px4Shell._on_timesync,
    "MISSION_REQUEST_LIST": Px4Shell._on_mission_request_list,
}


def _message_names() -> dict[int, str]:
    from fw_offboard.mavlink.adapter import message_id

    names = [
        "HEARTBEAT",
        "SYS_STATUS",
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT",
        "VFR_HUD",
        "HIGHRES_IMU",
        "ATTITUDE_TARGET",
        "ALTITUDE",
        "EXTENDED_SYS_STATE",
        "HOME_POSITION",
        "TIMESYNC",
        "AUTOPILOT_VERSION",
        "MESSAGE_INTERVAL",
    ]
    return {message_id(n): n for n in names}


_MSG_NAMES = _message_names()
