"""The offboard setpoint filter: which SET_ATTITUDE_TARGET the shell takes, and how.

Dropped unless MAV_FWDEXTSP is 1. Setpoints for another system or component (target not
ours and not 0) are ignored (counted). type_mask: attitude used when ``!(mask & 128)``, body
rates when ``!(mask & 1) && !(mask & 2)``, thrust unless ``mask & 64`` (with ``mask & 32``
thrust_body[0] is the throttle); attitude wins when both are given. A quaternion the mask
says to use that is NaN/inf or not unit (``|norm - 1| > 1e-3``), a non-finite used rate, or
a thrust outside [0, 1] or non-finite rejects the whole message without touching the vehicle
(counted). A message ignoring thrust keeps the last throttle and does not refresh proof of
life (PX4 PR #27627). Every accepted message with thrust refreshes proof of life, in any mode.

:func:`decide_attitude_target` is the acceptance rule as a pure function, to be replaced by
the shared ``fw_offboard.px4_setpoint`` one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

from fw_offboard.mavlink.adapter import AttitudeTargetTypemask as Tm
from fw_offboard.mavlink.adapter import Message
from sim_plant.attitude_loop import AttitudeTarget
from sim_plant.px4_shell.fields import px4_round
from sim_plant.px4_shell.outputs import ShellCounters

_RATE_BITS = (Tm.BODY_ROLL_RATE_IGNORE, Tm.BODY_PITCH_RATE_IGNORE, Tm.BODY_YAW_RATE_IGNORE)
_IDENTITY = (1.0, 0.0, 0.0, 0.0)


class Verdict(Enum):
    """What PX4 does with a SET_ATTITUDE_TARGET."""

    ACCEPT = "accept"
    REJECT = "reject"  # a used field is invalid: the whole message is dropped
    IGNORE = "ignore"  # neither attitude nor rates: PX4 publishes nothing


@dataclass(frozen=True, slots=True)
class SetpointDecision:
    """The acceptance rule's verdict on one SET_ATTITUDE_TARGET.

    Attributes
    ----------
    verdict : Verdict
        Accept, reject or ignore.
    use_attitude, use_rates, use_thrust : bool
        What the type_mask says to use.
    q_wxyz : tuple of float
        The attitude (identity when not used or not accepted).
    body_rates_radps : tuple of float
        Roll, pitch, yaw rates, NaN where the mask ignores them (all NaN unless accepted).
    throttle : float
        The throttle to fly: the message's when it carries thrust, else the last one.
    reason : str
        Why it was rejected ("" otherwise).
    """

    verdict: Verdict
    use_attitude: bool
    use_rates: bool
    use_thrust: bool
    q_wxyz: tuple[float, float, float, float] = _IDENTITY
    body_rates_radps: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    throttle: float = 0.0
    reason: str = ""

    @property
    def refreshes_proof_of_life(self) -> bool:
        """Accepted with thrust: PX4 publishes offboard_control_mode."""
        return self.verdict is Verdict.ACCEPT and self.use_thrust


def _number_ok(x: Any) -> bool:
    return isinstance(x, float | int) and math.isfinite(x)


def decide_attitude_target(
    type_mask: int,
    q: Sequence[Any],
    body_rates: Sequence[Any],
    thrust: Any,
    thrust_body: Sequence[Any] | None,
    last_throttle: float,
) -> SetpointDecision:
    """PX4's SET_ATTITUDE_TARGET acceptance and type_mask rule, as a pure function.

    Parameters
    ----------
    type_mask : int
        The message's type_mask (8 bits).
    q : sequence
        The quaternion (w, x, y, z) as received.
    body_rates : sequence
        body_roll_rate, body_pitch_rate, body_yaw_rate as received.
    thrust : Any
        The thrust field (used unless ``mask & 64``, or with ``mask & 32``).
    thrust_body : sequence or None
        The thrust_body field (its first entry is the throttle with ``mask & 32``).
    last_throttle : float
        The last accepted throttle (kept by a message that ignores thrust).

    Returns
    -------
    SetpointDecision
        The verdict, what is used, and the values to fly when accepted.
    """
    mask = type_mask
    use_att = not mask & Tm.ATTITUDE_IGNORE
    use_rates = not mask & Tm.BODY_ROLL_RATE_IGNORE and not mask & Tm.BODY_PITCH_RATE_IGNORE
    body_set = bool(mask & Tm.THRUST_BODY_SET)
    use_thrust = not mask & Tm.THROTTLE_IGNORE or body_set
    if not (use_att or use_rates):
        return SetpointDecision(Verdict.IGNORE, use_att, use_rates, use_thrust)
    if body_set:
        tb = thrust_body or [math.nan]
        thrust = tb[0] if tb else math.nan
    reason = ""
    if use_att:
        if len(q) != 4 or not all(math.isfinite(v) for v in q):
            reason = "quaternion not finite"
        elif abs(math.sqrt(sum(v * v for v in q)) - 1.0) > 1e-3:
            reason = "quaternion not unit"
    if not reason and use_rates:
        used = [r for bit, r in zip(_RATE_BITS, body_rates, strict=True) if not mask & bit]
        if not all(_number_ok(r) for r in used):
            reason = "rate not finite"
    if not reason and use_thrust and not (_number_ok(thrust) and 0.0 <= thrust <= 1.0):
        reason = "thrust outside [0, 1]"
    if reason:
        return SetpointDecision(Verdict.REJECT, use_att, use_rates, use_thrust, reason=reason)
    rates = tuple(
        float(r) if not mask & bit else math.nan
        for bit, r in zip(_RATE_BITS, body_rates, strict=True)
    )
    return SetpointDecision(
        Verdict.ACCEPT,
        use_att,
        use_rates,
        use_thrust,
        q_wxyz=(float(q[0]), float(q[1]), float(q[2]), float(q[3])) if use_att else _IDENTITY,
        body_rates_radps=(rates[0], rates[1], rates[2]),
        throttle=float(thrust) if use_thrust else last_throttle,
    )


class SetpointFilter:
    """The shell's offboard setpoint state: the last accepted setpoint and proof of life.

    Attributes
    ----------
    setpoint : AttitudeTarget or None
        The last accepted setpoint.
    last_setpoint_us : int or None
        Sim time of the last setpoint that refreshed proof of life.
    throttle : float
        The last accepted throttle.
    """

    def __init__(self) -> None:
        self.setpoint: AttitudeTarget | None = None
        self.last_setpoint_us: int | None = None
        self.throttle = 0.0

    def on_message(
        self,
        msg: Message,
        now_us: int,
        *,
        enabled: bool,
        system_id: int,
        component_id: int,
        counters: ShellCounters,
    ) -> None:
        """Take or refuse one SET_ATTITUDE_TARGET.

        Parameters
        ----------
        msg : Message
            The SET_ATTITUDE_TARGET.
        now_us : int
            Sim time it arrived.
        enabled : bool
            MAV_FWDEXTSP is 1 (otherwise the message is dropped uncounted).
        system_id, component_id : int
            Our ids (targets other than these and 0 are ignored).
        counters : ShellCounters
            Counts accepted, rejected, other-target and no-thrust setpoints.
        """
        if not enabled:
            return
        f = msg.fields
        ts, tc = f.get("target_system", 0), f.get("target_component", 0)
        if ts not in (0, system_id) or tc not in (0, component_id):
            counters.setpoints_other_target += 1
            return
        mask = px4_round(f.get("type_mask"), 0) & 0xFF
        rates = (f.get("body_roll_rate"), f.get("body_pitch_rate"), f.get("body_yaw_rate"))
        d = decide_attitude_target(
            mask,
            tuple(f.get("q") or ()),
            rates,
            f.get("thrust"),
            f.get("thrust_body"),
            self.throttle,
        )
        if d.verdict is Verdict.IGNORE:
            return
        if d.verdict is Verdict.REJECT:
            counters.setpoints_rejected += 1
            return
        self.throttle = d.throttle
        if d.refreshes_proof_of_life:
            self.last_setpoint_us = now_us  # proof of life (offboard_control_mode)
        else:
            counters.setpoints_no_thrust += 1
        self.setpoint = AttitudeTarget(
            time_us=now_us,
            type_mask=mask,
            q_wxyz=d.q_wxyz,
            body_rates_radps=d.body_rates_radps,
            throttle=d.throttle,
            use_attitude=d.use_attitude,
            use_rates=d.use_rates,
        )
        counters.setpoints_accepted += 1
