"""PX4's simulator API messages (HIL_SENSOR, HIL_GPS, HIL_STATE_QUATERNION) of the plant.

The sensor physics is :mod:`sim_plant.sensors`, the one observation model that ``fw-sim``'s
telemetry uses too (``docs/hil.md``, "Sensor models"); this module packs its readings into
the messages' fields and units. :class:`SensorConfig` says where the runway is, the Earth
field there, the GPS rate and accuracies, and the optional seeded noise and bias
(:class:`~sim_plant.sensors.SensorNoise`, applied by :class:`~sim_plant.sensors.GaussianErrors`
to the readings); :class:`SensorModel` builds the samples the bridge sends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fw_offboard.config import Environment
from sim_plant.constants import EARTH_FIELD_NED_GAUSS, HOME, STANDARD_GRAVITY_MPS2, Home
from sim_plant.sensors import (
    GaussianErrors,
    ImuReading,
    ObservationModel,
    PlantTruth,
    SensorErrors,
    SensorNoise,
    Vec3,
    attitude_quaternion,
    isa_pressure_hpa,
    pressure_altitude_m,
    specific_force_frd,
)

__all__ = [
    "ALL_SENSOR_BITS",
    "GpsSample",
    "HilSensorSample",
    "PlantTruth",
    "SensorConfig",
    "SensorModel",
    "StateQuaternionSample",
    "attitude_quaternion",
    "isa_pressure_hpa",
    "pressure_altitude_m",
    "specific_force_frd",
]

#: HIL_SENSOR ``fields_updated`` groups; PX4 takes a group only when all its bits are set.
ACCEL_BITS = 0b111  # 7
GYRO_BITS = 0b111000  # 56
MAG_BITS = 0b111000000  # 448
BARO_BITS = 512 | 2048 | 4096  # abs pressure, pressure alt, temperature: 6656
DIFF_PRESSURE_BITS = 1024
ALL_SENSOR_BITS = ACCEL_BITS | GYRO_BITS | MAG_BITS | BARO_BITS | DIFF_PRESSURE_BITS

#: HIL_GPS fix type: 3D.
GPS_FIX_3D = 3


@dataclass(frozen=True, slots=True)
class SensorConfig(SensorNoise):
    """Where the runway is, the Earth field there, the GPS, and optional noise and bias.

    The noise fields come first (inherited), so give every field by name.

    Parameters
    ----------
    home_lat_deg, home_lon_deg, home_alt_m
        The runway start (x = 0); defaults are PX4 SITL's default home (PX4_HOME_LAT/LON/ALT).
    runway_heading_deg
        Direction of the runway (+x) from true north, clockwise.
    mag_north_gauss, mag_east_gauss, mag_down_gauss
        Earth field in NED at home (default: WMM at Zurich, 0.48 G, incl. 63.4 deg, decl.
        2.6 deg E). PX4 checks the field against its own WMM table: change it with the home.
    gps_rate_hz
        HIL_GPS rate (sim time).
    gps_eph_m, gps_epv_m, gps_satellites
        Reported accuracies and satellite count.
    accel_noise_mps2, ..., baro_bias_hpa, seed
        Noise sigmas, biases and the seed: the fields of
        :class:`~sim_plant.sensors.SensorNoise` (all off by default).
    """

    home_lat_deg: float = HOME.lat_deg
    home_lon_deg: float = HOME.lon_deg
    home_alt_m: float = HOME.alt_amsl_m
    runway_heading_deg: float = 0.0
    mag_north_gauss: float = EARTH_FIELD_NED_GAUSS[0]
    mag_east_gauss: float = EARTH_FIELD_NED_GAUSS[1]
    mag_down_gauss: float = EARTH_FIELD_NED_GAUSS[2]
    gps_rate_hz: float = 10.0
    gps_eph_m: float = 0.3
    gps_epv_m: float = 0.4
    gps_satellites: int = 10


@dataclass(frozen=True, slots=True)
class HilSensorSample(ImuReading):
    """One HIL_SENSOR message: a reading in MAVLink's units (hPa, gauss) and its flags."""

    fields_updated: int = ALL_SENSOR_BITS
    sensor_id: int = 0

    def mavlink_fields(self) -> dict[str, float | int]:
        """Keyword arguments for ``MavCodec.encode("HIL_SENSOR", ...)``."""
        a, g, m = self.accel_frd_mps2, self.gyro_frd_radps, self.mag_frd_gauss
        return {
            "time_usec": self.time_usec,
            "xacc": a[0],
            "yacc": a[1],
            "zacc": a[2],
            "xgyro": g[0],
            "ygyro": g[1],
            "zgyro": g[2],
            "xmag": m[0],
            "ymag": m[1],
            "zmag": m[2],
            "abs_pressure": self.abs_pressure_hpa,
            "diff_pressure": self.diff_pressure_hpa,
            "pressure_alt": self.pressure_alt_m,
            "temperature": self.temperature_degc,
            "fields_updated": self.fields_updated,
            "id": self.sensor_id,
        }


