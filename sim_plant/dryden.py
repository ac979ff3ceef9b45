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
scalars (lower triangles): the step allocates nothing, and a compiled mission pays about
0.3 us for it where the 6x6 Van Loan exponential cost 4.5 us.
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
    """(T_u, T_w, T_q, k) of the filters at a height and airspeed; k = 0.177 + 0.000823 h."""
    v = max(airspeed_mps, MIN_TURBULENCE_AIRSPEED_MPS)
    h = min(max(alt_m / FT_M, H_TURB_MIN_FT), H_TURB_MAX_FT)
    k = 0.177 + 0.000823 * h
    return h / k**1.2 * FT_M / v, h * FT_M / v, 4.0 * span_m / (math.pi * v), k


@kernel
def _w_system(t_w: float, t_q: float) -> np.ndarray:
    """A of the unit-variance w/q filter (its B is ``[sqrt(1 / T_w), 0, 0]``).

    x1, x2 are the (1 + T s)^-2 chain: w_n = sqrt(3) x1 + (1 - sqrt(3)) x2 realises
    (1 + sqrt(3) T s) / (1 + T s)^2 driven by white noise of intensity 1 / T (unit
    stationary variance); x3 = w_n / (1 + Tq s) is the q_g filter's lag.
    """
    a, c = 1.0 / t_w, 1.0 / t_q
    A = np.zeros((3, 3))
    A[0, 0] = -a
    A[1, 0] = a
    A[1, 1] = -a
    A[2, 0] = _SQRT3 * c
    A[2, 1] = (1.0 - _SQRT3) * c
    A[2, 2] = -c
    return A


