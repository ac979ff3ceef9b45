"""The air the plant flies in: mean wind, Dryden turbulence and a discrete gust.

Facts and sources: ``real-air.md`` sections 2 and 3 (MIL-F-8785C). Along the runway only
(the plant is longitudinal): a headwind (+ from ahead), an updraft (+ up) and a pitch-rate
gust q_g, held constant over one physics step.

- Mean wind: uniform, or the MIL-F-8785C log profile ``W(h) = W20 ln(h / z0) / ln(20 ft /
  z0)``, z0 = 0.15 ft, held at its 3 ft value below 3 ft (``environment.headwind_mps`` is the
  value at 20 ft).
- Dryden turbulence, low altitude: ``L_w = h``, ``L_u = h / (0.177 + 0.000823 h)^1.2``
  (feet, h clipped to 10..1000 ft), ``sigma_w = 0.1 W20``, ``sigma_u = sigma_w / (0.177 +
  0.000823 h)^0.4``, with the transfer functions H_u, H_w and H_q (MathWorks "Dryden Wind
  Turbulence Model"). Each filter is discretised exactly for the step (matrix exponential
  and Van Loan's noise covariance), with its coefficients recomputed every step from the
  current height and airspeed, so the statistics do not depend on the step. The filters
  run on unit-variance states that the current sigmas scale, and start from their
  stationary distribution. The frozen-field assumption needs airspeed: below
  :data:`MIN_TURBULENCE_AIRSPEED_MPS` that floor is used.
- A 1-cosine gust (vertical and horizontal amplitudes, build-up time d): "pass" is
  ``(v/2)(1 - cos(pi t / d))`` over 2 d and then nothing; "hold" builds up over d and stays.
  It starts at ``environment.gust_at``: a time, or an event the plant sees (descending
  through 5 m, through the flare height or half of it; rotation speed on the ground).
"""

from __future__ import annotations

import math

import numpy as np

from fw_offboard.airframe import stall_speed_mps
from fw_offboard.config import Airframe, Config, Environment, trigger_time_s
from sim_plant.dynamics import WindSample

FT_M = 0.3048
#: Roughness length of the log profile (MIL-F-8785C terminal phase), m.
Z0_M = 0.15 * FT_M
#: The profile's reference height (20 ft) and its floor (3 ft), m.
H20_M = 20.0 * FT_M
H_PROFILE_MIN_M = 3.0 * FT_M
#: Turbulence below 10 ft uses the 10 ft scales; above 1000 ft is not low altitude.
H_TURB_MIN_FT = 10.0
H_TURB_MAX_FT = 1000.0
#: Airspeed floor of the frozen-field turbulence filters.
MIN_TURBULENCE_AIRSPEED_MPS = 1.0
#: Descending through this height is the "short_final" event.
SHORT_FINAL_M = 5.0
_SQRT3 = math.sqrt(3.0)


def mean_headwind_mps(env: Environment, alt_m: float) -> float:
    """The mean wind at height ``alt_m`` (uniform, or the log profile through 20 ft)."""
    if env.wind_profile == "uniform" or env.headwind_mps == 0.0:
        return env.headwind_mps
    h = max(alt_m, H_PROFILE_MIN_M)
    return env.headwind_mps * math.log(h / Z0_M) / math.log(H20_M / Z0_M)


def _expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential of a stack (..., n, n) by scaling and squaring a Taylor series."""
    norm = float(np.max(np.sum(np.abs(m), axis=-1)))
    s = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    a = m / (2.0**s)
    eye = np.broadcast_to(np.eye(m.shape[-1]), m.shape)
    out = eye.copy()
    term = eye.copy()
    for k in range(1, 14):
        term = term @ a / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def _w_system(T: np.ndarray, Tq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) stacks of the unit-variance w/q filter, one per aircraft.

    x1, x2 are the (1 + T s)^-2 chain: w_n = sqrt(3) x1 + (1 - sqrt(3)) x2 realises
    (1 + sqrt(3) T s) / (1 + T s)^2 driven by white noise of intensity 1 / T (unit
    stationary variance); x3 = w_n / (1 + Tq s) is the q_g filter's lag.
    """
    a, c = 1.0 / T, 1.0 / Tq
    A = np.zeros(T.shape + (3, 3))
    A[..., 0, 0] = -a
    A[..., 1, 0] = a
    A[..., 1, 1] = -a
    A[..., 2, 0] = _SQRT3 * c
    A[..., 2, 1] = (1.0 - _SQRT3) * c
    A[..., 2, 2] = -c
    B = np.zeros(T.shape + (3, 1))
    B[..., 0, 0] = np.sqrt(a)
    return A, B


