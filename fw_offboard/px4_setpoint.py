"""PX4's SET_ATTITUDE_TARGET rule, stated once: what a fixed-wing PX4 does with one message.

Both sides of the project use it: the offboard link checks its own setpoints before sending
(:func:`fw_offboard.links.setpoint.px4_check_attitude_target`), and fw-sim's PX4-like shell
decides with it what to fly. Pure: plain values in, a :class:`SetpointDecision` out.

The rule (``src/modules/mavlink/mavlink_receiver.cpp``,
``MavlinkReceiver::handle_message_set_attitude_target``, v1.13+; PR #27627):

- the attitude branch is taken when ATTITUDE_IGNORE (128) is clear; otherwise the body-rate
  branch when BODY_ROLL_RATE_IGNORE (1) and BODY_PITCH_RATE_IGNORE (2) are both clear (the
  yaw bit alone decides nothing); otherwise nothing is published (:attr:`Verdict.NO_SETPOINT`).
  The attitude branch wins when both are given: roll and pitch rates are then unused, the
  yaw rate is ``yaw_sp_move_rate`` unless BODY_YAW_RATE_IGNORE (4);
- thrust: with THRUST_BODY_SET (32) ``thrust_body[0]`` is the forward throttle; else, unless
  THROTTLE_IGNORE (64), ``thrust`` is (``fill_thrust``: forward throttle for
  MAV_TYPE_FIXED_WING). A message with neither gives no thrust source and, since PR #27627,
  neither refreshes ``offboard_control_mode`` (proof of life) nor publishes its setpoint:
  :attr:`Verdict.NO_THRUST`. The vehicle flies on with the last setpoint it took (attitude or
  rates *and* throttle) until COM_OF_LOSS_T runs out. (Before that PR such a message was
  published with a zero thrust and kept Offboard alive: PX4 issue #27622.)
- every other accepted message refreshes proof of life in any mode; its setpoint is flown
  only in OFFBOARD (the caller's business).

Validity (this project's rule, stricter than PX4, which copies what it is given): a used
quaternion must be four finite values of unit norm (``|norm - 1| <= 1e-3``), every used rate
finite, the used thrust finite and in [0, 1]; anything else is :attr:`Verdict.REJECTED` and
leaves the vehicle untouched.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

# ATTITUDE_TARGET_TYPEMASK (MAVLink common.xml), the bits of SET_ATTITUDE_TARGET.type_mask.
#: ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
ROLL_RATE_IGNORE = 1
#: ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
PITCH_RATE_IGNORE = 2
#: ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
YAW_RATE_IGNORE = 4
#: ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET (use ``thrust_body``, not ``thrust``)
THRUST_BODY_SET = 32
#: ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
THROTTLE_IGNORE = 64
#: ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
ATTITUDE_IGNORE = 128

#: type_mask of the project's body-rate setpoint (attitude ignored, all rates and thrust used).
RATES_TYPE_MASK = ATTITUDE_IGNORE
#: type_mask of the project's attitude setpoint (all body rates ignored, thrust used).
ATTITUDE_TYPE_MASK = ROLL_RATE_IGNORE | PITCH_RATE_IGNORE | YAW_RATE_IGNORE

#: Quaternion norm tolerance of the validity rule.
UNIT_NORM_TOL = 1e-3

_RATE_BITS = (ROLL_RATE_IGNORE, PITCH_RATE_IGNORE, YAW_RATE_IGNORE)


class Verdict(enum.Enum):
    """What PX4 does with one SET_ATTITUDE_TARGET."""

    ACCEPTED = "accepted"  # proof of life; flown in OFFBOARD
    NO_SETPOINT = "no setpoint"  # neither attitude nor body rates: nothing published
    NO_THRUST = "no thrust"  # no thrust source: neither proof of life nor flown (PR #27627)
    REJECTED = "rejected"  # a used value not valid (project rule): vehicle untouched


@dataclass(frozen=True, slots=True)
class SetpointDecision:
    """The decision on one SET_ATTITUDE_TARGET, and the setpoint when accepted.

    Attributes
    ----------
    verdict : Verdict
    reason : str or None
        One line when not accepted.
    use_attitude, use_rates : bool
        The branch PX4 takes (at most one is True; both False unless accepted).
    rates_given : bool
        The mask gives body rates (bits 1 and 2 clear), whichever branch won.
    q_wxyz : tuple of 4 float
        The attitude (body FRD to NED) when ``use_attitude``, else the unit quaternion.
    body_rates_radps : tuple of 3 float
        Roll, pitch, yaw rate; NaN where not used (in the attitude branch only the yaw
        rate can be used, as ``yaw_sp_move_rate``).
    throttle : float
        The forward throttle in [0, 1] when accepted, else NaN.
    """

    verdict: Verdict
    reason: str | None = None
    use_attitude: bool = False
    use_rates: bool = False
    q_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    body_rates_radps: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    throttle: float = math.nan
    rates_given: bool = False

    @property
    def accepted(self) -> bool:
        """True when PX4 takes the message (proof of life, and flown in OFFBOARD)."""
        return self.verdict is Verdict.ACCEPTED

    @property
    def proof_of_life(self) -> bool:
        """True when the message refreshes PX4's ``offboard_control_mode``."""
        return self.verdict is Verdict.ACCEPTED


