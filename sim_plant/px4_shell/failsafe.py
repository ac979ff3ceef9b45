"""The offboard-loss failsafe: proof of life (COM_OF_LOSS_T) and its action (COM_OBL_RC_ACT).

In OFFBOARD, no accepted setpoint for more than COM_OF_LOSS_T s triggers the COM_OBL_RC_ACT
failsafe: 0 Position, 1 Altitude, 2 Stabilized, 3 Return and 5 Hold all fly the shell's hold
(at the altitude where the failsafe began), shown as AUTO_LOITER; 4 Land flies AUTO_LAND;
6 Terminate cuts the outputs (MANUAL, system_status FLIGHT_TERMINATION); 7 Disarm disarms.
A failsafe is announced in STATUSTEXT and clears on a mode change or disarm.
"""

from __future__ import annotations

from dataclasses import dataclass

from sim_plant.px4_shell.mode_machine import AUTO_LAND, AUTO_LOITER, MANUAL, Mode, ModeMachine
from sim_plant.px4_shell.outputs import SEV_CRITICAL, Outgoing, ShellCounters


def offboard_signal_ok(last_setpoint_us: int | None, now_us: int, timeout_s: float) -> bool:
    """Proof of life: an accepted setpoint within ``timeout_s`` (COM_OF_LOSS_T).

    Parameters
    ----------
    last_setpoint_us : int or None
        Sim time of the last setpoint that refreshed proof of life (None: never).
    now_us : int
        Sim time now.
    timeout_s : float
        COM_OF_LOSS_T.

    Returns
    -------
    bool
        Whether the offboard signal is alive.
    """
    if last_setpoint_us is None:
        return False
    return now_us - last_setpoint_us <= timeout_s * 1e6


@dataclass(frozen=True, slots=True)
class OffboardLossAction:
    """What an offboard loss does, for one COM_OBL_RC_ACT value.

    Attributes
    ----------
    mode : tuple of int
        The mode the vehicle switches to.
    name : str
        The action's name in the STATUSTEXT.
    terminate, disarm, hold_here : bool
        Cut the outputs; disarm; hold the altitude where the failsafe began.
    """

    mode: Mode
    name: str
    terminate: bool = False
    disarm: bool = False
    hold_here: bool = False


def offboard_loss_action(com_obl_rc_act: int) -> OffboardLossAction:
    """The action for a COM_OBL_RC_ACT value (anything not 4, 6 or 7 holds)."""
    if com_obl_rc_act == 4:
        return OffboardLossAction(AUTO_LAND, "Land")
    if com_obl_rc_act == 6:
        return OffboardLossAction(MANUAL, "Terminate", terminate=True)
    if com_obl_rc_act == 7:
        return OffboardLossAction(AUTO_LOITER, "Disarm", disarm=True)
    return OffboardLossAction(AUTO_LOITER, "Hold", hold_here=True)


def trigger_offboard_loss(
    modes: ModeMachine,
    com_obl_rc_act: int,
    alt_m: float,
    counters: ShellCounters,
    out: list[Outgoing],
) -> None:
    """Apply the offboard-loss failsafe to ``modes`` and announce it.

    Parameters
    ----------
    modes : ModeMachine
        The shell's mode state (changed in place).
    com_obl_rc_act : int
        The action parameter, rounded.
    alt_m : float
        The plant's altitude now (a hold keeps it).
    counters : ShellCounters
        Counts the loss.
    out : list of Outgoing
        Receives the STATUSTEXT.
    """
    counters.offboard_losses += 1
    action = offboard_loss_action(com_obl_rc_act)
    modes.mode = action.mode
    if action.terminate:
        modes.terminated = True
    if action.hold_here:
        modes.hold_alt_m = alt_m
    modes.failsafe = "offboard signal lost"
    text = f"Failsafe: offboard lost, {action.name} (COM_OBL_RC_ACT={com_obl_rc_act})"
    out.append(modes.events.text(text, SEV_CRITICAL))
    if action.disarm:
        modes.armed = False
        modes.failsafe = None
