"""Dryden turbulence, MIL-F-8785C low altitude: u_g, w_g, q_g for a batch of aircraft.

``L_w = h``, ``L_u = h / (0.177 + 0.000823 h)^1.2`` (feet, h clipped to 10..1000 ft),
``sigma_w = 0.1 W20``, ``sigma_u = sigma_w / (0.177 + 0.000823 h)^0.4``, with the transfer
functions H_u, H_w and H_q (MathWorks "Dryden Wind Turbulence Model"; ``real-air.md`` §3).
Each filter is discretised exactly for the step (its transition matrix and the covariance of
the noise over the step, :func:`_discretise`), with its coefficients recomputed every step
from the current height and airspeed, so the statistics do not depend on the step. The
filters run on unit-variance states that the current sigmas scale, and start from their
stationary distribution. The frozen-field assumption needs airspeed: below
:data:`MIN_TURBULENCE_AIRSPEED_MPS` that floor is used.

The step is one compiled kernel of scalars (:func:`dryden_advance`), and
:func:`dryden_step` loops it over aircraft, each with its own discretisation, so an
aircraft's gusts do not depend on the others in its batch. The 3x3 matrices are kept as
scalars (lower triangles) and the step is in closed form (the transition's entries, and the
noise covariance that keeps the stationary one stationary): it allocates nothing and costs
about 0.1 us, where the Taylor series of the transition and covariance cost 0.36 us and the
6x6 Van Loan exponential 4.5 us.
"""

from __future__ import annotations

import math

import numpy as np

from fw_offboard.jit import kernel
from sim_plant.constants import FT_M

#: Turbulence below 10 ft uses the 10 ft scales; above 1000 ft is not low altitude.
H_TURB_MIN_FT = 10.0
H_TURB_MAX_FT = 1000.0
#: Airspeed floor of the frozen-field turbulence filters.
MIN_TURBULENCE_AIRSPEED_MPS = 1.0
_SQRT3 = math.sqrt(3.0)


@kernel
def _times(alt_m: float, airspeed_mps: float, span_m: float) -> tuple[float, float, float, float]:
    """(T_u, T_w, T_q, k^0.4) of the filters at a height and airspeed, k = 0.177 + 0.000823 h
    (sigma_u = sigma_w / k^0.4); one power serves both of k's (k^1.2 = k k^0.2)."""
    v = max(airspeed_mps, MIN_TURBULENCE_AIRSPEED_MPS)
    h = min(max(alt_m / FT_M, H_TURB_MIN_FT), H_TURB_MAX_FT)
    k = 0.177 + 0.000823 * h
    k02 = k**0.2
    return h / (k * k02) * FT_M / v, h * FT_M / v, 4.0 * span_m / (math.pi * v), k02 * k02


#: 1 / (k + 2)! for k = 0..15: the series of :func:`_phi12` (its term k = 16 is under 1e-19
#: for |z| < 0.5).
_PHI2_SERIES = tuple(1.0 / math.factorial(k + 2) for k in range(16))


@kernel
def _phi12(z: float) -> tuple[float, float]:
    """``(e^z - 1) / z`` and ``(e^z - 1 - z) / z^2``, accurate at every z (their series near
    0, where the quotients cancel; ``phi1 = 1 + z phi2`` exactly)."""
    if abs(z) < 0.5:
        p2 = _PHI2_SERIES[15]
        for k in range(14, -1, -1):
            p2 = p2 * z + _PHI2_SERIES[k]
        return 1.0 + z * p2, p2
    p1 = math.expm1(z) / z
    return p1, (p1 - 1.0) / z


@kernel
def _stationary_of(
    a: float, c: float, b0: float
) -> tuple[float, float, float, float, float, float]:
    """The w/q filter's stationary covariance P (A P + P A' + B B' = 0, B = [b0, 0, 0]) as
    its lower triangle ``(p00, p10, p11, p20, p21, p22)``; ``a = 1 / T_w``, ``c = 1 / T_q``.

    A is lower triangular (:func:`_discretise`), so the Lyapunov equation solves entry by entry:
    p00 = b0^2 / 2a, p10 = p11 = p00 / 2, p20 = c (sqrt(3) p00 + (1 - sqrt(3)) p10) / (a + c),
    p21 = (c p11 + a p20) / (a + c) (as sqrt(3) p10 + (1 - sqrt(3)) p11 = p11), and
    p22 = sqrt(3) p20 + (1 - sqrt(3)) p21. With b0^2 = a, w_n = sqrt(3) x1 + (1 - sqrt(3)) x2
    has unit variance.
    """
    p00 = b0 * b0 / (2.0 * a)
    p10 = 0.5 * p00
    p11 = p10
    p20 = c * (_SQRT3 * p00 + (1.0 - _SQRT3) * p10) / (a + c)
    p21 = (c * p11 + a * p20) / (a + c)
    p22 = _SQRT3 * p20 + (1.0 - _SQRT3) * p21
    return p00, p10, p11, p20, p21, p22


