"""Telemetry -> :class:`~fw_offboard.state.VehicleState`, and contact events from the states.

Contact. ``on_ground`` is ``alt_m <= ground_alt_threshold_m`` (2 cm by default) from
LOCAL_POSITION_NED. EXTENDED_SYS_STATE.landed_state is recorded but not used for the law:
PX4's fixed-wing land detector needs its conditions for LNDFW_TRIG_TIME (2 s) and requires
airspeed < LNDFW_AIRSPD_MAX (6 m/s), which this airframe (V_stall 4.4 m/s) meets in flight,
so it would report ON_GROUND while flying. Lift-off, touchdown and stop events are the
transitions of that contact flag (touchdown sink from the last airborne sample).

Angle of attack. alpha is the angle of the *air-relative* body velocity (see
:func:`air_relative_velocity`); the body velocity (u, w) the law's kinematics use stays
inertial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fw_offboard.records import ContactEvent
from fw_offboard.state import VehicleState

#: Below this airspeed reading a pitot says nothing useful (and reads 0 at rest).
MIN_AIRSPEED_MPS = 1.0
#: An airspeed reading within this of the inertial speed is calm air: the inertial velocity
#: (whose direction is known) is then the air-relative one.
CALM_AIR_TOL_MPS = 0.1


@dataclass(frozen=True, slots=True)
class Telemetry:
    """The latest telemetry samples the state is built from (SI units, NED as sent).

    ``x_m, z_m, vx_mps, vz_mps`` from LOCAL_POSITION_NED (runway along north); pitch and its
    rate from ATTITUDE; airspeed from VFR_HUD; ``landed_state`` from EXTENDED_SYS_STATE;
    ``wind_n_mps, wind_d_mps`` the wind (NED, north = along the runway) where the autopilot
    reports it (WIND_COV), else None.
    """

    time_ms: int
    x_m: float
    z_m: float
    vx_mps: float
    vz_mps: float
    pitch_rad: float
    pitch_rate_radps: float
    airspeed_mps: float
    landed_state: int = 0
    armed: bool = True
    offboard: bool = True
    wind_n_mps: float | None = None
    wind_d_mps: float = 0.0


def body_velocity(
    ground_speed_mps: float, climb_rate_mps: float, pitch_rad: float
) -> tuple[float, float]:
    """Body (u, w) in FRD from the along-runway speed, the climb rate (up) and pitch.

    ``u = vx cos th + vz_up sin th`` and ``w = vx sin th - vz_up cos th`` (the inverse of
    the model's dx/dt, dh/dt).
    """
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    return ground_speed_mps * c + climb_rate_mps * s, ground_speed_mps * s - climb_rate_mps * c


def air_relative_velocity(tel: Telemetry) -> tuple[float, float]:
    """The velocity relative to the air: (along-runway, climb) in m/s.

    In order of preference:

    1. the wind is reported (``wind_n_mps`` not None): inertial velocity minus the wind;
    2. a usable airspeed reading (VFR_HUD, above :data:`MIN_AIRSPEED_MPS`) that differs from
       the inertial speed by more than :data:`CALM_AIR_TOL_MPS`: the wind is assumed
       horizontal and along the runway (no vertical air motion, so the air-relative climb
       rate is the inertial one) and the aircraft moving forward through the air, so the
       along-runway air speed is ``sqrt(V_air^2 - climb^2)``;
    3. otherwise (calm air, at rest, no airspeed): the inertial velocity.
    """
    climb = -tel.vz_mps
    if tel.wind_n_mps is not None and math.isfinite(tel.wind_n_mps):
        return tel.vx_mps - tel.wind_n_mps, climb + tel.wind_d_mps
    va = tel.airspeed_mps
    if math.isfinite(va) and va > MIN_AIRSPEED_MPS and va > abs(climb):
        v_inertial = math.hypot(tel.vx_mps, climb)
        if abs(va - v_inertial) > CALM_AIR_TOL_MPS:
            return math.sqrt(va * va - climb * climb), climb
    return tel.vx_mps, climb


def vehicle_state(tel: Telemetry, ground_alt_threshold_m: float = 0.02) -> VehicleState:
    """The runner's :class:`~fw_offboard.state.VehicleState` from telemetry samples.

    ``u_mps, w_mps`` are the inertial body velocity; ``alpha_rad = atan2(w_air, u_air)``
    with the air-relative body velocity of :func:`air_relative_velocity` (0 below 1 mm/s).

    Parameters
    ----------
    tel
        The samples.
    ground_alt_threshold_m
        ``on_ground`` when the altitude (-z) is at or below this (see the module notes on
        why PX4's landed_state is not used).
    """
    alt = -tel.z_m
    climb = -tel.vz_mps
    u, w = body_velocity(tel.vx_mps, climb, tel.pitch_rad)
    u_air, w_air = body_velocity(*air_relative_velocity(tel), tel.pitch_rad)
    alpha = math.atan2(w_air, u_air) if math.hypot(u_air, w_air) > 1e-3 else 0.0
    return VehicleState(
        timestamp_us=tel.time_ms * 1000,
        x_m=tel.x_m,
        alt_m=alt,
        ground_speed_mps=tel.vx_mps,
        climb_rate_mps=climb,
        u_mps=u,
        w_mps=w,
        pitch_rad=tel.pitch_rad,
        q_radps=tel.pitch_rate_radps,
        airspeed_mps=tel.airspeed_mps,
        alpha_rad=alpha,
        on_ground=alt <= ground_alt_threshold_m,
        armed=tel.armed,
        offboard=tel.offboard,
    )


class ContactTracker:
    """Lift-off, touchdown and stop events from successive states' ``on_ground`` flag.

    Parameters
    ----------
    stop_speed_mps
        After a touchdown, the first state at or below this ground speed on the ground is
        "stopped" (once).
    """

    def __init__(self, stop_speed_mps: float) -> None:
        self.stop_speed_mps = stop_speed_mps
        self.prev: VehicleState | None = None
        self.touched_down = False
        self.stopped = False

    def update(self, st: VehicleState) -> list[ContactEvent]:
        """The events between the previous state and ``st``."""
        prev, self.prev = self.prev, st
        out: list[ContactEvent] = []
        if prev is None:
            return out
        if prev.on_ground and not st.on_ground:
            out.append(
                ContactEvent("liftoff", st.timestamp_us, st.x_m, st.airspeed_mps, st.pitch_rad, 0.0)
            )
        elif not prev.on_ground and st.on_ground:
            self.touched_down, self.stopped = True, False
            sink = max(-prev.climb_rate_mps, -st.climb_rate_mps, 0.0)
            out.append(
                ContactEvent(
                    "touchdown", st.timestamp_us, st.x_m, st.airspeed_mps, st.pitch_rad, sink
                )
            )
        if (
            self.touched_down
            and not self.stopped
            and st.on_ground
            and st.ground_speed_mps <= self.stop_speed_mps
        ):
            self.stopped = True
            out.append(
                ContactEvent("stopped", st.timestamp_us, st.x_m, st.airspeed_mps, st.pitch_rad, 0.0)
            )
        return out


__all__ = [
    "CALM_AIR_TOL_MPS",
    "MIN_AIRSPEED_MPS",
    "ContactTracker",
    "Telemetry",
    "air_relative_velocity",
    "body_velocity",
    "vehicle_state",
]
