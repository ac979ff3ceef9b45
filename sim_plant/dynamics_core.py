"""The plant's compiled core: the dynamics of :mod:`sim_plant.dynamics` as numba kernels.

Every function here is a kernel of scalars and tuples (`fw_offboard.jit`);
:func:`sim_plant.dynamics.advance` and :func:`sim_plant.dynamics.forces` are its typed edge.
The plant's constants travel as one tuple ``P`` (:func:`sim_plant.dynamics.plant_constants`);
the inputs as (thrust, tau, has_elevator, elevator); the wind as (headwind, updraft,
pitch-rate gust); a state as (x, alt, u, w, pitch, q, on_ground). Event kinds are codes into
:data:`EVENT_KINDS`. Nothing a kernel returns calls back into Python when it is boxed (no
arrays): a pending signal would otherwise be raised inside the call.
"""

from __future__ import annotations

import math

from fw_offboard.airframe import V_EPS_MPS, elevator_pitch_accel, flow_angle_of, lift_drag_with
from fw_offboard.jit import kernel

_BISECT_ITERATIONS = 40
#: Largest tilt of the relative flow on the runway from a vertical gust, rad.
GROUND_FLOW_TILT_MAX_RAD = 0.15
_SIN_TILT_MAX = math.sin(GROUND_FLOW_TILT_MAX_RAD)
_COS_TILT_MAX = math.cos(GROUND_FLOW_TILT_MAX_RAD)
#: An airborne state this far below the runway counts as contact (numerical guard).
_CONTACT_TOL_M = 1e-9

#: Contact event names by kernel code.
EVENT_KINDS = ("liftoff", "touchdown", "stopped", "tail_strike")
_LIFTOFF, _TOUCHDOWN, _STOPPED, _TAIL = 0, 1, 2, 3
_NO_EVENT = -1
#: Indices into the plant constants ``P``.
_P_MASS, _P_G, _P_TMAX, _P_MU, _P_TAIL = 15, 16, 17, 18, 19


@kernel
def _tau(tau_in, has_elev, elev, v, alpha, q, P):
    if not has_elev:
        return tau_in
    return elevator_pitch_accel(
        v, alpha, q, elev, P[7], P[8], P[9], P[10], P[11], P[12], P[13], P[14]
    )


@kernel
def _air_body(u, w, th, hw, up):
    """The air-relative velocity in body axes (ground velocity minus the wind's)."""
    st, ct = math.sin(th), math.cos(th)
    return u + hw * ct - up * st, w + hw * st + up * ct


@kernel
def _air_relative(u, w, th, hw, up):
    ua, wa = _air_body(u, w, th, hw, up)
    v = math.sqrt(ua * ua + wa * wa)  # the norm _air_deriv takes (an airspeed: no overflow)
    return v, (flow_angle_of(wa, ua) if v > V_EPS_MPS else th)


@kernel
def _air_deriv(y, T, tau_in, has_elev, elev, hw, up, qg, P):
    u, w, th, q = y[2], y[3], y[4], y[5]
    st, ct = math.sin(th), math.cos(th)
    if up == 0.0:
        ua, wa = u + hw * ct, w + hw * st
    else:
        ua, wa = _air_body(u, w, th, hw, up)
    v = math.sqrt(ua * ua + wa * wa)
    if v > V_EPS_MPS:  # sin and cos of alpha straight from the air-relative velocity
        a, sa, ca = flow_angle_of(wa, ua), wa / v, ua / v
    else:
        a, sa, ca = th, st, ct
    lift, drag = lift_drag_with(v, a, P)
    g, m = P[_P_G], P[_P_MASS]
    tau = _tau(tau_in, has_elev, elev, v, a, q - qg, P)
    return (
        u * ct + w * st,
        u * st - w * ct,
        -q * w - g * st + (lift * sa - drag * ca + T) / m,
        q * u + g * ct - (drag * sa + lift * ca) / m,
        q,
        tau,
    )


