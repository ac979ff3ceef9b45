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

import math
from collections.abc import Callable
from dataclasses import dataclass

from fw_offboard.airframe import (
    V_EPS_MPS,
    aero_constants,
    lift_drag_from,
    lift_drag_n,
    pitch_accel_from_elevator,
)
from fw_offboard.config import Airframe, Environment

_BISECT_ITERATIONS = 40
#: Largest tilt of the relative flow on the runway from a vertical gust, rad.
GROUND_FLOW_TILT_MAX_RAD = 0.15
#: An airborne state this far below the runway counts as contact (numerical guard).
_CONTACT_TOL_M = 1e-9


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


def _air_body(u: float, w: float, th: float, wd: WindSample) -> tuple[float, float]:
    """The air-relative velocity in body axes (ground velocity minus the wind's)."""
    st, ct = math.sin(th), math.cos(th)
    hw, up = wd.headwind_mps, wd.updraft_mps
    return u + hw * ct - up * st, w + hw * st + up * ct


def _air_relative(u: float, w: float, th: float, wd: WindSample) -> tuple[float, float]:
    ua, wa = _air_body(u, w, th, wd)
    v = math.hypot(ua, wa)
    return v, (math.atan2(wa, ua) if v > V_EPS_MPS else th)


def _tau(inp: PlantInputs, v: float, alpha: float, q: float, af: Airframe, env: Environment):
    if inp.elevator_rad is None:
        return inp.pitch_accel_radps2
    return pitch_accel_from_elevator(v, alpha, q, inp.elevator_rad, af, env)


def _air_deriv(y, T: float, inp: PlantInputs, af: Airframe, env: Environment, c: tuple, wd):
    _, _, u, w, th, q = y
    st, ct = math.sin(th), math.cos(th)
    if wd.updraft_mps == 0.0:
        ua, wa = u + wd.headwind_mps * ct, w + wd.headwind_mps * st
    else:
        ua, wa = _air_body(u, w, th, wd)
    v = math.sqrt(ua * ua + wa * wa)
    if v > V_EPS_MPS:  # sin and cos of alpha straight from the air-relative velocity
        a, sa, ca = math.atan2(wa, ua), wa / v, ua / v
    else:
        a, sa, ca = th, st, ct
    lift, drag = lift_drag_from(v, a, c, af)
    g, m = env.g_mps2, af.mass_kg
    if inp.elevator_rad is None:
        tau = inp.pitch_accel_radps2
    else:
        tau = _tau(inp, v, a, q - wd.q_gust_radps, af, env)
    return (
        u * ct + w * st,
        u * st - w * ct,
        -q * w - g * st + (lift * sa - drag * ca + T) / m,
        q * u + g * ct - (drag * sa + lift * ca) / m,
        q,
        tau,
    )


def _ground_aero(V: float, th: float, af, env, wd) -> tuple[float, ...]:
    """On the runway: (airspeed, alpha, lift, drag, vertical aero force, horizontal aero force).

    Horizontal air: alpha = theta, lift up, drag back (a flow from behind, in a tailwind at
    rest, pushes forward). An updraft tilts the relative flow by gamma_a = atan2(-w, V + u_w):
    lift and drag then both have vertical and horizontal parts.
    """
    va = V + wd.headwind_mps
    up = wd.updraft_mps
    if up == 0.0 or va <= 0.0:
        lift, drag = lift_drag_n(abs(va), th, af, env)
        if va < 0:
            drag = -drag
        return abs(va), th, lift, drag, lift, -drag
    # The flow tilt is bounded on the runway: past it the wing is outside the lift and drag
    # model's range (a flat plate there pushes straight down, into the runway).
    ga = min(max(math.atan2(-up, va), -GROUND_FLOW_TILT_MAX_RAD), GROUND_FLOW_TILT_MAX_RAD)
    v = va / math.cos(ga)
    lift, drag = lift_drag_n(v, th - ga, af, env)
    sg, cg = math.sin(ga), math.cos(ga)
    return v, th - ga, lift, drag, lift * cg - drag * sg, -lift * sg - drag * cg


