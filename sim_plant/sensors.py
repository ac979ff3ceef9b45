"""The one observation model: what the plant's sensors read, computed from its truth.

``fw-sim``'s telemetry (:mod:`sim_plant.telemetry`: HIGHRES_IMU, GLOBAL_POSITION_INT, ...)
and the HIL bridge's simulator API (:mod:`hil.sensors`: HIL_SENSOR, HIL_GPS,
HIL_STATE_QUATERNION) both read the plant through :class:`ObservationModel` and only pack
its values into message fields. The model (``docs/hil.md``, "Sensor models"):

- Frames: the runway (+x) points along ``heading_rad`` from true north; body axes FRD;
  attitude roll 0, yaw = the heading, pitch = the plant's pitch.
- Accelerometer: specific force, all non-gravitational forces over the mass in body FRD,
  so (0, 0, -g) at rest on the runway with the plant's own g.
- Gyro: (0, q, 0).
- Magnetometer: a constant Earth field in NED (default: WMM at the default home) rotated
  into the body.
- Barometer: ISA static pressure and temperature at home elevation + altitude; the
  pressure altitude is the ISA inverse of the pressure read (so it follows its errors).
- Air data: ``Forces.airspeed_mps`` is already the AIR-RELATIVE speed (the plant's velocity
  minus the wind, :mod:`sim_plant.dynamics`), and the pitot reads it as it is. Its
  differential pressure is rho V^2 / 2 with ``environment.rho_kgpm3``, the density the
  aerodynamics fly in (1.22, the paper's Table I; not the ISA's 1.225), so the pitot
  measures the dynamic pressure the lift and drag act with. The plant's atmosphere has that
  one density at every altitude, and the pitot is calibrated with it: the indicated
  airspeed sqrt(2 dp / rho) equals the true airspeed.
- Position: flat Earth from home and the position along the runway; NED velocity from the
  ground speed along the runway and the climb rate.

Errors (the seam for noise, bias and, later, latency): the model's readings are noise-free
values (:class:`ImuReading`, :class:`GpsReading`); a :class:`SensorErrors` turns a reading
into what the sensor reports, one reading at a time, so each sensor keeps its own rate.
:class:`GaussianErrors` is the seeded white noise and constant bias of :class:`SensorNoise`.

The layer above (``cfg.sensors``: noise and latency on the *estimated* state the law gets,
in the embedded link and fw-sim's estimator streams) is :mod:`sim_plant.state_errors`.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Protocol

from fw_offboard.config import Environment
from fw_offboard.px4 import quaternion_from_pitch
from sim_plant.constants import (
    EARTH_FIELD_NED_GAUSS,
    EARTH_RADIUS_M,
    HOME,
    ISA_EXPONENT,
    ISA_LAPSE_KPM,
    ISA_P0_HPA,
    ISA_T0_K,
    ZERO_CELSIUS_K,
    Home,
)
from sim_plant.dynamics import Forces, PlantState

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class PlantTruth:
    """The plant at one instant: state, forces at that state, and the thrust acting.

    Attributes
    ----------
    time_usec : int
        Sim time since boot (us).
    state : PlantState
        Truth state.
    forces : Forces
        Forces at that state under the applied inputs; ``airspeed_mps`` is air-relative.
    thrust_n : float
        Thrust applied (N).
    """

    time_usec: int
    state: PlantState
    forces: Forces
    thrust_n: float


# --- pure models ------------------------------------------------------------------------


def specific_force_frd(truth: PlantTruth, mass_kg: float) -> Vec3:
    """Accelerometer truth: (aero + thrust + runway) force / m in body FRD (m/s^2).

    Lift and drag act in the stability axes (rotated by alpha); on the runway, or held by a
    support (a normal force in the air), the reaction R is vertical up and rolling friction
    horizontal against the motion.
    """
    f, th = truth.forces, truth.state.pitch_rad
    a = f.alpha_rad
    sa, ca, st, ct = math.sin(a), math.cos(a), math.sin(th), math.cos(th)
    fx = f.lift_n * sa - f.drag_n * ca + truth.thrust_n
    fz = -(f.lift_n * ca + f.drag_n * sa)
    if truth.state.on_ground or f.normal_force_n > 0.0:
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
    """ISA static pressure (hPa) at an altitude MSL: p0 (T / T0)^(g0 M / (R L))."""
    return ISA_P0_HPA * (isa_temperature_k(alt_msl_m) / ISA_T0_K) ** ISA_EXPONENT


def pressure_altitude_m(pressure_hpa: float) -> float:
    """The ISA altitude at which the static pressure is ``pressure_hpa``."""
    return ISA_T0_K / ISA_LAPSE_KPM * (1.0 - (pressure_hpa / ISA_P0_HPA) ** (1.0 / ISA_EXPONENT))


def diff_pressure_hpa(airspeed_mps: float, rho_kgpm3: float) -> float:
    """Pitot differential pressure rho V^2 / 2 (hPa) of an air-relative speed.

    Give it the plant's own density (``environment.rho_kgpm3``), so that the pitot reads
    the dynamic pressure the aerodynamics act with.
    """
    return 0.5 * rho_kgpm3 * airspeed_mps * airspeed_mps / 100.0


def _along(length: float, heading_rad: float) -> tuple[float, float]:
    """North and east of a length along the runway (+ 0.0: no -0.0 east of a north runway)."""
    return length * math.cos(heading_rad), length * math.sin(heading_rad) + 0.0


def ned_position_m(state: PlantState, heading_rad: float) -> Vec3:
    """Position from the runway start in NED (m)."""
    return (*_along(state.x_m, heading_rad), -state.alt_m)


def ned_velocity_mps(truth: PlantTruth, heading_rad: float) -> Vec3:
    """Inertial velocity in NED (m/s) from the plant's ground speed and climb rate."""
    return (*_along(truth.forces.ground_speed_mps, heading_rad), -truth.forces.climb_rate_mps)


