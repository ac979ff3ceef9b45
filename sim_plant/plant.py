"""The one plant host: the airframe's truth state stepped in time, with its contact events.

Every edge that runs the plant hosts one :class:`Plant`: the embedded link (a whole control
period per command), ``fw-sim``'s server and the HIL bridge (one physics step at a time) and
the tests' fake autopilot. The plant owns the dynamics state, the sim time, the inputs in
force, the one sub-stepping rule (:attr:`fw_offboard.config.Sim.substeps`: the physics step
divides the control period), hold (frozen until released), the contact events (lift-off,
touchdown, stop, tail strike) and the ``fw_plant_state`` records. What each host adds is its
face: MAVLink telemetry, HIL sensors or a perfect measurement.

The state is a typed value (:class:`~sim_plant.dynamics.PlantState`) and the dynamics
(:func:`~sim_plant.dynamics.advance`) are a pure function of it, so a batch of aircraft is a
batch of these values stepped by the same function.
"""

from __future__ import annotations

from fw_offboard.airframe import truth_of
from fw_offboard.config import Airframe, Config, Environment
from fw_offboard.records import ContactEvent, EventRecord, PlantRecord, describe_contact
from sim_plant.dynamics import (
    Forces,
    PlantEvent,
    PlantInputs,
    PlantState,
    WindSample,
    advance,
    forces,
    warm_up,
)
from sim_plant.observe import plant_record
from sim_plant.wind import WindField

#: Inputs that apply nothing (the paper's tau model: no thrust, no pitch acceleration).
NO_INPUTS = PlantInputs()


class Plant:
    """The truth plant: state, sim time, inputs, hold, contact events and records.

    Parameters
    ----------
    airframe
        The true airframe (may differ from the law's estimate on purpose).
    environment
        Air, gravity and wind.
    physics_dt_s
        One physics step.
    state
        The initial state (default: at rest at the runway threshold).
    held
        Start held: the state is not integrated (time still runs) until :meth:`release`.
    rest_inputs
        The inputs whose forces a held plant shows (default :data:`NO_INPUTS`).
    wind
        The air it flies in (:class:`~sim_plant.wind.WindField`, sampled once per step);
        None: ``environment.headwind_mps``, uniform and steady.
    """

    def __init__(
        self,
        airframe: Airframe,
        environment: Environment,
        physics_dt_s: float,
        state: PlantState | None = None,
        *,
        held: bool = False,
        rest_inputs: PlantInputs = NO_INPUTS,
        wind: WindField | None = None,
    ) -> None:
        if not physics_dt_s > 0.0:
            raise ValueError(f"physics step must be > 0 s, got {physics_dt_s}")
        warm_up()  # a real-time host must not load the kernels in its first step
        self.airframe = airframe
        self.environment = environment
        self.dt_s = physics_dt_s
        self.dt_us = round(physics_dt_s * 1e6)
        self.state = state if state is not None else PlantState()
        self.time_us = 0
        self.held = held
        self.rest_inputs = rest_inputs
        self.inputs = rest_inputs
        self.wind = wind
        #: The wind over the last step.
        self.wind_sample = WindSample(environment.headwind_mps)
        #: Thrust applied over the last step (after the [0, T_max] limit).
        self.thrust_n = 0.0
        self.forces: Forces = forces(
            self.state, rest_inputs, airframe, environment, self.wind_sample
        )
        self._contacts: list[ContactEvent] = []
        self._events: list[EventRecord] = []

    @classmethod
    def for_config(
        cls,
        cfg: Config,
        physics_dt_s: float,
        state: PlantState | None = None,
        *,
        held: bool = False,
        rest_inputs: PlantInputs = NO_INPUTS,
    ) -> Plant:
        """The plant of a run: ``truth_of(airframe, truth)`` in ``cfg``'s environment and wind.

        Every host builds its plant here, so all of them fly the same truth and air.
        """
        af = truth_of(cfg.airframe, cfg.truth)
        wind = WindField(cfg, af)
        return cls(
            af,
            cfg.environment,
            physics_dt_s,
            state,
            held=held,
            rest_inputs=rest_inputs,
            wind=None if wind.calm else wind,
        )

    # --- stepping -------------------------------------------------------------------------

    def step(self, inputs: PlantInputs, *, with_forces: bool = True) -> None:
        """Advance one physics step under ``inputs`` (held: time runs, the state does not).

        ``with_forces=False`` skips the end-of-step forces (an intermediate sub-step);
        :attr:`forces` then still describes the previous step's end.
        """
        af, env = self.airframe, self.environment
        t0 = self.time_us
        self.inputs = inputs
        if self.wind is not None:
            s = self.state
            self.wind_sample = self.wind.sample(
                t0 * 1e-6, s.alt_m, s.on_ground, self.forces.airspeed_mps, self.dt_s
            )
        wd = self.wind_sample
        if self.held:
            self.forces = forces(self.state, self.rest_inputs, af, env, wd)
            self.thrust_n = 0.0
        else:
            r = advance(self.state, inputs, af, env, self.dt_s, with_forces=with_forces, wind=wd)
            self.state, self.thrust_n = r.state, r.thrust_n
            if r.forces is not None:
                self.forces = r.forces
            for e in r.events:
                self._note(e, t0 + round(e.dt_s * 1e6))
        self.time_us = t0 + self.dt_us

    def run(self, inputs: PlantInputs, substeps: int) -> None:
        """Hold ``inputs`` for ``substeps`` physics steps (one control period)."""
        for i in range(substeps):
            self.step(inputs, with_forces=i == substeps - 1)

    def release(self) -> None:
        """Integrate the state again from where it was held."""
        self.held = False

    # --- what it shows ------------------------------------------------------------------

    def forces_under(self, inputs: PlantInputs) -> Forces:
        """The forces of the current state under ``inputs`` (e.g. the next command's)."""
        return forces(self.state, inputs, self.airframe, self.environment, self.wind_sample)

    def record(self, inputs: PlantInputs | None = None) -> PlantRecord:
        """The ``fw_plant_state`` record now.

        With ``inputs``, the forces and thrust are those that ``inputs`` will apply from
        this state (the record of a period's start); without, those of the last step.
        """
        wd = self.wind_sample
        if inputs is None:
            return plant_record(self.state, self.forces, self.thrust_n, self.time_us, wd)
        applied = min(max(inputs.thrust_n, 0.0), self.airframe.thrust_max_n)
        return plant_record(self.state, self.forces_under(inputs), applied, self.time_us, wd)

    def drain_contacts(self) -> list[ContactEvent]:
        """The contact events since the last call, at their exact times."""
        out, self._contacts = self._contacts, []
        return out

    def drain_events(self) -> list[EventRecord]:
        """The contact events since the last call, as log lines."""
        out, self._events = self._events, []
        return out

    def _note(self, e: PlantEvent, ts: int) -> None:
        c = ContactEvent(e.kind, ts, e.x_m, e.airspeed_mps, e.pitch_rad, e.sink_mps)
        self._contacts.append(c)
        level = "WARNING" if e.kind == "tail_strike" else "INFO"
        self._events.append(EventRecord(ts, level, describe_contact(c)))
