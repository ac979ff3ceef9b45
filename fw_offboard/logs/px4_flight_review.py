"""PX4 topics for Flight Review's fixed-wing page, from what the simulation has.

Field names and types are PX4's (``msg/*.msg`` on PX4 main): SensorGps (logged as
vehicle_gps_position), VehicleGlobalPosition, VehicleAirData, Airspeed, SensorCombined,
ActuatorMotors, VehicleThrustSetpoint, TecsStatus; a subset, the leading ``timestamp``
implicit. Never invented: what the project does not know is NaN (GPS accuracies, the
accelerometer, the height-rate setpoint), and topics it cannot fill (battery, ESC, CPU,
actuator_servos, vehicle_torque_setpoint, failsafe_flags, vehicle_local_position_setpoint)
are not written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fw_offboard.logs.topic_definition import TopicDefinition
from fw_offboard.state import Command, VehicleState

_NAN = math.nan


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