def geodetic(ned_m: Vec3, home: Home) -> tuple[float, float, float]:
    """Flat-Earth (lat deg, lon deg, alt MSL m) of a NED offset from home."""
    lat = home.lat_deg + math.degrees(ned_m[0] / EARTH_RADIUS_M)
    coslat = math.cos(math.radians(home.lat_deg))
    lon = home.lon_deg + math.degrees(ned_m[1] / (EARTH_RADIUS_M * coslat))
    return lat, lon, home.alt_amsl_m - ned_m[2]


# --- readings ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ImuReading:
    """What the inertial, magnetic, baro and pitot sensors read at one instant.

    Attributes
    ----------
    time_usec : int
        Sim time of the sample (us).
    accel_frd_mps2, gyro_frd_radps, mag_frd_gauss : tuple of 3 float
        Specific force, body rates and magnetic field in body FRD.
    abs_pressure_hpa : float
        Static pressure.
    diff_pressure_hpa : float
        Pitot differential pressure.
    temperature_degc : float
        Air temperature.
    """

    time_usec: int
    accel_frd_mps2: Vec3
    gyro_frd_radps: Vec3
    mag_frd_gauss: Vec3
    abs_pressure_hpa: float
    diff_pressure_hpa: float
    temperature_degc: float

    @property
    def pressure_alt_m(self) -> float:
        """The ISA altitude of the pressure read (home elevation + altitude, noise-free)."""
        return pressure_altitude_m(self.abs_pressure_hpa)


@dataclass(frozen=True, slots=True)
class GpsReading:
    """Where the GPS puts the vehicle at one instant.

    Attributes
    ----------
    time_usec : int
        Sim time of the sample (us).
    position_ned_m : tuple of 3 float
        Position from home in NED.
    vel_ned_mps : tuple of 3 float
        Inertial velocity in NED.
    home : Home
        The NED origin.
    """

    time_usec: int
    position_ned_m: Vec3
    vel_ned_mps: Vec3
    home: Home

    def geodetic(self) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt MSL m) of the position, flat Earth."""
        return geodetic(self.position_ned_m, self.home)


@dataclass(frozen=True, slots=True)
class SensorReading:
    """Everything the plant shows at one instant, noise-free: the sensors and the air data.

    Attributes
    ----------
    imu : ImuReading
        Inertial, magnetic, baro and pitot sensors.
    gps : GpsReading
        Position and velocity.
    attitude_wxyz : tuple of 4 float
        Body FRD to NED quaternion.
    true_airspeed_mps : float
        Air-relative speed.
    indicated_airspeed_mps : float
        sqrt(2 dp / rho) with the pitot calibrated to the plant's density: the true airspeed.
    air_density_kgpm3 : float
        The plant's air density (``environment.rho_kgpm3``).
    """

    imu: ImuReading
    gps: GpsReading
    attitude_wxyz: tuple[float, float, float, float]
    true_airspeed_mps: float
    indicated_airspeed_mps: float
    air_density_kgpm3: float


@dataclass(frozen=True, slots=True)
class ObservationModel:
    """The plant's sensors: noise-free readings of a :class:`PlantTruth`.

    Attributes
    ----------
    environment : Environment
        The plant's environment; its ``rho_kgpm3`` is the pitot's density.
    mass_kg : float
        The plant's mass (for the specific force).
    home : Home
        The runway start (x = 0).
    heading_rad : float
        Direction of the runway (+x) from true north, clockwise.
    field_ned_gauss : tuple of 3 float
        Earth's magnetic field at home in NED.
    """

    environment: Environment
    mass_kg: float
    home: Home = HOME
    heading_rad: float = 0.0
    field_ned_gauss: Vec3 = EARTH_FIELD_NED_GAUSS

    def imu(self, truth: PlantTruth) -> ImuReading:
        """Accelerometer, gyro, magnetometer, barometer and pitot of ``truth``."""
        s = truth.state
        alt_msl = self.home.alt_amsl_m + s.alt_m
        return ImuReading(
            time_usec=truth.time_usec,
            accel_frd_mps2=specific_force_frd(truth, self.mass_kg),
            gyro_frd_radps=(0.0, s.q_radps, 0.0),
            mag_frd_gauss=ned_to_body(self.field_ned_gauss, s.pitch_rad, self.heading_rad),
            abs_pressure_hpa=isa_pressure_hpa(alt_msl),
            diff_pressure_hpa=diff_pressure_hpa(truth.forces.airspeed_mps, self.rho_kgpm3),
            temperature_degc=isa_temperature_k(alt_msl) - ZERO_CELSIUS_K,
        )

    def gps(self, truth: PlantTruth) -> GpsReading:
        """Position and velocity of ``truth``."""
        return GpsReading(
            truth.time_usec,
            ned_position_m(truth.state, self.heading_rad),
            ned_velocity_mps(truth, self.heading_rad),
            self.home,
        )

    def read(self, truth: PlantTruth) -> SensorReading:
        """All of ``truth``'s readings and air data."""
        v = truth.forces.airspeed_mps
        return SensorReading(
            imu=self.imu(truth),
            gps=self.gps(truth),
            attitude_wxyz=attitude_quaternion(truth.state.pitch_rad, self.heading_rad),
            true_airspeed_mps=v,
            indicated_airspeed_mps=v,  # the pitot's calibration density is the plant's
            air_density_kgpm3=self.rho_kgpm3,
        )

    @property
    def rho_kgpm3(self) -> float:
        """The plant's air density: the aerodynamics' and the pitot's."""
        return self.environment.rho_kgpm3