@kernel
def _stage6(y, h, k):
    """y + h k for the air state (six entries)."""
    return (
        y[0] + h * k[0], y[1] + h * k[1], y[2] + h * k[2],
        y[3] + h * k[3], y[4] + h * k[4], y[5] + h * k[5],
    )  # fmt: skip


@kernel
def _rk4_sum(y, c, k1, k2, k3, k4, i):
    """Entry ``i`` of RK4's y + c (k1 + 2 (k2 + k3) + k4)."""
    return y[i] + c * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@kernel
def _rk4_air(y, dt, T, tau_in, has_elev, elev, hw, up, qg, P):
    h = 0.5 * dt
    k1 = _air_deriv(y, T, tau_in, has_elev, elev, hw, up, qg, P)
    k2 = _air_deriv(_stage6(y, h, k1), T, tau_in, has_elev, elev, hw, up, qg, P)
    k3 = _air_deriv(_stage6(y, h, k2), T, tau_in, has_elev, elev, hw, up, qg, P)
    k4 = _air_deriv(_stage6(y, dt, k3), T, tau_in, has_elev, elev, hw, up, qg, P)
    c = dt / 6.0
    return (
        _rk4_sum(y, c, k1, k2, k3, k4, 0), _rk4_sum(y, c, k1, k2, k3, k4, 1),
        _rk4_sum(y, c, k1, k2, k3, k4, 2), _rk4_sum(y, c, k1, k2, k3, k4, 3),
        _rk4_sum(y, c, k1, k2, k3, k4, 4), _rk4_sum(y, c, k1, k2, k3, k4, 5),
    )  # fmt: skip


@kernel
def _ground_aero(V, th, hw, up, P):
    """On the runway: (airspeed, alpha, lift, drag, vertical aero force, horizontal aero force).

    Horizontal air: alpha = theta, lift up, drag back (a flow from behind, in a tailwind at
    rest, pushes forward). An updraft tilts the relative flow by gamma_a = atan2(-w, V + u_w):
    lift and drag then both have vertical and horizontal parts.
    """
    va = V + hw
    if up == 0.0 or va <= 0.0:
        lift, drag = lift_drag_with(abs(va), th, P)
        if va < 0:
            drag = -drag
        return abs(va), th, lift, drag, lift, -drag
    # The flow tilt is bounded on the runway: past it the wing is outside the lift and drag
    # model's range (a flat plate there pushes straight down, into the runway).
    ga = flow_angle_of(-up, va)
    if abs(ga) > GROUND_FLOW_TILT_MAX_RAD:  # at the bound: its sine and cosine are constants
        side = math.copysign(1.0, ga)
        ga, sg, cg = side * GROUND_FLOW_TILT_MAX_RAD, side * _SIN_TILT_MAX, _COS_TILT_MAX
        v = va / cg
    else:  # the tilt's sine and cosine straight from the relative flow (va > 0 here)
        v = math.sqrt(va * va + up * up)
        sg, cg = -up / v, va / v
    lift, drag = lift_drag_with(v, th - ga, P)
    return v, th - ga, lift, drag, lift * cg - drag * sg, -lift * sg - drag * cg


