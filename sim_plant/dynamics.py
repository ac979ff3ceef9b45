"""Longitudinal dynamics of the airframe in the air and on the runway (GUIDE section 3).

Pure functions of (state, inputs, airframe, environment). :func:`advance` integrates one
physics step with fixed-step RK4 and locates the contact events inside the step by
bisection: touchdown (h reaching 0 from above), lift-off (the net vertical force N
becoming >= 0 while rolling), stopping (rolling friction never reverses motion) and a
tail strike (on the runway the pitch is bounded by the nose gear at 0 and the tail at
``airframe.tail_strike_pitch_rad``; reaching the tail is a contact whose reaction stops the
nose-up rate and cancels any further nose-up tau, not a flag on an impossible attitude).
"""

from __future__ import annotations

from dataclasses import dataclass

from fw_offboard.airframe import aero_constants, elevator_constants, warm_up_kernels
from fw_offboard.config import Airframe, Environment
from sim_plant.dynamics_core import EVENT_KINDS, advance_kernel, forces_kernel


@dataclass(frozen=True, slots=True)
class PlantState:
    """Truth state. x along the runway, altitude up, body velocities FRD, pitch nose-up."""

    x_m: float = 0.0
    alt_m: float = 0.0
    u_mps: float = 0.0
    w_mps: float = 0.0
    pitch_rad: float = 0.0
    q_radps: float = 0.0
    on_ground: bool = True


@dataclass(frozen=True, slots=True)
class PlantInputs:
    """Thrust along body x, and either the pitch acceleration tau or an elevator angle.

    With ``elevator_rad`` set, tau comes from the pitch-moment model (the elevator-driven
    plant used for HIL); otherwise ``pitch_accel_radps2`` is applied directly (the paper's
    model).
    """

    thrust_n: float = 0.0
    pitch_accel_radps2: float = 0.0
    elevator_rad: float | None = None


@dataclass(frozen=True, slots=True)
class PlantEvent:
    """A contact event located inside a step; ``dt_s`` is its time from the step start."""

    kind: str  # "liftoff" | "touchdown" | "stopped" | "tail_strike"
    dt_s: float
    sink_mps: float = 0.0
    pitch_rad: float = 0.0
    airspeed_mps: float = 0.0
    x_m: float = 0.0


@dataclass(frozen=True, slots=True)
class Forces:
    """Derived quantities of a state under given inputs."""

    airspeed_mps: float
    alpha_rad: float
    lift_n: float
    drag_n: float
    normal_force_n: float  # runway reaction R >= 0 on the ground, 0 in the air
    friction_n: float
    pitch_accel_radps2: float
    climb_rate_mps: float
    ground_speed_mps: float


@dataclass(frozen=True, slots=True)
class StepResult:
    """Outcome of :func:`advance`: the new state, what acted at its end, and the events."""

    state: PlantState
    forces: Forces | None
    events: tuple[PlantEvent, ...]
    thrust_n: float


@dataclass(frozen=True, slots=True)
class WindSample:
    """The air's motion over the ground at the aircraft, held over one physics step.

    Attributes
    ----------
    headwind_mps : float
        Horizontal air speed against the direction of take-off (+ from ahead).
    updraft_mps : float
        Vertical air speed (+ up).
    q_gust_radps : float
        Pitch-rate gust (felt through the pitch damping of the elevator-driven plant).
    """

    headwind_mps: float = 0.0
    updraft_mps: float = 0.0
    q_gust_radps: float = 0.0


CALM = WindSample()


#: plant_constants per (airframe, environment) object pair; the core reads them by ``_P_*``.
_PLANT_CONSTANTS: dict[tuple[int, int], tuple] = {}