# --- errors -----------------------------------------------------------------------------


class SensorErrors(Protocol):
    """What turns a noise-free reading into what the sensor reports (noise, bias, delay)."""

    def imu(self, reading: ImuReading) -> ImuReading:
        """The reported IMU, baro and pitot sample of a noise-free one."""
        ...

    def gps(self, reading: GpsReading) -> GpsReading:
        """The reported GPS sample of a noise-free one."""
        ...


@dataclass(frozen=True, slots=True)
class SensorNoise:
    """White Gaussian noise (standard deviations, 0 = off) and constant biases of the sensors.

    Parameters
    ----------
    accel_noise_mps2, gyro_noise_radps, mag_noise_gauss, baro_noise_hpa,
    diff_pressure_noise_hpa, gps_pos_noise_m, gps_vel_noise_mps
        Standard deviations of white Gaussian noise (0 = off).
    accel_bias_x_mps2, accel_bias_z_mps2, gyro_bias_y_radps, baro_bias_hpa
        Constant biases added to the measurements.
    seed
        Seed of the noise generator (runs are repeatable).
    """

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


class GaussianErrors:
    """:class:`SensorErrors` of a :class:`SensorNoise`: one seeded generator for all sensors.

    Each reading draws its noise in a fixed order (accel x y z, gyro x y z, mag x y z, baro,
    pitot; GPS position n e d, velocity n e d), and only for a sigma above 0, so a run is
    repeatable for a seed and a set of sigmas.

    Parameters
    ----------
    noise : SensorNoise
        Sigmas, biases and the seed.
    """

    def __init__(self, noise: SensorNoise) -> None:
        self.noise = noise
        self._rng = random.Random(noise.seed)

    def _n(self, sigma: float) -> float:
        return self._rng.gauss(0.0, sigma) if sigma > 0.0 else 0.0

    def _add(self, v: Vec3, sigma: float) -> Vec3:
        x = v[0] + self._n(sigma)
        y = v[1] + self._n(sigma)
        return (x, y, v[2] + self._n(sigma))

    def imu(self, reading: ImuReading) -> ImuReading:
        """Noise and bias on the accelerometer, gyro, magnetometer, baro and pitot."""
        c, r = self.noise, reading
        a, g = r.accel_frd_mps2, r.gyro_frd_radps
        biased = (a[0] + c.accel_bias_x_mps2, a[1], a[2] + c.accel_bias_z_mps2)
        accel = self._add(biased, c.accel_noise_mps2)
        gyro = self._add((g[0], g[1] + c.gyro_bias_y_radps, g[2]), c.gyro_noise_radps)
        mag = self._add(r.mag_frd_gauss, c.mag_noise_gauss)
        p = r.abs_pressure_hpa + c.baro_bias_hpa + self._n(c.baro_noise_hpa)
        dp = r.diff_pressure_hpa + self._n(c.diff_pressure_noise_hpa)
        return ImuReading(r.time_usec, accel, gyro, mag, p, dp, r.temperature_degc)

    def gps(self, reading: GpsReading) -> GpsReading:
        """Noise on the GPS position (in NED, before the geodetic conversion) and velocity."""
        c, r = self.noise, reading
        pos = self._add(r.position_ned_m, c.gps_pos_noise_m)
        return GpsReading(r.time_usec, pos, self._add(r.vel_ned_mps, c.gps_vel_noise_mps), r.home)
