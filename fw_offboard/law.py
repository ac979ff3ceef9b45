"""The unified law (GUIDE section 4): a saturated feedback-linearising thrust law and a PD
pitch law, one formula for the ground and the air.

Pure functions of (vehicle state, reference, the law's airframe estimate, gains). The
thrust makes du/dt = du_d/dt - k_T sigma(e1) under the law's model in the contact state
that model predicts; tau = -k_theta e2 - k_q e3 + dq_d/dt. See ``docs/law.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fw_offboard.airframe import aero_constants, lift_drag_with
from fw_offboard.config import Airframe, Environment, LawGains
from fw_offboard.jit import kernel, py_max, py_min
from fw_offboard.state import VehicleState


@dataclass(frozen=True, slots=True)
class Reference:
    """Desired trajectories at one instant, with their analytic derivatives."""

    u_d_mps: float
    u_d_dot_mps2: float
    pitch_d_rad: float
    q_d_radps: float
    q_d_dot_radps2: float


@dataclass(frozen=True, slots=True)
class LawOutput:
    """The law's output: thrust before and after the [0, T_max] limit, and tau."""

    thrust_cmd_n: float
    thrust_n: float
    pitch_accel_radps2: float
    e1: float
    e2: float
    e3: float
    saturated: bool
    ground_model: bool


@kernel
def sigma(s: float, L: float, M: float) -> float:
    """Linear saturation for (L, M): identity on [-L, L], odd, continuous, |sigma| < M.

    ``sigma(s) = L + atan(n (s - L)) / n`` above L and ``-L + atan(n (s + L)) / n`` below
    -L, with ``n = pi / (2 (M - L))`` (the paper prints ``+L`` on the lower branch, which
    breaks continuity and oddness; see ``docs/law.md``). A kernel.
    """
    if s > L:
        n = math.pi / (2.0 * (M - L))
        return L + math.atan(n * (s - L)) / n
    if s < -L:
        n = math.pi / (2.0 * (M - L))
        return -L + math.atan(n * (s + L)) / n
    return s


def law_constants(af: Airframe, env: Environment) -> tuple[float, ...]:
    """The law's airframe as the kernels take it: :func:`~fw_offboard.airframe.aero_constants`
    then (mass, g, mu_roll, T_max)."""
    return (*aero_constants(af, env), af.mass_kg, env.g_mps2, af.mu_roll, af.thrust_max_n)


def gain_constants(gains: LawGains) -> tuple[float, float, float, float, float]:
    """(L, M, k_T, k_theta, k_q): the gains as :func:`law_kernel` takes them."""
    return gains.sat_L, gains.sat_M, gains.k_T, gains.k_theta, gains.k_q


@kernel
def air_body_of(airspeed, alpha):
    """(u, w) of the air-relative velocity in body axes (:func:`air_body_velocity`; a
    kernel)."""
    return airspeed * math.cos(alpha), airspeed * math.sin(alpha)


@kernel
def thrust_air_of(airspeed, alpha, pitch, q, u_dot_wanted, A):
    """:func:`thrust_air_n` over scalars and :func:`law_constants` (a kernel)."""
    lift, drag = lift_drag_with(airspeed, alpha, A)
    w_air = air_body_of(airspeed, alpha)[1]
    return (
        A[7] * (u_dot_wanted + q * w_air + A[8] * math.sin(pitch))
        - lift * math.sin(alpha)
        + drag * math.cos(alpha)
    )


@kernel
def thrust_ground_of(airspeed, alpha, pitch, q, u_dot_wanted, A):
    """:func:`thrust_ground_n` over scalars and :func:`law_constants` (a kernel)."""
    th = pitch
    lift, drag = lift_drag_with(airspeed, th, A)
    ct = math.cos(th)
    m, g, mu = A[7], A[8], A[9]
    return (
        m * (u_dot_wanted + q * air_body_of(airspeed, alpha)[1]) / ct + drag + mu * (m * g - lift)
    ) / (ct + mu * math.sin(th))