@kernel
def _ground_terms(V, th, q, T, tau_in, has_elev, elev, moving, hw, up, qg, P):
    """Ground roll: returns (accel along runway, R, friction, lift, drag, tau, va, alpha).

    ``moving`` is fixed for a whole step (the motion at its start): friction then keeps
    opposing that motion in every RK4 stage, and the step is cut where the speed reaches
    zero, so friction can stop the aircraft but never push it backwards.
    """
    va, alpha, lift, drag, fz, fx = _ground_aero(V, th, hw, up, P)
    m, g = P[_P_MASS], P[_P_G]
    R = m * g - fz - T * math.sin(th)
    Rp = max(R, 0.0)
    F = T * math.cos(th) + fx
    fmax = P[_P_MU] * Rp
    if moving or fmax < F:
        fric = fmax
        acc = (F - fric) / m
    else:  # at rest: static friction cancels the forward force (no reverse thrust exists)
        fric = F
        acc = 0.0
    tau = _tau(tau_in, has_elev, elev, va, alpha, q - qg, P)
    if th <= 0.0 and q <= 0.0 and tau < 0.0:  # nose gear holds theta >= 0
        tau = 0.0
    if th >= P[_P_TAIL] and q >= 0.0 and tau > 0.0:  # the tail holds it below
        tau = 0.0
    return acc, R, fric, lift, drag, tau, va, alpha


@kernel
def _ground_deriv(y, T, tau_in, has_elev, elev, moving, hw, up, qg, P):
    V, th, q = y[1], y[2], y[3]
    terms = _ground_terms(V, th, q, T, tau_in, has_elev, elev, moving, hw, up, qg, P)
    acc, tau = terms[0], terms[5]
    if (th <= 0.0 and q < 0.0) or (th >= P[_P_TAIL] and q > 0.0):
        q = 0.0
    return (V, acc, q, tau)


@kernel
def _stage4(y, h, k):
    """y + h k for the ground state (four entries)."""
    return (y[0] + h * k[0], y[1] + h * k[1], y[2] + h * k[2], y[3] + h * k[3])


@kernel
def _roll(y, dt, T, tau_in, has_elev, elev, moving, hw, up, qg, P):
    """The ground roll from ``y`` over ``dt`` (RK4)."""
    args = (T, tau_in, has_elev, elev, moving, hw, up, qg, P)
    h = 0.5 * dt
    k1 = _ground_deriv(y, *args)
    k2 = _ground_deriv(_stage4(y, h, k1), *args)
    k3 = _ground_deriv(_stage4(y, h, k2), *args)
    k4 = _ground_deriv(_stage4(y, dt, k3), *args)
    c = dt / 6.0
    return (
        _rk4_sum(y, c, k1, k2, k3, k4, 0), _rk4_sum(y, c, k1, k2, k3, k4, 1),
        _rk4_sum(y, c, k1, k2, k3, k4, 2), _rk4_sum(y, c, k1, k2, k3, k4, 3),
    )  # fmt: skip


@kernel
def _ground_N(y, T, hw, up, P):
    V, th = y[1], y[2]
    fz = _ground_aero(V, th, hw, up, P)[4]
    return fz + T * math.sin(th) - P[_P_MASS] * P[_P_G]


@kernel
def _to_state(x, V, th, q):
    """A state on the runway: (x, alt, u, w, pitch, q, on_ground)."""
    return (x, 0.0, V * math.cos(th), V * math.sin(th), th, q, True)


@kernel
def _airborne(x, V, th, q):
    return (x, 0.0, V * math.cos(th), V * math.sin(th), th, q, False)


@kernel
def _clamp_nose(y):
    x, V, th, q = y
    if th < 0.0:
        return (x, V, 0.0, max(q, 0.0))
    return y


@kernel
def _clamp_tail(y, tail_rad):
    """On the tail: pitch at the tail-strike angle, the runway's reaction stops the nose-up rate."""
    x, V, th, q = y
    if th >= tail_rad:
        return (x, V, tail_rad, min(q, 0.0))
    return y


@kernel
def _liftoff_airspeed(y, hw, up, P):
    if up != 0.0:
        return _ground_aero(y[1], y[2], hw, up, P)[0]
    return y[1] + hw


