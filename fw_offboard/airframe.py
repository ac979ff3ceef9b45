"""The one airframe model: aerodynamic coefficients, forces, stall speed, pitch moment.

Used by the plant as truth and by the law as its estimate (built with :func:`estimate_of`,
which may differ from the truth on purpose). Pure functions of scalars; see ``docs/model.md``.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

from fw_offboard.config import Airframe, Environment, Estimate, Truth
from fw_offboard.jit import kernel, py_max

#: Below this airspeed the angle of attack is taken as the pitch (no flow direction).
V_EPS_MPS = 1e-3


@kernel
def flow_angle_of(y: float, x: float) -> float:
    """``atan2(y, x)``, as ``atan(y / x)`` where ``x > 0`` (a kernel).

    The plant takes an angle of the flow (its angle of attack, the runway's flow tilt) four
    or five times a physics step, and glibc's ``atan2`` costs about twice ``atan`` and a
    division. For ``x > 0`` the two agree to within two ulps (the quotient's rounding;
    ``docs/model.md``, ``tests/test_dynamics.py``).
    """
    if x > 0.0:
        return math.atan(y / x)
    return math.atan2(y, x)


def aspect_ratio(af: Airframe) -> float:
    """Wing aspect ratio b^2 / S."""
    return af.span_m * af.span_m / af.wing_area_m2


# The formulas are compiled kernels of scalars (`fw_offboard.jit`): the plant's compiled
# step calls them directly, the law through the thin wrappers below that take an Airframe.


@kernel
def stall_alphas(cl0: float, cla: float, clmax: float) -> tuple[float, float]:
    """:func:`stall_alpha_rad` from the coefficients (a kernel)."""
    return (-clmax - cl0) / cla, (clmax - cl0) / cla


@kernel
def lift_coefficient_of(alpha: float, cl0: float, cla: float, clmax: float, post: float) -> float:
    """:func:`lift_coefficient` from the coefficients (a kernel)."""
    cl = cl0 + cla * alpha
    if -clmax <= cl <= clmax:
        return cl
    a_neg, a_pos = stall_alphas(cl0, cla, clmax)
    plate = 2.0 * math.sin(alpha) * math.cos(alpha)
    if cl > clmax:
        return max(clmax - post * (alpha - a_pos), plate)
    return min(-clmax + post * (a_neg - alpha), plate)


@kernel
def lift_drag_of(
    v: float,
    alpha: float,
    k: float,
    cl0: float,
    cla: float,
    clmax: float,
    induced: float,
    cd0: float,
    post: float,
) -> tuple[float, float]:
    """:func:`lift_drag_from` with the :func:`aero_constants` unpacked (a kernel)."""
    cl = cl0 + cla * alpha
    if not -clmax <= cl <= clmax:
        cl = lift_coefficient_of(alpha, cl0, cla, clmax, post)
    qs = k * v * v
    return qs * cl, qs * (cd0 + cl * cl * induced)


@kernel
def lift_drag_with(v, alpha, C):  # type: ignore[no-untyped-def]
    """:func:`lift_drag_of` with the :func:`aero_constants` the first seven numbers of ``C``,
    as the law's and the plant's constants start (a kernel)."""
    return lift_drag_of(v, alpha, C[0], C[1], C[2], C[3], C[4], C[5], C[6])


@kernel
def elevator_pitch_accel(
    v_air: float,
    alpha: float,
    q: float,
    elevator: float,
    k: float,
    chord: float,
    cm0: float,
    cma: float,
    cmq: float,
    cmde: float,
    limit: float,
    jyy: float,
) -> float:
    """:func:`pitch_accel_from_elevator` with :func:`elevator_constants` unpacked (a kernel)."""
    de = min(max(elevator, -limit), limit)
    v = max(v_air, V_EPS_MPS)
    cm = cm0 + cma * alpha + cmq * chord * q / (2.0 * v) + cmde * de
    moment = k * v_air * v_air * chord * cm
    return moment / jyy


def warm_up_kernels() -> None:
    """Load the compiled kernels now (numba's first call in a process loads its registries
    and the cached kernels: about 0.3 s here, see ``fw_offboard/jit.py``).

    Real-time loops (``fly``, ``fw-sim``, ``fw-hil``) call it before they start, so the
    first control step or physics step is not the one that stalls.
    """
    stall_alphas(0.2, 5.0, 1.2)
    lift_coefficient_of(0.1, 0.2, 5.0, 1.2, 2.0)
    lift_drag_of(5.0, 0.1, 1.2, 0.2, 5.0, 1.2, 0.08, 0.04, 2.0)
    elevator_pitch_accel(5.0, 0.1, 0.0, 0.0, 1.2, 0.7, 0.0, -2.7, -38.0, -1.0, 0.35, 0.35)


def stall_alpha_rad(af: Airframe) -> tuple[float, float]:
    """Angles of attack (negative, positive) at which the linear C_L reaches -/+ C_Lmax."""
    return stall_alphas(af.cl0, af.cl_alpha_per_rad, af.cl_max)


def lift_coefficient(alpha_rad: float, af: Airframe) -> float:
    """C_L(alpha): linear ``cl0 + cl_alpha alpha`` up to +-C_Lmax, then a continuous stall.

    Past the stall angle C_L falls off linearly with ``post_stall_slope_per_rad`` but never
    below the flat-plate value ``2 sin(alpha) cos(alpha)``, so the curve stays continuous.
    """
    return lift_coefficient_of(
        alpha_rad, af.cl0, af.cl_alpha_per_rad, af.cl_max, af.post_stall_slope_per_rad
    )


def dynamic_factor(af: Airframe, env: Environment) -> float:
    """K = rho S / 2, so that L = K V^2 C_L."""
    return 0.5 * env.rho_kgpm3 * af.wing_area_m2


_CONSTANTS: dict[tuple[int, int], tuple] = {}


def aero_constants(
    af: Airframe, env: Environment
) -> tuple[float, float, float, float, float, float, float]:
    """(K, C_L0, C_La, C_Lmax, 1 / (pi e AR), C_D0, post-stall slope): :func:`lift_drag_of`'s."""
    # Reused per airframe object: keyed by identity, checked by identity (hashing a
    # dataclass each call costs more than the lift and drag).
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
            af.post_stall_slope_per_rad,
        )
        entry = (af, env, consts)
        _CONSTANTS[(id(af), id(env))] = entry
    return entry[2]


