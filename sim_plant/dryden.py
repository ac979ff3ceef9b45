"""Dryden turbulence, MIL-F-8785C low altitude: u_g, w_g, q_g for a batch of aircraft.

``L_w = h``, ``L_u = h / (0.177 + 0.000823 h)^1.2`` (feet, h clipped to 10..1000 ft),
``sigma_w = 0.1 W20``, ``sigma_u = sigma_w / (0.177 + 0.000823 h)^0.4``, with the transfer
functions H_u, H_w and H_q (MathWorks "Dryden Wind Turbulence Model"; ``real-air.md`` §3).
Each filter is discretised exactly for the step (matrix exponential and Van Loan's noise
covariance), with its coefficients recomputed every step from the current height and
airspeed, so the statistics do not depend on the step. The filters run on unit-variance
states that the current sigmas scale, and start from their stationary distribution. The
frozen-field assumption needs airspeed: below :data:`MIN_TURBULENCE_AIRSPEED_MPS` that floor
is used.

The step is one compiled kernel (:func:`dryden_step`) looping over aircraft, each with its
own discretisation, so an aircraft's gusts do not depend on the others in its batch. It
allocates nothing per aircraft, and its matrix products skip the terms of zero entries
(the Van Loan matrix is half zeros): a sum with a zero term left out is the same sum, so
this changes no nonzero number the filter computes (at most the sign of a zero).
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
#: Taylor terms of the matrix exponential after scaling to a norm <= 0.25 (error < 1e-20).
_TAYLOR_TERMS = 13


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
def _matmul_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``out = a @ b``, summed over k in order (no allocation: the step's scratch). Terms
    of a zero ``a[i, k]`` are skipped: they add a zero, which leaves every sum as it is (a
    zero sum may keep the other sign; the matrices here are half zeros)."""
    n, m, p = a.shape[0], a.shape[1], b.shape[1]
    for i in range(n):
        for j in range(p):
            out[i, j] = 0.0
    for i in range(n):
        for k in range(m):
            aik = a[i, k]
            if aik == 0.0:
                continue
            for j in range(p):
                out[i, j] += aik * b[k, j]


@kernel
def _eye_into(out: np.ndarray) -> None:
    n = out.shape[0]
    for i in range(n):
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0


@kernel
def _matmul_sparse_into(
    a: np.ndarray, b: np.ndarray, cols: np.ndarray, ncols: np.ndarray, out: np.ndarray
) -> None:
    """``out = a @ b`` over ``b``'s nonzeros only (row k's columns ``cols[k, :ncols[k]]``):
    every sum keeps its terms in the order of k, without the zero ones (module notes)."""
    n, m = a.shape[0], a.shape[1]
    for i in range(n):
        for j in range(b.shape[1]):
            out[i, j] = 0.0
    for i in range(n):
        for k in range(m):
            aik = a[i, k]
            if aik == 0.0:
                continue
            for t in range(ncols[k]):
                j = cols[k, t]
                out[i, j] += aik * b[k, j]


@kernel
def _expm_into(
    m: np.ndarray,
    out: np.ndarray,
    term: np.ndarray,
    tmp: np.ndarray,
    cols: np.ndarray,
    ncols: np.ndarray,
) -> None:
    """``out`` = the matrix exponential of ``m``, by scaling and squaring a Taylor series;
    ``term`` and ``tmp`` are scratch of the same shape, ``cols`` (n, n) and ``ncols`` (n,)
    integer scratch (``m`` is scaled in place)."""
    n = m.shape[0]
    norm = 0.0
    for i in range(n):
        row = 0.0
        for j in range(n):
            row += abs(m[i, j])
        norm = max(norm, row)
    s = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    scale = 2.0**s
    for i in range(n):
        ncols[i] = 0
        for j in range(n):
            if s > 0:  # x / 1.0 is x: no division when there is no scaling
                m[i, j] = m[i, j] / scale
            if m[i, j] != 0.0:
                cols[i, ncols[i]] = j
                ncols[i] += 1
    _eye_into(out)
    _eye_into(term)
    for k in range(1, _TAYLOR_TERMS + 1):
        _matmul_sparse_into(term, m, cols, ncols, tmp)
        for i in range(n):
            for j in range(n):
                t = tmp[i, j]
                term[i, j] = t / k if t != 0.0 else t  # a zero over k is that zero
                out[i, j] = out[i, j] + term[i, j]
    for _ in range(s):
        _matmul_into(out, out, tmp)
        out[:, :] = tmp