@kernel
def _air_step(s, T, tau_in, has_elev, elev, dt, hw, up, qg, P):
    """(state, time used, event kind, sink, pitch, airspeed, x) of one step in the air."""
    y0 = (s[0], s[1], s[2], s[3], s[4], s[5])
    y1 = _rk4_air(y0, dt, T, tau_in, has_elev, elev, hw, up, qg, P)
    if y1[1] >= -_CONTACT_TOL_M:
        return (y1[0], y1[1], y1[2], y1[3], y1[4], y1[5], False), dt, _NO_EVENT, 0.0, 0.0, 0.0, 0.0
    lo, hi = 0.0, dt  # bisection: the first time the wheels reach the runway
    for _ in range(_BISECT_ITERATIONS):
        mid = 0.5 * (lo + hi)
        if _rk4_air(y0, mid, T, tau_in, has_elev, elev, hw, up, qg, P)[1] < 0.0:
            hi = mid
        else:
            lo = mid
    t = hi
    x, _h, u, w, th, q = _rk4_air(y0, t, T, tau_in, has_elev, elev, hw, up, qg, P)
    st, ct = math.sin(th), math.cos(th)
    sink = -(u * st - w * ct)
    V = u * ct + w * st  # horizontal speed kept; the vertical speed is absorbed
    v_air = _air_relative(u, w, th, hw, up)[0]
    pitch_at_contact = th
    if th < 0.0:  # nose gear first: the runway sets the pitch to zero
        th, q = 0.0, max(q, 0.0)
    landed = _to_state(x, max(V, 0.0), th, q)
    return landed, t, _TOUCHDOWN, sink, pitch_at_contact, v_air, x


@kernel
def _ground_step(s, T, tau_in, has_elev, elev, dt, hw, up, qg, P):
    """(state, time used, event kind, sink, pitch, airspeed, x) of one step on the runway."""
    th0 = s[4]
    V0 = s[2] * math.cos(th0) + s[3] * math.sin(th0)
    y0 = (s[0], V0, th0, s[5])
    mv = V0 > 0.0
    tail = P[_P_TAIL]
    if th0 > tail:  # touched down nose-high: the tail meets the runway with the mains
        y = _clamp_tail(y0, tail)
        return _to_state(y[0], y[1], y[2], y[3]), 0.0, _TAIL, 0.0, th0, 0.0, y[0]
    if _ground_N(y0, T, hw, up, P) >= 0.0 and V0 > 0.0:  # airborne at once
        va = _liftoff_airspeed(y0, hw, up, P)
        return _airborne(y0[0], y0[1], y0[2], y0[3]), 0.0, _LIFTOFF, 0.0, y0[2], va, y0[0]
    y1 = _roll(y0, dt, T, tau_in, has_elev, elev, mv, hw, up, qg, P)
    tail_cut = False
    if th0 < tail < y1[2]:  # the tail reaches the runway inside the step: cut the step there
        lo, hi = 0.0, dt
        for _ in range(_BISECT_ITERATIONS):
            mid = 0.5 * (lo + hi)
            if _roll(y0, mid, T, tau_in, has_elev, elev, mv, hw, up, qg, P)[2] >= tail:
                hi = mid
            else:
                lo = mid
        dt = hi
        tail_cut = True
        y1 = _roll(y0, dt, T, tau_in, has_elev, elev, mv, hw, up, qg, P)
    if _ground_N(y1, T, hw, up, P) >= 0.0 and y1[1] > 0.0:
        lo, hi = 0.0, dt
        for _ in range(_BISECT_ITERATIONS):
            mid = 0.5 * (lo + hi)
            ym = _roll(y0, mid, T, tau_in, has_elev, elev, mv, hw, up, qg, P)
            if _ground_N(ym, T, hw, up, P) >= 0.0:
                hi = mid
            else:
                lo = mid
        t = hi
        y = _roll(y0, t, T, tau_in, has_elev, elev, mv, hw, up, qg, P)
        va = _liftoff_airspeed(y, hw, up, P)
        return _airborne(y[0], y[1], y[2], y[3]), t, _LIFTOFF, 0.0, y[2], va, y[0]
    if V0 > 0.0 and y1[1] < 0.0:  # friction stops the roll; it never reverses it
        lo, hi = 0.0, dt
        for _ in range(_BISECT_ITERATIONS):
            mid = 0.5 * (lo + hi)
            if _roll(y0, mid, T, tau_in, has_elev, elev, mv, hw, up, qg, P)[1] <= 0.0:
                hi = mid
            else:
                lo = mid
        t = hi
        x, _V, th, q = _roll(y0, t, T, tau_in, has_elev, elev, mv, hw, up, qg, P)
        stopped = _clamp_tail(_clamp_nose((x, 0.0, th, q)), tail)
        st = _to_state(stopped[0], stopped[1], stopped[2], stopped[3])
        return st, t, _STOPPED, 0.0, th, 0.0, x
    if tail_cut:
        y = _clamp_tail(y1, tail)
        v_air = _ground_aero(y[1], tail, hw, up, P)[0]
        return _to_state(y[0], y[1], y[2], y[3]), dt, _TAIL, 0.0, tail, v_air, y[0]
    y = _clamp_tail(_clamp_nose(y1), tail)
    return _to_state(y[0], y[1], y[2], y[3]), dt, _NO_EVENT, 0.0, 0.0, 0.0, 0.0


