"""PX4 uORB topics the flight log carries, and the rows the project's values make of them.

Field names and types are PX4's (``msg/versioned/*.msg`` on PX4 main), a subset holding what
PX4 Flight Review and PlotJuggler plot. The leading ``uint64_t timestamp`` is implicit (the
`ULogWriter` adds it). Each ``*_row`` function returns one value per field, in field order.

Frames: the runway points north, so x (forward) is NED north, heading is 0 and NED down is
``-alt_m``. The attitude has zero roll and yaw; the FRD->NED quaternion of a pitch angle
is ``(cos(pitch/2), 0, sin(pitch/2), 0)`` in PX4's (w, x, y, z) order.
"""

from __future__ import annotations

import math

from fw_offboard.logs.topic_definition import TopicDefinition
from fw_offboard.px4 import nav_state, quaternion_from_pitch
from fw_offboard.state import Command, VehicleState

# vehicle_status constants (PX4 VehicleStatus.msg).
ARMING_STATE_DISARMED = 1
ARMING_STATE_ARMED = 2
NAVIGATION_STATE_MANUAL = 0
NAVIGATION_STATE_OFFBOARD = 14
VEHICLE_TYPE_FIXED_WING = 2
MAV_TYPE_FIXED_WING = 1
# airspeed_validated.airspeed_source (PX4 AirspeedValidated.msg).
AIRSPEED_SOURCE_SENSOR_1 = 1

_NAN = math.nan


VEHICLE_LOCAL_POSITION = TopicDefinition(
    "vehicle_local_position",
    (
        ("uint64_t", "timestamp_sample"),
        ("bool", "xy_valid"),
        ("bool", "z_valid"),
        ("bool", "v_xy_valid"),
        ("bool", "v_z_valid"),
        ("float", "x"),
        ("float", "y"),
        ("float", "z"),
        ("float", "vx"),
        ("float", "vy"),
        ("float", "vz"),
        ("float", "z_deriv"),
        ("float", "ax"),
        ("float", "ay"),
        ("float", "az"),
        ("float", "heading"),
        ("bool", "xy_global"),
        ("bool", "z_global"),
        ("uint64_t", "ref_timestamp"),
        ("double", "ref_lat"),
        ("double", "ref_lon"),
        ("float", "ref_alt"),
        ("bool", "dist_bottom_valid"),
        ("float", "dist_bottom"),
    ),
)

VEHICLE_ATTITUDE = TopicDefinition(
    "vehicle_attitude",
    (
        ("uint64_t", "timestamp_sample"),
        ("float[4]", "q"),
        ("float[4]", "delta_q_reset"),
        ("uint8_t", "quat_reset_counter"),
    ),
)

VEHICLE_ANGULAR_VELOCITY = TopicDefinition(
    "vehicle_angular_velocity",
    (
        ("uint64_t", "timestamp_sample"),
        ("float[3]", "xyz"),
    ),
)

#: ``roll_body``/``pitch_body``/``yaw_body`` are from PX4 <= 1.14 (Flight Review still
#: plots them); ``q_d`` and ``thrust_body`` are current.
VEHICLE_ATTITUDE_SETPOINT = TopicDefinition(
    "vehicle_attitude_setpoint",
    (
        ("float", "roll_body"),
        ("float", "pitch_body"),
        ("float", "yaw_body"),
        ("float[4]", "q_d"),
        ("float[3]", "thrust_body"),
        ("float", "yaw_sp_move_rate"),
    ),
)

VEHICLE_RATES_SETPOINT = TopicDefinition(
    "vehicle_rates_setpoint",
    (
        ("float", "roll"),
        ("float", "pitch"),
        ("float", "yaw"),
        ("float[3]", "thrust_body"),
        ("bool", "reset_integral"),
    ),
)

VEHICLE_STATUS = TopicDefinition(
    "vehicle_status",
    (
        ("uint8_t", "arming_state"),
        ("uint8_t", "nav_state"),
        ("uint8_t", "vehicle_type"),
        ("bool", "failsafe"),
        ("bool", "is_vtol"),
        ("uint8_t", "system_type"),
        ("bool", "failsafe_and_user_took_over"),
    ),
)

AIRSPEED_VALIDATED = TopicDefinition(
    "airspeed_validated",
    (
        ("float", "indicated_airspeed_m_s"),
        ("float", "calibrated_airspeed_m_s"),
        ("float", "true_airspeed_m_s"),
        ("int8_t", "airspeed_source"),
        ("bool", "airspeed_sensor_measurement_valid"),
    ),
)

#: The PX4 topics of a flight log, in the order they are added to the ULog.
PX4_TOPICS: tuple[TopicDefinition, ...] = (
    VEHICLE_LOCAL_POSITION,
    VEHICLE_ATTITUDE,
    VEHICLE_ANGULAR_VELOCITY,
    VEHICLE_STATUS,
    AIRSPEED_VALIDATED,
    VEHICLE_ATTITUDE_SETPOINT,
    VEHICLE_RATES_SETPOINT,
)