@kernel
def _discretise_into(
    A: np.ndarray,
    b0: float,
    dt_s: float,
    scratch: np.ndarray,
    cols: np.ndarray,
    phi: np.ndarray,
    q: np.ndarray,
) -> None:
    """Exact transition ``phi`` and noise covariance ``q`` of dx = A x dt + B dW over
    ``dt_s`` (Van Loan); B = [b0, 0, 0]; ``scratch`` is (4, 6, 6), ``cols`` (7, 6) integers."""
    n = A.shape[0]
    m, e, term, tmp = scratch[0], scratch[1], scratch[2], scratch[3]
    for i in range(2 * n):
        for j in range(2 * n):
            m[i, j] = 0.0
    for i in range(n):
        for j in range(n):
            m[i, j] = -A[i, j] * dt_s
            m[n + i, n + j] = A[j, i] * dt_s
    m[0, n] = b0 * b0 * dt_s
    _expm_into(m, e, term, tmp, cols[: 2 * n], cols[2 * n])
    for i in range(n):
        for j in range(n):
            phi[i, j] = e[n + j, n + i]
    # q = phi @ e[:n, n:], symmetrised
    for i in range(n):
        for j in range(n):
            tmp[i, j] = 0.0
    for i in range(n):
        for k in range(n):
            aik = phi[i, k]
            for j in range(n):
                tmp[i, j] += aik * e[k, n + j]
    for i in range(n):
        for j in range(n):
            q[i, j] = 0.5 * (tmp[i, j] + tmp[j, i])


@kernel
def _cholesky3_into(c: np.ndarray, L: np.ndarray) -> None:
    """Lower Cholesky factor of a 3x3 positive definite matrix into ``L``."""
    for i in range(3):
        for j in range(3):
            L[i, j] = 0.0
    for i in range(3):
        for j in range(i + 1):
            s = c[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = math.sqrt(s) if i == j else s / L[j, j]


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
    ``out`` (n, 3).
    """
    scratch = np.empty((4, 6, 6))
    cols = np.empty((7, 6), dtype=np.int64)
    phi, q, L = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    x = np.empty(3)
    for i in range(x_u.shape[0]):
        t_u, t_w, t_q, k = _times(alt_m[i], airspeed_mps[i], span_m)
        a_u = math.exp(-dt_s / t_u)  # exact for the first-order u filter
        x_u[i] = a_u * x_u[i] + math.sqrt(1.0 - a_u * a_u) * z[i, 0]
        _discretise_into(_w_system(t_w, t_q), math.sqrt(1.0 / t_w), dt_s, scratch, cols, phi, q)
        for r in range(3):  # q + 1e-15 I, as it was written with arrays
            for c in range(3):
                q[r, c] = q[r, c] + (1e-15 if r == c else 0.0)
        _cholesky3_into(q, L)
        for r in range(3):
            x[r] = x_w[i, r]
        for r in range(3):
            acc = 0.0
            for j in range(3):
                acc += phi[r, j] * x[j] + L[r, j] * z[i, 1 + j]
            x_w[i, r] = acc
        v = max(airspeed_mps[i], MIN_TURBULENCE_AIRSPEED_MPS)
        sigma_w = 0.1 * w20_mps[i]
        w_n = _SQRT3 * x_w[i, 0] + (1.0 - _SQRT3) * x_w[i, 1]
        out[i, 0] = sigma_w / k**0.4 * x_u[i]
        out[i, 1] = sigma_w * w_n
        out[i, 2] = -sigma_w * (w_n - x_w[i, 2]) / (v * t_q)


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

    def step_one(
        self, alt_m: np.ndarray, airspeed_mps: np.ndarray, dt_s: float, z: np.ndarray
    ) -> tuple[float, float, float]:
        """:meth:`step` for a batch of one, with ``alt_m``, ``airspeed_mps`` (1,) and ``z``
        (1, 4) float arrays given as they are; (u_g, w_g, q_g) as floats."""
        out = self._out
        dryden_step(
            self.x_u, self.x_w, alt_m, airspeed_mps, dt_s, z, self.w20_mps, self.span_m, out
        )
        return float(out[0, 0]), float(out[0, 1]), float(out[0, 2])
