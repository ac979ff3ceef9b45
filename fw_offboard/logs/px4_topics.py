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
from dataclasses import dataclass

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


@dataclass(frozen=True, slots=True)
class TopicDefinition:
    """A topic's name and its ``(type, name)`` fields, without the timestamp."""

    name: str
    fields: tuple[tuple[str, str], ...]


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


# --- the topics of Flight Review's fixed-wing page ------------------------------------------


@dataclass(frozen=True, slots=True)
class GeoReference:
    """Where the runway starts (fw-sim's home, PX4 SITL's default: ``sim_plant.constants``).

    The logs place the flat-Earth position along the runway (north) from here, as fw-sim's
    simulated GPS does, so Flight Review draws the map and the GPS altitude.
    """

    lat_deg: float = 47.397742
    lon_deg: float = 8.545594
    alt_amsl_m: float = 488.0


HOME = GeoReference()
EARTH_RADIUS_M = 6_371_000.0
# ISA troposphere (as fw-sim's barometer): sea-level temperature, lapse rate, pressure.
_ISA_T0_K, _ISA_LAPSE_KPM, _ISA_P0_PA, _ISA_EXPONENT = 288.15, 0.0065, 101_325.0, 5.25588
_ZERO_CELSIUS_K = 273.15
#: sensor_gps fix type of a 3-D fix. No receiver is simulated: the accuracies are not known
#: (NaN) and no satellite is used (0).
GPS_FIX_3D = 3
GPS_EPH_M = GPS_EPV_M = _NAN
GPS_SATELLITES = 0

#: PX4 msg/SensorGps.msg (logged as vehicle_gps_position; ``ver_data_format`` info 2).
VEHICLE_GPS_POSITION = TopicDefinition(
    "vehicle_gps_position",
    (
        ("uint64_t", "timestamp_sample"),
        ("uint32_t", "device_id"),
        ("double", "latitude_deg"),
        ("double", "longitude_deg"),
        ("double", "altitude_msl_m"),
        ("double", "altitude_ellipsoid_m"),
        ("uint8_t", "fix_type"),
        ("float", "eph"),
        ("float", "epv"),
        ("float", "vel_m_s"),
        ("float", "vel_n_m_s"),
        ("float", "vel_e_m_s"),
        ("float", "vel_d_m_s"),
        ("float", "cog_rad"),
        ("bool", "vel_ned_valid"),
        ("uint8_t", "satellites_used"),
    ),
)

#: PX4 msg/VehicleGlobalPosition.msg (current: no velocities; Flight Review's old
#: ``vel_n``/``vel_e`` are gone from PX4 and are not written).
VEHICLE_GLOBAL_POSITION = TopicDefinition(
    "vehicle_global_position",
    (
        ("uint64_t", "timestamp_sample"),
        ("double", "lat"),
        ("double", "lon"),
        ("float", "alt"),
        ("bool", "lat_lon_valid"),
        ("bool", "alt_valid"),
        ("float", "eph"),
        ("float", "epv"),
    ),
)

#: PX4 msg/VehicleAirData.msg (PX4's own spelling ``baro_temp_celcius``).
VEHICLE_AIR_DATA = TopicDefinition(
    "vehicle_air_data",
    (
        ("uint64_t", "timestamp_sample"),
        ("float", "baro_alt_meter"),
        ("float", "baro_temp_celcius"),
        ("float", "baro_pressure_pa"),
        ("float", "rho"),
    ),
)

#: PX4 msg/Airspeed.msg: the raw sensor.
AIRSPEED = TopicDefinition(
    "airspeed",
    (
        ("uint64_t", "timestamp_sample"),
        ("float", "indicated_airspeed_m_s"),
        ("float", "true_airspeed_m_s"),
        ("float", "air_temperature_celsius"),
        ("float", "confidence"),
    ),
)

#: PX4 msg/SensorCombined.msg. Only the gyro is known (the state has no accelerations):
#: ``accelerometer_m_s2`` is NaN, as PX4 marks a missing value.
SENSOR_COMBINED = TopicDefinition(
    "sensor_combined",
    (
        ("float[3]", "gyro_rad"),
        ("uint32_t", "gyro_integral_dt"),
        ("int32_t", "accelerometer_timestamp_relative"),
        ("float[3]", "accelerometer_m_s2"),
        ("uint32_t", "accelerometer_integral_dt"),
        ("uint8_t", "accelerometer_clipping"),
        ("uint8_t", "gyro_clipping"),
        ("uint8_t", "accel_calibration_count"),
        ("uint8_t", "gyro_calibration_count"),
    ),
)

#: PX4 msg/ActuatorMotors.msg: control[0] the normalised throttle, the other motors NaN.
ACTUATOR_MOTORS = TopicDefinition(
    "actuator_motors",
    (
        ("uint64_t", "timestamp_sample"),
        ("uint16_t", "reversible_flags"),
        ("float[12]", "control"),
    ),
)

#: PX4 msg/VehicleThrustSetpoint.msg: body-x thrust = throttle.
VEHICLE_THRUST_SETPOINT = TopicDefinition(
    "vehicle_thrust_setpoint",
    (
        ("uint64_t", "timestamp_sample"),
        ("float[3]", "xyz"),
    ),
)