@kernel
def _discretise(
    a: float, c: float, b0: float, dt_s: float
) -> tuple[
    tuple[float, float, float, float, float, float],
    tuple[float, float, float, float, float, float],
]:
    """Exact transition and noise covariance of the w/q filter (:func:`_w_system`) over
    ``dt_s``: ``phi = e^(A dt)`` and ``q = int_0^dt e^(A s) B B' e^(A' s) ds``, B = [b0, 0, 0].

    ``a = 1 / T_w``, ``c = 1 / T_q``. Both come back as their lower triangles
    ``(x00, x10, x11, x20, x21, x22)`` (``phi`` is lower triangular, ``q`` symmetric).
    They are the Taylor series over ``h = dt / 2^s`` (``|A h| <= 1/4``),
    ``phi(h) = sum (A h)^k / k!`` and ``q(h) = sum h^(k+1) / (k+1)! M_k`` with
    ``M_0 = B B'``, ``M_k = A M_(k-1) + M_(k-1) A'`` (the derivatives of
    ``e^(A s) B B' e^(A' s)`` at 0), summed until a term's bound ``(2 |A| h)^k / (k+1)!``
    falls below 1e-18, then doubled ``s`` times: ``q(2h) = q(h) + phi(h) q(h) phi(h)'``,
    ``phi(2h) = phi(h)^2``. That is Van Loan's result without his 6x6 exponential (the same
    numbers to rounding), in scalars, and ``q`` stays a sum of positive-definite terms
    (no ``P - phi P phi'`` cancellation).
    """
    # A = [[a00, 0, 0], [a10, a11, 0], [a20, a21, a22]]
    a00, a10, a11 = -a, a, -a
    a20, a21, a22 = _SQRT3 * c, (1.0 - _SQRT3) * c, -c
    norm = max(a, 2.0 * a, abs(a20) + abs(a21) + c, a + a + abs(a20), a + abs(a21), c) * dt_s
    s = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    h = dt_s / 2.0**s
    ratio = 2.0 * norm / 2.0**s  # 2 |A| h
    # phi(h): the running term t = (A h)^k / k! and the sum f, lower triangles
    t00, t10, t11, t20, t21, t22 = 1.0, 0.0, 1.0, 0.0, 0.0, 1.0
    f00, f10, f11, f20, f21, f22 = 1.0, 0.0, 1.0, 0.0, 0.0, 1.0
    # q(h): M_k (symmetric) and the sum
    m00, m10, m11, m20, m21, m22 = b0 * b0, 0.0, 0.0, 0.0, 0.0, 0.0
    coef = h
    q00, q10, q11, q20, q21, q22 = coef * m00, 0.0, 0.0, 0.0, 0.0, 0.0
    bound = 1.0
    k = 0
    while bound > 1e-18:
        k += 1
        g = h / k
        t00, t10, t11, t20, t21, t22 = (
            t00 * a00 * g,
            (t10 * a00 + t11 * a10) * g,
            t11 * a11 * g,
            (t20 * a00 + t21 * a10 + t22 * a20) * g,
            (t21 * a11 + t22 * a21) * g,
            t22 * a22 * g,
        )
        f00, f10, f11, f20, f21, f22 = (
            f00 + t00,
            f10 + t10,
            f11 + t11,
            f20 + t20,
            f21 + t21,
            f22 + t22,
        )
        # S = A M; M <- S + S'
        s01, s02 = a00 * m10, a00 * m20
        s10, s11, s12 = a10 * m00 + a11 * m10, a10 * m10 + a11 * m11, a10 * m20 + a11 * m21
        s20 = a20 * m00 + a21 * m10 + a22 * m20
        s21 = a20 * m10 + a21 * m11 + a22 * m21
        s22 = a20 * m20 + a21 * m21 + a22 * m22
        m00, m10, m11 = 2.0 * a00 * m00, s10 + s01, 2.0 * s11
        m20, m21, m22 = s20 + s02, s21 + s12, 2.0 * s22
        coef *= h / (k + 1)
        q00, q10, q11 = q00 + coef * m00, q10 + coef * m10, q11 + coef * m11
        q20, q21, q22 = q20 + coef * m20, q21 + coef * m21, q22 + coef * m22
        bound *= ratio / (k + 1)
    for _ in range(s):
        # W = phi q (the entries phi q phi' needs), then q += W phi'
        w00 = f00 * q00
        w10 = f10 * q00 + f11 * q10
        w11 = f10 * q10 + f11 * q11
        w20 = f20 * q00 + f21 * q10 + f22 * q20
        w21 = f20 * q10 + f21 * q11 + f22 * q21
        w22 = f20 * q20 + f21 * q21 + f22 * q22
        q00, q10, q11 = q00 + w00 * f00, q10 + w10 * f00, q11 + w10 * f10 + w11 * f11
        q20, q21 = q20 + w20 * f00, q21 + w20 * f10 + w21 * f11
        q22 = q22 + w20 * f20 + w21 * f21 + w22 * f22
        f00, f10, f11, f20, f21, f22 = (
            f00 * f00,
            f10 * f00 + f11 * f10,
            f11 * f11,
            f20 * f00 + f21 * f10 + f22 * f20,
            f21 * f11 + f22 * f21,
            f22 * f22,
        )
    return (f00, f10, f11, f20, f21, f22), (q00, q10, q11, q20, q21, q22)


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

    ``x_u`` is the unit-variance u filter, ``x0..x2`` the w/q filter (:func:`_w_system`). A
    function of scalars, so a compiled caller passes no arrays (each one passed costs numba
    a reference count in and out).
    """
    t_u, t_w, t_q, k = _times(alt_m, airspeed_mps, span_m)
    a_u = math.exp(-dt_s / t_u)  # exact for the first-order u filter
    x_u = a_u * x_u + math.sqrt(1.0 - a_u * a_u) * z0
    phi, q = _discretise(1.0 / t_w, 1.0 / t_q, math.sqrt(1.0 / t_w), dt_s)
    f00, f10, f11, f20, f21, f22 = phi
    # Cholesky factor of q + 1e-15 I (the floor keeps it definite at tiny steps)
    l00 = math.sqrt(q[0] + 1e-15)
    l10 = q[1] / l00
    l11 = math.sqrt(q[2] + 1e-15 - l10 * l10)
    l20 = q[3] / l00
    l21 = (q[4] - l20 * l10) / l11
    l22 = math.sqrt(q[5] + 1e-15 - l20 * l20 - l21 * l21)
    n0 = f00 * x0 + l00 * z1
    n1 = f10 * x0 + f11 * x1 + l10 * z1 + l11 * z2
    n2 = f20 * x0 + f21 * x1 + f22 * x2 + l20 * z1 + l21 * z2 + l22 * z3
    v = max(airspeed_mps, MIN_TURBULENCE_AIRSPEED_MPS)
    sigma_w = 0.1 * w20_mps
    w_n = _SQRT3 * n0 + (1.0 - _SQRT3) * n1
    u_g = sigma_w / k**0.4 * x_u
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


def _stationary(A: np.ndarray, b0: float) -> np.ndarray:
    """P with A P + P A' + B B' = 0 (the stationary covariance); B = [b0, 0, 0]."""
    n = A.shape[0]
    eye = np.eye(n)
    k = np.kron(A, eye) + np.kron(eye, A)
    rhs = np.zeros(n * n)
    rhs[0] = -b0 * b0
    p = np.linalg.solve(k, rhs).reshape(n, n)
    return 0.5 * (p + p.T)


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
            _t_u, t_w, t_q, _k = _times(float(alts[i]), float(speeds[i]), self.span_m)
            P = _stationary(_w_system(t_w, t_q), math.sqrt(1.0 / t_w))
            self.x_w[i] = np.linalg.cholesky(P + 1e-15 * np.eye(3)) @ z0[i, 1:]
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
