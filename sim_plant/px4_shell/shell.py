"""The shell itself: :class:`Px4Shell` wires its parts to the plant and to MAVLink.

It owns the sim-time clock of its events, dispatches each decoded message to the part that
handles it, runs the failsafe and land detector every physics step, and builds telemetry.
"""

from __future__ import annotations

from collections.abc import Callable

from fw_offboard.airframe import stall_speed_mps
from fw_offboard.config import Config
from fw_offboard.mavlink.adapter import MavCmd, MavResult, Message
from fw_offboard.px4 import unpack_custom_mode
from fw_offboard.records import EventRecord
from sim_plant.attitude_loop import AttitudeTarget
from sim_plant.dynamics import Forces, PlantInputs, PlantState
from sim_plant.px4_shell.commands import (
    MSG_AUTOPILOT_VERSION,
    MSG_MESSAGE_INTERVAL,
    MSG_NAMES,
    autopilot_version,
    command_ack,
    command_params,
    command_target_ok,
    message_interval,
    mission_count_reply,
    timesync_reply,
)
from sim_plant.px4_shell.failsafe import offboard_signal_ok, trigger_offboard_loss
from sim_plant.px4_shell.fields import px4_round
from sim_plant.px4_shell.hold_land import Control, shell_control
from sim_plant.px4_shell.mode_machine import AUTO_LAND, OFFBOARD, Mode, ModeMachine
from sim_plant.px4_shell.outputs import SEV_INFO, EventLog, Outgoing, ShellCounters
from sim_plant.px4_shell.params import ParamServer, land_detector_params, loop_gains
from sim_plant.px4_shell.setpoint_filter import SetpointFilter
from sim_plant.state_errors import ESTIMATED_STREAMS, StateErrors, estimated_input
from sim_plant.telemetry import (
    MAV_LANDED_STATE_IN_AIR,
    MAV_LANDED_STATE_ON_GROUND,
    Home,
    LandDetector,
    StreamRates,
    TelemetryInput,
    builders,
)


