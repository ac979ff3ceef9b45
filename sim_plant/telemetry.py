"""Telemetry of the plant as PX4 sends it: message field values (pure), stream rates, land detector.

The builders take a :class:`TelemetryInput` (the plant truth plus the shell's status) and
return the field values of one MAVLink message, ready for ``MavCodec.encode``. Geometry: the
runway points north (heading 0), so x along the runway is NED north, ``z = -alt``, and the
global position is the home position moved north by x. Timestamps are sim time since boot.
The sensor physics (specific force, ISA baro, pitot, magnetometer, geodetic position) is
:mod:`sim_plant.sensors`, the observation model the HIL bridge uses too; the builders here
only pack its readings.

:class:`StreamRates` holds PX4's ONBOARD-mode default rates (``mavlink_main.cpp
configure_streams_to_default``) and the changes made by SET_MESSAGE_INTERVAL, and says which
streams are due at a sim time. :class:`LandDetector` is PX4's ``FixedwingLandDetector``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from fw_offboard.config import Environment
from fw_offboard.px4 import quaternion_from_pitch
from sim_plant.attitude_loop import AttitudeTarget
from sim_plant.constants import HOME, Home
from sim_plant.dynamics import Forces, PlantState
from sim_plant.sensors import ObservationModel, PlantTruth, SensorReading

# MAVLink enum values used here (common.xml), kept as numbers so this module stays pure.
MAV_TYPE_FIXED_WING = 1
MAV_AUTOPILOT_PX4 = 12
MAV_LANDED_STATE_ON_GROUND = 1
MAV_LANDED_STATE_IN_AIR = 2
MAV_VTOL_STATE_UNDEFINED = 0


@dataclass(frozen=True, slots=True)
class TelemetryInput:
    """Everything one telemetry message may need, at one sim instant.

    Attributes
    ----------
    time_us : int
        Sim time since boot.
    plant : PlantState
        Truth state.
    forces : Forces
        Forces at that state under the applied inputs.
    thrust_n : float
        Thrust applied.
    throttle : float
        Throttle 0..1 applied.
    base_mode, custom_mode, system_status : int
        HEARTBEAT status from the shell.
    landed_state : int
        MAV_LANDED_STATE from the land detector.
    target : AttitudeTarget or None
        The setpoint the shell is flying (for ATTITUDE_TARGET).
    mass_kg : float
        Airframe mass, for the specific force.
    mav_type : int
        The MAV_TYPE parameter.
    environment : Environment
        The plant's environment (its air density is the pitot's).
    """

    time_us: int
    plant: PlantState
    forces: Forces
    thrust_n: float
    throttle: float
    base_mode: int
    custom_mode: int
    system_status: int
    landed_state: int
    target: AttitudeTarget | None
    mass_kg: float
    mav_type: int = MAV_TYPE_FIXED_WING
    environment: Environment = Environment()

    def reading(self, home: Home = HOME) -> SensorReading:
        """What the plant's sensors read (the runway north of ``home``), noise-free."""
        model = ObservationModel(self.environment, self.mass_kg, home)
        return model.read(PlantTruth(self.time_us, self.plant, self.forces, self.thrust_n))