#: PX4 msg/TecsStatus.msg, the parts the unified law has: the height rate and the law's
#: speed demand (``true_airspeed_sp`` = u_d); no height-rate setpoint is logged by the law,
#: so ``height_rate_setpoint`` is NaN.
TECS_STATUS = TopicDefinition(
    "tecs_status",
    (
        ("float", "height_rate_setpoint"),
        ("float", "height_rate"),
        ("float", "true_airspeed_sp"),
        ("float", "true_airspeed_filtered"),
    ),
)

#: The topics written from the vehicle state (after `PX4_TOPICS`'s), then from the command.
FLIGHT_REVIEW_STATE_TOPICS: tuple[TopicDefinition, ...] = (
    VEHICLE_GPS_POSITION,
    VEHICLE_GLOBAL_POSITION,
    VEHICLE_AIR_DATA,
    AIRSPEED,
    SENSOR_COMBINED,
)
FLIGHT_REVIEW_COMMAND_TOPICS: tuple[TopicDefinition, ...] = (
    ACTUATOR_MOTORS,
    VEHICLE_THRUST_SETPOINT,
)

#: Intervals of these topics (us). vehicle_angular_velocity and sensor_combined go at every
#: step (the FFT/PSD plots need >= 100 Hz: fw-sim's 5 ms steps give 200 Hz; the embedded
#: run's 20 ms control step gives 50 Hz, all it has).
FLIGHT_REVIEW_INTERVALS_US: dict[str, int] = {
    "vehicle_gps_position": 100_000,
    "vehicle_global_position": 100_000,
    "vehicle_air_data": 50_000,
    "airspeed": 50_000,
    "sensor_combined": 0,
    "actuator_motors": 20_000,
    "vehicle_thrust_setpoint": 20_000,
    "tecs_status": 50_000,
}
PX4_LOGGER_INTERVALS_US.update(FLIGHT_REVIEW_INTERVALS_US)


def geodetic(x_north_m: float, alt_m: float, home: GeoReference = HOME) -> tuple[float, ...]:
    """Flat-Earth (lat deg, lon deg, alt MSL m) of a point `x_north_m` north of `home`."""
    return (
        home.lat_deg + math.degrees(x_north_m / EARTH_RADIUS_M),
        home.lon_deg,
        home.alt_amsl_m + alt_m,
    )


def isa_air(alt_msl_m: float) -> tuple[float, float]:
    """ISA (temperature degC, static pressure Pa) at an altitude MSL."""
    t_k = _ISA_T0_K - _ISA_LAPSE_KPM * alt_msl_m
    return t_k - _ZERO_CELSIUS_K, _ISA_P0_PA * (t_k / _ISA_T0_K) ** _ISA_EXPONENT


def gps_position_row(v: VehicleState) -> tuple:
    """`vehicle_gps_position` (SensorGps) of a vehicle state: its position from HOME."""
    lat, lon, alt = geodetic(v.x_m, v.alt_m)
    gs, vd = v.ground_speed_mps, -v.climb_rate_mps
    return (
        v.timestamp_us,
        0,
        lat,
        lon,
        alt,
        alt,  # ellipsoid: the geoid is not modelled
        GPS_FIX_3D,
        GPS_EPH_M,
        GPS_EPV_M,
        math.hypot(gs, vd),
        gs,
        0.0,
        vd,
        0.0,
        True,
        GPS_SATELLITES,
    )


def global_position_row(v: VehicleState) -> tuple:
    """`vehicle_global_position` of a vehicle state."""
    lat, lon, alt = geodetic(v.x_m, v.alt_m)
    return (v.timestamp_us, lat, lon, alt, True, True, GPS_EPH_M, GPS_EPV_M)


def air_data_row(v: VehicleState, rho_kgpm3: float) -> tuple:
    """`vehicle_air_data`: ISA temperature and pressure at the altitude, the run's rho."""
    alt = HOME.alt_amsl_m + v.alt_m
    temp_c, p_pa = isa_air(alt)
    return (v.timestamp_us, alt, temp_c, p_pa, rho_kgpm3)


def airspeed_row(v: VehicleState) -> tuple:
    """`airspeed` (raw sensor) of a vehicle state, with the ISA temperature."""
    temp_c, _ = isa_air(HOME.alt_amsl_m + v.alt_m)
    return (v.timestamp_us, v.airspeed_mps, v.airspeed_mps, temp_c, 1.0)


def sensor_combined_row(v: VehicleState) -> tuple:
    """`sensor_combined`: the pitch rate as the gyro; accelerations unknown (NaN)."""
    return (
        (0.0, v.q_radps, 0.0),
        0,
        0,
        (_NAN, _NAN, _NAN),
        0,
        0,
        0,
        0,
        0,
    )


def actuator_motors_row(c: Command) -> tuple:
    """`actuator_motors` of a command: motor 0 at the throttle, no other motor (NaN)."""
    return (c.timestamp_us, 0, (c.throttle, *([_NAN] * 11)))


def thrust_setpoint_row(c: Command) -> tuple:
    """`vehicle_thrust_setpoint` of a command (normalised body-x thrust)."""
    return (c.timestamp_us, (c.throttle, 0.0, 0.0))


def tecs_status_row(v: VehicleState, u_d_mps: float) -> tuple:
    """`tecs_status`: the measured height rate and airspeed, the law's speed demand."""
    return (_NAN, v.climb_rate_mps, u_d_mps, v.airspeed_mps)