def _discretise(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact transition and noise covariance of dx = A x dt + B dW over ``dt`` (Van Loan)."""
    n = A.shape[-1]
    m = np.zeros(A.shape[:-2] + (2 * n, 2 * n))
    m[..., :n, :n] = -A
    m[..., :n, n:] = B @ np.swapaxes(B, -1, -2)
    m[..., n:, n:] = np.swapaxes(A, -1, -2)
    e = _expm(m * dt)
    phi = np.swapaxes(e[..., n:, n:], -1, -2)
    q = phi @ e[..., :n, n:]
    return phi, 0.5 * (q + np.swapaxes(q, -1, -2))


def _stationary(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """P with A P + P A' + B B' = 0 (the stationary covariance), per aircraft."""
    n = A.shape[-1]
    eye = np.eye(n)
    k = np.einsum("ij,...kl->...ikjl", eye, A).reshape(A.shape[:-2] + (n * n, n * n))
    k = k + np.einsum("...ij,kl->...ikjl", A, eye).reshape(k.shape)
    rhs = -(B @ np.swapaxes(B, -1, -2)).reshape(A.shape[:-2] + (n * n, 1))
    p = np.linalg.solve(k, rhs).reshape(A.shape)
    return 0.5 * (p + np.swapaxes(p, -1, -2))


def _correlated(cov: np.ndarray, z: np.ndarray) -> np.ndarray:
    """N(0, cov) from standard normals ``z`` (..., n); ``cov`` positive definite."""
    n = cov.shape[-1]
    chol = np.linalg.cholesky(cov + 1e-15 * np.eye(n))
    return (chol @ z[..., None])[..., 0]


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
        self.w20_mps = np.asarray(w20_mps, dtype=float)
        self.span_m = span_m
        self.x_u = np.array(z0[:, 0], dtype=float)
        A, B = _w_system(*self._times(alt_m, airspeed_mps)[1:])
        self.x_w = _correlated(_stationary(A, B), z0[:, 1:])

    def _times(self, alt_m: np.ndarray, airspeed_mps: np.ndarray):
        v = np.maximum(airspeed_mps, MIN_TURBULENCE_AIRSPEED_MPS)
        h = np.clip(np.asarray(alt_m, dtype=float) / FT_M, H_TURB_MIN_FT, H_TURB_MAX_FT)
        k = 0.177 + 0.000823 * h
        t_u = h / k**1.2 * FT_M / v
        return t_u, h * FT_M / v, 4.0 * self.span_m / (math.pi * v)

    def step(
        self, alt_m: np.ndarray, airspeed_mps: np.ndarray, dt_s: float, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance ``dt_s`` with standard normals ``z`` (n, 4); return (u_g, w_g, q_g) after it.

        u_g is along the body x axis (+ forward), w_g along body z (+ down), q_g nose-up.
        """
        v = np.maximum(airspeed_mps, MIN_TURBULENCE_AIRSPEED_MPS)
        t_u, t_w, t_q = self._times(alt_m, airspeed_mps)
        a_u = np.exp(-dt_s / t_u)  # exact for the first-order u filter
        self.x_u = a_u * self.x_u + np.sqrt(1.0 - a_u * a_u) * z[:, 0]
        A, B = _w_system(t_w, t_q)
        phi, q = _discretise(A, B, dt_s)
        self.x_w = (phi @ self.x_w[..., None])[..., 0] + _correlated(q, z[:, 1:])
        h = np.clip(np.asarray(alt_m, dtype=float) / FT_M, H_TURB_MIN_FT, H_TURB_MAX_FT)
        sigma_w = 0.1 * self.w20_mps
        sigma_u = sigma_w / (0.177 + 0.000823 * h) ** 0.4
        w_n = _SQRT3 * self.x_w[:, 0] + (1.0 - _SQRT3) * self.x_w[:, 1]
        q_g = -sigma_w * (w_n - self.x_w[:, 2]) / (v * t_q)
        return sigma_u * self.x_u, sigma_w * w_n, q_g


def gust_value(t_since_s: float, length_s: float, shape: str) -> float:
    """The 1-cosine gust's fraction of its amplitude ``t_since_s`` after it starts."""
    if t_since_s <= 0.0:
        return 0.0
    if shape == "hold" and t_since_s >= length_s:
        return 1.0
    if t_since_s >= 2.0 * length_s:
        return 0.0
    return 0.5 * (1.0 - math.cos(math.pi * t_since_s / length_s))


class WindField:
    """The run's wind: mean profile + turbulence + gust, sampled once per physics step.

    Parameters
    ----------
    cfg
        The run's configuration (``environment.*``; the flare height and rotation speed
        for the gust's events).
    airframe
        The plant's airframe (span for q_g; stall speed for the "rotation" event).
    """

    def __init__(self, cfg: Config, airframe: Airframe) -> None:
        env = cfg.environment
        self.env = env
        self.turbulence: Dryden | None = None
        if env.turbulence == "dryden" and env.w20_mps > 0.0:
            alt0 = cfg.scenario.landing_alt_m if cfg.scenario.name == "landing" else 0.0
            v0 = cfg.scenario.landing_u_mps if cfg.scenario.name == "landing" else 0.0
            self.rng = np.random.default_rng(env.seed)
            self.turbulence = Dryden(
                env.w20_mps,
                airframe.span_m,
                np.array([alt0]),
                np.array([v0]),
                self.rng.standard_normal((1, 4)),
            )
        self.gust_on = env.gust_vertical_mps != 0.0 or env.gust_horizontal_mps != 0.0
        self.gust_start_s = trigger_time_s("environment.gust_at", env.gust_at)
        self.gust_event = env.gust_at if self.gust_start_s is None and env.gust_at else ""
        self.event_heights = {
            "short_final": SHORT_FINAL_M,
            "flare": cfg.reference.flare_height_m,
            "mid_flare": 0.5 * cfg.reference.flare_height_m,
        }
        self.rotation_mps = cfg.reference.vr_frac * stall_speed_mps(airframe, env)
        self._last_alt_m: float | None = None

    @property
    def calm(self) -> bool:
        """True when the wind is a constant headwind (no turbulence and no gust)."""
        return self.turbulence is None and not self.gust_on and self.env.wind_profile == "uniform"

    def sample(
        self, t_s: float, alt_m: float, on_ground: bool, airspeed_mps: float, dt_s: float
    ) -> WindSample:
        """The wind for the step starting at ``t_s`` (advancing the turbulence by ``dt_s``)."""
        env = self.env
        head = mean_headwind_mps(env, alt_m)
        up = 0.0
        q_g = 0.0
        if self.turbulence is not None:
            ug, wg, qg = self.turbulence.step(
                np.array([alt_m]), np.array([airspeed_mps]), dt_s, self.rng.standard_normal((1, 4))
            )
            u_g, w_g, q_g = float(ug[0]), float(wg[0]), float(qg[0])
            head -= u_g  # u_g: air moving along +x (body x ~ horizontal here), i.e. a tailwind
            up -= w_g
        if self.gust_on:
            self._arm_gust(t_s, alt_m, on_ground, airspeed_mps)
            if self.gust_start_s is not None:
                g = gust_value(t_s - self.gust_start_s, env.gust_length_s, env.gust_shape)
                head += g * env.gust_horizontal_mps
                up += g * env.gust_vertical_mps
        self._last_alt_m = alt_m
        return WindSample(head, up, q_g)

    def _arm_gust(self, t_s: float, alt_m: float, on_ground: bool, airspeed_mps: float) -> None:
        if self.gust_start_s is not None or not self.gust_event:
            return
        if self.gust_event == "rotation":
            hit = on_ground and airspeed_mps >= self.rotation_mps
        else:
            h = self.event_heights[self.gust_event]
            prev = self._last_alt_m
            hit = prev is not None and prev > h >= alt_m and not on_ground
        if hit:
            self.gust_start_s = t_s