def _ground_terms(V: float, th: float, q: float, T: float, inp, af, env, moving: bool, wd):
    """Ground roll: returns (accel along runway, R, friction, lift, drag, tau, va, alpha).

    ``moving`` is fixed for a whole step (the motion at its start): friction then keeps
    opposing that motion in every RK4 stage, and the step is cut where the speed reaches
    zero, so friction can stop the aircraft but never push it backwards.
    """
    va, alpha, lift, drag, fz, fx = _ground_aero(V, th, af, env, wd)
    m, g = af.mass_kg, env.g_mps2
    R = m * g - fz - T * math.sin(th)
    Rp = max(R, 0.0)
    F = T * math.cos(th) + fx
    fmax = af.mu_roll * Rp
    if moving or fmax < F:
        fric = fmax
        acc = (F - fric) / m
    else:  # at rest: static friction cancels the forward force (no reverse thrust exists)
        fric = F
        acc = 0.0
    tau = _tau(inp, va, alpha, q - wd.q_gust_radps, af, env)
    if th <= 0.0 and q <= 0.0 and tau < 0.0:  # nose gear holds theta >= 0
        tau = 0.0
    if th >= af.tail_strike_pitch_rad and q >= 0.0 and tau > 0.0:  # the tail holds it below
        tau = 0.0
    return acc, R, fric, lift, drag, tau, va, alpha


def _ground_deriv(y, T: float, inp: PlantInputs, af: Airframe, env: Environment, moving, wd):
    _, V, th, q = y
    acc, *_rest, tau, _va, _alpha = _ground_terms(V, th, q, T, inp, af, env, moving, wd)
    if (th <= 0.0 and q < 0.0) or (th >= af.tail_strike_pitch_rad and q > 0.0):
        q = 0.0
    return (V, acc, q, tau)


def _rk4(f: Callable, y: tuple, dt: float, *args) -> tuple:
    h = 0.5 * dt
    k1 = f(y, *args)
    k2 = f([a + h * b for a, b in zip(y, k1, strict=True)], *args)
    k3 = f([a + h * b for a, b in zip(y, k2, strict=True)], *args)
    k4 = f([a + dt * b for a, b in zip(y, k3, strict=True)], *args)
    c = dt / 6.0
    return tuple(
        [
            a + c * (b1 + 2.0 * (b2 + b3) + b4)
            for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4, strict=True)
        ]
    )


def _bisect(pred: Callable[[float], bool], dt: float) -> float:
    """Smallest fraction of ``dt`` (to bisection accuracy) at which ``pred`` becomes true."""
    lo, hi = 0.0, dt
    for _ in range(_BISECT_ITERATIONS):
        mid = 0.5 * (lo + hi)
        if pred(mid):
            hi = mid
        else:
            lo = mid
    return hi


def _wind_of(env: Environment, wind: WindSample | None) -> WindSample:
    """The wind of a step: as given, else the config's uniform mean headwind."""
    if wind is not None:
        return wind
    return WindSample(env.headwind_mps) if env.headwind_mps else CALM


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
    T = min(max(inp.thrust_n, 0.0), af.thrust_max_n)
    th, q = state.pitch_rad, state.q_radps
    if state.on_ground:
        V = state.u_mps * math.cos(th) + state.w_mps * math.sin(th)
        _acc, R, fric, lift, drag, tau, va, alpha = _ground_terms(
            V, th, q, T, inp, af, env, V > 0.0, wd
        )
        return Forces(va, alpha, lift, drag, max(R, 0.0), fric, tau, 0.0, V)
    v, a = _air_relative(state.u_mps, state.w_mps, th, wd)
    lift, drag = lift_drag_n(v, a, af, env)
    u, w = state.u_mps, state.w_mps
    return Forces(
        v,
        a,
        lift,
        drag,
        0.0,
        0.0,
        _tau(inp, v, a, q - wd.q_gust_radps, af, env),
        u * math.sin(th) - w * math.cos(th),
        u * math.cos(th) + w * math.sin(th),
    )


def _ground_N(y, T, af, env, wd) -> float:
    _, V, th, _q = y
    fz = _ground_aero(V, th, af, env, wd)[4]
    return fz + T * math.sin(th) - af.mass_kg * env.g_mps2


def _to_state(y_ground) -> PlantState:
    x, V, th, q = y_ground
    return PlantState(x, 0.0, V * math.cos(th), V * math.sin(th), th, q, True)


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
    T = min(max(inp.thrust_n, 0.0), af.thrust_max_n)
    events: list[PlantEvent] = []
    s, remaining = state, dt_s
    for _ in range(4):  # at most a few contact changes in one step
        if remaining <= 0.0:
            break
        step = _ground_step if s.on_ground else _air_step
        s, used, event = step(s, T, inp, af, env, remaining, wd)
        if event is not None:
            events.append(
                PlantEvent(
                    event.kind,
                    dt_s - remaining + used,
                    event.sink_mps,
                    event.pitch_rad,
                    event.airspeed_mps,
                    event.x_m,
                )
            )
        remaining -= used
    return StepResult(s, forces(s, inp, af, env, wd) if with_forces else None, tuple(events), T)


