"""The shell's mode machine: PX4 modes, mode switches, arming and disarming.

``custom_mode = main << 16 | sub << 24``. Implemented: OFFBOARD (6), AUTO_LOITER (4/3,
"Hold") and AUTO_LAND (4/6); a switch to any other mode is TEMPORARILY_REJECTED with a
STATUSTEXT (the manual modes need RC; AUTO_TAKEOFF/MISSION/RTL are not implemented). Boot
mode is AUTO_LOITER. Arming runs PX4-like preflight checks (:meth:`ModeMachine.arm_refusal`);
disarming in the air needs param2 = 21196 (forced). The command target rule and the
COMMAND_ACK and AUTOPILOT_VERSION replies are here too; the shell dispatches the commands.
"""

from __future__ import annotations

from fw_offboard.mavlink.adapter import (
    MavModeFlag,
    MavResult,
    MavState,
)
from fw_offboard.px4 import (  # PX4 mode numbers, kept in one place
    MAIN_ACRO,
    MAIN_ALTCTL,
    MAIN_AUTO,
    MAIN_MANUAL,
    MAIN_OFFBOARD,
    MAIN_POSCTL,
    MAIN_STABILIZED,
    SUB_AUTO_LAND,
    SUB_AUTO_LOITER,
    custom_mode,
)
from sim_plant.dynamics import Forces, PlantState
from sim_plant.px4_shell.fields import px4_round
from sim_plant.px4_shell.outputs import SEV_CRITICAL, EventLog, Outgoing

#: A PX4 mode as (main, sub); sub is 0 outside AUTO.
Mode = tuple[int, int]
OFFBOARD: Mode = (MAIN_OFFBOARD, 0)
AUTO_LOITER: Mode = (MAIN_AUTO, SUB_AUTO_LOITER)
AUTO_LAND: Mode = (MAIN_AUTO, SUB_AUTO_LAND)
MANUAL: Mode = (MAIN_MANUAL, 0)

#: COMPONENT_ARM_DISARM param2 that forces a disarm in the air (PX4's magic number).
FORCE_MAGIC = 21196


