"""Sensor models for PX4's simulator API, computed from the plant's truth state.

Pure functions of a :class:`PlantTruth` (state, forces and the applied thrust at one
instant) and a :class:`SensorConfig`; :class:`SensorModel` adds optional, seeded noise
and bias on top. The models (``docs/hil.md``, "Sensor models"):

- Attitude: roll 0, pitch = plant pitch, yaw = the runway heading; body axes FRD.
- Accelerometer: specific force (all non-gravitational forces / m) in body FRD, so about
  (0, 0, -g) at rest on the runway.
- Gyro: (0, q, 0) rad/s.
- Magnetometer: a constant Earth field given in NED gauss at the home location (default:
  PX4's SITL home in Zurich, WMM values), rotated into the body.
- Barometer: ISA (1013.25 hPa, 15 C, -6.5 K/km at sea level) at home elevation + altitude;
  pressure altitude is the ISA inverse of the pressure; temperature the ISA temperature.
- Differential pressure: rho V^2 / 2 in hPa with the plant's own air density, so that
  the pitot measures the dynamic pressure the aerodynamics act with.
- GPS: flat-Earth lat/lon from the position along the runway heading, alt MSL in mm, NED
  velocity in cm/s, 3D fix.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from fw_offboard.config import Environment
from fw_offboard.px4 import quaternion_from_pitch
from sim_plant.dynamics import Forces, PlantState

#: HIL_SENSOR ``fields_updated`` groups; PX4 takes a group only when all its bits are set.
ACCEL_BITS = 0b111  # 7
GYRO_BITS = 0b111000  # 56
MAG_BITS = 0b111000000  # 448
BARO_BITS = 512 | 2048 | 4096  # abs pressure, pressure alt, temperature: 6656
DIFF_PRESSURE_BITS = 1024
ALL_SENSOR_BITS = ACCEL_BITS | GYRO_BITS | MAG_BITS | BARO_BITS | DIFF_PRESSURE_BITS

# ISA sea-level constants
ISA_P0_HPA = 1013.25
ISA_T0_K = 288.15
ISA_LAPSE_KPM = 0.0065
_ISA_EXPONENT = 9.80665 * 0.0289644 / (8.3144598 * ISA_LAPSE_KPM)  # g M / (R L), ~5.2559
EARTH_RADIUS_M = 6_371_000.0
GPS_FIX_3D = 3


@dataclass(frozen=True, slots=True)
class SensorConfig:
    """Where the runway is, the Earth field there, sensor rates, and optional noise.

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
    accel_noise_mps2, gyro_noise_radps, mag_noise_gauss, baro_noise_hpa,
    diff_pressure_noise_hpa, gps_pos_noise_m, gps_vel_noise_mps
        Standard deviations of white Gaussian noise (0 = off).
    accel_bias_x_mps2, accel_bias_z_mps2, gyro_bias_y_radps, baro_bias_hpa
        Constant biases added to the measurements.
    seed
        Seed of the noise generator (runs are repeatable).
    """

    home_lat_deg: float = 47.397742
    home_lon_deg: float = 8.545594
    home_alt_m: float = 488.0
    runway_heading_deg: float = 0.0
    mag_north_gauss: float = 0.2148
    mag_east_gauss: float = 0.0098
    mag_down_gauss: float = 0.4292
    gps_rate_hz: float = 10.0
    gps_eph_m: float = 0.3
    gps_epv_m: float = 0.4
    gps_satellites: int = 10
    accel_noise_mps2: float = 0.0
    gyro_noise_radps: float = 0.0
    mag_noise_gauss: float = 0.0
    baro_noise_hpa: float = 0.0
    diff_pressure_noise_hpa: float = 0.0
    gps_pos_noise_m: float = 0.0
    gps_vel_noise_mps: float = 0.0
    accel_bias_x_mps2: float = 0.0
    accel_bias_z_mps2: float = 0.0
    gyro_bias_y_radps: float = 0.0
    baro_bias_hpa: float = 0.0
    seed: int = 0


@dataclass(frozen=True, slots=True)
class PlantTruth:
    """The plant at one instant: state, forces at that state, and the thrust acting."""

    time_usec: int
    state: PlantState
    forces: Forces
    thrust_n: float


Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class HilSensorSample:
    """One HIL_SENSOR message in SI-ish units (as MAVLink wants them: hPa, gauss)."""

    time_usec: int
    accel_frd_mps2: Vec3
    gyro_frd_radps: Vec3
    mag_frd_gauss: Vec3
    abs_pressure_hpa: float
    diff_pressure_hpa: float
    pressure_alt_m: float
    temperature_degc: float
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
            "xacc": _clamp_int(a[0] / 9.80665 * 1000.0, -32767, 32767),  # mG
            "yacc": _clamp_int(a[1] / 9.80665 * 1000.0, -32767, 32767),
            "zacc": _clamp_int(a[2] / 9.80665 * 1000.0, -32767, 32767),
        }


def _clamp_int(value: float, lo: int, hi: int) -> int:
    return int(min(max(round(value), lo), hi))


# --- pure models ------------------------------------------------------------------------


def specific_force_frd(truth: PlantTruth, mass_kg: float) -> Vec3:
    """Accelerometer truth: (aero + thrust + runway) force / m in body FRD (m/s^2).

    Lift and drag act in the stability axes (rotated by alpha); on the runway the
    reaction R is vertical up and rolling friction horizontal against the motion.
    """
    f, th = truth.forces, truth.state.pitch_rad
    a = f.alpha_rad
    sa, ca, st, ct = math.sin(a), math.cos(a), math.sin(th), math.cos(th)
    fx = f.lift_n * sa - f.drag_n * ca + truth.thrust_n
    fz = -(f.lift_n * ca + f.drag_n * sa)
    if truth.state.on_ground or f.normal_force_n > 0.0:  # runway, or a holding support
        R, fric = f.normal_force_n, f.friction_n
        fx += R * st - fric * ct  # up = (sin th, 0, -cos th); forward = (cos th, 0, sin th)
        fz += -R * ct - fric * st
    return (fx / mass_kg, 0.0, fz / mass_kg)


#: Body FRD to NED, Hamilton (w, x, y, z): yaw = heading, then pitch; roll 0.
attitude_quaternion = quaternion_from_pitch


def ned_to_body(v_ned: Vec3, pitch_rad: float, heading_rad: float) -> Vec3:
    """Rotate a NED vector into body FRD (roll 0): R^T = Ry(theta)^T Rz(psi)^T."""
    n, e, d = v_ned
    cp, sp = math.cos(heading_rad), math.sin(heading_rad)
    x1, y1 = cp * n + sp * e, -sp * n + cp * e  # heading frame
    ct, st = math.cos(pitch_rad), math.sin(pitch_rad)
    return (ct * x1 - st * d, y1, st * x1 + ct * d)


def isa_temperature_k(alt_msl_m: float) -> float:
    """ISA temperature (troposphere) at a geometric altitude MSL."""
    return ISA_T0_K - ISA_LAPSE_KPM * alt_msl_m


def isa_pressure_hpa(alt_msl_m: float) -> float:
    """ISA static pressure (hPa) at an altitude MSL: p0 (T / T0)^(g M / (R L))."""
    return ISA_P0_HPA * (isa_temperature_k(alt_msl_m) / ISA_T0_K) ** _ISA_EXPONENT


def pressure_altitude_m(pressure_hpa: float) -> float:
    """The ISA altitude at which the static pressure is ``pressure_hpa``."""
    return ISA_T0_K / ISA_LAPSE_KPM * (1.0 - (pressure_hpa / ISA_P0_HPA) ** (1.0 / _ISA_EXPONENT))


def diff_pressure_hpa(airspeed_mps: float, rho_kgpm3: float) -> float:
    """Pitot differential pressure rho V^2 / 2, in hPa."""
    return 0.5 * rho_kgpm3 * airspeed_mps * airspeed_mps / 100.0


def ned_position_m(state: PlantState, heading_rad: float) -> Vec3:
    """Position from the runway start in NED (m)."""
    return (state.x_m * math.cos(heading_rad), state.x_m * math.sin(heading_rad), -state.alt_m)


def ned_velocity_mps(truth: PlantTruth, heading_rad: float) -> Vec3:
    """Inertial velocity in NED (m/s) from the plant's ground speed and climb rate."""
    v = truth.forces.ground_speed_mps
    return (v * math.cos(heading_rad), v * math.sin(heading_rad), -truth.forces.climb_rate_mps)