@kernel
def law_kernel(u, airspeed, alpha, pitch, q, on_ground, u_d, u_d_dot, pitch_d, q_d, q_d_dot, A, G):
    """:func:`unified_law` over scalars (a kernel): ``u`` is the speed it tracks, ``A``
    :func:`law_constants`, ``G`` :func:`gain_constants`. Returns (thrust before and after
    the limit, tau, e1, e2, e3, saturated, ground model)."""
    e1 = u - u_d
    e2 = pitch - pitch_d
    e3 = q - q_d
    u_dot = u_d_dot - G[2] * sigma(e1, G[0], G[1])
    ground = False
    thrust = thrust_air_of(airspeed, alpha, pitch, q, u_dot, A)
    if on_ground:
        t_ground = thrust_ground_of(airspeed, alpha, pitch, q, u_dot, A)
        lift = lift_drag_with(airspeed, pitch, A)[0]
        reaction = A[7] * A[8] - lift - py_max(t_ground, 0.0) * math.sin(pitch)
        if reaction > 0.0:
            thrust, ground = t_ground, True
    limited = py_min(py_max(thrust, 0.0), A[10])
    tau = -G[3] * e2 - G[4] * e3 + q_d_dot
    return thrust, limited, tau, e1, e2, e3, limited != thrust, ground


def air_body_velocity(st: VehicleState) -> tuple[float, float]:
    """(u, w) of the air-relative velocity in body axes, from airspeed and alpha.

    Lift, drag and the stall depend on the flow, so the law tracks u_d on it; in calm air
    these are the inertial u and w.
    """
    return air_body_of(st.airspeed_mps, st.alpha_rad)  # type: ignore[no-any-return]


def thrust_air_n(st: VehicleState, u_dot_wanted: float, af: Airframe, env: Environment) -> float:
    """Thrust that gives du/dt = ``u_dot_wanted`` in the air under the law's model.

    u and w are air-relative (steady wind: the same dynamics as the inertial ones).
    """
    A = law_constants(af, env)
    return thrust_air_of(st.airspeed_mps, st.alpha_rad, st.pitch_rad, st.q_radps, u_dot_wanted, A)  # type: ignore[no-any-return]


def thrust_ground_n(st: VehicleState, u_dot_wanted: float, af: Airframe, env: Environment) -> float:
    """Thrust that gives du/dt = ``u_dot_wanted`` rolling on the runway (alpha = theta).

    From m x'' = T cos(theta) - D - mu (m g - L - T sin(theta)) and
    du/dt = cos(theta) x'' - q w.
    """
    A = law_constants(af, env)
    return thrust_ground_of(
        st.airspeed_mps, st.alpha_rad, st.pitch_rad, st.q_radps, u_dot_wanted, A
    )  # type: ignore[no-any-return]


def unified_law(
    st: VehicleState,
    ref: Reference,
    af: Airframe,
    env: Environment,
    gains: LawGains,
    *,
    on_ground_speed: bool = False,
) -> LawOutput:
    """Evaluate the unified law once.

    On the ground the ground inversion is used while the runway reaction it predicts stays
    positive; otherwise (airborne, or a thrust that would lift the aircraft) the air one.
    u is the air-relative one (:func:`air_body_velocity`), or with ``on_ground_speed`` the
    inertial one (the roll-out stops over the ground, whatever the wind).
    """
    u = st.u_mps if on_ground_speed else air_body_velocity(st)[0]
    out = law_kernel(
        u,
        st.airspeed_mps,
        st.alpha_rad,
        st.pitch_rad,
        st.q_radps,
        st.on_ground,
        ref.u_d_mps,
        ref.u_d_dot_mps2,
        ref.pitch_d_rad,
        ref.q_d_radps,
        ref.q_d_dot_radps2,
        law_constants(af, env),
        gain_constants(gains),
    )
    return LawOutput(*out)
