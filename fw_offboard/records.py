"""Per-step log records: what the runner hands to every log writer.

These are the two project topics of the flight log (`fw_plant_state`, `fw_unified_law`),
one of each per control step, plus the run's events. Field names are the ULog/CSV column
names; units are in the names. Timestamps are microseconds of simulation (autopilot) time.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from enum import IntEnum


class Phase(IntEnum):
    """Phases of the take-off and landing, with their logged numbers."""

    TAXI = 0
    ACCELERATION = 1
    ROTATION = 2
    CLIMB = 3
    ALTITUDE_HOLD = 4
    APPROACH = 5
    FLARE = 6
    TOUCHDOWN = 7
    GROUND_ROLL = 8
    STOPPED = 9
    GO_AROUND = 10
    REJECTED_TAKEOFF = 11


@dataclass(frozen=True, slots=True)
class PlantRecord:
    """Truth of the plant at one control step (topic `fw_plant_state`).

    `thrust_n` and `pitch_accel_radps2` are the inputs the plant actually applied.
    """

    timestamp: int
    x_m: float
    alt_m: float
    u_mps: float
    w_mps: float
    pitch_rad: float
    q_radps: float
    airspeed_mps: float
    alpha_rad: float
    on_ground: int
    normal_force_n: float
    friction_n: float
    thrust_n: float
    pitch_accel_radps2: float
    #: The wind the plant applied over the step (+ headwind, + updraft).
    wind_headwind_mps: float = 0.0
    wind_updraft_mps: float = 0.0


@dataclass(frozen=True, slots=True)
class LawRecord:
    """What the unified law saw and did at one control step (topic `fw_unified_law`).

    `thrust_cmd_n` is before the [0, T_max] limit; `thrust_saturated` is 1 when the limit acted.
    """

    timestamp: int
    phase: int
    u_d_mps: float
    u_d_dot_mps2: float
    pitch_d_rad: float
    q_d_radps: float
    q_d_dot_radps2: float
    e1: float
    e2: float
    e3: float
    thrust_cmd_n: float
    pitch_accel_cmd_radps2: float
    thrust_saturated: int


@dataclass(frozen=True, slots=True)
class EventRecord:
    """A discrete event (lift-off, touchdown, phase change, failsafe, ...), logged as a string."""

    timestamp: int
    level: str
    text: str


def field_names(record_type: type) -> tuple[str, ...]:
    """Names of a record type's fields, in order (the CSV/ULog column order)."""
    return tuple(f.name for f in fields(record_type))


@dataclass(frozen=True, slots=True)
class ContactEvent:
    """Lift-off, touchdown or stop, as the link observed it (exactly, for the embedded plant)."""

    kind: str  # "liftoff" | "touchdown" | "stopped" | "tail_strike"
    timestamp: int
    x_m: float
    airspeed_mps: float
    pitch_rad: float
    sink_mps: float


def describe_contact(e: ContactEvent, seen_in: str = "") -> str:
    """One log line for a contact event (``seen_in``: e.g. "telemetry", named after the kind)."""
    kind = {"touchdown": "touchdown", "liftoff": "lift-off", "tail_strike": "tail strike"}.get(
        e.kind, e.kind
    )
    head = f"{kind} ({seen_in}) at" if seen_in else f"{kind} at"
    if e.kind == "touchdown":
        return f"{head} x={e.x_m:.2f} m, sink {e.sink_mps:.3f} m/s, pitch {e.pitch_rad:.3f} rad"
    if e.kind == "liftoff":
        return f"{head} x={e.x_m:.2f} m, airspeed {e.airspeed_mps:.2f} m/s"
    if e.kind == "tail_strike":
        return f"{head} x={e.x_m:.2f} m, pitch {e.pitch_rad:.3f} rad"
    return f"{head} x={e.x_m:.2f} m"