def _number(v: object) -> float | None:
    """``v`` as a finite float, or None (NaN, inf, missing, not a number)."""
    if isinstance(v, bool) or not isinstance(v, float | int):
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def decide_attitude_target(
    type_mask: int,
    q: Sequence[float] | None,
    body_rates: Sequence[float | None],
    thrust: float | None,
    thrust_body: Sequence[float] | None = None,
) -> SetpointDecision:
    """Decide one SET_ATTITUDE_TARGET as a fixed-wing PX4 does (module notes).

    Parameters
    ----------
    type_mask
        The message's type_mask (only the low 8 bits count).
    q
        The quaternion field (w, x, y, z).
    body_rates
        (roll, pitch, yaw) body rates in rad/s as sent (None where the field is missing).
    thrust
        The ``thrust`` field (normalised, 0..1).
    thrust_body
        The ``thrust_body`` extension field (x, y, z), used only with THRUST_BODY_SET; None
        when absent (then that bit gives no thrust).

    Returns
    -------
    SetpointDecision
    """
    mask = int(type_mask) & 0xFF
    use_att = not mask & ATTITUDE_IGNORE
    rates_given = not mask & ROLL_RATE_IGNORE and not mask & PITCH_RATE_IGNORE
    use_rates = not use_att and rates_given
    if not use_att and not use_rates:
        return SetpointDecision(Verdict.NO_SETPOINT, "neither attitude nor body rates given")
    if mask & THRUST_BODY_SET:
        raw_thrust: object = thrust_body[0] if thrust_body else None
    elif not mask & THROTTLE_IGNORE:
        raw_thrust = thrust
    else:
        return SetpointDecision(
            Verdict.NO_THRUST, "thrust ignored (PX4 needs thrust with every setpoint)"
        )
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    if use_att:
        vals = [_number(v) for v in (q or ())]
        if len(vals) != 4 or any(v is None for v in vals):
            return SetpointDecision(Verdict.REJECTED, "quaternion not finite")
        w, x, y, z = (float(v or 0.0) for v in vals)
        if abs(math.sqrt(w * w + x * x + y * y + z * z) - 1.0) > UNIT_NORM_TOL:
            return SetpointDecision(Verdict.REJECTED, "quaternion not unit")
        quat = (w, x, y, z)
    # the rates each branch uses: all three in the rate branch, the yaw rate in the attitude one
    used_bits = _RATE_BITS if use_rates else (YAW_RATE_IGNORE,)
    rates = list(body_rates) + [None] * (3 - len(body_rates))
    out = [math.nan, math.nan, math.nan]
    for i, bit in enumerate(_RATE_BITS):
        if bit in used_bits and not mask & bit:
            r = _number(rates[i])
            if r is None:
                return SetpointDecision(Verdict.REJECTED, "body rate not finite")
            out[i] = r
    t = _number(raw_thrust)
    if t is None or not 0.0 <= t <= 1.0:
        return SetpointDecision(Verdict.REJECTED, "thrust outside [0, 1]")
    return SetpointDecision(
        Verdict.ACCEPTED,
        None,
        use_attitude=use_att,
        use_rates=use_rates,
        q_wxyz=quat,
        body_rates_radps=(out[0], out[1], out[2]),
        throttle=t,
        rates_given=bool(rates_given),
    )


__all__ = [
    "ATTITUDE_IGNORE",
    "ATTITUDE_TYPE_MASK",
    "PITCH_RATE_IGNORE",
    "RATES_TYPE_MASK",
    "ROLL_RATE_IGNORE",
    "THROTTLE_IGNORE",
    "THRUST_BODY_SET",
    "UNIT_NORM_TOL",
    "YAW_RATE_IGNORE",
    "SetpointDecision",
    "Verdict",
    "decide_attitude_target",
]