#: Logging intervals (us) of PX4's default logger profile for these topics
#: (``src/modules/logger/logged_topics.cpp``, ``add_default_topics``): Flight Review and
#: PlotJuggler see the rates a PX4 log has. ``vehicle_status`` is also written on a change.
PX4_LOGGER_INTERVALS_US: dict[str, int] = {
    "vehicle_local_position": 100_000,
    "vehicle_attitude": 50_000,
    # every step (PX4's high-rate profile): Flight Review's FFT/PSD plots need >= 100 Hz
    "vehicle_angular_velocity": 0,
    "vehicle_attitude_setpoint": 50_000,
    "vehicle_rates_setpoint": 20_000,
    "vehicle_status": 1_000_000,
    "airspeed_validated": 200_000,
}

#: FRD->NED quaternion (w, x, y, z) of a pitch angle with zero roll and yaw.
pitch_to_quaternion = quaternion_from_pitch


def local_position_row(v: VehicleState) -> tuple:
    """`vehicle_local_position` of a vehicle state (NED; no acceleration estimate: NaN)."""
    down_rate = -v.climb_rate_mps
    return (
        v.timestamp_us,
        True,
        True,
        True,
        True,
        v.x_m,
        0.0,
        -v.alt_m,
        v.ground_speed_mps,
        0.0,
        down_rate,
        down_rate,
        _NAN,
        _NAN,
        _NAN,
        0.0,
        True,  # xy_global: referenced to HOME
        True,  # z_global
        0,
        HOME.lat_deg,
        HOME.lon_deg,
        HOME.alt_amsl_m,
        True,
        v.alt_m,
    )


_ZERO_Q = (0.0, 0.0, 0.0, 0.0)


def attitude_row(v: VehicleState) -> tuple:
    """`vehicle_attitude` of a vehicle state (pitch only)."""
    return (v.timestamp_us, pitch_to_quaternion(v.pitch_rad), _ZERO_Q, 0)


def angular_velocity_row(v: VehicleState) -> tuple:
    """`vehicle_angular_velocity` of a vehicle state (FRD body rates; pitch rate only)."""
    return (v.timestamp_us, (0.0, v.q_radps, 0.0))


def vehicle_status_row(v: VehicleState) -> tuple:
    """`vehicle_status` of a vehicle state.

    ``nav_state`` comes from the PX4 mode where the state carries it (``px4_mode``, as fw-sim
    gives); otherwise OFFBOARD (14) when offboard control is active, else MANUAL (0).
    """
    if v.px4_mode is not None:
        nav = nav_state(v.px4_mode)
    else:
        nav = NAVIGATION_STATE_OFFBOARD if v.offboard else NAVIGATION_STATE_MANUAL
    return (
        ARMING_STATE_ARMED if v.armed else ARMING_STATE_DISARMED,
        nav,
        VEHICLE_TYPE_FIXED_WING,
        v.failsafe,
        False,  # is_vtol
        MAV_TYPE_FIXED_WING,
        False,  # failsafe_and_user_took_over: no pilot in the loop
    )


def airspeed_validated_row(v: VehicleState) -> tuple:
    """`airspeed_validated` of a vehicle state.

    Near sea level at take-off and landing speeds IAS, CAS and TAS are taken as equal.
    """
    a = v.airspeed_mps
    return (a, a, a, AIRSPEED_SOURCE_SENSOR_1, True)


def attitude_setpoint_row(c: Command) -> tuple:
    """`vehicle_attitude_setpoint` of a command: pitch setpoint, thrust_body[0] = throttle."""
    return (
        0.0,
        c.pitch_sp_rad,
        0.0,
        pitch_to_quaternion(c.pitch_sp_rad),
        (c.throttle, 0.0, 0.0),
        0.0,  # yaw_sp_move_rate: the heading is held along the runway
    )


def rates_setpoint_row(c: Command) -> tuple:
    """`vehicle_rates_setpoint` of a command: pitch-rate setpoint, thrust_body[0] = throttle."""
    return (0.0, c.pitch_rate_sp_radps, 0.0, (c.throttle, 0.0, 0.0), False)


# Flight Review's topics (their own module), re-exported here with their intervals.
from fw_offboard.logs.px4_flight_review import (  # noqa: E402
    ACTUATOR_MOTORS,
    AIRSPEED,
    FLIGHT_REVIEW_INTERVALS_US,
    HOME,
    SENSOR_COMBINED,
    TECS_STATUS,
    VEHICLE_AIR_DATA,
    VEHICLE_GLOBAL_POSITION,
    VEHICLE_GPS_POSITION,
    VEHICLE_THRUST_SETPOINT,
    actuator_motors_row,
    air_data_row,
    airspeed_row,
    global_position_row,
    gps_position_row,
    sensor_combined_row,
    tecs_status_row,
    thrust_setpoint_row,
)

PX4_LOGGER_INTERVALS_US.update(FLIGHT_REVIEW_INTERVALS_US)
__all__ = [
    "TopicDefinition",
    "ACTUATOR_MOTORS",
    "AIRSPEED",
    "HOME",
    "SENSOR_COMBINED",
    "TECS_STATUS",
    "VEHICLE_AIR_DATA",
    "VEHICLE_GLOBAL_POSITION",
    "VEHICLE_GPS_POSITION",
    "VEHICLE_THRUST_SETPOINT",
    "actuator_motors_row",
    "air_data_row",
    "airspeed_row",
    "global_position_row",
    "gps_position_row",
    "sensor_combined_row",
    "tecs_status_row",
    "thrust_setpoint_row",
]