def _ms(t: TelemetryInput) -> int:
    return (t.time_us // 1000) & 0xFFFFFFFF


def _i(x: float, lo: int, hi: int) -> int:
    """Round to an int field's range (NaN -> 0), so a field never fails to pack."""
    if not math.isfinite(x):
        return 0
    return max(lo, min(hi, round(x)))


def heartbeat(t: TelemetryInput) -> dict[str, Any]:
    """HEARTBEAT: PX4's type, autopilot, base_mode, custom_mode and system_status."""
    return {
        "type": t.mav_type,
        "autopilot": MAV_AUTOPILOT_PX4,
        "base_mode": t.base_mode,
        "custom_mode": t.custom_mode,
        "system_status": t.system_status,
        "mavlink_version": 3,
    }


def attitude(t: TelemetryInput) -> dict[str, Any]:
    """ATTITUDE: roll and yaw zero (longitudinal plant, runway north)."""
    return {
        "time_boot_ms": _ms(t),
        "roll": 0.0,
        "pitch": t.plant.pitch_rad,
        "yaw": 0.0,
        "rollspeed": 0.0,
        "pitchspeed": t.plant.q_radps,
        "yawspeed": 0.0,
    }


def attitude_quaternion(t: TelemetryInput) -> dict[str, Any]:
    """ATTITUDE_QUATERNION: body FRD -> NED, w x y z."""
    w, x, y, z = t.reading().attitude_wxyz
    return {
        "time_boot_ms": _ms(t),
        "q1": w,
        "q2": x,
        "q3": y,
        "q4": z,
        "rollspeed": 0.0,
        "pitchspeed": t.plant.q_radps,
        "yawspeed": 0.0,
        "repr_offset_q": [1.0, 0.0, 0.0, 0.0],
    }


def local_position_ned(t: TelemetryInput) -> dict[str, Any]:
    """LOCAL_POSITION_NED: x north along the runway, z = -alt, vz = -climb rate."""
    gps = t.reading().gps
    (x, y, z), (vx, vy, vz) = gps.position_ned_m, gps.vel_ned_mps
    return {"time_boot_ms": _ms(t), "x": x, "y": y, "z": z, "vx": vx, "vy": vy, "vz": vz}


def global_position_int(t: TelemetryInput, home: Home) -> dict[str, Any]:
    """GLOBAL_POSITION_INT: degE7, mm, cm/s; heading 0 (north)."""
    gps = t.reading(home).gps
    lat, lon, alt = gps.geodetic()
    vn, ve, vd = gps.vel_ned_mps
    return {
        "time_boot_ms": _ms(t),
        "lat": _i(lat * 1e7, -(2**31), 2**31 - 1),
        "lon": _i(lon * 1e7, -(2**31), 2**31 - 1),
        "alt": _i(alt * 1000.0, -(2**31), 2**31 - 1),
        "relative_alt": _i(t.plant.alt_m * 1000.0, -(2**31), 2**31 - 1),
        "vx": _i(vn * 100.0, -32768, 32767),
        "vy": _i(ve * 100.0, -32768, 32767),
        "vz": _i(vd * 100.0, -32768, 32767),
        "hdg": 0,
    }


def vfr_hud(t: TelemetryInput, home: Home) -> dict[str, Any]:
    """VFR_HUD: airspeed, groundspeed, heading, throttle in %, alt AMSL, climb."""
    r = t.reading(home)
    return {
        "airspeed": r.indicated_airspeed_mps,
        "groundspeed": abs(t.forces.ground_speed_mps),
        "heading": 0,
        "throttle": _i(t.throttle * 100.0, 0, 100),
        "alt": r.gps.geodetic()[2],
        "climb": -r.gps.vel_ned_mps[2],
    }


def altitude(t: TelemetryInput, home: Home) -> dict[str, Any]:
    """ALTITUDE: AMSL, local (= relative to home) and the clearance above the runway."""
    amsl = t.reading(home).gps.geodetic()[2]
    return {
        "time_usec": t.time_us,
        "altitude_monotonic": amsl,
        "altitude_amsl": amsl,
        "altitude_local": t.plant.alt_m,
        "altitude_relative": t.plant.alt_m,
        "altitude_terrain": home.alt_amsl_m,
        "bottom_clearance": t.plant.alt_m,
    }


def highres_imu(t: TelemetryInput, home: Home) -> dict[str, Any]:
    """HIGHRES_IMU: specific force and rates (body FRD), the Earth field, baro, pitot."""
    r = t.reading(home).imu
    (ax, ay, az), (gx, gy, gz), (mx, my, mz) = r.accel_frd_mps2, r.gyro_frd_radps, r.mag_frd_gauss
    return {
        "time_usec": t.time_us,
        "xacc": ax,
        "yacc": ay,
        "zacc": az,
        "xgyro": gx,
        "ygyro": gy,
        "zgyro": gz,
        "xmag": mx,
        "ymag": my,
        "zmag": mz,
        "abs_pressure": r.abs_pressure_hpa,
        "diff_pressure": r.diff_pressure_hpa,
        "pressure_alt": r.pressure_alt_m,
        "temperature": r.temperature_degc,
        "fields_updated": 0x1FFF,
        "id": 0,
    }


# Sensor bits (MAV_SYS_STATUS_SENSOR): 3D gyro, accel, mag, abs and diff pressure, GPS,
# angular rate control, attitude stabilisation, z/xy control, motor outputs, AHRS.
_SENSORS = 1 | 2 | 4 | 8 | 16 | 32 | 1024 | 2048 | 4096 | 8192 | 32768 | 2097152


def sys_status(t: TelemetryInput) -> dict[str, Any]:
    """SYS_STATUS: all sensors present, enabled and healthy; a full 3S battery."""
    return {
        "onboard_control_sensors_present": _SENSORS,
        "onboard_control_sensors_enabled": _SENSORS,
        "onboard_control_sensors_health": _SENSORS,
        "load": 200,
        "voltage_battery": 12600,
        "current_battery": -1,
        "battery_remaining": 100,
        "drop_rate_comm": 0,
        "errors_comm": 0,
        "errors_count1": 0,
        "errors_count2": 0,
        "errors_count3": 0,
        "errors_count4": 0,
        "onboard_control_sensors_present_extended": 0,
        "onboard_control_sensors_enabled_extended": 0,
        "onboard_control_sensors_health_extended": 0,
    }


def extended_sys_state(t: TelemetryInput) -> dict[str, Any]:
    """EXTENDED_SYS_STATE: landed state from the land detector; not a VTOL."""
    return {"vtol_state": MAV_VTOL_STATE_UNDEFINED, "landed_state": t.landed_state}


def attitude_target(t: TelemetryInput) -> dict[str, Any]:
    """ATTITUDE_TARGET: the setpoint the shell is flying (the current attitude if none)."""
    tg = t.target
    if tg is None:
        q = quaternion_from_pitch(t.plant.pitch_rad)
        return {
            "time_boot_ms": _ms(t),
            "type_mask": 0,
            "q": list(q),
            "body_roll_rate": 0.0,
            "body_pitch_rate": 0.0,
            "body_yaw_rate": 0.0,
            "thrust": t.throttle,
        }
    rates = [0.0 if not math.isfinite(r) else r for r in tg.body_rates_radps]
    return {
        "time_boot_ms": _ms(t),
        "type_mask": tg.type_mask & 0xFF,
        "q": list(tg.q_wxyz) if tg.use_attitude else list(quaternion_from_pitch(0.0)),
        "body_roll_rate": rates[0],
        "body_pitch_rate": rates[1],
        "body_yaw_rate": rates[2],
        "thrust": tg.throttle,
    }


def home_position(t: TelemetryInput, home: Home) -> dict[str, Any]:
    """HOME_POSITION: the runway start, local origin."""
    return {
        "latitude": _i(home.lat_deg * 1e7, -(2**31), 2**31 - 1),
        "longitude": _i(home.lon_deg * 1e7, -(2**31), 2**31 - 1),
        "altitude": _i(home.alt_amsl_m * 1000.0, -(2**31), 2**31 - 1),
        "x": 0.0,
        "y": 0.0,
        "z": 0.0,
        "q": [1.0, 0.0, 0.0, 0.0],
        "approach_x": 0.0,
        "approach_y": 0.0,
        "approach_z": 0.0,
        "time_usec": t.time_us,
    }


def timesync_request(t: TelemetryInput) -> dict[str, Any]:
    """TIMESYNC as PX4 streams it: a request (tc1 = 0) stamped with our time in ns."""
    return {"tc1": 0, "ts1": t.time_us * 1000}


def builders(home: Home) -> dict[str, Callable[[TelemetryInput], dict[str, Any]]]:
    """Field builders of every streamable message, by name."""
    return {
        "HEARTBEAT": heartbeat,
        "ATTITUDE": attitude,
        "ATTITUDE_QUATERNION": attitude_quaternion,
        "HIGHRES_IMU": lambda t: highres_imu(t, home),
        "LOCAL_POSITION_NED": local_position_ned,
        "GLOBAL_POSITION_INT": lambda t: global_position_int(t, home),
        "ALTITUDE": lambda t: altitude(t, home),
        "VFR_HUD": lambda t: vfr_hud(t, home),
        "SYS_STATUS": sys_status,
        "EXTENDED_SYS_STATE": extended_sys_state,
        "ATTITUDE_TARGET": attitude_target,
        "TIMESYNC": timesync_request,
        "HOME_POSITION": lambda t: home_position(t, home),
    }


#: PX4's ONBOARD-mode default rates (Hz), px4-facts.md section 3.
DEFAULT_RATES_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0,
    "ATTITUDE": 100.0,
    "ATTITUDE_QUATERNION": 50.0,
    "HIGHRES_IMU": 50.0,
    "LOCAL_POSITION_NED": 30.0,
    "GLOBAL_POSITION_INT": 50.0,
    "ALTITUDE": 10.0,
    "VFR_HUD": 10.0,
    "SYS_STATUS": 5.0,
    "EXTENDED_SYS_STATE": 5.0,
    "ATTITUDE_TARGET": 10.0,
    "TIMESYNC": 10.0,
    "HOME_POSITION": 0.5,
}


