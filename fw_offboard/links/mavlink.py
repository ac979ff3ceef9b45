"""The MAVLink link: the runner flies PX4 (SITL, HITL, a vehicle) or ``fw-sim`` over MAVLink 2.

One import path for the link's public names; the parts live in files of one purpose each:

- :mod:`fw_offboard.links.setpoint`: a :class:`~fw_offboard.state.Command` as
  SET_ATTITUDE_TARGET (``rates`` or ``attitude``), and the PX4 pre-check, which is
  :mod:`fw_offboard.px4_setpoint`'s rule;
- :mod:`fw_offboard.links.telemetry`: telemetry -> :class:`~fw_offboard.state.VehicleState`
  (alpha from the air-relative velocity), contact events;
- :mod:`fw_offboard.links.link_types`: options, counters, latency samples, errors;
- :mod:`fw_offboard.links.transport`: the injected byte pipe and clock, and their real
  defaults;
- :mod:`fw_offboard.links.session`: the session (autopilot clock, staleness, safe actions,
  setpoints, the :class:`~fw_offboard.links.Link` protocol);
- :mod:`fw_offboard.links.lifecycle`: :class:`MavlinkLink`, connect / start / finish.

pymavlink is reached only through :mod:`fw_offboard.mavlink.adapter`.
"""

from __future__ import annotations

from fw_offboard import px4
from fw_offboard.links.lifecycle import MavlinkLink, result_name
from fw_offboard.links.link_types import (
    AutopilotInfo,
    LatencyRecorder,
    LinkOptions,
    LinkStats,
    MavlinkError,
    TlogSink,
)
from fw_offboard.links.session import DEFAULT_URL, OFFBOARD_CUSTOM_MODE, SAFE_BURST, MavlinkSession
from fw_offboard.links.setpoint import (
    ATTITUDE_IGNORE,
    ATTITUDE_TYPE_MASK,
    PITCH_RATE_IGNORE,
    RATES_TYPE_MASK,
    ROLL_RATE_IGNORE,
    THROTTLE_IGNORE,
    THRUST_BODY_SET,
    YAW_RATE_IGNORE,
    AttitudeTarget,
    attitude_target,
    px4_check_attitude_target,
)
from fw_offboard.links.telemetry import (
    ContactTracker,
    Telemetry,
    air_relative_velocity,
    body_velocity,
    vehicle_state,
)
from fw_offboard.links.transport import ByteTransport, UrlTransport
from fw_offboard.mavlink.adapter import MavCmd, MavLandedState, MavModeFlag, MavResult

PX4_MAIN_AUTO = px4.MAIN_AUTO
PX4_MAIN_OFFBOARD = px4.MAIN_OFFBOARD
PX4_SUB_AUTO_LOITER = px4.SUB_AUTO_LOITER

# the former module-level numbers, now from pymavlink's enums (through the adapter)
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = MavModeFlag.CUSTOM_MODE_ENABLED
MAV_MODE_FLAG_SAFETY_ARMED = MavModeFlag.SAFETY_ARMED
MAV_LANDED_STATE_ON_GROUND = MavLandedState.ON_GROUND
MAV_RESULT_ACCEPTED = MavResult.ACCEPTED
MAV_RESULT_IN_PROGRESS = MavResult.IN_PROGRESS
MAV_CMD_COMPONENT_ARM_DISARM = MavCmd.COMPONENT_ARM_DISARM
MAV_CMD_DO_SET_MODE = MavCmd.DO_SET_MODE
MAV_CMD_SET_MESSAGE_INTERVAL = MavCmd.SET_MESSAGE_INTERVAL

px4_custom_mode = px4.custom_mode
px4_mode_name = px4.mode_name

__all__ = [
    "ATTITUDE_IGNORE",
    "ATTITUDE_TYPE_MASK",
    "DEFAULT_URL",
    "MAV_CMD_COMPONENT_ARM_DISARM",
    "MAV_CMD_DO_SET_MODE",
    "MAV_CMD_SET_MESSAGE_INTERVAL",
    "MAV_LANDED_STATE_ON_GROUND",
    "MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
    "MAV_MODE_FLAG_SAFETY_ARMED",
    "MAV_RESULT_ACCEPTED",
    "MAV_RESULT_IN_PROGRESS",
    "OFFBOARD_CUSTOM_MODE",
    "PITCH_RATE_IGNORE",
    "PX4_MAIN_AUTO",
    "PX4_MAIN_OFFBOARD",
    "PX4_SUB_AUTO_LOITER",
    "RATES_TYPE_MASK",
    "ROLL_RATE_IGNORE",
    "SAFE_BURST",
    "THROTTLE_IGNORE",
    "THRUST_BODY_SET",
    "YAW_RATE_IGNORE",
    "AttitudeTarget",
    "AutopilotInfo",
    "ByteTransport",
    "ContactTracker",
    "LatencyRecorder",
    "LinkOptions",
    "LinkStats",
    "MavlinkError",
    "MavlinkLink",
    "MavlinkSession",
    "Telemetry",
    "TlogSink",
    "UrlTransport",
    "air_relative_velocity",
    "attitude_target",
    "body_velocity",
    "px4_check_attitude_target",
    "px4_custom_mode",
    "px4_mode_name",
    "result_name",
    "vehicle_state",
]
