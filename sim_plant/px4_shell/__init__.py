"""The PX4-like autopilot shell around the plant, as a pure state machine.

No sockets and no clock: every method takes the sim time (``now_us``, microseconds since
boot) and returns the messages to send as :class:`Outgoing` values. The server turns
datagrams into :class:`~fw_offboard.mavlink.adapter.Message` values, hands them to
:meth:`Px4Shell.handle`, calls :meth:`Px4Shell.step` every physics step for the plant inputs,
and :meth:`Px4Shell.telemetry` for the streams that are due.

What it implements, after PX4 (``px4-facts.md`` sections 1 to 3):

Modes
    ``custom_mode = main << 16 | sub << 24``. Implemented: OFFBOARD (6), AUTO_LOITER (4/3,
    "Hold") and AUTO_LAND (4/6). The manual modes (MANUAL, ALTCTL, POSCTL, ACRO, STABILIZED)
    need RC, which the sim has not, and AUTO_TAKEOFF/MISSION/RTL are not implemented: a switch
    to any of them is TEMPORARILY_REJECTED, as PX4 rejects a mode whose requirements fail.
    Boot mode is AUTO_LOITER.
Mode switch
    DO_SET_MODE (param1 base_mode, acted on only with CUSTOM_MODE_ENABLED; param2 main;
    param3 sub) over COMMAND_LONG or COMMAND_INT, and SET_MODE (custom_mode unpacked the same
    way, acked as DO_SET_MODE like PX4 does). OFFBOARD is refused (TEMPORARILY_REJECTED and a
    STATUSTEXT) without a setpoint received within COM_OF_LOSS_T.
Arming (COMPONENT_ARM_DISARM)
    Preflight checks, each refusal TEMPORARILY_REJECTED with a STATUSTEXT: the vehicle must
    be on the runway at rest (ground speed < 0.2 m/s; PX4's land detector alone would not do,
    it says landed whenever disarmed), no failsafe may be active, the mode must
    allow arming (not AUTO_LAND; OFFBOARD only with a live setpoint stream). Arming when
    armed is ACCEPTED. Disarming in the air needs param2 = 21196 (forced), as PX4. param1
    other than 0 or 1 is TEMPORARILY_REJECTED. No auto-disarm on the ground (PX4's
    COM_DISARM_PRFLT/COM_DISARM_LAND would disarm this slow airframe during its take-off roll,
    since its lift-off speed is below LNDFW_AIRSPD_MAX); AUTO_LAND disarms once landed.
Command results
    FAILED for a wrong target (target_system not ours, or target_component neither ours nor
    0; REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES and REQUEST_PROTOCOL_VERSION also take
    target_system 0), UNSUPPORTED for a command not implemented, DENIED for REQUEST_MESSAGE of
    a message it cannot send (as PX4), FAILED for SET_MESSAGE_INTERVAL of a message it cannot
    stream. Commands from our own system and component are ignored.
Offboard
    Every accepted SET_ATTITUDE_TARGET refreshes proof of life in any mode (PX4 publishes
    offboard_control_mode whatever the mode); the setpoint is flown only in OFFBOARD. In
    OFFBOARD, no accepted setpoint for more than COM_OF_LOSS_T s triggers the COM_OBL_RC_ACT
    failsafe: 0 Position, 1 Altitude, 2 Stabilized, 3 Return and 5 Hold all fly the shell's
    hold (level at the altitude where the failsafe began, at FW_AIRSPD_TRIM; on the runway:
    throttle idle, nose down, roll to a stop), shown as AUTO_LOITER; 4 Land flies AUTO_LAND (a
    shallow descent, a flare and a disarm once landed); 6 Terminate cuts the throttle and
    damps the pitch rate (system_status FLIGHT_TERMINATION); 7 Disarm disarms. A failsafe
    shows system_status CRITICAL while armed and is announced in STATUSTEXT; it clears on a
    mode change or disarm (PX4 does not return to OFFBOARD by itself).
SET_ATTITUDE_TARGET
    Dropped unless MAV_FWDEXTSP is 1. Setpoints for another system or component (target not
    ours and not 0) are ignored (counted). type_mask: attitude used when ``!(mask & 128)``,
    body rates when ``!(mask & 1) && !(mask & 2)``, thrust unless ``mask & 64`` (with
    ``mask & 32`` thrust_body[0] is the throttle); attitude wins when both are given. A
    quaternion the mask says to use that is NaN/inf or not unit (``|norm - 1| > 1e-3``), a
    non-finite used rate, or a thrust outside [0, 1] or non-finite rejects the whole message
    without touching the vehicle (counted). A message ignoring thrust keeps the last throttle
    and does not refresh proof of life (PX4 PR #27627).
Parameters
    PARAM_REQUEST_LIST, PARAM_REQUEST_READ (by id or index) and PARAM_SET, each answered by
    PARAM_VALUE; INT32 values use PX4's bytewise encoding. A rejected set (out of range,
    non-finite, read-only) answers with the unchanged value. See :data:`PARAMS`.
Layout
    ``params`` (parameter server), ``mode_machine`` (modes, arming), ``commands`` (command
    basics and replies), ``setpoint_filter`` (SET_ATTITUDE_TARGET acceptance),
    ``failsafe`` (offboard loss), ``hold_land`` (the shell's own controller), ``outputs``
    (messages, events, counters) and ``shell`` (:class:`Px4Shell`, which wires them).
"""

from __future__ import annotations

from sim_plant.px4_shell.commands import CAPABILITIES
from sim_plant.px4_shell.failsafe import (
    OffboardLossAction,
    offboard_loss_action,
    offboard_signal_ok,
)
from sim_plant.px4_shell.hold_land import Control, hold_land_setpoint, shell_control
from sim_plant.px4_shell.mode_machine import (
    AUTO_LAND,
    AUTO_LOITER,
    FORCE_MAGIC,
    MANUAL,
    OFFBOARD,
    ModeMachine,
)
from sim_plant.px4_shell.outputs import (
    SEV_CRITICAL,
    SEV_INFO,
    SEV_NOTICE,
    SEV_WARNING,
    EventLog,
    Outgoing,
    ShellCounters,
)
from sim_plant.px4_shell.params import PARAMS, ParamServer, ParamSpec
from sim_plant.px4_shell.setpoint_filter import SetpointFilter
from sim_plant.px4_shell.shell import Px4Shell

__all__ = [
    "AUTO_LAND",
    "AUTO_LOITER",
    "CAPABILITIES",
    "FORCE_MAGIC",
    "MANUAL",
    "OFFBOARD",
    "PARAMS",
    "SEV_CRITICAL",
    "SEV_INFO",
    "SEV_NOTICE",
    "SEV_WARNING",
    "Control",
    "EventLog",
    "ModeMachine",
    "OffboardLossAction",
    "Outgoing",
    "ParamServer",
    "ParamSpec",
    "Px4Shell",
    "SetpointFilter",
    "ShellCounters",
    "hold_land_setpoint",
    "offboard_loss_action",
    "offboard_signal_ok",
    "shell_control",
]