class Px4Shell:
    """The PX4-like autopilot shell (see :mod:`sim_plant.px4_shell` for the behaviour).

    Parameters
    ----------
    cfg : Config
        Airframe, environment and sim steps (the plant's truth; the hold controller uses it
        as its model).
    airborne : bool
        Start armed in the air (the landing scenario), held frozen until a mode change.
    system_id, component_id : int
        Our MAVLink ids (PX4: 1, 1).
    home : Home
        Home position for the global telemetry.
    params : dict of str to float, optional
        Initial values overriding :data:`PARAMS` defaults.
    speed_factor : float
        The server's speed factor (shown as SIM_SPEED).
    """

    def __init__(
        self,
        cfg: Config,
        *,
        airborne: bool = False,
        system_id: int = 1,
        component_id: int = 1,
        home: Home | None = None,
        params: dict[str, float] | None = None,
        speed_factor: float = 1.0,
    ) -> None:
        self.cfg = cfg
        self.system_id = system_id
        self.component_id = component_id
        self.home = home or Home()
        af = cfg.airframe
        self.v_stall_mps = stall_speed_mps(af, cfg.environment)
        fixed = {
            "MAV_SYS_ID": system_id,
            "MAV_COMP_ID": component_id,
            "SIM_SPEED": speed_factor,
            "SIM_PHYS_DT": cfg.sim.physics_dt_s,
            "SIM_MASS": af.mass_kg,
            "SIM_T_MAX": af.thrust_max_n,
            "SIM_WING_AREA": af.wing_area_m2,
            "SIM_CL_MAX": af.cl_max,
            "SIM_MU_ROLL": af.mu_roll,
            "SIM_V_STALL": round(self.v_stall_mps, 4),
        }
        self.param_server = ParamServer(fixed, params, on_change=self._params_changed)
        #: Parameter values by name (the parameter server's own dict).
        self.params = self.param_server.values
        self.gains = loop_gains(self.params)
        self.land_params = land_detector_params(self.params)
        self.rates = StreamRates()
        self._builders = builders(self.home)
        self.state_errors = StateErrors(cfg.sensors)  # the estimator's noise and latency

        self._log = EventLog()
        self.modes = ModeMachine(self._log, airborne=airborne)
        self.setpoints = SetpointFilter()
        self.counters = ShellCounters()
        self.control = Control()
        self.land_detector = LandDetector(landed=not airborne)
        self._next_land_us = 0
        # The plant as last observed (observe_plant / step); names kept for older callers.
        self._plant = PlantState()
        self._forces: Forces | None = None

    # --- parameters ----------------------------------------------------------------------

    def _params_changed(self) -> None:
        self.gains = loop_gains(self.params)
        self.land_params = land_detector_params(self.params)

    def set_param(self, name: str, value: float) -> bool:
        """Set a parameter in-process (as PARAM_SET would); False if refused."""
        return self.param_server.set(name, value)

    # --- status --------------------------------------------------------------------------

    @property
    def armed(self) -> bool:
        """Whether the vehicle is armed."""
        return self.modes.armed

    @property
    def mode(self) -> Mode:
        """(main, sub) of the current PX4 mode."""
        return self.modes.mode

    @property
    def frozen(self) -> bool:
        """Held frozen (the airborne start) until a mode change or arming."""
        return self.modes.frozen

    @property
    def failsafe(self) -> str | None:
        """The active failsafe's reason, or None."""
        return self.modes.failsafe

    @property
    def terminated(self) -> bool:
        """Whether flight termination cut the outputs."""
        return self.modes.terminated

    @property
    def hold_alt_m(self) -> float:
        """The altitude AUTO_LOITER holds."""
        return self.modes.hold_alt_m

    @property
    def setpoint(self) -> AttitudeTarget | None:
        """The last accepted offboard setpoint."""
        return self.setpoints.setpoint

    @property
    def last_setpoint_us(self) -> int | None:
        """Sim time of the last setpoint that refreshed proof of life."""
        return self.setpoints.last_setpoint_us

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT custom_mode of the current mode."""
        return self.modes.custom_mode

    @property
    def base_mode(self) -> int:
        """HEARTBEAT base_mode: CUSTOM_MODE_ENABLED, and the control flags of the mode."""
        return self.modes.base_mode

    @property
    def system_status(self) -> int:
        """STANDBY disarmed, ACTIVE armed, CRITICAL armed with a failsafe, or TERMINATION."""
        return self.modes.system_status

    @property
    def landed(self) -> bool:
        """The land detector's verdict."""
        return self.land_detector.landed

    @property
    def offboard(self) -> bool:
        """Whether the vehicle is in OFFBOARD."""
        return self.modes.mode == OFFBOARD

    def offboard_signal_ok(self, now_us: int) -> bool:
        """Proof of life: an accepted setpoint within COM_OF_LOSS_T."""
        return offboard_signal_ok(
            self.setpoints.last_setpoint_us, now_us, self.params["COM_OF_LOSS_T"]
        )

    @property
    def events(self) -> list[EventRecord]:
        """Events since the last :meth:`drain_events`."""
        return self._log.events

    def statustext(self, text: str, severity: int = SEV_INFO) -> Outgoing:
        """A STATUSTEXT (at most 50 characters), also kept in :attr:`events`."""
        return self._log.text(text, severity)

    def drain_events(self) -> list[EventRecord]:
        """Events since the last call, oldest first, for the log.

        Each is a :class:`~fw_offboard.records.EventRecord` stamped with the sim time of the
        call that produced it (``handle``, ``step``, or the last of them before
        ``statustext``/``on_contact``).
        """
        return self._log.drain()

    # --- the plant -----------------------------------------------------------------------

    def observe_plant(self, state: PlantState, forces: Forces) -> None:
        """Tell the shell the plant's state and forces now, outside :meth:`step`.

        A host calls it once the plant exists (before the first step) and after each
        physics step, before :meth:`telemetry`, so that telemetry, REQUEST_MESSAGE replies
        and the arming check see the plant as it is.

        Parameters
        ----------
        state : PlantState
            The plant's state.
        forces : Forces
            The forces and derived speeds at that state.
        """
        self._plant, self._forces = state, forces

    # --- incoming messages ---------------------------------------------------------------

    def handle(self, msg: Message, now_us: int) -> list[Outgoing]:
        """React to one decoded message; returns the replies.

        Never raises on field values (NaN, out of range, garbage ids are refused).
        """
        self._log.now_us = now_us
        if msg.src_system == self.system_id and msg.src_component == self.component_id:
            return []  # our own messages echoed back
        handler = _HANDLERS.get(msg.name)
        if handler is None:
            return []
        return handler(self, msg, now_us)

    def _on_command(self, msg: Message, now_us: int) -> list[Outgoing]:
        command = px4_round(msg.get("command"), 0)
        p = command_params(msg)
        self.counters.commands += 1
        if not command_target_ok(command, msg, self.system_id, self.component_id):
            self.counters.commands_wrong_target += 1
            return [command_ack(msg, command, MavResult.FAILED)]
        out: list[Outgoing] = []
        result = self._command(command, p, now_us, out)
        return [command_ack(msg, command, result), *out]

    def _command(self, command: int, p: list[float], now_us: int, out: list[Outgoing]) -> int:
        if command == MavCmd.COMPONENT_ARM_DISARM:
            return self.modes.arm_disarm(
                p,
                out,
                plant=self._plant,
                forces=self._forces,
                landed=self.landed,
                offboard_ok=self.offboard_signal_ok(now_us),
            )
        if command == MavCmd.DO_SET_MODE:
            base, main, sub = px4_round(p[0], 0), px4_round(p[1], 0), px4_round(p[2], 0)
            return self._set_mode(base, main, sub, now_us, out)
        if command == MavCmd.SET_MESSAGE_INTERVAL:
            name = MSG_NAMES.get(px4_round(p[0], -1))
            interval = px4_round(p[1], -2)
            if name is None or interval < -1:
                return MavResult.FAILED
            ok = self.rates.set_interval(name, interval, now_us)
            return MavResult.ACCEPTED if ok else MavResult.FAILED
        if command == MavCmd.GET_MESSAGE_INTERVAL:
            out.append(message_interval(px4_round(p[0], -1), self.rates))
            return MavResult.ACCEPTED
        if command == MavCmd.REQUEST_MESSAGE:
            return self._request_message(px4_round(p[0], -1), now_us, out)
        if command == MavCmd.REQUEST_AUTOPILOT_CAPABILITIES:
            out.append(self.autopilot_version())
            return MavResult.ACCEPTED
        return MavResult.UNSUPPORTED

    def _set_mode(
        self, base_mode: int, main: int, sub: int, now_us: int, out: list[Outgoing]
    ) -> int:
        return self.modes.set_mode(
            base_mode,
            main,
            sub,
            out,
            offboard_ok=self.offboard_signal_ok(now_us),
            alt_m=self._plant.alt_m,
        )

    def _request_message(self, msg_id: int, now_us: int, out: list[Outgoing]) -> int:
        if msg_id == MSG_AUTOPILOT_VERSION:
            out.append(self.autopilot_version())
            return MavResult.ACCEPTED
        if msg_id == MSG_MESSAGE_INTERVAL:
            return MavResult.DENIED  # needs param2 = the id; handled via GET_MESSAGE_INTERVAL
        name = MSG_NAMES.get(msg_id)
        if name is not None and name in self._builders and self._forces is not None:
            out.append(Outgoing(name, self._builders[name](self._telemetry_input(now_us))))
            return MavResult.ACCEPTED
        return MavResult.DENIED

    def autopilot_version(self) -> Outgoing:
        """AUTOPILOT_VERSION with PX4's capability bits (the ones this shell honours)."""
        return autopilot_version()

    def _on_set_mode(self, msg: Message, now_us: int) -> list[Outgoing]:
        if msg.get("target_system") != self.system_id:
            return []
        main, sub = unpack_custom_mode(px4_round(msg.get("custom_mode"), 0) & 0xFFFFFFFF)
        out: list[Outgoing] = []
        result = self._set_mode(px4_round(msg.get("base_mode"), 0), main, sub, now_us, out)
        return [command_ack(msg, MavCmd.DO_SET_MODE, result), *out]

    def _on_attitude_target(self, msg: Message, now_us: int) -> list[Outgoing]:
        self.setpoints.on_message(
            msg,
            now_us,
            enabled=px4_round(self.params["MAV_FWDEXTSP"], 0) == 1,
            system_id=self.system_id,
            component_id=self.component_id,
            counters=self.counters,
        )
        return []

    def _on_param_request_list(self, msg: Message, now_us: int) -> list[Outgoing]:
        return self.param_server.on_request_list(msg, self.system_id, self.component_id)

    def _on_param_request_read(self, msg: Message, now_us: int) -> list[Outgoing]:
        return self.param_server.on_request_read(msg, self.system_id, self.component_id)

    def _on_param_set(self, msg: Message, now_us: int) -> list[Outgoing]:
        return self.param_server.on_set(msg, self.system_id, self.component_id)

    # --- stepping ------------------------------------------------------------------------

    def step(
        self, now_us: int, plant: PlantState, forces: Forces
    ) -> tuple[PlantInputs, list[Outgoing]]:
        """One physics step: failsafe checks, land detector, and the plant inputs to apply."""
        self._log.now_us = now_us
        self.observe_plant(plant, forces)
        out: list[Outgoing] = []
        if self.modes.mode == OFFBOARD and not self.offboard_signal_ok(now_us):
            action = px4_round(self.params["COM_OBL_RC_ACT"], 0)
            trigger_offboard_loss(self.modes, action, plant.alt_m, self.counters, out)
        if now_us >= self._next_land_us:
            self._next_land_us = now_us + 20_000  # PX4's land detector runs at 50 Hz
            was = self.landed
            self.land_detector.update(
                now_us,
                forces.airspeed_mps,
                forces.ground_speed_mps,
                -forces.climb_rate_mps,
                self.armed,
                self.land_params,
                plant.alt_m,
            )
            if self.landed != was and self.armed:
                out.append(
                    self._log.text("Landing detected" if self.landed else "Takeoff detected")
                )
            stopped = plant.on_ground and abs(forces.ground_speed_mps) < 0.1
            if self.modes.mode == AUTO_LAND and self.armed and self.landed and stopped:
                self.modes.disarm(out, "Landed: disarmed")
        m = self.modes
        self.control = shell_control(
            plant,
            forces,
            armed=m.armed,
            terminated=m.terminated,
            mode=m.mode,
            setpoint=self.setpoints.setpoint,
            gains=self.gains,
            cfg=self.cfg,
            params=self.params,
            v_stall_mps=self.v_stall_mps,
            hold_alt_m=m.hold_alt_m,
        )
        return PlantInputs(self.control.thrust_n, self.control.pitch_accel_radps2), out

    def on_contact(
        self, kind: str, x_m: float, airspeed_mps: float, pitch_rad: float, sink_mps: float
    ) -> list[Outgoing]:
        """STATUSTEXT for a plant contact event (lift-off, touchdown, stop)."""
        if kind == "liftoff":
            return [self._log.text(f"Lift-off at x={x_m:.1f} m, {airspeed_mps:.2f} m/s")]
        if kind == "touchdown":
            text = f"Touchdown: sink {sink_mps:.2f} m/s, pitch {pitch_rad:.3f} rad"
            return [self._log.text(text)]
        if kind == "stopped":
            return [self._log.text(f"Stopped at x={x_m:.1f} m")]
        return []

    # --- telemetry -----------------------------------------------------------------------

    def _telemetry_input(self, now_us: int) -> TelemetryInput:
        c = self.control
        return TelemetryInput(
            time_us=now_us,
            plant=self._plant,
            forces=self._forces,  # type: ignore[arg-type]
            thrust_n=c.thrust_n,
            throttle=c.throttle,
            base_mode=self.base_mode,
            custom_mode=self.custom_mode,
            system_status=self.system_status,
            landed_state=MAV_LANDED_STATE_ON_GROUND if self.landed else MAV_LANDED_STATE_IN_AIR,
            target=self.setpoint if self.offboard else None,
            mass_kg=self.cfg.airframe.mass_kg,
            mav_type=px4_round(self.params["MAV_TYPE"], 1),
            environment=self.cfg.environment,
        )

    def telemetry(self, now_us: int) -> list[Outgoing]:
        """The streams due at ``now_us`` (call after :meth:`step` and :meth:`observe_plant`)."""
        if self._forces is None:
            return []
        self.state_errors.push(now_us, self._plant, self._forces)  # every physics step
        due = self.rates.due(now_us)
        if not due:
            return []
        t = self._telemetry_input(now_us)
        est = estimated_input(t, self.state_errors, due)
        return [Outgoing(n, self._builders[n](est if n in ESTIMATED_STREAMS else t)) for n in due]


_HANDLERS: dict[str, Callable[[Px4Shell, Message, int], list[Outgoing]]] = {
    "COMMAND_LONG": Px4Shell._on_command,
    "COMMAND_INT": Px4Shell._on_command,
    "SET_MODE": Px4Shell._on_set_mode,
    "SET_ATTITUDE_TARGET": Px4Shell._on_attitude_target,
    "PARAM_REQUEST_LIST": Px4Shell._on_param_request_list,
    "PARAM_REQUEST_READ": Px4Shell._on_param_request_read,
    "PARAM_SET": Px4Shell._on_param_set,
    "TIMESYNC": lambda sh, msg, now_us: timesync_reply(msg, now_us),
    "MISSION_REQUEST_LIST": lambda sh, msg, now_us: mission_count_reply(
        msg, sh.system_id, sh.component_id
    ),
}
