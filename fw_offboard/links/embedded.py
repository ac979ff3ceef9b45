"""The in-process link: the bundled plant stepped by the runner, with exact contact events."""

from __future__ import annotations

import math

from fw_offboard.config import Config
from fw_offboard.jit import kernel, py_max, py_min
from fw_offboard.records import ContactEvent, EventRecord, PlantRecord
from fw_offboard.state import Command, VehicleState
from sim_plant.attitude_loop import AttitudeLoopGains, pitch_rate_setpoint_of
from sim_plant.dynamics import PlantInputs, PlantState
from sim_plant.observe import initial_plant_state, vehicle_state
from sim_plant.plant import Plant
from sim_plant.state_errors import StateErrors


def kept_loops(cfg: Config) -> tuple[float, ...]:
    """PX4's pitch loops as :func:`kept_tau_of` takes them: (attitude mode, attitude and rate
    time constants, rate limits nose up and down, tau limit)."""
    sp = cfg.setpoint
    g = AttitudeLoopGains(
        attitude_time_constant_s=sp.attitude_time_constant_s,
        rate_time_constant_s=sp.rate_time_constant_s,
    )
    return (
        1.0 if sp.mode == "attitude" else 0.0,
        g.attitude_time_constant_s,
        g.rate_time_constant_s,
        g.pitch_rate_max_pos_radps,
        g.pitch_rate_max_neg_radps,
        g.tau_max_radps2,
    )


@kernel
def kept_tau_of(pitch, q, q_sp_cmd, pitch_sp_cmd, loops, dt_s):  # type: ignore[no-untyped-def]
    """The tau PX4's loops fly a kept setpoint with over one physics step of ``dt_s``, on the
    pitch and rate of now (:func:`kept_loops`; a kernel)."""
    if loops[0] > 0.0:  # the attitude loop
        q_sp = pitch_rate_setpoint_of(pitch_sp_cmd, pitch, loops[1], loops[3], loops[4])
    else:
        q_sp = q_sp_cmd
    # q' = (q_sp - q) / T over the step: the tau that gives its exact end rate
    k = loops[2]
    tau = (q_sp - q) * -math.expm1(-dt_s / k) / dt_s
    return py_min(py_max(tau, -loops[5]), loops[5])


class EmbeddedLink:
    """The plant in the same process: ``send`` holds the command for one control period.

    The control period is ``sim.substeps`` whole physics steps of ``sim.physics_dt_s``.
    A command computed on the state of now applies its pitch acceleration tau as given. One
    computed on an older state (a state lost or late on a faulty link), and the last one
    when none arrived (:meth:`hold`), are flown the way PX4 flies a setpoint it keeps: its
    pitch-rate setpoint (``setpoint.mode = "attitude"``: its pitch setpoint through the
    attitude loop) through the rate loop on the pitch rate of now, tau = (q_sp - q) / T
    (``setpoint.rate_time_constant_s``, averaged exactly over each physics step). PX4 never
    keeps a raw pitch acceleration: a nose-down tau held through a loss burst used to slam
    the nose gear at 1.3 rad/s.
    ``receive`` measures the plant through ``cfg.sensors``
    (:class:`~sim_plant.state_errors.StateErrors`: noise, and latency to the physics step);
    with both off the state is the plant's, measured perfectly.

    Parameters
    ----------
    cfg
        The run's configuration (the plant flies ``cfg.airframe``, the truth).
    state
        The initial plant state (default: the scenario's).
    """

    def __init__(self, cfg: Config, state: PlantState | None = None) -> None:
        self.cfg = cfg
        self.n_sub = cfg.sim.substeps
        self.plant = Plant.for_config(
            cfg,
            cfg.sim.control_dt_s / self.n_sub,
            state or initial_plant_state(cfg),
        )
        self._record: PlantRecord | None = None
        self._last: Command | None = None
        self._loops = kept_loops(cfg)
        errors = StateErrors(cfg.sensors)
        self.errors: StateErrors | None = errors if errors.active else None

    @property
    def state(self) -> PlantState:
        """The plant's truth state now."""
        return self.plant.state

    def receive(self) -> VehicleState:
        """The plant's state now as measured (``cfg.sensors``), stamped with the time now."""
        p = self.plant
        if self.errors is None:
            return vehicle_state(p.state, p.forces, p.time_us)
        m = self.errors.measure(p.time_us, p.state, p.forces)
        return vehicle_state(m.state, m.forces, p.time_us)

    def plant_record(self) -> PlantRecord | None:
        """Truth at the start of the last period, with the inputs applied over it.

        So a log row holds the state the law saw and the thrust and tau that followed.
        """
        return self._record

    def send(self, command: Command) -> None:
        """Apply ``command`` for one control period and advance the plant."""
        self._last = command
        if command.timestamp_us >= self.plant.time_us:  # computed on the state of now
            self._apply(PlantInputs(command.thrust_n, command.pitch_accel_radps2))
        else:
            self._follow(command)

    def hold(self) -> None:
        """Advance one control period on the last command kept (no command arrived)."""
        if self._last is None:
            self._apply(self.plant.inputs)
        else:
            self._follow(self._last)

    def _kept_inputs(self, command: Command) -> PlantInputs:
        """What PX4's loops make of a kept setpoint on the state of now (class notes)."""
        st = self.plant.state
        tau = kept_tau_of(
            st.pitch_rad,
            st.q_radps,
            command.pitch_rate_sp_radps,
            command.pitch_sp_rad,
            self._loops,
            self.plant.dt_s,
        )
        return PlantInputs(command.thrust_n, tau)

    def _follow(self, command: Command) -> None:
        errors, p = self.errors, self.plant
        inputs = self._kept_inputs(command)
        self._record = p.record(inputs)
        for i in range(self.n_sub):
            if i:  # the rate loop runs on each physics step's pitch rate
                inputs = self._kept_inputs(command)
            p.step(inputs)
            if errors is not None and errors.latency_us:
                errors.push(p.time_us, p.state, p.forces)

    def _apply(self, inputs: PlantInputs) -> None:
        self._record = self.plant.record(inputs)
        errors, p = self.errors, self.plant
        if errors is None or errors.latency_us == 0:
            p.run(inputs, self.n_sub)
            return
        for _ in range(self.n_sub):  # the latency is to the physics step: keep every one
            p.step(inputs)
            errors.push(p.time_us, p.state, p.forces)

    def drain_contacts(self) -> list[ContactEvent]:
        """The lift-off, touchdown, stop and tail-strike events since the last call."""
        return self.plant.drain_contacts()

    def drain_events(self) -> list[EventRecord]:
        """The events to log since the last call."""
        return self.plant.drain_events()

    def close(self) -> None:
        """Nothing to release."""