@kernel
def _discretise(
    a: float, c: float, b0: float, dt_s: float
) -> tuple[
    tuple[float, float, float, float, float, float],
    tuple[float, float, float, float, float, float],
]:
    """Exact transition and noise covariance of the w/q filter over ``dt_s``:
    ``phi = e^(A dt)`` and ``q = int_0^dt e^(A s) B B' e^(A' s) ds``, B = [b0, 0, 0], with

        A = [[-a, 0, 0], [a, -a, 0], [sqrt(3) c, (1 - sqrt(3)) c, -c]]

    (``a = 1 / T_w``, ``c = 1 / T_q``): x1, x2 are the (1 + T_w s)^-2 chain, and
    w_n = sqrt(3) x1 + (1 - sqrt(3)) x2 realises (1 + sqrt(3) T_w s) / (1 + T_w s)^2 driven
    by white noise of intensity 1 / T_w (unit stationary variance); x3 = w_n / (1 + T_q s) is
    the q_g filter's lag. Both come back as their lower triangles ``(x00, x10, x11, x20, x21,
    x22)`` (``phi`` is lower triangular, ``q`` symmetric).

    ``phi`` in closed form: with E = e^(-a h), F = e^(-c h), z = (c - a) h,
    phi00 = phi11 = E, phi10 = a h E, phi22 = F, phi21 = (1 - sqrt(3)) c h F phi1(z) and
    phi20 = c h F (sqrt(3) phi1(z) + (1 - sqrt(3)) a h (phi1(z) - phi2(z))), where
    phi1(z) = (e^z - 1) / z and phi2(z) = (e^z - 1 - z) / z^2 (:func:`_phi12`, exact through
    the double pole c = a, which the flight crosses at h = 4 b / pi). ``q = P - phi P phi'``
    with P the stationary covariance (:func:`_stationary_of`): the covariance a step adds is
    what keeps P stationary.
    """
    h = dt_s
    e, f = math.exp(-a * h), math.exp(-c * h)
    p1, p2 = _phi12((c - a) * h)
    f00, f10, f11 = e, a * h * e, e
    f21 = (1.0 - _SQRT3) * c * h * f * p1
    f20 = c * h * f * (_SQRT3 * p1 + (1.0 - _SQRT3) * a * h * (p1 - p2))
    f22 = f
    p00, p10, p11, p20, p21, p22 = _stationary_of(a, c, b0)
    # M = phi P (full rows), then q = P - M phi' (lower triangle)
    m00 = f00 * p00
    m10 = f10 * p00 + f11 * p10
    m11 = f10 * p10 + f11 * p11
    m20 = f20 * p00 + f21 * p10 + f22 * p20
    m21 = f20 * p10 + f21 * p11 + f22 * p21
    m22 = f20 * p20 + f21 * p21 + f22 * p22
    q00 = p00 - m00 * f00
    q10 = p10 - m10 * f00
    q11 = p11 - (m10 * f10 + m11 * f11)
    q20 = p20 - m20 * f00
    q21 = p21 - (m20 * f10 + m21 * f11)
    q22 = p22 - (m20 * f20 + m21 * f21 + m22 * f22)
    return (f00, f10, f11, f20, f21, f22), (q00, q10, q11, q20, q21, q22)


@kernel
def _cholesky_of(
    m: tuple[float, float, float, float, float, float],
) -> tuple[float, float, float, float, float, float]:
    """The lower Cholesky factor of the symmetric 3x3 ``m + 1e-15 I``, both as lower triangles
    ``(x00, x10, x11, x20, x21, x22)``; the floor keeps a step's tiny covariance definite."""
    l00 = math.sqrt(m[0] + 1e-15)
    l10 = m[1] / l00
    l11 = math.sqrt(m[2] + 1e-15 - l10 * l10)
    l20 = m[3] / l00
    l21 = (m[4] - l20 * l10) / l11
    l22 = math.sqrt(m[5] + 1e-15 - l20 * l20 - l21 * l21)
    return l00, l10, l11, l20, l21, l22


@kernel
def dryden_advance(
    x_u: float,
    x0: float,
    x1: float,
    x2: float,
    alt_m: float,
    airspeed_mps: float,
    dt_s: float,
    z0: float,
    z1: float,
    z2: float,
    z3: float,
    w20_mps: float,
    span_m: float,
) -> tuple[float, float, float, float, float, float, float]:
    """One aircraft's filters advanced by ``dt_s`` with the standard normals ``z0..z3``:
    the new states ``(x_u, x0, x1, x2)`` and ``(u_g, w_g, q_g)`` after the step.

    ``x_u`` is the unit-variance u filter, ``x0..x2`` the w/q filter (:func:`_discretise`). A
    function of scalars, so a compiled caller passes no arrays (each one passed costs numba
    a reference count in and out).
    """
    t_u, t_w, t_q, k04 = _times(alt_m, airspeed_mps, span_m)
    a_u = math.exp(-dt_s / t_u)  # exact for the first-order u filter
    x_u = a_u * x_u + math.sqrt(1.0 - a_u * a_u) * z0
    phi, q = _discretise(1.0 / t_w, 1.0 / t_q, math.sqrt(1.0 / t_w), dt_s)
    f00, f10, f11, f20, f21, f22 = phi
    l00, l10, l11, l20, l21, l22 = _cholesky_of(q)
    n0 = f00 * x0 + l00 * z1
    n1 = f10 * x0 + f11 * x1 + l10 * z1 + l11 * z2
    n2 = f20 * x0 + f21 * x1 + f22 * x2 + l20 * z1 + l21 * z2 + l22 * z3
    v = max(airspeed_mps, MIN_TURBULENCE_AIRSPEED_MPS)
    sigma_w = 0.1 * w20_mps
    w_n = _SQRT3 * n0 + (1.0 - _SQRT3) * n1
    u_g = sigma_w / k04 * x_u
    w_g = sigma_w * w_n
    q_g = -sigma_w * (w_n - n2) / (v * t_q)
    return x_u, n0, n1, n2, u_g, w_g, q_g


