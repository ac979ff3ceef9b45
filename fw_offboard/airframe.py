"""The one airframe model: aerodynamic coefficients, forces, stall speed, pitch moment.

Used by the plant as truth and by the law as its estimate (built with :func:`estimate_of`,
which may differ from the truth on purpose). Pure functions of scalars; see ``docs/model.md``.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

from fw_offboard.config import Airframe, Environment, Estimate, Truth

#: Below this airspeed the angle of attack is taken as the pitch (no flow direction).
V_EPS_MPS = 1e-3


def aspect_ratio(af: Airframe) -> float:
    """Wing aspect ratio b^2 / S."""
    return af.span_m * af.span_m / af.wing_area_m2


def stall_alpha_rad(af: Airframe) -> tuple[float, float]:
    """Angles of attack (negative, positive) at which the linear C_L reaches -/+ C_Lmax."""
    return ((-af.cl_max - af.cl0) / af.cl_alpha_per_rad, (af.cl_max - af.cl0) / af.cl_alpha_per_rad)


def lift_coefficient(alpha_rad: float, af: Airframe) -> float:
    """C_L(alpha): linear ``cl0 + cl_alpha alpha`` up to +-C_Lmax, then a continuous stall.

    Past the stall angle C_L falls off linearly with ``post_stall_slope_per_rad`` but never
    below the flat-plate value ``2 sin(alpha) cos(alpha)``, so the curve stays continuous.
    """
    cl = af.cl0 + af.cl_alpha_per_rad * alpha_rad
    if -af.cl_max <= cl <= af.cl_max:
        return cl
    a_neg, a_pos = stall_alpha_rad(af)
    plate = 2.0 * math.sin(alpha_rad) * math.cos(alpha_rad)
    if cl > af.cl_max:
        return max(af.cl_max - af.post_stall_slope_per_rad * (alpha_rad - a_pos), plate)
    return min(-af.cl_max + af.post_stall_slope_per_rad * (a_neg - alpha_rad), plate)


def dynamic_factor(af: Airframe, env: Environment) -> float:
    """K = rho S / 2, so that L = K V^2 C_L."""
    return 0.5 * env.rho_kgpm3 * af.wing_area_m2


_CONSTANTS: dict[tuple[int, int], tuple] = {}


def aero_constants(
    af: Airframe, env: Environment
) -> tuple[float, float, float, float, float, float]:
    """(K, C_L0, C_La, C_Lmax, 1 / (pi e AR), C_D0) for the hot path of the plant."""
    # The hot path (four RK4 stages per physics step) reuses these per airframe object.
    # Keyed by identity, checked by identity: hashing a dataclass each call costs more.
    entry = _CONSTANTS.get((id(af), id(env)))
    if entry is None or entry[0] is not af or entry[1] is not env:
        if len(_CONSTANTS) > 256:
            _CONSTANTS.clear()
        consts = (
            dynamic_factor(af, env),
            af.cl0,
            af.cl_alpha_per_rad,
            af.cl_max,
            1.0 / (math.pi * af.oswald_e * aspect_ratio(af)),
            af.cd0,
        )
        entry = (af, env, consts)
        _CONSTANTS[(id(af), id(env))] = entry
    return entry[2]


def lift_drag_n(
    airspeed_mps: float, alpha_rad: float, af: Airframe, env: Environment
) -> tuple[float, float]:
    """Lift and drag (N) at an airspeed and angle of attack."""
    return lift_drag_from(airspeed_mps, alpha_rad, aero_constants(af, env), af)


def lift_drag_from(
    airspeed_mps: float, alpha_rad: float, constants: tuple, af: Airframe
) -> tuple[float, float]:
    """Lift and drag (N) from :func:`aero_constants` fetched once (the plant's RK4 stages).

    L = K V^2 C_L(alpha), D = K V^2 (C_D0 + C_L^2 / (pi e AR)).
    """
    k, cl0, cla, clmax, induced, cd0 = constants
    cl = cl0 + cla * alpha_rad
    if not -clmax <= cl <= clmax:
        cl = lift_coefficient(alpha_rad, af)
    qs = k * airspeed_mps * airspeed_mps
    return qs * cl, qs * (cd0 + cl * cl * induced)


def stall_speed_mps(af: Airframe, env: Environment) -> float:
    """V_stall = sqrt(2 m g / (rho C_Lmax S)) (4.39 m/s for Table I)."""
    return math.sqrt(2.0 * af.mass_kg * env.g_mps2 / (env.rho_kgpm3 * af.cl_max * af.wing_area_m2))


def is_stalled(alpha_rad: float, af: Airframe) -> bool:
    """True when alpha is past either stall angle."""
    a_neg, a_pos = stall_alpha_rad(af)
    return not a_neg <= alpha_rad <= a_pos


def trim_alpha_rad(airspeed_mps: float, lift_n: float, af: Airframe, env: Environment) -> float:
    """Angle of attack giving ``lift_n`` at ``airspeed_mps`` on the linear lift curve."""
    qs = dynamic_factor(af, env) * max(airspeed_mps, 1.0) ** 2
    return (lift_n / qs - af.cl0) / af.cl_alpha_per_rad


def pitch_accel_from_elevator(
    airspeed_mps: float,
    alpha_rad: float,
    q_radps: float,
    elevator_rad: float,
    af: Airframe,
    env: Environment,
) -> float:
    """tau = M / Jyy from the pitch-moment model (elevator-driven plant, for HIL).

    C_m = C_m0 + C_m_alpha alpha + C_m_q c q / (2 V) + C_m_delta_e delta_e, with the
    elevator limited to +-``elevator_limit_rad`` and chord c = S / b.
    """
    lim = af.elevator_limit_rad
    de = min(max(elevator_rad, -lim), lim)
    chord = af.wing_area_m2 / af.span_m
    v = max(airspeed_mps, V_EPS_MPS)
    cm = (
        af.cm0
        + af.cm_alpha_per_rad * alpha_rad
        + af.cm_q * chord * q_radps / (2.0 * v)
        + af.cm_delta_e_per_rad * de
    )
    moment = dynamic_factor(af, env) * airspeed_mps * airspeed_mps * chord * cm
    return moment / af.jyy_kgm2


def truth_of(af: Airframe, truth: Truth) -> Airframe:
    """The plant's airframe: ``af`` with every key that ``truth`` sets replaced."""
    changes = {f.name: getattr(truth, f.name) for f in fields(truth)}
    return replace(af, **{k: v for k, v in changes.items() if v is not None})


def estimate_of(af: Airframe, est: Estimate) -> Airframe:
    """The law's own airframe: the truth with the configured mismatch applied."""
    return replace(
        af,
        mass_kg=af.mass_kg * est.mass_scale,
        cd0=af.cd0 * est.cd0_scale,
        mu_roll=af.mu_roll * est.mu_scale,
        cl0=af.cl0 + est.cl0_offset,
    )