class ModeMachine:
    """Mode, arming and failsafe state, and the rules that change them.

    Parameters
    ----------
    events : EventLog
        Where STATUSTEXTs (and their log events) are made.
    airborne : bool
        Start armed and frozen in the air (the landing scenario).

    Attributes
    ----------
    mode : tuple of int
        (main, sub) of the current mode.
    armed, frozen, terminated : bool
        Armed; held frozen until a mode change or arming; flight terminated.
    failsafe : str or None
        The active failsafe's reason.
    hold_alt_m : float
        The altitude AUTO_LOITER holds.
    """

    def __init__(self, events: EventLog, *, airborne: bool = False) -> None:
        self.events = events
        self.armed = airborne
        self.mode: Mode = AUTO_LOITER
        self.frozen = airborne
        self.failsafe: str | None = None
        self.terminated = False
        self.hold_alt_m = 0.0

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT custom_mode of the current mode."""
        return custom_mode(*self.mode)

    @property
    def base_mode(self) -> int:
        """HEARTBEAT base_mode: CUSTOM_MODE_ENABLED, and the control flags of the mode."""
        bm = MavModeFlag.CUSTOM_MODE_ENABLED
        if self.mode[0] == MAIN_AUTO:
            bm |= MavModeFlag.AUTO_ENABLED | MavModeFlag.GUIDED_ENABLED
            bm |= MavModeFlag.STABILIZE_ENABLED
        elif self.mode[0] == MAIN_OFFBOARD:
            bm |= MavModeFlag.STABILIZE_ENABLED
        if self.armed:
            bm |= MavModeFlag.SAFETY_ARMED
        return int(bm)

    @property
    def system_status(self) -> int:
        """STANDBY disarmed, ACTIVE armed, CRITICAL armed with a failsafe, or TERMINATION."""
        if self.terminated:
            return int(MavState.FLIGHT_TERMINATION)
        if not self.armed:
            return int(MavState.STANDBY)
        return int(MavState.CRITICAL if self.failsafe else MavState.ACTIVE)

    def set_mode(
        self,
        base_mode: int,
        main: int,
        sub: int,
        out: list[Outgoing],
        *,
        offboard_ok: bool,
        alt_m: float,
    ) -> MavResult:
        """DO_SET_MODE / SET_MODE: switch mode if its requirements hold.

        Parameters
        ----------
        base_mode, main, sub : int
            The request (acted on only with CUSTOM_MODE_ENABLED in base_mode).
        out : list of Outgoing
            Receives the STATUSTEXT of a refusal.
        offboard_ok : bool
            Whether proof of life holds now (OFFBOARD needs it).
        alt_m : float
            The plant's altitude (AUTO_LOITER holds it).

        Returns
        -------
        MavResult
            ACCEPTED or TEMPORARILY_REJECTED.
        """
        if not base_mode & MavModeFlag.CUSTOM_MODE_ENABLED:
            return MavResult.TEMPORARILY_REJECTED
        if main == MAIN_AUTO and sub == 0:
            sub = SUB_AUTO_LOITER  # PX4 reads AUTO without a sub-mode as the default (Hold)
        wanted = (main, sub if main == MAIN_AUTO else 0)
        if wanted == OFFBOARD:
            if not offboard_ok:
                text = "Switching to Offboard is currently not available"
                out.append(self.events.text(text, SEV_CRITICAL))
                return MavResult.TEMPORARILY_REJECTED
        elif wanted == AUTO_LOITER:
            self.hold_alt_m = alt_m
        elif wanted == AUTO_LAND:
            pass
        elif main in (MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_ACRO, MAIN_STABILIZED):
            text = "Mode not available: no manual control (RC)"
            out.append(self.events.text(text, SEV_CRITICAL))
            return MavResult.TEMPORARILY_REJECTED
        else:
            out.append(self.events.text("Mode not available in fw-sim", SEV_CRITICAL))
            return MavResult.TEMPORARILY_REJECTED
        if wanted != self.mode:
            self.mode = wanted
            self.failsafe = None  # a mode change clears a failsafe, as PX4's clear condition
        self.frozen = False
        return MavResult.ACCEPTED

    def arm_disarm(
        self,
        p: list[float],
        out: list[Outgoing],
        *,
        plant: PlantState,
        forces: Forces | None,
        landed: bool,
        offboard_ok: bool,
    ) -> MavResult:
        """COMPONENT_ARM_DISARM with params ``p`` (param1 1 arm, 0 disarm; param2 force).

        Parameters
        ----------
        p : list of float
            The command's seven params (NaN where not numeric).
        out : list of Outgoing
            Receives the STATUSTEXTs.
        plant, forces : PlantState, Forces or None
            The plant now, for the preflight check.
        landed : bool
            The land detector's verdict (disarming needs it, unless forced).
        offboard_ok : bool
            Whether proof of life holds now.

        Returns
        -------
        MavResult
            ACCEPTED or TEMPORARILY_REJECTED.
        """
        action = px4_round(p[0], -1)
        forced = px4_round(p[1], 0) == FORCE_MAGIC
        if action == 1:
            if self.armed:
                return MavResult.ACCEPTED
            reason = self.arm_refusal(plant, forces, offboard_ok)
            if reason:
                out.append(self.events.text(f"Arming denied: {reason}", SEV_CRITICAL))
                return MavResult.TEMPORARILY_REJECTED
            self.armed = True
            self.frozen = False
            self.terminated = False
            out.append(self.events.text("Armed by external command"))
            return MavResult.ACCEPTED
        if action == 0:
            if not self.armed:
                return MavResult.ACCEPTED
            if not landed and not forced:
                out.append(self.events.text("Disarming denied: not landed", SEV_CRITICAL))
                return MavResult.TEMPORARILY_REJECTED
            self.disarm(out, "Disarmed by external command")
            return MavResult.ACCEPTED
        return MavResult.TEMPORARILY_REJECTED

    def arm_refusal(
        self, plant: PlantState, forces: Forces | None, offboard_ok: bool
    ) -> str | None:
        """Why arming is refused now, or None (the preflight checks)."""
        # PX4's land detector says "landed" whenever disarmed, so the preflight check looks
        # at the vehicle itself: on the runway and not rolling.
        at_rest = plant.on_ground and (forces is None or abs(forces.ground_speed_mps) < 0.2)
        if not at_rest:
            return "not landed (on the runway, at rest)"
        if self.failsafe:
            return f"failsafe active ({self.failsafe})"
        if self.mode == AUTO_LAND:
            return "not in a mode that allows arming"
        if self.mode == OFFBOARD and not offboard_ok:
            return "offboard signal lost"
        return None

    def disarm(self, out: list[Outgoing], text: str) -> None:
        """Disarm, unfreeze, clear a failsafe, and say ``text``."""
        self.armed = False
        self.frozen = False
        self.failsafe = None
        out.append(self.events.text(text))