@kernel
def dryden_step(
    x_u: np.ndarray,
    x_w: np.ndarray,
    alt_m: np.ndarray,
    airspeed_mps: np.ndarray,
    dt_s: float,
    z: np.ndarray,
    w20_mps: np.ndarray,
    span_m: float,
    out: np.ndarray,
) -> None:
    """Advance every aircraft's filters by ``dt_s`` in place; (u_g, w_g, q_g) into ``out``.

    ``x_u`` (n,), ``x_w`` (n, 3) unit-variance states; ``z`` (n, 4) standard normals;
    ``out`` (n, 3). Each aircraft is :func:`dryden_advance`.
    """
    for i in range(x_u.shape[0]):
        x_u[i], x_w[i, 0], x_w[i, 1], x_w[i, 2], out[i, 0], out[i, 1], out[i, 2] = dryden_advance(
            x_u[i],
            x_w[i, 0],
            x_w[i, 1],
            x_w[i, 2],
            alt_m[i],
            airspeed_mps[i],
            dt_s,
            z[i, 0],
            z[i, 1],
            z[i, 2],
            z[i, 3],
            w20_mps[i],
            span_m,
        )


def _row(values: np.ndarray | float, n: int) -> np.ndarray:
    """``values`` as a contiguous float array of shape (n,) (a copy only when needed)."""
    a = np.asarray(values, dtype=float)
    if a.shape != (n,) or not a.flags.c_contiguous:
        a = np.ascontiguousarray(np.broadcast_to(a, (n,)))
    return a


class Dryden:
    """Dryden u_g, w_g, q_g for a batch of aircraft (shape ``(n,)``; 1 for one flight).

    The filter states are unit-variance; the current sigmas scale them. Noise comes in
    from the caller as standard normals, four per aircraft and step, so each aircraft can
    draw from its own seeded generator.

    Parameters
    ----------
    w20_mps
        Wind at 20 ft (sets the intensities), per aircraft or one for all.
    span_m
        Wing span (the q_g filter's length).
    alt_m, airspeed_mps
        Where the filters start, per aircraft (drawn from their stationary distribution).
    z0
        Standard normals of shape ``(n, 4)`` for that first draw.
    """

    def __init__(
        self,
        w20_mps: float | np.ndarray,
        span_m: float,
        alt_m: np.ndarray,
        airspeed_mps: np.ndarray,
        z0: np.ndarray,
    ) -> None:
        n = z0.shape[0]
        self.w20_mps = np.ascontiguousarray(np.broadcast_to(np.asarray(w20_mps, float), (n,)))
        self.span_m = float(span_m)
        self.x_u = np.array(z0[:, 0], dtype=float)
        self.x_w = np.empty((n, 3))
        alts = np.broadcast_to(np.asarray(alt_m, float), (n,))
        speeds = np.broadcast_to(np.asarray(airspeed_mps, float), (n,))
        for i in range(n):
            _t_u, t_w, t_q, _k04 = _times(float(alts[i]), float(speeds[i]), self.span_m)
            l00, l10, l11, l20, l21, l22 = _cholesky_of(
                _stationary_of(1.0 / t_w, 1.0 / t_q, math.sqrt(1.0 / t_w))
            )
            z1, z2, z3 = (float(v) for v in z0[i, 1:])
            self.x_w[i] = (l00 * z1, l10 * z1 + l11 * z2, l20 * z1 + l21 * z2 + l22 * z3)
        self._out = np.empty((n, 3))

    def step(
        self, alt_m: np.ndarray, airspeed_mps: np.ndarray, dt_s: float, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance ``dt_s`` with standard normals ``z`` (n, 4); return (u_g, w_g, q_g) after it.

        u_g is along the body x axis (+ forward), w_g along body z (+ down), q_g nose-up.
        """
        n = self.x_u.shape[0]
        dryden_step(
            self.x_u,
            self.x_w,
            _row(alt_m, n),
            _row(airspeed_mps, n),
            float(dt_s),
            np.ascontiguousarray(z, dtype=float),
            self.w20_mps,
            self.span_m,
            self._out,
        )
        out = self._out
        return out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy()