class StreamRates:
    """Stream intervals in sim time: PX4's defaults, changed by SET_MESSAGE_INTERVAL.

    Parameters
    ----------
    defaults_hz : dict of str to float
        Default rate per message name (0 or absent: not streamed by default).
    """

    def __init__(self, defaults_hz: dict[str, float] | None = None) -> None:
        self.defaults_hz = dict(DEFAULT_RATES_HZ if defaults_hz is None else defaults_hz)
        self._interval_us: dict[str, int] = {}
        self._next_us: dict[str, int] = {}
        for name, hz in self.defaults_hz.items():
            self._interval_us[name] = round(1e6 / hz) if hz > 0 else -1
            self._next_us[name] = 0

    def streamable(self, name: str) -> bool:
        """Whether the message can be streamed at all."""
        return name in self.defaults_hz

    def interval_us(self, name: str) -> int:
        """Current interval (-1: disabled)."""
        return self._interval_us.get(name, -1)

    def set_interval(self, name: str, interval_us: int, now_us: int) -> bool:
        """Apply SET_MESSAGE_INTERVAL: > 0 interval, -1 disable, 0 default.

        Returns False (nothing changed) for a message that cannot be streamed.
        """
        if name not in self.defaults_hz:
            return False
        if interval_us == 0:
            hz = self.defaults_hz[name]
            interval_us = round(1e6 / hz) if hz > 0 else -1
        elif interval_us < 0:
            interval_us = -1
        self._interval_us[name] = interval_us
        self._next_us[name] = now_us  # send the first one at once at the new rate
        return True

    def due(self, now_us: int) -> list[str]:
        """The streams due at ``now_us``, in table order; schedules their next time."""
        out = []
        for name, iv in self._interval_us.items():
            if iv <= 0:
                continue
            nxt = self._next_us[name]
            if now_us >= nxt:
                out.append(name)
                nxt += iv
                # Behind by more than one interval (e.g. after a rate change): re-anchor.
                self._next_us[name] = nxt if nxt > now_us else now_us + iv
        return out


