"""The in-process link: the bundled plant stepped by the runner, with exact contact events."""

from __future__ import annotations

from fw_offboard.config import Config
from fw_offboard.records import ContactEvent, EventRecord, PlantRecord
from fw_offboard.state import Command, VehicleState
from sim_plant.dynamics import PlantInputs, PlantState
from sim_plant.observe import initial_plant_state, vehicle_state
from sim_plant.plant import Plant


class EmbeddedLink:
    """The plant in the same process: ``send`` holds the command for one control period.

    The control period is ``sim.substeps`` whole physics steps of ``sim.physics_dt_s``.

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

    @property
    def state(self) -> PlantState:
        """The plant's truth state now."""
        return self.plant.state

    def receive(self) -> VehicleState:
        """The plant's state now, measured perfectly."""
        p = self.plant
        return vehicle_state(p.state, p.forces, p.time_us)

    def plant_record(self) -> PlantRecord | None:
        """Truth at the start of the last period, with the inputs applied over it.

        So a log row holds the state the law saw and the thrust and tau that followed.
        """
        return self._record

    def send(self, command: Command) -> None:
        """Apply ``command`` for one control period and advance the plant."""
        inputs = PlantInputs(command.thrust_n, command.pitch_accel_radps2)
        self._record = self.plant.record(inputs)
        self.plant.run(inputs, self.n_sub)

    def drain_contacts(self) -> list[ContactEvent]:
        """The lift-off, touchdown, stop and tail-strike events since the last call."""
        return self.plant.drain_contacts()

    def drain_events(self) -> list[EventRecord]:
        """The events to log since the last call."""
        return self.plant.drain_events()

    def close(self) -> None:
        """Nothing to release."""
