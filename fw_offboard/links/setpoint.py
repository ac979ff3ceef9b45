"""Setpoint encoding: a runner :class:`~fw_offboard.state.Command` as SET_ATTITUDE_TARGET.

PX4 takes no torque over MAVLink, so the law's (T, tau) reaches it through
SET_ATTITUDE_TARGET (``docs/law.md``, "Reaching PX4"), thrust always sent as
``Command.throttle = T / T_max`` clamped to [0, 1] (PX4 ``fill_thrust``: forward throttle for
MAV_TYPE_FIXED_WING):

- ``rates`` (default): body rates (roll 0, pitch ``Command.pitch_rate_sp_radps``, yaw 0) +
  thrust; type_mask = ATTITUDE_IGNORE (128) only, since PX4 takes the rate branch only when
  bits 1 and 2 are both clear; the (ignored) quaternion is the unit quaternion (1, 0, 0, 0).
- ``attitude``: quaternion from ``Command.pitch_sp_rad`` (w, x, y, z = cos(t/2), 0,
  sin(t/2), 0: pitch t about body y, wings level, heading north = along the runway) +
  thrust; type_mask = 1 | 2 | 4 (all body rates ignored).

What PX4 does with the message is :mod:`fw_offboard.px4_setpoint`'s, stated once;
:func:`px4_check_attitude_target` is the link's pre-check built on it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from fw_offboard import px4
from fw_offboard.airframe import lift_drag_n
from fw_offboard.config import Airframe, Environment
from fw_offboard.px4_setpoint import (
    ATTITUDE_IGNORE,
    ATTITUDE_TYPE_MASK,
    PITCH_RATE_IGNORE,
    RATES_TYPE_MASK,
    ROLL_RATE_IGNORE,
    THROTTLE_IGNORE,
    THRUST_BODY_SET,
    YAW_RATE_IGNORE,
    decide_attitude_target,
)
from fw_offboard.state import Command, VehicleState

SetpointMode = Literal["rates", "attitude"]


@dataclass(frozen=True, slots=True)
class AttitudeTarget:
    """The fields of one SET_ATTITUDE_TARGET (without time and target ids).

    ``q`` is (w, x, y, z), body FRD to NED; rates in rad/s; ``thrust`` normalised 0..1.
    """

    type_mask: int
    q: tuple[float, float, float, float]
    body_roll_rate_radps: float
    body_pitch_rate_radps: float
    body_yaw_rate_radps: float
    thrust: float


def _finite(x: float, default: float = 0.0) -> float:
    return x if math.isfinite(x) else default


def attitude_target(command: Command, mode: SetpointMode) -> AttitudeTarget:
    """Map a runner :class:`~fw_offboard.state.Command` to SET_ATTITUDE_TARGET fields.

    Parameters
    ----------
    command
        The controller's output; ``throttle`` (T / T_max) is clamped to [0, 1] and a
        non-finite value becomes 0 (a setpoint PX4 would reject is never sent).
    mode
        ``"rates"``: body pitch rate + thrust (roll and yaw rate 0, attitude ignored);
        ``"attitude"``: pitch attitude + thrust (all rates ignored).

    Returns
    -------
    AttitudeTarget
    """
    thrust = min(max(_finite(command.throttle), 0.0), 1.0)
    if mode == "attitude":
        q = px4.quaternion_from_pitch(_finite(command.pitch_sp_rad))
        return AttitudeTarget(ATTITUDE_TYPE_MASK, q, 0.0, 0.0, 0.0, thrust)
    if mode != "rates":
        raise ValueError(f"setpoint mode must be 'rates' or 'attitude', got {mode!r}")
    rate = _finite(command.pitch_rate_sp_radps)
    return AttitudeTarget(RATES_TYPE_MASK, (1.0, 0.0, 0.0, 0.0), 0.0, rate, 0.0, thrust)


def hold_command(
    st: VehicleState, airframe: Airframe, env: Environment, thrust_override: float | None = None
) -> Command:
    """A holding setpoint: pitch rate 0 at the current pitch, thrust 0 on the ground and the
    level-flight trim (drag, at most T_max) in the air.

    Parameters
    ----------
    st
        The latest state.
    airframe, env
        The airframe estimate and environment the trim drag is computed with.
    thrust_override
        Thrust in N instead (the safe action's 0).
    """
    if thrust_override is not None:
        thrust = thrust_override
    elif st.on_ground:
        thrust = 0.0
    else:
        _, drag = lift_drag_n(st.airspeed_mps, st.alpha_rad, airframe, env)
        thrust = min(max(drag, 0.0), airframe.thrust_max_n)
    return Command(
        timestamp_us=st.timestamp_us,
        thrust_n=thrust,
        throttle=thrust / airframe.thrust_max_n,
        pitch_accel_radps2=0.0,
        pitch_rate_sp_radps=0.0,
        pitch_sp_rad=st.pitch_rad,
    )


def px4_check_attitude_target(
    type_mask: int,
    q: Sequence[float],
    rates: tuple[float, float, float],
    thrust: float,
) -> str | None:
    """Why PX4 (fixed wing) would not take a SET_ATTITUDE_TARGET as an offboard setpoint.

    :func:`fw_offboard.px4_setpoint.decide_attitude_target` (PX4's rule and the project's
    validity checks): the message must give an attitude (bit 128 clear) or body rates (bits
    1 and 2 clear), and thrust (bit 64 clear); a used quaternion finite and unit, used rates
    finite, thrust in [0, 1].

    Returns
    -------
    str or None
        None when accepted, else the reason.
    """
    return decide_attitude_target(type_mask, q, rates, thrust).reason


__all__ = [
    "ATTITUDE_IGNORE",
    "ATTITUDE_TYPE_MASK",
    "PITCH_RATE_IGNORE",
    "RATES_TYPE_MASK",
    "ROLL_RATE_IGNORE",
    "THROTTLE_IGNORE",
    "THRUST_BODY_SET",
    "YAW_RATE_IGNORE",
    "AttitudeTarget",
    "SetpointMode",
    "attitude_target",
    "hold_command",
    "px4_check_attitude_target",
]