def _air_step(s: PlantState, T, inp, af, env, dt, wd):
    c = aero_constants(af, env)
    y0 = (s.x_m, s.alt_m, s.u_mps, s.w_mps, s.pitch_rad, s.q_radps)
    y1 = _rk4(_air_deriv, y0, dt, T, inp, af, env, c, wd)
    if y1[1] >= -_CONTACT_TOL_M:
        x, h, u, w, th, q = y1
        return PlantState(x, h, u, w, th, q, False), dt, None
    t = _bisect(lambda h: _rk4(_air_deriv, y0, h, T, inp, af, env, c, wd)[1] < 0.0, dt)
    x, _h, u, w, th, q = _rk4(_air_deriv, y0, t, T, inp, af, env, c, wd)
    st, ct = math.sin(th), math.cos(th)
    sink = -(u * st - w * ct)
    V = u * ct + w * st  # horizontal speed kept; the vertical speed is absorbed
    v_air, _ = _air_relative(u, w, th, wd)
    pitch_at_contact = th
    if th < 0.0:  # nose gear first: the runway sets the pitch to zero
        th, q = 0.0, max(q, 0.0)
    landed = _to_state((x, max(V, 0.0), th, q))
    return landed, t, PlantEvent("touchdown", t, sink, pitch_at_contact, v_air, x)


def _ground_step(s: PlantState, T, inp, af, env, dt, wd):
    th0 = s.pitch_rad
    V0 = s.u_mps * math.cos(th0) + s.w_mps * math.sin(th0)
    y0 = (s.x_m, V0, th0, s.q_radps)
    mv = V0 > 0.0
    tail = af.tail_strike_pitch_rad

    def roll(h: float) -> tuple:  # the ground roll from y0 over h seconds
        return _rk4(_ground_deriv, y0, h, T, inp, af, env, mv, wd)

    if th0 > tail:  # touched down nose-high: the tail meets the runway with the mains
        y = _clamp_tail(y0, tail)
        return _to_state(y), 0.0, PlantEvent("tail_strike", 0.0, pitch_rad=th0, x_m=y[0])
    if _ground_N(y0, T, af, env, wd) >= 0.0 and V0 > 0.0:  # airborne at once
        return _airborne(y0, af, env), 0.0, _liftoff_event(y0, 0.0, af, env, wd)
    y1 = roll(dt)
    t_tail = None
    if th0 < tail < y1[2]:  # the tail reaches the runway inside the step: cut the step there
        t_tail = _bisect(lambda h: roll(h)[2] >= tail, dt)
        dt = t_tail
        y1 = roll(dt)
    if _ground_N(y1, T, af, env, wd) >= 0.0 and y1[1] > 0.0:
        t = _bisect(lambda h: _ground_N(roll(h), T, af, env, wd) >= 0.0, dt)
        y = roll(t)
        return _airborne(y, af, env), t, _liftoff_event(y, t, af, env, wd)
    if V0 > 0.0 and y1[1] < 0.0:  # friction stops the roll; it never reverses it
        t = _bisect(lambda h: roll(h)[1] <= 0.0, dt)
        x, _V, th, q = roll(t)
        stopped = _clamp_tail(_clamp_nose((x, 0.0, th, q)), tail)
        return _to_state(stopped), t, PlantEvent("stopped", t, x_m=x, pitch_rad=th)
    if t_tail is not None:
        y = _clamp_tail(y1, tail)
        v_air = _ground_aero(y[1], tail, af, env, wd)[0]
        return _to_state(y), dt, PlantEvent("tail_strike", dt, 0.0, tail, v_air, y[0])
    return _to_state(_clamp_tail(_clamp_nose(y1), tail)), dt, None


def _clamp_nose(y):
    x, V, th, q = y
    if th < 0.0:
        return (x, V, 0.0, max(q, 0.0))
    return y


def _clamp_tail(y, tail_rad: float):
    """On the tail: pitch at the tail-strike angle, the runway's reaction stops the nose-up rate."""
    x, V, th, q = y
    if th >= tail_rad:
        return (x, V, tail_rad, min(q, 0.0))
    return y


def _airborne(y, af, env) -> PlantState:
    x, V, th, q = y
    return PlantState(x, 0.0, V * math.cos(th), V * math.sin(th), th, q, False)


def _liftoff_event(y, t: float, af, env: Environment, wd: WindSample) -> PlantEvent:
    x, V, th, _q = y
    va = _ground_aero(V, th, af, env, wd)[0] if wd.updraft_mps else V + wd.headwind_mps
    return PlantEvent("liftoff", t, 0.0, th, va, x)
