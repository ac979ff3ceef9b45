"""The MAVLink link's lifecycle: connect, start (rates, arm, OFFBOARD), finish.

What ``fw-offboard fly`` does::

    link = MavlinkLink(cfg, "udpin:127.0.0.1:14540")
    link.connect()     # autopilot HEARTBEAT within heartbeat_timeout_s, fixed wing only
    link.start()       # message rates, arm, stream setpoints, OFFBOARD, confirm from HEARTBEAT
    run(cfg, link, log)  # the one runner loop: receive() -> controller -> send()
    link.finish()      # clean end: disarm after the stop, or AUTO_LOITER in the air
    # (after Ctrl-C: link.hand_to_hold(), AUTO_LOITER in the air, throttle 0 on the ground)
    link.close()

Every wait pumps the session (hold setpoints while streaming) and is bounded on the link's
clock, scaled by the measured speed factor (:meth:`MavlinkSession.wall_timeout_s`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable

from fw_offboard import px4
from fw_offboard.links import LinkLost
from fw_offboard.links.link_types import AutopilotInfo, MavlinkError
from fw_offboard.links.session import OFFBOARD_CUSTOM_MODE, SAFE_BURST, MavlinkSession
from fw_offboard.mavlink.adapter import (
    MAV_AUTOPILOT_INVALID,
    MAV_TYPE_FIXED_WING,
    MAV_TYPE_GCS,
    MavCmd,
    MavModeFlag,
    MavResult,
    message_id,
)
from fw_offboard.state import VehicleState


def result_name(result: int) -> str:
    """The MAV_RESULT name of a COMMAND_ACK result."""
    try:
        return MavResult(result).name
    except ValueError:
        return f"RESULT_{result}"


_ARMED = MavModeFlag.SAFETY_ARMED
_CUSTOM = MavModeFlag.CUSTOM_MODE_ENABLED


class MavlinkLink(MavlinkSession):
    """The runner's link to a PX4-like autopilot over MAVLink 2 (see the module notes).

    Parameters are :class:`~fw_offboard.links.session.MavlinkSession`'s: ``cfg``, ``url``,
    and the keywords ``options``, ``signing_key``, ``tlog``, ``latency``, ``transport``,
    ``clock`` (``wall_clock``), ``epoch``.
    """

    def connect(self) -> AutopilotInfo:
        """Wait for an autopilot HEARTBEAT (a vehicle, not a GCS) and check it is a fixed wing.

        Raises
        ------
        MavlinkError
            No heartbeat within ``heartbeat_timeout_wall_s``, or the vehicle's MAV_TYPE is
            not fixed wing (1).
        """
        timeout = self.options.heartbeat_timeout_wall_s
        deadline = self._wall() + timeout
        self._gcs_heartbeat(force=True)
        while True:
            while self._queue:
                m = self._queue.popleft()
                if m.name != "HEARTBEAT":
                    continue
                if m["autopilot"] == MAV_AUTOPILOT_INVALID or m["type"] == MAV_TYPE_GCS:
                    continue
                info = AutopilotInfo(
                    m.src_system,
                    m.src_component,
                    int(m["type"]),
                    int(m["autopilot"]),
                    int(m["base_mode"]),
                    int(m["custom_mode"]),
                )
                if info.mav_type != MAV_TYPE_FIXED_WING:
                    raise MavlinkError(
                        f"{self.url}: system {info.system_id} is MAV_TYPE {info.mav_type}, "
                        f"not a fixed wing ({MAV_TYPE_FIXED_WING}); refusing to fly it"
                    )
                self.info = info
                self._base_mode, self._custom_mode = info.base_mode, info.custom_mode
                self._last_progress_wall = self._wall()
                return info
            now = self._wall()
            if now >= deadline:
                raise MavlinkError(
                    f"no autopilot HEARTBEAT on {self.url} within {timeout:g} s"
                    + (" (signed link: is the key right?)" if self.codec.signing else "")
                )
            if now - self._last_gcs_hb_wall >= 1.0:
                self._gcs_heartbeat(force=True)
            self._read(min(0.05, deadline - now))

    def _wait_ack(self, command: int, what: str, *params: float) -> int:
        """Send a COMMAND_LONG until it is acked (streaming holds); returns the result."""
        opts = self.options
        for _ in range(max(1, opts.ack_retries)):
            self._acks.pop(command, None)
            self._command_long(command, *params)
            deadline = self._wall() + self.wall_timeout_s(opts.ack_timeout_s)
            while self._wall() < deadline:
                st = self._next_state(deadline)
                if st is not None and self._streaming:
                    self._send_setpoint(self._hold_command(st))
                result = self._acks.get(command)
                if result is not None and result != MavResult.IN_PROGRESS:
                    return result
        raise MavlinkError(f"{what}: no COMMAND_ACK from {self.url} after {opts.ack_retries} tries")

    def _wait_for(self, pred: Callable[[], bool], autopilot_s: float) -> bool:
        """Pump (streaming holds if streaming) until ``pred()`` or the timeout."""
        start = self._wall()
        deadline = start + self.wall_timeout_s(autopilot_s)
        hard_deadline = start + 3 * self.wall_timeout_s(autopilot_s) + 1.0
        t_end = self._ap_now_ms + autopilot_s * 1000
        while not pred():
            now = self._wall()
            if now >= deadline and (self._ap_now_ms >= t_end or now >= hard_deadline):
                return False
            st = self._next_state(self._wall() + 0.05)
            if st is not None and self._streaming:
                self._send_setpoint(self._hold_command(st))
        return True

    def start(self, check: Callable[[VehicleState], None] | None = None) -> None:
        """Set message rates, arm, stream setpoints, switch to OFFBOARD and confirm it.

        Parameters
        ----------
        check
            Called with the first telemetry state, before anything is armed or switched;
            it raises (a :class:`MavlinkError`) to refuse the vehicle as it is, e.g. a
            landing asked of a vehicle on the runway.

        Raises
        ------
        MavlinkError
            A command refused or not acked, OFFBOARD not confirmed in time, or what
            `check` raised.
        LinkLost
            Telemetry stale while starting.
        """
        if self.info is None:
            self.connect()
        period_us = 1e6 / self.rate_hz
        slow_us = 1e6 / self.options.sensor_rate_hz
        for name, interval in (
            ("ATTITUDE", period_us),
            ("LOCAL_POSITION_NED", period_us),
            ("VFR_HUD", period_us),
            ("EXTENDED_SYS_STATE", slow_us),
        ):
            result = self._wait_ack(
                MavCmd.SET_MESSAGE_INTERVAL,
                f"SET_MESSAGE_INTERVAL {name}",
                message_id(name),
                interval,
            )
            if result != MavResult.ACCEPTED:
                text = f"SET_MESSAGE_INTERVAL {name}: {result_name(result)}"
                self._events.append(self._event("WARNING", text))
        # telemetry must flow before anything else
        if not self._wait_for(lambda: self._last_state is not None, self.options.confirm_timeout_s):
            raise MavlinkError(f"no ATTITUDE/LOCAL_POSITION_NED telemetry from {self.url}")
        if check is not None and self._last_state is not None:
            check(self._last_state)
        self._streaming = True
        if not self._base_mode & _ARMED:
            result = self._wait_ack(MavCmd.COMPONENT_ARM_DISARM, "arm", 1.0)
            if result != MavResult.ACCEPTED:
                raise MavlinkError(f"arming refused by the autopilot: {result_name(result)}")
        t_stream_end = self._ap_now_ms + self.options.stream_before_switch_s * 1000
        self._wait_for(
            lambda: self._ap_now_ms >= t_stream_end, self.options.stream_before_switch_s + 1.0
        )
        result = self._wait_ack(
            MavCmd.DO_SET_MODE, "DO_SET_MODE OFFBOARD", _CUSTOM, px4.MAIN_OFFBOARD, 0
        )
        if result != MavResult.ACCEPTED:
            self._abandon_start()
            raise MavlinkError(f"OFFBOARD refused by the autopilot: {result_name(result)}")
        ok = self._wait_for(
            lambda: self._custom_mode == OFFBOARD_CUSTOM_MODE, self.options.confirm_timeout_s
        )
        if not ok:
            self._abandon_start()
            raise MavlinkError(
                f"OFFBOARD not confirmed by HEARTBEAT within {self.options.confirm_timeout_s:g} s "
                f"(mode {px4.mode_name(self._custom_mode)})"
            )
        if not self._base_mode & _ARMED:
            raise MavlinkError("autopilot disarmed during the OFFBOARD switch")
        self._streaming = False
        self._monitor = True
        text = f"OFFBOARD confirmed, {self.mode} setpoints at {self.rate_hz:g} Hz"
        self._events.append(self._event("INFO", text))

    def _abandon_start(self) -> None:
        """After a refused switch on the ground: disarm (best effort)."""
        self._streaming = False
        st = self._last_state
        if st is not None and st.on_ground:
            with contextlib.suppress(MavlinkError, LinkLost):
                self._wait_ack(MavCmd.COMPONENT_ARM_DISARM, "disarm", 0.0)

    def finish(self) -> str:
        """The clean end after the runner returns: leave OFFBOARD.

        On the ground (after the stop): disarm and check the ACK, streaming thrust-0
        setpoints until it is accepted (PX4 may refuse until its land detector agrees).
        In the air: DO_SET_MODE AUTO_LOITER, streaming trim holds until a HEARTBEAT shows it.

        Returns
        -------
        str
            What was done.

        Raises
        ------
        MavlinkError
            When the autopilot did not accept the end within ``confirm_timeout_s`` (x3 for
            disarming).
        """
        if self.lost_reason is not None or self.info is None:
            return "no clean end: link lost"
        self._monitor = False
        self._streaming = True
        st = self._last_state
        try:
            if st is not None and st.on_ground:
                t_end = self._ap_now_ms + 3000 * self.options.confirm_timeout_s
                last = "no ACK"
                while self._ap_now_ms < t_end:
                    result = self._wait_ack(MavCmd.COMPONENT_ARM_DISARM, "disarm", 0.0)
                    if result == MavResult.ACCEPTED:
                        # disarmed: no more setpoints; the autopilot (fw-sim
                        # --exit-after-stop) may go quiet now, which is not a loss
                        self._streaming, self._stale_ok = False, True
                        ok = self._wait_for(
                            lambda: not self._base_mode & _ARMED, self.options.confirm_timeout_s
                        )
                        seen = "HEARTBEAT confirmed" if ok else "no HEARTBEAT after"
                        return f"disarmed on the runway (ACK ACCEPTED, {seen})"
                    last = result_name(result)
                    self._wait_for(lambda: False, 0.5)
                raise MavlinkError(f"disarm not accepted after the stop ({last})")
            self._loiter()
            return "switched to AUTO_LOITER"
        finally:
            self._streaming = False
            self._commanding = False

    def _loiter(self) -> None:
        """DO_SET_MODE AUTO_LOITER (1, 4, 3), streaming trim holds until a HEARTBEAT shows it."""
        result = self._wait_ack(
            MavCmd.DO_SET_MODE,
            "DO_SET_MODE AUTO_LOITER",
            _CUSTOM,
            px4.MAIN_AUTO,
            px4.SUB_AUTO_LOITER,
        )
        if result != MavResult.ACCEPTED:
            raise MavlinkError(f"AUTO_LOITER refused by the autopilot: {result_name(result)}")
        loiter = px4.custom_mode(px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)
        if not self._wait_for(lambda: self._custom_mode == loiter, self.options.confirm_timeout_s):
            raise MavlinkError(
                f"AUTO_LOITER not confirmed (mode {px4.mode_name(self._custom_mode)})"
            )

    def hand_to_hold(self) -> str:
        """After an interrupt: hand the vehicle to PX4 rather than leave it to a failsafe.

        In the air: DO_SET_MODE AUTO_LOITER (PX4's Hold: base mode 1 = custom, main mode 4
        = AUTO, sub mode 3 = LOITER), streaming trim holds until a HEARTBEAT shows it, so
        the autopilot never sees the offboard signal stop while in OFFBOARD. On the ground:
        throttle 0 (a burst, as for a lost link), commanding stopped.

        Returns
        -------
        str
            What was done.

        Raises
        ------
        MavlinkError
            AUTO_LOITER refused or not confirmed within ``confirm_timeout_s``.
        """
        if self.lost_reason is not None or self.info is None:
            return "no hand-over: link lost"
        if not self._base_mode & _ARMED:
            return "disarmed: nothing to hand over"
        self._monitor = False
        st = self._last_state
        try:
            if st is not None and st.on_ground:
                cut = self._hold_command(st, thrust_override=0.0)
                for _ in range(SAFE_BURST):
                    self._send_setpoint(cut)
                return "on the ground: throttle 0 sent, commanding stopped"
            self._streaming = True
            self._loiter()
            return "in the air: handed to PX4's Hold (AUTO_LOITER, confirmed by HEARTBEAT)"
        finally:
            self._streaming = False
            self._commanding = False


__all__ = ["MavlinkLink", "result_name"]
