"""Value types that cross the runner: what the vehicle is doing, and what the law commands."""

from __future__ import annotations

import math
from dataclasses import dataclass

from fw_offboard.jit import kernel


@dataclass(frozen=True, slots=True)
class VehicleState:
    """The controller's view of the vehicle at one instant (from telemetry or the plant).

    Longitudinal only. Positions along the runway (x, forward) and altitude up; PX4's NED
    down axis is ``-alt_m``. Body velocities are x forward, z down (FRD).
    """

    timestamp_us: int
    x_m: float
    alt_m: float
    ground_speed_mps: float
    climb_rate_mps: float
    u_mps: float
    w_mps: float
    pitch_rad: float
    q_radps: float
    airspeed_mps: float
    alpha_rad: float
    on_ground: bool
    armed: bool = True
    offboard: bool = True
    px4_mode: int | None = None  # HEARTBEAT custom_mode, where the source knows it
    failsafe: bool = False


@dataclass(frozen=True, slots=True)
class Command:
    """One control output of the runner, in every form a link may need.

    The embedded plant takes ``thrust_n`` and ``pitch_accel_radps2`` directly; a MAVLink link
    sends ``throttle`` (``thrust_n / T_max``) with either ``pitch_rate_sp_radps`` (body-rate
    setpoint) or ``pitch_sp_rad`` (attitude setpoint).
    """

    timestamp_us: int
    thrust_n: float
    throttle: float
    pitch_accel_radps2: float
    pitch_rate_sp_radps: float
    pitch_sp_rad: float


def measured_updraft_mps(st: VehicleState, airspeed_mps: float) -> float:
    """The air mass's own climb rate: the climb over the ground less the climb through the
    air at ``airspeed_mps``, h_dot - V sin(theta - alpha)."""
    return measured_updraft_of(st.climb_rate_mps, st.pitch_rad, st.alpha_rad, airspeed_mps)  # type: ignore[no-any-return]


@kernel
def measured_updraft_of(climb_rate: float, pitch: float, alpha: float, airspeed: float) -> float:
    """:func:`measured_updraft_mps` over scalars (a kernel)."""
    return climb_rate - airspeed * math.sin(pitch - alpha)
