"""The lockstep core of the HIL bridge: actuator controls in, one physics step, sensors out.

:class:`LockstepBridge` is transport-free and clock-free: the session (``hil.transport``)
feeds it decoded HIL_ACTUATOR_CONTROLS and asks it for free-run ticks; it returns the
messages to send as values. The rules, as PX4 SITL's lockstep works with Gazebo:

- Free-run: until the first HIL_ACTUATOR_CONTROLS (and again after PX4 disconnects) the
  session calls :meth:`LockstepBridge.free_run_tick` at the physics rate in wall time;
  each tick is one physics step and one HIL_SENSOR. PX4 boots on these sensors.
- Lockstep: then each HIL_ACTUATOR_CONTROLS causes exactly one physics step of
  ``sim.physics_dt_s`` and exactly one HIL_SENSOR stamped with the new sim time.
- Real time (HITL, no lockstep on hardware): actuator messages only update the inputs, and
  the session ticks physics in wall time.

Actuator mapping (``docs/hil.md``): ``thrust_n = controls[throttle] * T_max`` and
``elevator_rad = elevator_sign * controls[elevator] * elevator_limit``. PX4's elevator
output +1 is nose-up pitch torque (``CA_SV_CS2_TRQ_P = 1`` on the plane airframe), while the
plant's ``C_m_delta_e < 0`` makes positive ``delta_e`` (trailing edge down) nose-down, so
the default sign is -1. While the ``mode`` field has the armed bit (128) clear, the inputs
are zero. A message whose mapped channels hold NaN/inf or lie outside their range is
rejected: the inputs hold the last valid ones (zero before any), and the rejection is
counted in :class:`BridgeStats` and reported as an event.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from fw_offboard.config import Config
from fw_offboard.records import EventRecord, PlantRecord
from hil.sensors import (
    GpsSample,
    HilSensorSample,
    PlantTruth,
    SensorConfig,
    SensorModel,
    StateQuaternionSample,
)
from sim_plant.dynamics import Forces, PlantInputs, PlantState
from sim_plant.observe import initial_plant_state, plant_record
from sim_plant.plant import Plant

MODE_FLAG_ARMED = 128
#: Default HIL physics step: 250 Hz, the IMU rate PX4's SITL expects (IMU_INTEG_RATE 250).
HIL_PHYSICS_DT_S = 0.004
#: Slack on the [0, 1] / [-1, 1] ranges for float rounding in PX4's output scaling.
RANGE_TOLERANCE = 1e-3
#: Disarmed: no thrust, elevator centred.
SERVOS_AT_REST = PlantInputs(0.0, elevator_rad=0.0)


@dataclass(frozen=True, slots=True)
class ChannelMap:
    """Which HIL_ACTUATOR_CONTROLS channels drive the plant, and the elevator sign.

    Defaults are PX4's plane airframe (``1030_plane``): output 5 (index 4) is the motor
    (PWM_MAIN_FUNC5 = 101) and output 8 (index 7) the elevator (FUNC8 = 203, CS2 type 3).
    ``elevator_sign`` maps PX4's +1 (nose-up torque) to the plant's delta_e (see module
    docstring); set it to +1 for a plant whose positive elevator is nose-up.
    """

    throttle_index: int = 4
    elevator_index: int = 7
    elevator_sign: float = -1.0

    def __post_init__(self) -> None:
        for name in ("throttle_index", "elevator_index"):
            value = getattr(self, name)
            if not 0 <= value < 16:
                raise ValueError(f"{name}: must be in 0..15, got {value}")
        if self.throttle_index == self.elevator_index:
            raise ValueError("throttle_index and elevator_index must differ")
        if self.elevator_sign not in (-1.0, 1.0):
            raise ValueError(f"elevator_sign: must be -1 or 1, got {self.elevator_sign}")


@dataclass(frozen=True, slots=True)
class MappedInputs:
    """Result of mapping one actuator message: plant inputs, or why it was rejected."""

    inputs: PlantInputs | None
    armed: bool
    reason: str = ""


def map_actuators(
    controls: Sequence[float],
    mode: int,
    channels: ChannelMap,
    thrust_max_n: float,
    elevator_limit_rad: float,
) -> MappedInputs:
    """Map HIL_ACTUATOR_CONTROLS ``controls``/``mode`` to plant inputs (pure).

    Returns zero inputs when disarmed, and ``inputs=None`` with a reason when a mapped
    channel is non-finite or out of range (throttle 0..1, elevator -1..1).
    """
    armed = bool(mode & MODE_FLAG_ARMED)
    if not armed:
        return MappedInputs(PlantInputs(0.0, elevator_rad=0.0), False)
    if len(controls) <= max(channels.throttle_index, channels.elevator_index):
        return MappedInputs(None, True, f"only {len(controls)} controls")
    thr = float(controls[channels.throttle_index])
    elev = float(controls[channels.elevator_index])
    if not (math.isfinite(thr) and math.isfinite(elev)):
        return MappedInputs(None, True, f"non-finite control (throttle {thr}, elevator {elev})")
    tol = RANGE_TOLERANCE
    if not -tol <= thr <= 1.0 + tol:
        return MappedInputs(None, True, f"throttle {thr:g} outside 0..1")
    if not -1.0 - tol <= elev <= 1.0 + tol:
        return MappedInputs(None, True, f"elevator {elev:g} outside -1..1")
    thr = min(max(thr, 0.0), 1.0)
    elev = min(max(elev, -1.0), 1.0)
    return MappedInputs(
        PlantInputs(
            thr * thrust_max_n, elevator_rad=channels.elevator_sign * elev * elevator_limit_rad
        ),
        True,
    )


@dataclass(slots=True)
class BridgeStats:
    """Counters the bridge reports (and the tests check)."""

    actuator_messages: int = 0
    lockstep_steps: int = 0
    free_run_steps: int = 0
    stall_steps: int = 0
    sensors_sent: int = 0
    gps_sent: int = 0
    state_quaternion_sent: int = 0
    rejected_actuators: int = 0
    #: Lockstep answers to a sensor older than the last one sent (inputs taken, no step).
    stale_actuators: int = 0
    disarmed_messages: int = 0
    last_reject_reason: str = ""
    connections: int = 0
    disconnects: int = 0
    reject_reasons: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class StepOutput:
    """What to send after one physics step, in this order, and what to log."""

    state_quaternion: StateQuaternionSample | None
    gps: GpsSample | None
    sensor: HilSensorSample
    record: PlantRecord
    truth: PlantTruth
    events: tuple[EventRecord, ...]


class LockstepBridge:
    """The plant served as PX4's simulator, one physics step at a time.

    Parameters
    ----------
    cfg
        The run's configuration (airframe, environment, ``sim.physics_dt_s``, scenario).
    sensor_cfg
        Home location, Earth field, rates, noise.
    channels
        Actuator channel map.
    lockstep
        True for SITL (one step per actuator message), False for HITL (real time).
    state
        Initial plant state (default: the scenario's, :func:`initial_plant_state`).
    physics_dt_s
        The lockstep step (default :data:`HIL_PHYSICS_DT_S`; ``sim.physics_dt_s`` is the
        embedded runner's step and is not used here).
    hold_until_armed
        Keep the plant at its initial state until the first armed actuator message
        (default: when the initial state is airborne, e.g. the landing scenario, so the
        aircraft does not fall while PX4 boots).
    """

    def __init__(
        self,
        cfg: Config,
        sensor_cfg: SensorConfig | None = None,
        channels: ChannelMap | None = None,
        *,
        lockstep: bool = True,
        state: PlantState | None = None,
        physics_dt_s: float = HIL_PHYSICS_DT_S,
        hold_until_armed: bool | None = None,
    ) -> None:
        self.cfg = cfg
        self.channels = channels or ChannelMap()
        self.lockstep = lockstep
        self.sensors = SensorModel(
            sensor_cfg or SensorConfig(), cfg.environment, cfg.airframe.mass_kg
        )
        state = state or initial_plant_state(cfg)
        if not 0 < round(physics_dt_s * 1e6) <= 100_000:
            raise ValueError(f"physics step must be in (0, 0.1] s, got {physics_dt_s}")
        self.plant = Plant.for_config(
            cfg,
            physics_dt_s,
            state,
            held=(not state.on_ground) if hold_until_armed is None else hold_until_armed,
            rest_inputs=SERVOS_AT_REST,
        )
        self.dt_us = self.plant.dt_us
        self.stats = BridgeStats()
        self.in_lockstep = False
        self.inputs = SERVOS_AT_REST
        self.armed = False
        self.throttle = 0.0
        gps_rate = self.sensors.cfg.gps_rate_hz
        self._gps_period_us = round(1e6 / gps_rate) if gps_rate > 0 else 0
        self._next_gps_us = 0
        self.state_quaternion_interval_us = 5000  # what PX4 requests on connect
        self._next_sq_us = 0
        self._pending: list[EventRecord] = []

    # --- inputs --------------------------------------------------------------------------

    def set_state_quaternion_interval(self, interval_us: float) -> None:
        """Answer SET_MESSAGE_INTERVAL for HIL_STATE_QUATERNION (0: default, -1: off)."""
        if interval_us == 0:
            self.state_quaternion_interval_us = 5000
        elif interval_us < 0:
            self.state_quaternion_interval_us = -1
        else:
            self.state_quaternion_interval_us = round(interval_us)
        self._next_sq_us = self.time_us

    def on_actuator_controls(
        self, controls: Sequence[float], mode: int, time_usec: int = 0
    ) -> StepOutput | None:
        """Take one HIL_ACTUATOR_CONTROLS; in lockstep, advance one step and return it.

        In real-time mode only the inputs change and None is returned. ``time_usec`` is the
        message's stamp: PX4 in lockstep stamps its controls with the time of the sensor it
        ran on, so an answer to a sensor older than the last one sent (free-run sensors that
        crossed the first answers) updates the inputs but steps nothing; PX4 answers the
        newest sensor too, and exactly one answer per sensor steps the plant. 0: unstamped,
        always a step.
        """
        st = self.stats
        st.actuator_messages += 1
        af = self.cfg.airframe
        m = map_actuators(controls, mode, self.channels, af.thrust_max_n, af.elevator_limit_rad)
        if m.inputs is None:
            st.rejected_actuators += 1
            st.last_reject_reason = m.reason
            st.reject_reasons[m.reason] = st.reject_reasons.get(m.reason, 0) + 1
            if st.rejected_actuators == 1 or st.rejected_actuators % 100 == 0:
                self._event(
                    "WARNING",
                    f"actuator message rejected ({m.reason}); holding last valid input "
                    f"(rejected {st.rejected_actuators} so far)",
                )
        else:
            if not m.armed:
                st.disarmed_messages += 1
            if m.armed != self.armed:
                self._event("INFO", "PX4 armed" if m.armed else "PX4 disarmed: actuators zero")
                if m.armed and self.held:
                    self.plant.release()
                    self._event("INFO", "plant released from its initial state")
            self.armed = m.armed
            self.inputs = m.inputs
            self.throttle = m.inputs.thrust_n / af.thrust_max_n
        if not self.lockstep:
            return None
        if not self.in_lockstep:
            self.in_lockstep = True
            self._event("INFO", f"lockstep started at t={self.time_us} us")
        elif 0 < time_usec < self.time_us:
            st.stale_actuators += 1
            return None
        st.lockstep_steps += 1
        return self._step()

    def free_run_tick(self) -> StepOutput:
        """One physics step without an actuator message (free-run, or HITL real time).

        Inputs hold their last valid values (zero before any): a servo keeps its position
        when the autopilot goes quiet.
        """
        self.stats.free_run_steps += 1
        return self._step()

    def on_disconnect(self) -> None:
        """PX4 went away: back to free-run until its next actuator message."""
        self.stats.disconnects += 1
        if self.in_lockstep:
            self._event("WARNING", f"PX4 disconnected at t={self.time_us} us; free-running")
        self.in_lockstep = False

    def on_connect(self, peer: str) -> None:
        """A PX4 connected (first time or again)."""
        self.stats.connections += 1
        self._event("INFO", f"PX4 connected from {peer} (connection {self.stats.connections})")
        self._next_sq_us = self.time_us
        self._next_gps_us = self.time_us

    # --- the step ------------------------------------------------------------------------

    @property
    def state(self) -> PlantState:
        """The plant's truth state now."""
        return self.plant.state

    @property
    def time_us(self) -> int:
        """Sim time (the plant's)."""
        return self.plant.time_us

    @property
    def held(self) -> bool:
        """True while the plant is kept at its initial state (until PX4 first arms)."""
        return self.plant.held

    def truth(self) -> PlantTruth:
        """The plant now (a plant held in the air shows a vehicle at rest on a support)."""
        p = self.plant
        f = p.forces
        if p.held and not p.state.on_ground:  # held in the air: no acceleration is felt as 1 g
            f = _held_forces(f, self.cfg.airframe.mass_kg * self.cfg.environment.g_mps2, p.state)
        return PlantTruth(p.time_us, p.state, f, p.thrust_n)

    def _step(self) -> StepOutput:
        self.plant.step(self.inputs)
        self._pending += self.plant.drain_events()
        self.plant.drain_contacts()
        truth = self.truth()
        sq = gps = None
        sqi = self.state_quaternion_interval_us
        if sqi > 0 and self.time_us >= self._next_sq_us:
            sq = self.sensors.hil_state_quaternion(truth)
            self._next_sq_us = max(self._next_sq_us + sqi, self.time_us + 1 - self.dt_us // 2)
            self.stats.state_quaternion_sent += 1
        if self._gps_period_us and self.time_us >= self._next_gps_us:
            gps = self.sensors.hil_gps(truth)
            self._next_gps_us = max(self._next_gps_us + self._gps_period_us, self.time_us + 1)
            self.stats.gps_sent += 1
        sensor = self.sensors.hil_sensor(truth)
        self.stats.sensors_sent += 1
        record = plant_record(truth.state, truth.forces, truth.thrust_n, truth.time_usec)
        events, self._pending = tuple(self._pending), []
        return StepOutput(sq, gps, sensor, record, truth, events)

    def _event(self, level: str, text: str, ts: int | None = None) -> None:
        self._pending.append(EventRecord(self.time_us if ts is None else ts, level, text))

    def drain_events(self) -> list[EventRecord]:
        """Events raised outside a step (e.g. on connect), for the log."""
        out, self._pending = self._pending, []
        return out


def _held_forces(f: Forces, weight_n: float, s: PlantState) -> Forces:
    """Forces of a state held in place: a support cancels gravity (accelerometer 1 g)."""
    # The support is a vertical reaction (accelerometer (sin th, 0, -cos th) g); the sensors
    # show a vehicle at rest in still air at the held altitude and pitch.
    return Forces(0.0, s.pitch_rad, 0.0, 0.0, weight_n, 0.0, 0.0, 0.0, 0.0)