def geodetic(ned_m: Vec3, cfg: SensorConfig) -> tuple[float, float, float]:
    """Flat-Earth (lat deg, lon deg, alt MSL m) of a NED offset from home."""
    lat = cfg.home_lat_deg + math.degrees(ned_m[0] / EARTH_RADIUS_M)
    coslat = math.cos(math.radians(cfg.home_lat_deg))
    lon = cfg.home_lon_deg + math.degrees(ned_m[1] / (EARTH_RADIUS_M * coslat))
    return lat, lon, cfg.home_alt_m - ned_m[2]


# --- the model with noise ---------------------------------------------------------------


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
        self._rng = random.Random(cfg.seed)

    def _n(self, sigma: float) -> float:
        return self._rng.gauss(0.0, sigma) if sigma > 0.0 else 0.0

    def hil_sensor(self, truth: PlantTruth) -> HilSensorSample:
        """The HIL_SENSOR of ``truth``, all groups updated, id 0."""
        c, s = self.cfg, truth.state
        fx, fy, fz = specific_force_frd(truth, self.mass_kg)
        na = c.accel_noise_mps2
        accel = (fx + c.accel_bias_x_mps2 + self._n(na), fy + self._n(na))
        accel = (*accel, fz + c.accel_bias_z_mps2 + self._n(na))
        ng = c.gyro_noise_radps
        gyro = (self._n(ng), s.q_radps + c.gyro_bias_y_radps + self._n(ng), self._n(ng))
        mb = ned_to_body(
            (c.mag_north_gauss, c.mag_east_gauss, c.mag_down_gauss), s.pitch_rad, self.heading_rad
        )
        nm = c.mag_noise_gauss
        mag = (mb[0] + self._n(nm), mb[1] + self._n(nm), mb[2] + self._n(nm))
        alt_msl = c.home_alt_m + s.alt_m
        p = isa_pressure_hpa(alt_msl) + c.baro_bias_hpa + self._n(c.baro_noise_hpa)
        dp = diff_pressure_hpa(truth.forces.airspeed_mps, self.env.rho_kgpm3)
        dp += self._n(c.diff_pressure_noise_hpa)
        return HilSensorSample(
            time_usec=truth.time_usec,
            accel_frd_mps2=accel,
            gyro_frd_radps=gyro,
            mag_frd_gauss=mag,
            abs_pressure_hpa=p,
            diff_pressure_hpa=dp,
            pressure_alt_m=pressure_altitude_m(p),
            temperature_degc=isa_temperature_k(alt_msl) - 273.15,
        )

    def hil_gps(self, truth: PlantTruth) -> GpsSample:
        """The HIL_GPS of ``truth`` (3D fix)."""
        c = self.cfg
        npos, nvel = c.gps_pos_noise_m, c.gps_vel_noise_mps
        n, e, d = ned_position_m(truth.state, self.heading_rad)
        lat, lon, alt = geodetic((n + self._n(npos), e + self._n(npos), d + self._n(npos)), c)
        vn, ve, vd = ned_velocity_mps(truth, self.heading_rad)
        vel = (vn + self._n(nvel), ve + self._n(nvel), vd + self._n(nvel))
        return GpsSample(
            truth.time_usec, lat, lon, alt, vel, c.gps_eph_m, c.gps_epv_m, c.gps_satellites
        )

    def hil_state_quaternion(self, truth: PlantTruth) -> StateQuaternionSample:
        """Ground truth of ``truth`` (no noise)."""
        s = truth.state
        lat, lon, alt = geodetic(ned_position_m(s, self.heading_rad), self.cfg)
        return StateQuaternionSample(
            time_usec=truth.time_usec,
            quaternion_wxyz=attitude_quaternion(s.pitch_rad, self.heading_rad),
            rates_frd_radps=(0.0, s.q_radps, 0.0),
            lat_deg=lat,
            lon_deg=lon,
            alt_msl_m=alt,
            vel_ned_mps=ned_velocity_mps(truth, self.heading_rad),
            airspeed_mps=truth.forces.airspeed_mps,
            accel_frd_mps2=specific_force_frd(truth, self.mass_kg),
        )