@dataclass(frozen=True, slots=True)
class LandDetectorParams:
    """PX4 ``land_detector_params_fw.yaml`` defaults."""

    airspeed_max_mps: float = 6.0  # LNDFW_AIRSPD_MAX
    vel_xy_max_mps: float = 5.0  # LNDFW_VEL_XY_MAX
    vel_z_max_mps: float = 1.0  # LNDFW_VEL_Z_MAX
    trigger_time_s: float = 2.0  # LNDFW_TRIG_TIME
    alt_max_m: float = 0.5  # SIM_LND_ALT_MAX, fw-sim's own (< 0 disables; see LandDetector)


class LandDetector:
    """PX4's FixedwingLandDetector, run at 50 Hz like PX4's land detector.

    Landed once filtered airspeed, horizontal speed and |vz| are all below their limits for
    ``trigger_time_s``; in the air as soon as one is not. Always landed while disarmed.
    Filters as PX4: vxy 0.97/0.03, vz 0.99/0.01, airspeed 0.95/0.05 per update.

    One addition: landed also needs the altitude above the runway below ``alt_max_m``. This
    airframe flies at 5 m/s, below PX4's LNDFW_AIRSPD_MAX (6 m/s) and LNDFW_VEL_XY_MAX
    (5 m/s), so PX4's detector alone reports slow flight as landed (on PX4 one would lower
    those parameters for it). A negative ``alt_max_m`` gives PX4's detector unchanged.

    Parameters
    ----------
    landed : bool
        Initial state (PX4 starts landed).
    """

    def __init__(self, landed: bool = True) -> None:
        self.landed = landed
        self._vxy = 0.0
        self._vz = 0.0
        self._airspeed = 0.0
        self._since_us: int | None = None

    def update(
        self,
        now_us: int,
        airspeed_mps: float,
        ground_speed_mps: float,
        vz_mps: float,
        armed: bool,
        params: LandDetectorParams,
        alt_m: float = 0.0,
    ) -> bool:
        """Take one sample; returns whether the vehicle is landed."""
        self._vxy = 0.97 * self._vxy + 0.03 * abs(ground_speed_mps)
        self._vz = 0.99 * self._vz + 0.01 * vz_mps
        self._airspeed = 0.95 * self._airspeed + 0.05 * airspeed_mps
        if not armed:
            self.landed = True
            self._since_us = now_us
            return True
        calm = (
            self._airspeed < params.airspeed_max_mps
            and self._vxy < params.vel_xy_max_mps
            and abs(self._vz) < params.vel_z_max_mps
            and (params.alt_max_m < 0 or alt_m < params.alt_max_m)
        )
        if not calm:
            self.landed = False
            self._since_us = None
        elif not self.landed:
            if self._since_us is None:
                self._since_us = now_us
            elif now_us - self._since_us >= params.trigger_time_s * 1e6:
                self.landed = True
        return self.landed

    def prime(self, airspeed_mps: float, ground_speed_mps: float, vz_mps: float) -> None:
        """Start the filters at a state (for a start in the air)."""
        self._vxy, self._vz, self._airspeed = abs(ground_speed_mps), vz_mps, airspeed_mps
