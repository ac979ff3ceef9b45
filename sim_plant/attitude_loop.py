"""A PX4-like fixed-wing pitch attitude and rate loop, as pure functions.

The shell flies the plant in its direct-tau form (``PlantInputs(thrust_n,
pitch_accel_radps2)``), so the loop ends in a pitch acceleration rather than an elevator:

- attitude loop (PX4 ``FW_P_TC``): ``q_sp = (theta_sp - theta) / attitude_time_constant_s``,
  limited to ``[-pitch_rate_max_neg_radps, pitch_rate_max_pos_radps]`` (PX4 ``FW_P_RMAX_POS``
  and ``FW_P_RMAX_NEG``, 60 deg/s each);
- rate loop: ``tau = (q_sp - q) / rate_time_constant_s``, limited to ``+-tau_max_radps2``.

The two time constants default to ``fw_offboard.config.RATE_TIME_CONSTANT_S`` and
``ATTITUDE_TIME_CONSTANT_S``, the ones :class:`fw_offboard.config.Setpoint` maps with: the
offboard side turns its law's tau into ``q_sp = q + rate_time_constant_s * tau``, which this
rate loop turns back into exactly tau. The tau limit (20 rad/s^2) is about what the
airframe's elevator (+-0.35 rad, ``C_m_delta_e`` -0.99, Jyy 0.35 kg m^2) gives at the
landing speed of 5.2 m/s, and well above what the unified law asks for (a few rad/s^2).

Offboard body-rate setpoints go straight to the rate loop, without the attitude loop's rate
limit, as in PX4 (the FW rate controller takes ``vehicle_rates_setpoint`` as is).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fw_offboard.config import ATTITUDE_TIME_CONSTANT_S, RATE_TIME_CONSTANT_S
from fw_offboard.jit import kernel
from fw_offboard.px4 import pitch_from_quaternion


@dataclass(frozen=True, slots=True)
class AttitudeLoopGains:
    """Time constants and limits of the pitch loops.

    Attributes
    ----------
    attitude_time_constant_s : float
        Attitude loop time constant (PX4 ``FW_P_TC``; default
        ``fw_offboard.config.ATTITUDE_TIME_CONSTANT_S``).
    rate_time_constant_s : float
        Rate loop time constant: tau = (q_sp - q) / this (default
        ``fw_offboard.config.RATE_TIME_CONSTANT_S``).
    pitch_rate_max_pos_radps, pitch_rate_max_neg_radps : float
        Limits on the attitude loop's rate setpoint, nose up and nose down (60 deg/s).
    tau_max_radps2 : float
        Limit on the pitch acceleration the rate loop commands.
    """

    attitude_time_constant_s: float = ATTITUDE_TIME_CONSTANT_S
    rate_time_constant_s: float = RATE_TIME_CONSTANT_S
    pitch_rate_max_pos_radps: float = math.radians(60.0)
    pitch_rate_max_neg_radps: float = math.radians(60.0)
    tau_max_radps2: float = 20.0


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def pitch_rate_setpoint(pitch_sp_rad: float, pitch_rad: float, gains: AttitudeLoopGains) -> float:
    """The attitude loop: pitch-rate setpoint (rad/s) for a pitch setpoint.

    Parameters
    ----------
    pitch_sp_rad, pitch_rad : float
        Pitch setpoint and measured pitch (nose up positive).
    gains : AttitudeLoopGains
        Time constant and rate limits.
    """
    return pitch_rate_setpoint_of(  # type: ignore[no-any-return]
        pitch_sp_rad,
        pitch_rad,
        gains.attitude_time_constant_s,
        gains.pitch_rate_max_pos_radps,
        gains.pitch_rate_max_neg_radps,
    )


@kernel
def pitch_rate_setpoint_of(
    pitch_sp_rad: float,
    pitch_rad: float,
    attitude_time_constant_s: float,
    rate_max_pos_radps: float,
    rate_max_neg_radps: float,
) -> float:
    """:func:`pitch_rate_setpoint` with the gains unpacked (a kernel)."""
    q_sp = (pitch_sp_rad - pitch_rad) / attitude_time_constant_s
    lo, hi = -rate_max_neg_radps, rate_max_pos_radps
    return lo if q_sp < lo else hi if q_sp > hi else q_sp


def pitch_accel_from_rate(q_sp_radps: float, q_radps: float, gains: AttitudeLoopGains) -> float:
    """The rate loop: pitch acceleration tau (rad/s^2) for a pitch-rate setpoint.

    Parameters
    ----------
    q_sp_radps, q_radps : float
        Pitch-rate setpoint and measured pitch rate.
    gains : AttitudeLoopGains
        Time constant and tau limit.
    """
    tau = (q_sp_radps - q_radps) / gains.rate_time_constant_s
    return _clamp(tau, -gains.tau_max_radps2, gains.tau_max_radps2)


def pitch_accel_from_attitude(
    pitch_sp_rad: float, pitch_rad: float, q_radps: float, gains: AttitudeLoopGains
) -> float:
    """Both loops in cascade: tau for a pitch setpoint."""
    return pitch_accel_from_rate(
        pitch_rate_setpoint(pitch_sp_rad, pitch_rad, gains), q_radps, gains
    )


@dataclass(frozen=True, slots=True)
class AttitudeTarget:
    """A validated SET_ATTITUDE_TARGET, as the shell keeps it.

    Attributes
    ----------
    time_us : int
        Sim time it arrived.
    type_mask : int
        The message's type_mask.
    q_wxyz : tuple of float
        Attitude quaternion (body FRD -> NED); meaningful when ``use_attitude``.
    body_rates_radps : tuple of float
        Roll, pitch, yaw rate setpoints (NaN where the mask ignores them).
    throttle : float
        Forward throttle 0..1 (the last one given, when this message ignores thrust).
    use_attitude, use_rates : bool
        PX4's ``!(mask & 128)`` and ``!(mask & 1) && !(mask & 2)``.
    """

    time_us: int
    type_mask: int
    q_wxyz: tuple[float, float, float, float]
    body_rates_radps: tuple[float, float, float]
    throttle: float
    use_attitude: bool
    use_rates: bool

    @property
    def pitch_sp_rad(self) -> float:
        """Pitch of the attitude quaternion."""
        return pitch_from_quaternion(*self.q_wxyz)