def elevator_constants(af: Airframe, env: Environment) -> tuple[float, ...]:
    """(K, chord S / b, C_m0, C_m_alpha, C_m_q, C_m_delta_e, elevator limit, Jyy):
    :func:`elevator_pitch_accel`'s."""
    return (
        dynamic_factor(af, env),
        af.wing_area_m2 / af.span_m,
        af.cm0,
        af.cm_alpha_per_rad,
        af.cm_q,
        af.cm_delta_e_per_rad,
        af.elevator_limit_rad,
        af.jyy_kgm2,
    )


def lift_drag_n(
    airspeed_mps: float, alpha_rad: float, af: Airframe, env: Environment
) -> tuple[float, float]:
    """Lift and drag (N) at an airspeed and angle of attack."""
    return lift_drag_from(airspeed_mps, alpha_rad, aero_constants(af, env), af)


def lift_drag_from(
    airspeed_mps: float, alpha_rad: float, constants: tuple, af: Airframe
) -> tuple[float, float]:
    """Lift and drag (N) from :func:`aero_constants` fetched once.

    L = K V^2 C_L(alpha), D = K V^2 (C_D0 + C_L^2 / (pi e AR)).
    """
    return lift_drag_of(airspeed_mps, alpha_rad, *constants)  # type: ignore[no-any-return]


def stall_speed_mps(af: Airframe, env: Environment) -> float:
    """V_stall = sqrt(2 m g / (rho C_Lmax S)) (4.39 m/s for Table I)."""
    return math.sqrt(2.0 * af.mass_kg * env.g_mps2 / (env.rho_kgpm3 * af.cl_max * af.wing_area_m2))


def is_stalled(alpha_rad: float, af: Airframe) -> bool:
    """True when alpha is past either stall angle."""
    return stalled_of(alpha_rad, stall_alpha_rad(af))  # type: ignore[no-any-return]


@kernel
def stalled_of(alpha: float, stall_a: tuple[float, float]) -> bool:
    """:func:`is_stalled` with the stall angles (:func:`stall_alphas`) given (a kernel)."""
    return not stall_a[0] <= alpha <= stall_a[1]


def trim_alpha_rad(airspeed_mps: float, lift_n: float, af: Airframe, env: Environment) -> float:
    """Angle of attack giving ``lift_n`` at ``airspeed_mps`` on the linear lift curve."""
    k = dynamic_factor(af, env)
    return trim_alpha_of(airspeed_mps, lift_n, k, af.cl0, af.cl_alpha_per_rad)  # type: ignore[no-any-return]


@kernel
def trim_alpha_of(airspeed: float, lift_n: float, k: float, cl0: float, cla: float) -> float:
    """:func:`trim_alpha_rad` with K = rho S / 2 and the lift curve unpacked (a kernel)."""
    v = py_max(airspeed, 1.0)
    qs = k * (v * v)
    return (lift_n / qs - cl0) / cla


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
    consts = elevator_constants(af, env)
    return elevator_pitch_accel(airspeed_mps, alpha_rad, q_radps, elevator_rad, *consts)  # type: ignore[no-any-return]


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
