"""The shell's command basics: COMMAND_LONG/INT params, PX4's target rule, and replies.

Command results: FAILED for a wrong target (target_system not ours, or target_component
neither ours nor 0; REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES and
REQUEST_PROTOCOL_VERSION also take target_system 0), UNSUPPORTED for a command not
implemented, DENIED for REQUEST_MESSAGE of a message it cannot send (as PX4), FAILED for
SET_MESSAGE_INTERVAL of a message it cannot stream. The shell dispatches the commands to
the mode machine and the stream rates.
"""

from __future__ import annotations

import math

from fw_offboard.mavlink.adapter import MavCmd, MavProtocolCapability, Message, message_id
from sim_plant.px4_shell.fields import addressed_to, px4_round
from sim_plant.px4_shell.outputs import Outgoing
from sim_plant.telemetry import StreamRates

#: Commands that also take target_system 0 (as PX4).
_BROADCAST_OK = {
    MavCmd.REQUEST_MESSAGE,
    MavCmd.REQUEST_PROTOCOL_VERSION,
    MavCmd.REQUEST_AUTOPILOT_CAPABILITIES,
}

#: AUTOPILOT_VERSION capabilities: those of PX4 that this shell honours (no position
#: targets: it takes SET_ATTITUDE_TARGET only).
CAPABILITIES = int(
    MavProtocolCapability.MISSION_FLOAT
    | MavProtocolCapability.PARAM_FLOAT
    | MavProtocolCapability.MISSION_INT
    | MavProtocolCapability.COMMAND_INT
    | MavProtocolCapability.PARAM_ENCODE_BYTEWISE
    | MavProtocolCapability.SET_ATTITUDE_TARGET
    | MavProtocolCapability.MAVLINK2
)

#: Message ids the shell can stream or answer REQUEST_MESSAGE / MESSAGE_INTERVAL for.
MSG_NAMES: dict[int, str] = {
    message_id(n): n
    for n in (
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
    )
}
MSG_AUTOPILOT_VERSION = message_id("AUTOPILOT_VERSION")
MSG_MESSAGE_INTERVAL = message_id("MESSAGE_INTERVAL")


def command_params(msg: Message) -> list[float]:
    """The seven params of a COMMAND_LONG, or of a COMMAND_INT (x, y, z as 5 to 7), as floats
    (NaN where a value is not numeric)."""
    f = msg.fields
    if msg.name == "COMMAND_INT":
        p = [f.get("param1"), f.get("param2"), f.get("param3"), f.get("param4")]
        p += [f.get("x"), f.get("y"), f.get("z")]
    else:
        p = [f.get(f"param{i}") for i in range(1, 8)]
    return [float(v) if isinstance(v, int | float) else math.nan for v in p]


def command_target_ok(command: int, msg: Message, system_id: int, component_id: int) -> bool:
    """PX4's target rule: our system and our component (or 0); some requests also system 0."""
    ts, tc = msg.get("target_system", 0), msg.get("target_component", 0)
    if command in _BROADCAST_OK:
        return bool(ts in (0, system_id))
    return bool(ts == system_id and tc in (0, component_id))


def command_ack(msg: Message, command: int, result: int) -> Outgoing:
    """COMMAND_ACK of ``command`` to the sender of ``msg``."""
    return Outgoing(
        "COMMAND_ACK",
        {
            "command": command & 0xFFFF,
            "result": int(result),
            "progress": 0,
            "result_param2": 0,
            "target_system": msg.src_system,
            "target_component": msg.src_component,
        },
    )


def autopilot_version() -> Outgoing:
    """AUTOPILOT_VERSION with PX4's capability bits (see :data:`CAPABILITIES`)."""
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


def message_interval(msg_id: int, rates: StreamRates) -> Outgoing:
    """MESSAGE_INTERVAL of a message id (-1: not streamed or unknown)."""
    name = MSG_NAMES.get(msg_id)
    interval = rates.interval_us(name) if name else -1
    return Outgoing(
        "MESSAGE_INTERVAL",
        {"message_id": msg_id & 0xFFFF if msg_id >= 0 else 0, "interval_us": interval},
    )


def timesync_reply(msg: Message, now_us: int) -> list[Outgoing]:
    """TIMESYNC answered in sim time (ns); nothing for an answer or garbage."""
    tc1 = msg.get("tc1")
    ts1 = msg.get("ts1")
    if tc1 != 0 or not isinstance(ts1, int):
        return []  # an answer to our own request, or garbage
    return [Outgoing("TIMESYNC", {"tc1": now_us * 1000, "ts1": ts1})]


def mission_count_reply(msg: Message, system_id: int, component_id: int) -> list[Outgoing]:
    """MISSION_REQUEST_LIST: the shell has no mission, so MISSION_COUNT 0."""
    if not addressed_to(msg, system_id, component_id):
        return []
    mtype = px4_round(msg.get("mission_type"), 0)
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
