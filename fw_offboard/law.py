"""The unified law (GUIDE section 4): a saturated feedback-linearising thrust law and a PD
pitch law, one formula for the ground and the air.

Pure functions of (vehicle state, reference, the law's airframe estimate, gains). The
thrust makes du/dt = du_d/dt - k_T sigma(e1) under the law's model in the contact state
that model predicts; tau = -k_theta e2 - k_q e3 + dq_d/dt. See ``docs/law.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fw_offboard.airframe import lift_drag_n
from fw_offboard.config import Airframe, Environment, LawGains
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


def sigma(s: float, L: float, M: float) -> float:
    """Linear saturation for (L, M): identity on [-L, L], odd, continuous, |sigma| < M.

    ``sigma(s) = L + atan(n (s - L)) / n`` above L and ``-L + atan(n (s + L)) / n`` below
    -L, with ``n = pi / (2 (M - L))`` (the paper prints ``+L`` on the lower branch, which
    breaks continuity and oddness; see ``docs/law.md``).
    """
    if s > L:
        n = math.pi / (2.0 * (M - L))
        return L + math.atan(n * (s - L)) / n
    if s < -L:
        n = math.pi / (2.0 * (M - L))
        return -L + math.atan(n * (s + L)) / n
    return s


def air_body_velocity(st: VehicleState) -> tuple[float, float]:
    """(u, w) of the air-relative velocity in body axes, from airspeed and alpha.

    Lift, drag and the stall depend on the flow, so the law tracks u_d on it; in calm air
    these are the inertial u and w.
    """
    return st.airspeed_mps * math.cos(st.alpha_rad), st.airspeed_mps * math.sin(st.alpha_rad)


def thrust_air_n(st: VehicleState, u_dot_wanted: float, af: Airframe, env: Environment) -> float:
    """Thrust that gives du/dt = ``u_dot_wanted`` in the air under the law's model.

    u and w are air-relative (steady wind: the same dynamics as the inertial ones).
    """
    lift, drag = lift_drag_n(st.airspeed_mps, st.alpha_rad, af, env)
    a = st.alpha_rad
    w_air = air_body_velocity(st)[1]
    return (
        af.mass_kg * (u_dot_wanted + st.q_radps * w_air + env.g_mps2 * math.sin(st.pitch_rad))
        - lift * math.sin(a)
        + drag * math.cos(a)
    )


def thrust_ground_n(st: VehicleState, u_dot_wanted: float, af: Airframe, env: Environment) -> float:
    """Thrust that gives du/dt = ``u_dot_wanted`` rolling on the runway (alpha = theta).

    From m x'' = T cos(theta) - D - mu (m g - L - T sin(theta)) and
    du/dt = cos(theta) x'' - q w.
    """
    th = st.pitch_rad
    lift, drag = lift_drag_n(st.airspeed_mps, th, af, env)
    ct = math.cos(th)
    m = af.mass_kg
    return (
        m * (u_dot_wanted + st.q_radps * air_body_velocity(st)[1]) / ct
        + drag
        + af.mu_roll * (m * env.g_mps2 - lift)
    ) / (ct + af.mu_roll * math.sin(th))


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
    e1 = u - ref.u_d_mps
    e2 = st.pitch_rad - ref.pitch_d_rad
    e3 = st.q_radps - ref.q_d_radps
    u_dot = ref.u_d_dot_mps2 - gains.k_T * sigma(e1, gains.sat_L, gains.sat_M)
    ground = False
    thrust = thrust_air_n(st, u_dot, af, env)
    if st.on_ground:
        t_ground = thrust_ground_n(st, u_dot, af, env)
        lift, _ = lift_drag_n(st.airspeed_mps, st.pitch_rad, af, env)
        reaction = af.mass_kg * env.g_mps2 - lift - max(t_ground, 0.0) * math.sin(st.pitch_rad)
        if reaction > 0.0:
            thrust, ground = t_ground, True
    limited = min(max(thrust, 0.0), af.thrust_max_n)
    tau = -gains.k_theta * e2 - gains.k_q * e3 + ref.q_d_dot_radps2
    return LawOutput(thrust, limited, tau, e1, e2, e3, limited != thrust, ground)