@kernel
def forces_kernel(s, T_in, tau_in, has_elev, elev, hw, up, qg, P):
    """:func:`forces` on tuples: (airspeed, alpha, lift, drag, R, friction, tau, climb rate,
    ground speed)."""
    T = min(max(T_in, 0.0), P[_P_TMAX])
    th, q = s[4], s[5]
    if s[6]:
        V = s[2] * math.cos(th) + s[3] * math.sin(th)
        acc, R, fric, lift, drag, tau, va, alpha = _ground_terms(
            V, th, q, T, tau_in, has_elev, elev, V > 0.0, hw, up, qg, P
        )
        return (va, alpha, lift, drag, max(R, 0.0), fric, tau, 0.0, V)
    v, a = _air_relative(s[2], s[3], th, hw, up)
    lift, drag = lift_drag_with(v, a, P)
    u, w = s[2], s[3]
    return (
        v,
        a,
        lift,
        drag,
        0.0,
        0.0,
        _tau(tau_in, has_elev, elev, v, a, q - qg, P),
        u * math.sin(th) - w * math.cos(th),
        u * math.cos(th) + w * math.sin(th),
    )


@kernel
def advance_kernel(s, T_in, tau_in, has_elev, elev, dt_s, hw, up, qg, P):
    """:func:`advance` on tuples: (state, applied thrust, event count, events (4 x (kind,
    time, sink, pitch, airspeed, x)), the forces at the end (:func:`forces_kernel`))."""
    T = min(max(T_in, 0.0), P[_P_TMAX])
    # events as tuples, not an array: boxing an array calls back into Python (numba
    # unpickles its dtype), where a pending SIGINT raised inside the call (a SystemError)
    none = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    e0, e1, e2, e3 = none, none, none, none
    n = 0
    remaining = dt_s
    for _ in range(4):  # at most a few contact changes in one step
        if remaining <= 0.0:
            break
        if s[6]:
            s, used, kind, sink, pitch, va, x = _ground_step(
                s, T, tau_in, has_elev, elev, remaining, hw, up, qg, P
            )
        else:
            s, used, kind, sink, pitch, va, x = _air_step(
                s, T, tau_in, has_elev, elev, remaining, hw, up, qg, P
            )
        if kind != _NO_EVENT:
            ev = (float(kind), dt_s - remaining + used, sink, pitch, va, x)
            if n == 0:
                e0 = ev
            elif n == 1:
                e1 = ev
            elif n == 2:
                e2 = ev
            else:
                e3 = ev
            n += 1
        remaining -= used
    return s, T, n, (e0, e1, e2, e3), forces_kernel(s, T_in, tau_in, has_elev, elev, hw, up, qg, P)