def plant_constants(af: Airframe, env: Environment) -> tuple[float, ...]:
    """The kernels' constants of an airframe in an environment: :func:`aero_constants` (7),
    :func:`elevator_constants` (8), then mass, g, T_max, mu_roll and the tail-strike pitch."""
    entry = _PLANT_CONSTANTS.get((id(af), id(env)))
    if entry is None or entry[0] is not af or entry[1] is not env:
        if len(_PLANT_CONSTANTS) > 256:
            _PLANT_CONSTANTS.clear()
        consts = (
            *aero_constants(af, env),
            *elevator_constants(af, env),
            af.mass_kg,
            env.g_mps2,
            af.thrust_max_n,
            af.mu_roll,
            af.tail_strike_pitch_rad,
        )
        entry = (af, env, tuple(float(c) for c in consts))
        _PLANT_CONSTANTS[(id(af), id(env))] = entry
    return entry[2]


# --- The typed edge --------------------------------------------------------------------------


def _wind_of(env: Environment, wind: WindSample | None) -> WindSample:
    """The wind of a step: as given, else the config's uniform mean headwind."""
    if wind is not None:
        return wind
    return WindSample(env.headwind_mps) if env.headwind_mps else CALM


def warm_up() -> None:
    """Load the plant's compiled kernels and the airframe's now (see
    :func:`~fw_offboard.airframe.warm_up_kernels`): every plant host calls it when built."""
    warm_up_kernels()
    af, env = Airframe(), Environment()
    for state in (PlantState(), PlantState(alt_m=1.0, u_mps=5.0, on_ground=False)):
        advance(state, PlantInputs(1.0, 0.0), af, env, 0.001)
        forces(state, PlantInputs(1.0, 0.0), af, env)


def _state_tuple(st: PlantState) -> tuple[float, float, float, float, float, float, bool]:
    return (
        float(st.x_m),
        float(st.alt_m),
        float(st.u_mps),
        float(st.w_mps),
        float(st.pitch_rad),
        float(st.q_radps),
        bool(st.on_ground),
    )


def _inputs(inp: PlantInputs) -> tuple[float, float, bool, float]:
    elev = inp.elevator_rad
    e = 0.0 if elev is None else float(elev)
    return float(inp.thrust_n), float(inp.pitch_accel_radps2), elev is not None, e


def forces(
    state: PlantState,
    inp: PlantInputs,
    af: Airframe,
    env: Environment,
    wind: WindSample | None = None,
) -> Forces:
    """Airspeed, alpha, aerodynamic and runway forces, and tau for a state and inputs.

    ``wind`` is the air's motion (default: ``env.headwind_mps``, uniform); airspeed and
    alpha are those of the air-relative velocity.
    """
    wd = _wind_of(env, wind)
    s = _state_tuple(state)
    T, tau, has_elev, elev = _inputs(inp)
    f = forces_kernel(
        s,
        T,
        tau,
        has_elev,
        elev,
        float(wd.headwind_mps),
        float(wd.updraft_mps),
        float(wd.q_gust_radps),
        plant_constants(af, env),
    )
    return Forces(*f)


def advance(
    state: PlantState,
    inp: PlantInputs,
    af: Airframe,
    env: Environment,
    dt_s: float,
    *,
    with_forces: bool = True,
    wind: WindSample | None = None,
) -> StepResult:
    """Integrate one physics step of ``dt_s`` seconds, locating contact events inside it.

    Thrust is limited to [0, T_max]; ``wind`` is held over the step (default: the config's
    uniform headwind). Returns the new state, the forces at its end (None when
    ``with_forces`` is false, to save the work on intermediate steps), the events in time
    order, and the thrust actually applied.
    """
    wd = _wind_of(env, wind)
    P = plant_constants(af, env)
    hw, up, qg = float(wd.headwind_mps), float(wd.updraft_mps), float(wd.q_gust_radps)
    s0 = _state_tuple(state)
    T_in, tau, has_elev, elev = _inputs(inp)
    s, T, n, ev, f = advance_kernel(s0, T_in, tau, has_elev, elev, float(dt_s), hw, up, qg, P)
    new = PlantState(*s)
    events = tuple(PlantEvent(EVENT_KINDS[int(e[0])], *(float(v) for v in e[1:])) for e in ev[:n])
    # the end forces cost the kernel less than a second call would (``with_forces``: kept)
    return StepResult(new, Forces(*f) if with_forces else None, events, T)
