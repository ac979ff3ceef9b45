"""What the law measures: noise and latency on the estimated state (``cfg.sensors``).

The layer above the raw sensors of :mod:`sim_plant.sensors`: PX4's EKF2 outputs (the state
the law is given) are smooth but not perfect, and old by the time the law gets them
(``real-air.md`` section 4). :class:`StateErrors` turns the plant's truth, a
(:class:`~sim_plant.dynamics.PlantState`, :class:`~sim_plant.dynamics.Forces`) pair, into
that measurement, and both places that show the law a state use it: the embedded link
(``fw_offboard.links.embedded``) and ``fw-sim``'s estimator streams (ATTITUDE,
LOCAL_POSITION_NED, VFR_HUD, ...: :data:`ESTIMATED_STREAMS`). The HIL
sensors keep their own raw-sensor noise (:class:`~sim_plant.sensors.GaussianErrors`):
there PX4's own estimator makes the state.

The model:

- Latency: the measurement shown at time t is the truth of the newest physics step at or
  before ``t - latency_s`` (a ring buffer of past truths in sim time, :func:`keep_of` and
  :func:`delayed_row_of`, which the compiled mission keeps its truths by too; before the
  run has that much history, its first truth).
- Noise: additive white Gaussian noise, ``sigma x noise_scale``, on altitude, ground
  speed, airspeed, pitch, pitch rate and climb rate, drawn in that order, six numbers per
  measurement, from one ``np.random.default_rng(seed)``; none is drawn with
  ``noise_scale = 0``. The airspeed reading is kept >= 0 (a pitot reads no negative speed).
- Consistency: the body velocity (u, w) is the one of the noisy ground speed, climb rate
  and pitch (``u = V_g cos th + h' sin th``, ``w = V_g sin th - h' cos th``, as the MAVLink
  link derives it). alpha is the noisy pitch less the noisy air-relative path angle:
  ``alpha' = th' - asin((V sin(th - alpha) + e_climb) / V')``, i.e. the truth's alpha moved
  by the pitch error and the path-angle error (the latter 0 below 1 m/s of airspeed, where
  a path angle means nothing). Position along the runway, the contact flag (a weight-on-
  wheels switch) and the forces other than those named stay the truth.
- Off (``noise_scale = 0`` and ``latency_s = 0``): :attr:`StateErrors.active` is False and
  the callers skip the model, so a run is bit-identical to one without it.
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass, replace

import numpy as np

from fw_offboard.config import Sensors
from fw_offboard.jit import inlined_kernel, py_max, py_min
from sim_plant.dynamics import Forces, PlantState

if typing.TYPE_CHECKING:
    from sim_plant.telemetry import TelemetryInput

#: Below this airspeed the path-angle part of the alpha error is left out.
MIN_PATH_AIRSPEED_MPS = 1.0
#: Truths the latency ring starts with (it grows when the latency needs more).
RING_ROWS = 64
#: What :func:`keep_of` returns instead of a row: a truth of that time (or later) is kept
#: already; the ring is full.
KEPT_ALREADY, RING_FULL = -1, -2


@dataclass(frozen=True, slots=True)
class Measurement:
    """The truth of one physics step (or what the law is shown of it).

    Attributes
    ----------
    time_us : int
        Sim time of the truth the measurement is of.
    state : PlantState
        The state (measured: noisy altitude, u, w, pitch and q).
    forces : Forces
        The forces at it (measured: noisy airspeed, alpha, climb rate and ground speed).
    """

    time_us: int
    state: PlantState
    forces: Forces


def body_velocity(
    ground_speed_mps: float, climb_rate_mps: float, pitch_rad: float
) -> tuple[float, float]:
    """Body (u, w) in FRD of an along-runway speed, a climb rate (up) and a pitch."""
    return body_velocity_of(ground_speed_mps, climb_rate_mps, pitch_rad)  # type: ignore[no-any-return]


@inlined_kernel
def body_velocity_of(ground_speed_mps: float, climb_rate_mps: float, pitch_rad: float):  # type: ignore[no-untyped-def]
    """:func:`body_velocity` (a kernel)."""
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    return ground_speed_mps * c + climb_rate_mps * s, ground_speed_mps * s - climb_rate_mps * c


@inlined_kernel
def noisy_of(alt, pitch, q, airspeed, alpha, climb, gs, e_h, e_gs, e_v, e_th, e_q, e_c):  # type: ignore[no-untyped-def]
    """:meth:`StateErrors.noise` on scalars: the truth's altitude, pitch, q, airspeed,
    alpha, climb rate and ground speed with one draw of the errors on them, as (alt, u, w,
    pitch, q, airspeed, alpha, climb rate, ground speed) (a kernel)."""
    pitch_m = pitch + e_th
    gs_m = gs + e_gs
    climb_m = climb + e_c
    v = py_max(airspeed + e_v, 0.0)
    u, w = body_velocity_of(gs_m, climb_m, pitch_m)
    gamma = pitch - alpha  # the air-relative path angle of the truth
    gamma_m = gamma
    if v > MIN_PATH_AIRSPEED_MPS and airspeed > MIN_PATH_AIRSPEED_MPS:
        climb_air = airspeed * math.sin(gamma) + e_c
        gamma_m = math.asin(py_min(py_max(climb_air / v, -1.0), 1.0))
    return alt + e_h, u, w, pitch_m, q + e_q, v, pitch_m - gamma_m, climb_m, gs_m


@inlined_kernel
def keep_of(ring, hc, o, t_us, latency_us):  # type: ignore[no-untyped-def]
    """Keep a truth of time ``t_us`` in the latency ring: its row (the caller writes the
    truth there), or :data:`KEPT_ALREADY` / :data:`RING_FULL` (nothing changed).

    ``ring[:, 0]`` are the kept truths' times, ``hc[o]`` the first row kept and ``hc[o + 1]``
    how many; rows older than the newest at or before ``t_us - latency_us`` are let go (a
    kernel: both hosts of the sensor errors, :class:`StateErrors` and the compiled
    mission, keep their truths by it).
    """
    head, count = int(hc[o]), int(hc[o + 1])
    n = ring.shape[0]
    if count > 0 and t_us <= ring[(head + count - 1) % n, 0]:
        return KEPT_ALREADY
    if count == n:
        return RING_FULL
    r = (head + count) % n
    ring[r, 0] = t_us
    count += 1
    cut = t_us - latency_us
    while count >= 2 and ring[(head + 1) % n, 0] <= cut:  # the newest at or before it stays
        head = (head + 1) % n
        count -= 1
    hc[o], hc[o + 1] = head, count
    return r


@inlined_kernel
def delayed_row_of(ring, hc, o, t_us, latency_us):  # type: ignore[no-untyped-def]
    """The ring's row (:func:`keep_of`) of the newest truth at or before
    ``t_us - latency_us``; the first kept when none is that old."""
    head, count, n = int(hc[o]), int(hc[o + 1]), ring.shape[0]
    cut = t_us - latency_us
    best = head
    for i in range(count):
        r = (head + i) % n
        if ring[r, 0] > cut:
            break
        best = r
    return best


@dataclass(frozen=True, slots=True)
class ErrorNumbers:
    """The numbers of the ``[sensors]`` section the model runs on (:func:`error_numbers`)."""

    #: The latency, whole microseconds.
    latency_us: int
    #: The six sigmas, ``noise_scale`` applied, in the order the noise is drawn.
    sigmas: tuple[float, ...]

    @property
    def noisy(self) -> bool:
        """Whether noise is added (``noise_scale > 0`` and some sigma > 0)."""
        return any(v > 0.0 for v in self.sigmas)

    @property
    def active(self) -> bool:
        """Whether the model changes anything (noise or latency on)."""
        return self.noisy or self.latency_us > 0


def error_numbers(sensors: Sensors) -> ErrorNumbers:
    """The latency and the six sigmas of ``sensors`` (a negative ``noise_scale`` is none).

    Parameters
    ----------
    sensors
        The ``[sensors]`` section.
    """
    k = max(sensors.noise_scale, 0.0)
    return ErrorNumbers(
        round(sensors.latency_s * 1e6),
        (
            sensors.alt_sigma_m * k,
            sensors.speed_sigma_mps * k,
            sensors.airspeed_sigma_mps * k,
            sensors.pitch_sigma_rad * k,
            sensors.q_sigma_radps * k,
            sensors.climb_rate_sigma_mps * k,
        ),
    )


class StateErrors:
    """Noise and latency of the measured state, seeded (see the module notes).

    Feed it the truth at every physics step (:meth:`push`), and take the measurement when
    the law (or a telemetry stream) needs one (:meth:`sample`); :meth:`measure` does both.

    Parameters
    ----------
    sensors : Sensors
        The ``[sensors]`` section: sigmas, ``noise_scale``, ``latency_s`` and ``seed``.
    """

    def __init__(self, sensors: Sensors) -> None:
        self.sensors = sensors
        numbers = error_numbers(sensors)
        self.latency_us = numbers.latency_us
        self.sigmas = np.array(numbers.sigmas)
        self._rng = np.random.default_rng(sensors.seed)
        # the latency ring (keep_of): times, first row and count; the truths by row
        self._ring = np.zeros((RING_ROWS, 1))
        self._hc = np.zeros(2)
        self._truths: list[Measurement | None] = [None] * RING_ROWS
        #: Whether noise is added (:attr:`ErrorNumbers.noisy`).
        self.noisy = numbers.noisy
        #: Whether the model changes anything (:attr:`ErrorNumbers.active`).
        self.active = numbers.active

    def push(self, time_us: int, state: PlantState, forces: Forces) -> None:
        """Take the truth at ``time_us`` (a time already taken, or the model off: ignored)."""
        if not self.active:
            return
        t, lat = float(time_us), float(self.latency_us)
        r = keep_of(self._ring, self._hc, 0, t, lat)
        if r == RING_FULL:
            self._grow()
            r = keep_of(self._ring, self._hc, 0, t, lat)
        if r >= 0:
            self._truths[r] = Measurement(time_us, state, forces)

    def delayed(self, time_us: int) -> Measurement:
        """The truth of the newest step at or before ``time_us - latency`` (noise-free)."""
        if self._hc[1] == 0.0:
            raise ValueError("no truth pushed yet")
        r = delayed_row_of(self._ring, self._hc, 0, float(time_us), float(self.latency_us))
        m = self._truths[r]
        assert m is not None  # a kept row
        return m

    def _grow(self) -> None:
        """Twice the ring's rows, the kept truths first, in order."""
        head, count = int(self._hc[0]), int(self._hc[1])
        n = self._ring.shape[0]
        order = [(head + i) % n for i in range(count)]
        ring = np.zeros((2 * n, 1))
        ring[:count, 0] = self._ring[order, 0]
        self._truths = [self._truths[r] for r in order] + [None] * (2 * n - count)
        self._ring, self._hc[0] = ring, 0.0

    def sample(self, time_us: int) -> Measurement:
        """What is measured at ``time_us``: the delayed truth with fresh noise on it."""
        m = self.delayed(time_us)
        return self.noise(m) if self.noisy else m

    def measure(self, time_us: int, state: PlantState, forces: Forces) -> Measurement:
        """:meth:`push` the truth at ``time_us``, then :meth:`sample` at that time."""
        self.push(time_us, state, forces)
        return self.sample(time_us)

    def noise(self, m: Measurement) -> Measurement:
        """``m`` with one draw of the noise on it (six normals, in the documented order)."""
        e_h, e_gs, e_v, e_th, e_q, e_c = (self._rng.standard_normal(6) * self.sigmas).tolist()
        s, f = m.state, m.forces
        alt, u, w, pitch, q, v, alpha, climb, gs = noisy_of(
            s.alt_m,
            s.pitch_rad,
            s.q_radps,
            f.airspeed_mps,
            f.alpha_rad,
            f.climb_rate_mps,
            f.ground_speed_mps,
            e_h,
            e_gs,
            e_v,
            e_th,
            e_q,
            e_c,
        )
        state = replace(s, alt_m=alt, u_mps=u, w_mps=w, pitch_rad=pitch, q_radps=q)
        forces = replace(
            f, airspeed_mps=v, alpha_rad=alpha, climb_rate_mps=climb, ground_speed_mps=gs
        )
        return Measurement(m.time_us, state, forces)


#: fw-sim's streams that carry PX4's estimate of the state (EKF2 outputs): built from the
#: measured state. The others, the raw sensors (HIGHRES_IMU) and the status, show the truth.
ESTIMATED_STREAMS = frozenset(
    {
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT",
        "ALTITUDE",
        "VFR_HUD",
    }
)


def estimated_input(t: TelemetryInput, errors: StateErrors, due: list[str]) -> TelemetryInput:
    """``t`` with the measured state in place of the truth, for :data:`ESTIMATED_STREAMS`.

    One measurement (one draw of the noise) serves every estimated stream due at once; with
    the errors off, or no such stream due, ``t`` itself (nothing drawn).
    """
    if not errors.active or ESTIMATED_STREAMS.isdisjoint(due):
        return t
    m = errors.sample(t.time_us)
    return replace(t, plant=m.state, forces=m.forces)