@dataclass(frozen=True, slots=True)
class GpsSample:
    """One HIL_GPS message."""

    time_usec: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: Vec3
    eph_m: float
    epv_m: float
    satellites: int
    fix_type: int = GPS_FIX_3D

    @property
    def ground_speed_mps(self) -> float:
        return math.hypot(self.vel_ned_mps[0], self.vel_ned_mps[1])

    @property
    def cog_deg(self) -> float | None:
        """Course over ground, or None when not moving (sent as 65535, unknown)."""
        if self.ground_speed_mps < 0.1:
            return None
        return math.degrees(math.atan2(self.vel_ned_mps[1], self.vel_ned_mps[0])) % 360.0

    def mavlink_fields(self) -> dict[str, float | int]:
        """Keyword arguments for ``MavCodec.encode("HIL_GPS", ...)`` (degE7, mm, cm, cm/s)."""
        vn, ve, vd = self.vel_ned_mps
        cog = self.cog_deg
        return {
            "time_usec": self.time_usec,
            "fix_type": self.fix_type,
            "lat": round(self.lat_deg * 1e7),
            "lon": round(self.lon_deg * 1e7),
            "alt": round(self.alt_msl_m * 1000.0),
            "eph": _clamp_int(self.eph_m * 100.0, 0, 65534),
            "epv": _clamp_int(self.epv_m * 100.0, 0, 65534),
            "vel": _clamp_int(self.ground_speed_mps * 100.0, 0, 65534),
            "vn": _clamp_int(vn * 100.0, -32767, 32767),
            "ve": _clamp_int(ve * 100.0, -32767, 32767),
            "vd": _clamp_int(vd * 100.0, -32767, 32767),
            "cog": 65535 if cog is None else _clamp_int(cog * 100.0, 0, 35999),
            "satellites_visible": self.satellites,
            "id": 0,
            "yaw": 0,  # 0 = no GPS yaw
        }


@dataclass(frozen=True, slots=True)
class StateQuaternionSample:
    """One HIL_STATE_QUATERNION message (ground truth; PX4 logs it as *_groundtruth)."""

    time_usec: int
    quaternion_wxyz: tuple[float, float, float, float]
    rates_frd_radps: Vec3
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned_mps: Vec3
    airspeed_mps: float
    accel_frd_mps2: Vec3

    def mavlink_fields(self) -> dict[str, object]:
        """Keyword arguments for ``MavCodec.encode("HIL_STATE_QUATERNION", ...)``."""
        r, v, a = self.rates_frd_radps, self.vel_ned_mps, self.accel_frd_mps2
        cas = _clamp_int(self.airspeed_mps * 100.0, 0, 65535)
        return {
            "time_usec": self.time_usec,
            "attitude_quaternion": list(self.quaternion_wxyz),
            "rollspeed": r[0],
            "pitchspeed": r[1],
            "yawspeed": r[2],
            "lat": round(self.lat_deg * 1e7),
            "lon": round(self.lon_deg * 1e7),
            "alt": round(self.alt_msl_m * 1000.0),
            "vx": _clamp_int(v[0] * 100.0, -32767, 32767),
            "vy": _clamp_int(v[1] * 100.0, -32767, 32767),
            "vz": _clamp_int(v[2] * 100.0, -32767, 32767),
            "ind_airspeed": cas,
            "true_airspeed": cas,
            "xacc": _clamp_int(a[0] / STANDARD_GRAVITY_MPS2 * 1000.0, -32767, 32767),  # mG
            "yacc": _clamp_int(a[1] / STANDARD_GRAVITY_MPS2 * 1000.0, -32767, 32767),
            "zacc": _clamp_int(a[2] / STANDARD_GRAVITY_MPS2 * 1000.0, -32767, 32767),
        }


def _clamp_int(value: float, lo: int, hi: int) -> int:
    return int(min(max(round(value), lo), hi))


class SensorModel:
    """Build HIL_SENSOR, HIL_GPS and HIL_STATE_QUATERNION samples from plant truth.

    Parameters
    ----------
    cfg
        Home, Earth field, rates, noise and bias.
    env
        The plant's environment (air density for the pitot).
    mass_kg
        The plant's mass (for the specific force).
    """

    def __init__(self, cfg: SensorConfig, env: Environment, mass_kg: float) -> None:
        self.cfg = cfg
        self.env = env
        self.mass_kg = mass_kg
        self.heading_rad = math.radians(cfg.runway_heading_deg)
        self.observe = ObservationModel(
            env,
            mass_kg,
            Home(cfg.home_lat_deg, cfg.home_lon_deg, cfg.home_alt_m),
            self.heading_rad,
            (cfg.mag_north_gauss, cfg.mag_east_gauss, cfg.mag_down_gauss),
        )
        self.errors: SensorErrors = GaussianErrors(cfg)  # the seam for noise and bias

    def hil_sensor(self, truth: PlantTruth) -> HilSensorSample:
        """The HIL_SENSOR of ``truth``, all groups updated, id 0."""
        r = self.errors.imu(self.observe.imu(truth))
        return HilSensorSample(
            r.time_usec,
            r.accel_frd_mps2,
            r.gyro_frd_radps,
            r.mag_frd_gauss,
            r.abs_pressure_hpa,
            r.diff_pressure_hpa,
            r.temperature_degc,
        )

    def hil_gps(self, truth: PlantTruth) -> GpsSample:
        """The HIL_GPS of ``truth`` (3D fix)."""
        c = self.cfg
        r = self.errors.gps(self.observe.gps(truth))
        lat, lon, alt = r.geodetic()
        return GpsSample(
            r.time_usec, lat, lon, alt, r.vel_ned_mps, c.gps_eph_m, c.gps_epv_m, c.gps_satellites
        )

    def hil_state_quaternion(self, truth: PlantTruth) -> StateQuaternionSample:
        """Ground truth of ``truth`` (no noise)."""
        r = self.observe.read(truth)
        lat, lon, alt = r.gps.geodetic()
        return StateQuaternionSample(
            time_usec=truth.time_usec,
            quaternion_wxyz=r.attitude_wxyz,
            rates_frd_radps=r.imu.gyro_frd_radps,
            lat_deg=lat,
            lon_deg=lon,
            alt_msl_m=alt,
            vel_ned_mps=r.gps.vel_ned_mps,
            airspeed_mps=r.true_airspeed_mps,  # = the indicated one (sim_plant.sensors)
            accel_frd_mps2=r.imu.accel_frd_mps2,
        )
