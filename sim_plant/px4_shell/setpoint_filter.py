"""The offboard setpoint filter: which SET_ATTITUDE_TARGET the shell takes, and how.

Dropped unless MAV_FWDEXTSP is 1. Setpoints for another system or component (target not
ours and not 0) are ignored (counted). What PX4 does with the rest is PX4's rule, stated
once in :func:`fw_offboard.px4_setpoint.decide_attitude_target` (shared with the offboard
link's pre-check): attitude or body rates by type_mask, attitude winning when both are
given; an invalid used value rejects the whole message without touching the vehicle
(counted); a message with no thrust source neither refreshes proof of life nor replaces
the setpoint being flown (PX4 PR #27627; counted); every accepted message refreshes proof
of life, in any mode.
"""

from __future__ import annotations

from fw_offboard.mavlink.adapter import Message
from fw_offboard.px4_setpoint import Verdict, decide_attitude_target
from sim_plant.attitude_loop import AttitudeTarget
from sim_plant.px4_shell.fields import px4_round
from sim_plant.px4_shell.outputs import ShellCounters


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
        d = decide_attitude_target(mask, f.get("q"), rates, f.get("thrust"), f.get("thrust_body"))
        if d.verdict is Verdict.NO_SETPOINT:
            return
        if d.verdict is Verdict.REJECTED:
            counters.setpoints_rejected += 1
            return
        if d.verdict is Verdict.NO_THRUST:  # the last setpoint and throttle are flown on
            counters.setpoints_no_thrust += 1
            return
        self.throttle = d.throttle
        self.last_setpoint_us = now_us  # proof of life (offboard_control_mode)
        self.setpoint = AttitudeTarget(
            time_us=now_us,
            type_mask=mask,
            q_wxyz=d.q_wxyz,
            body_rates_radps=d.body_rates_radps,
            throttle=d.throttle,
            use_attitude=d.use_attitude,
            use_rates=d.rates_given,
        )
        counters.setpoints_accepted += 1
