"""The in-process link: the bundled plant stepped by the runner, with exact contact events."""

from __future__ import annotations

import math

from fw_offboard.config import Config
from fw_offboard.records import ContactEvent, EventRecord, PlantRecord
from fw_offboard.state import Command, VehicleState
from sim_plant.dynamics import PlantInputs, PlantState, advance, forces
from sim_plant.observe import initial_plant_state, plant_record, vehicle_state


class EmbeddedLink:
    """The plant in the same process: ``send`` holds the command for one control period.

    The control period is split into whole physics steps of at most ``sim.physics_dt_s``.
    """

    def __init__(self, cfg: Config, state: PlantState | None = None) -> None:
        self.cfg = cfg
        self.state = state or initial_plant_state(cfg)
        self.time_us = 0
        self.n_sub = max(1, math.ceil(cfg.sim.control_dt_s / cfg.sim.physics_dt_s - 1e-9))
        self.dt_s = cfg.sim.control_dt_s / self.n_sub
        self._inputs = PlantInputs()
        self._forces = forces(self.state, self._inputs, cfg.airframe, cfg.environment)
        self._record: PlantRecord | None = None
        self._contacts: list[ContactEvent] = []
        self._events: list[EventRecord] = []

    def receive(self) -> VehicleState:
        """The plant's state now, measured perfectly."""
        return vehicle_state(self.state, self._forces, self.time_us)

    def plant_record(self) -> PlantRecord | None:
        """Truth at the start of the last period, with the inputs applied over it.

        So a log row holds the state the law saw and the thrust and tau that followed.
        """
        return self._record

    def send(self, command: Command) -> None:
        """Apply ``command`` for one control period and advance the plant."""
        self._inputs = PlantInputs(command.thrust_n, command.pitch_accel_radps2)
        af, env = self.cfg.airframe, self.cfg.environment
        start = forces(self.state, self._inputs, af, env)
        applied = min(max(command.thrust_n, 0.0), af.thrust_max_n)
        self._record = plant_record(self.state, start, applied, self.time_us)
        for i in range(self.n_sub):
            t0 = self.time_us
            last = i == self.n_sub - 1
            r = advance(self.state, self._inputs, af, env, self.dt_s, with_forces=last)
            self.state = r.state
            if r.forces is not None:
                self._forces = r.forces
            self.time_us = t0 + round(self.dt_s * 1e6)
            for e in r.events:
                ts = t0 + round(e.dt_s * 1e6)
                self._contacts.append(
                    ContactEvent(e.kind, ts, e.x_m, e.airspeed_mps, e.pitch_rad, e.sink_mps)
                )
                self._events.append(EventRecord(ts, "INFO", _describe(e.kind, e)))

    def drain_contacts(self) -> list[ContactEvent]:
        """The lift-off, touchdown and stop events since the last call (exact times)."""
        out, self._contacts = self._contacts, []
        return out

    def drain_events(self) -> list[EventRecord]:
        """The events to log since the last call."""
        out, self._events = self._events, []
        return out

    def close(self) -> None:
        """Nothing to release."""


def _describe(kind: str, e) -> str:
    if kind == "touchdown":
        return (
            f"touchdown at x={e.x_m:.2f} m, sink {e.sink_mps:.3f} m/s, pitch {e.pitch_rad:.3f} rad"
        )
    if kind == "liftoff":
        return f"lift-off at x={e.x_m:.2f} m, airspeed {e.airspeed_mps:.2f} m/s"
    return f"stopped at x={e.x_m:.2f} m"
