"""The outer loop: shapes the pitch command theta_c so the unified law stays the inner loop.

Altitude hold after climb-out, a glide path to a planned touchdown point, and a flare to a
small sink rate (GUIDE section 5, item 6). The vertical path is a function of the distance
along the runway, h_ref(x); a climb-rate command follows it and is turned into a pitch
through the law's own lift model. Pure functions of state and plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fw_offboard.airframe import lift_drag_with, stall_alphas, trim_alpha_of
from fw_offboard.config import Airframe, Environment, Reference
from fw_offboard.jit import kernel, kernel_values, py_max, py_min
from fw_offboard.law import law_constants
from fw_offboard.state import VehicleState, measured_updraft_of


@dataclass(frozen=True, slots=True)
class GlidePath:
    """A level segment, a straight glide and an exponential flare ending on the runway.

    The flare is tangent to the glide at ``flare_start_x_m`` and reaches the runway at
    ``touchdown_x_m`` with slope ``touchdown_slope`` (the design sink over the touchdown
    speed).
    """

    start_alt_m: float
    intercept_x_m: float
    tan_glide: float
    flare_start_x_m: float
    flare_lambda_m: float
    flare_offset_m: float
    touchdown_x_m: float
    touchdown_slope: float

    def altitude_m(self, x_m: float) -> tuple[float, float]:
        """h_ref(x) and dh_ref/dx."""
        return glide_altitude(self.values(), x_m)  # type: ignore[no-any-return]

    def values(self) -> tuple[float, ...]:
        """The fields in order, as the kernels take a path."""
        return kernel_values(self)


@kernel
def glide_altitude(path, x_m):
    """:meth:`GlidePath.altitude_m` over :meth:`GlidePath.values` (a kernel)."""
    start_alt, intercept_x, tan_glide, flare_x, lam, offset, touchdown_x, slope_td = path
    if x_m <= intercept_x:
        return start_alt, 0.0
    if x_m <= flare_x:
        return start_alt - (x_m - intercept_x) * tan_glide, -tan_glide
    if x_m <= touchdown_x:
        amp = tan_glide * lam
        e = math.exp(-(x_m - flare_x) / lam)
        return amp * e - offset, -tan_glide * e
    return 0.0, -slope_td


def plan_glide_path(
    x0_m: float, alt0_m: float, touchdown_speed_mps: float, ref: Reference, intercept_m: float
) -> GlidePath:
    """Plan the path from (x0, alt0): level for ``intercept_m``, glide, flare to the runway."""
    return GlidePath(
        *glide_plan(
            x0_m,
            alt0_m,
            touchdown_speed_mps,
            ref.glide_angle_rad,
            ref.flare_sink_mps,
            ref.flare_height_m,
            intercept_m,
        )
    )


@kernel
def glide_plan(x0_m, alt0_m, touchdown_speed, glide_angle, flare_sink, flare_height, intercept_m):
    """:func:`plan_glide_path` over scalars: the path's :meth:`GlidePath.values` (a kernel)."""
    tan_g = math.tan(glide_angle)
    slope_td = py_min(flare_sink / touchdown_speed, 0.9 * tan_g)
    lam = flare_height / (tan_g - slope_td)
    flare_len = lam * math.log(tan_g / slope_td)
    intercept = x0_m + intercept_m
    flare_x = intercept + (alt0_m - flare_height) / tan_g
    return alt0_m, intercept, tan_g, flare_x, lam, lam * slope_td, flare_x + flare_len, slope_td


def climb_rate_command(st: VehicleState, alt_ref_m: float, dalt_dx: float, ref: Reference) -> float:
    """Climb-rate command: path feed-forward plus altitude feedback, within limits."""
    return climb_rate_of(  # type: ignore[no-any-return]
        st.ground_speed_mps,
        st.alt_m,
        alt_ref_m,
        dalt_dx,
        ref.alt_gain_per_s,
        ref.sink_rate_max_mps,
        ref.climb_rate_mps,
    )


@kernel
def climb_rate_of(ground_speed, alt, alt_ref, dalt_dx, alt_gain, sink_max, climb_max):
    """:func:`climb_rate_command` over scalars (a kernel)."""
    cmd = ground_speed * dalt_dx + alt_gain * (alt_ref - alt)
    return py_min(py_max(cmd, -sink_max), climb_max)


def flare_climb_floor_mps(alt_m: float, entry_sink_mps: float, ref: Reference) -> float:
    """The least sink the flare commands at a height: from the sink at flare entry down to
    ``flare_sink_mps`` at the runway, linear in height (PX4's flare shape).

    The flare path h_ref(x) sinks at the ground speed times its slope: in a strong headwind
    the ground speed at touchdown is small and the path alone would float (a 5 m/s headwind
    at 5.5 m/s airspeed leaves 0.5 m/s over the ground). Flown through the air, the flare
    comes down in the same few seconds whatever the wind.
    """
    return flare_floor_of(alt_m, entry_sink_mps, ref.flare_sink_mps, ref.flare_height_m)  # type: ignore[no-any-return]


@kernel
def flare_floor_of(alt_m, entry_sink, flare_sink, flare_height):
    """:func:`flare_climb_floor_mps` over scalars (a kernel)."""
    s_td = flare_sink
    s_e = py_max(entry_sink, s_td)
    frac = py_min(py_max(alt_m / flare_height, 0.0), 1.0)
    return -(s_td + (s_e - s_td) * frac)


def path_constants(ref: Reference) -> tuple[float, ...]:
    """The outer loop's gains and limits as :func:`path_pitch` takes them."""
    return (
        ref.updraft_gain,
        ref.climb_rate_gain_radpmps,
        ref.alpha_max_rad,
        ref.stall_alpha_margin_rad,
        ref.pitch_min_rad,
        ref.pitch_max_rad,
        ref.climb_rate_integral_gain_radpm,
        ref.trim_integral_limit_rad,
    )


@kernel
def _unlimited_pitch(airspeed, alpha, pitch, climb, rate, A, R):
    v = py_max(airspeed, 1.0)
    # the climb rate over the ground is the air's plus the air mass's own (an updraft): fly
    # the path relative to the air that gives the commanded one over the ground
    updraft = R[0] * measured_updraft_of(climb, pitch, alpha, v)
    gamma_c = math.asin(py_min(py_max((rate - updraft) / v, -0.5), 0.5))
    trim = trim_alpha_of(v, A[7] * A[8] * math.cos(gamma_c), A[0], A[1], A[2])
    return gamma_c + trim + R[1] * (rate - climb)


@kernel
def alpha_limit_of(alpha_max, stall_margin, cl0, cla, clmax):
    """The largest alpha the outer loop asks for: ``alpha_max_rad``, and at least
    ``stall_alpha_margin_rad`` below the law's model stall angle (a kernel)."""
    return py_min(alpha_max, stall_alphas(cl0, cla, clmax)[1] - stall_margin)


@kernel
def _limited_pitch(theta, alpha, pitch, A, R):
    a_limit = alpha_limit_of(R[2], R[3], A[1], A[2], A[3])
    theta = py_min(theta, pitch - alpha + a_limit)
    return py_min(py_max(theta, R[4]), R[5])


#: The trim integral learns only from climb-rate errors smaller than this, m/s.
TRIM_LEARN_BAND_MPS = 0.3


@kernel
def path_pitch(airspeed, alpha, pitch, climb, rate, trim, dt_s, learn, has_floor, floor, A, R):
    """:meth:`FlightPathLoop.command` over scalars: (theta_c, the trim integral after the
    step); ``A`` is :func:`~fw_offboard.law.law_constants`, ``R`` :func:`path_constants`
    (a kernel)."""
    raw = _unlimited_pitch(airspeed, alpha, pitch, climb, rate, A, R) + trim
    theta = _limited_pitch(raw, alpha, pitch, A, R)
    free = _limited_pitch(raw + 1e-6, alpha, pitch, A, R)  # would more trim move the command?
    err = rate - climb
    if has_floor and theta <= floor:
        theta = floor
        free = theta if err < 0.0 else theta + 1.0  # less trim would not move it
    learn = learn and abs(err) < TRIM_LEARN_BAND_MPS
    if learn and (free > theta or err * trim < 0.0):  # not limited, or unwinding
        lim = R[7]
        trim = py_min(py_max(trim + R[6] * err * dt_s, -lim), lim)
    return theta, trim


class FlightPathLoop:
    """The climb-rate loop with integral action, so the flight path holds its target sink or
    climb under model error and steady wind (``docs/law.md``, "Flight path").

    The integral of the climb-rate error is the trim the law's model gets wrong. It learns
    only in steady flight (the caller says when; and only while the error is under
    :data:`TRIM_LEARN_BAND_MPS`: a capture or a gust is not a trim error), stops while the
    pitch command is limited (conditional anti-windup) and is bounded by
    ``reference.trim_integral_limit_rad``.

    Parameters
    ----------
    ref
        Gains and limits (``climb_rate_integral_gain_radpm``, ``trim_integral_limit_rad``).
    """

    def __init__(self, ref: Reference) -> None:
        self.ref = ref
        self.trim_rad = 0.0
        self._R = path_constants(ref)

    def command(
        self,
        st: VehicleState,
        climb_rate_cmd_mps: float,
        af: Airframe,
        env: Environment,
        dt_s: float,
        learn: bool = True,
        pitch_floor_rad: float | None = None,
    ) -> float:
        """The pitch command now, after integrating the climb-rate error over ``dt_s``
        (when ``learn``).

        ``pitch_floor_rad`` (the flare's nose-up floor) bounds the command from below; the
        integral does not wind down against it.
        """
        theta, self.trim_rad = path_pitch(
            st.airspeed_mps,
            st.alpha_rad,
            st.pitch_rad,
            st.climb_rate_mps,
            climb_rate_cmd_mps,
            self.trim_rad,
            dt_s,
            learn,
            pitch_floor_rad is not None,
            0.0 if pitch_floor_rad is None else pitch_floor_rad,
            law_constants(af, env),
            self._R,
        )
        return theta  # type: ignore[no-any-return]

    def reset(self) -> None:
        """Forget the integral (a new phase of flight)."""
        self.trim_rad = 0.0


#: The lift estimate learns only while the climb rate is this close to its command, m/s.
LIFT_LEARN_BAND_MPS = 0.15


class LiftEstimate:
    """How much more lift than the law's model the airframe needs: an on-line estimate.

    In steady flight the lift equals the weight, so s = L_model(alpha, V) / (m g cos gamma),
    with alpha and V measured and L_model, m the law's, is the factor by which the real
    weight-to-lift ratio exceeds the model's (1 on a matched airframe; a heavier or
    lower-lift airframe flies at a higher alpha and gives s > 1). It behaves as the model
    with its stall speed times sqrt(s): :meth:`speed_factor` scales the approach and
    touchdown speeds by it, so the flare keeps the model's alpha margin (the true stall
    angle is not known, so the alpha cap stays where it is). A first-order filter of time
    constant ``tau_s``; it learns only when told (steady flight) and near the commanded
    climb rate.

    Parameters
    ----------
    tau_s
        Filter time constant (``reference.lift_estimate_tau_s``).
    max_scale
        Upper bound on s (``reference.lift_scale_max``).
    """

    def __init__(self, tau_s: float, max_scale: float) -> None:
        self.tau_s = tau_s
        self.max_scale = max_scale
        self.scale = 1.0

    def update(
        self,
        st: VehicleState,
        climb_rate_cmd_mps: float,
        af: Airframe,
        env: Environment,
        dt_s: float,
    ) -> None:
        """Filter one sample of s over ``dt_s`` (call only in steady flight)."""
        self.scale = lift_scale_update(
            self.scale,
            self.tau_s,
            self.max_scale,
            st.airspeed_mps,
            st.alpha_rad,
            st.climb_rate_mps,
            climb_rate_cmd_mps,
            dt_s,
            law_constants(af, env),
        )

    def speed_factor(self) -> float:
        """sqrt(s), never under 1: an airframe with more lift keeps the model's speeds (its
        true stall angle may be lower than the model's)."""
        return speed_factor_of(self.scale, self.max_scale)  # type: ignore[no-any-return]


@kernel
def lift_scale_update(scale, tau_s, max_scale, airspeed, alpha, climb, rate, dt_s, A):
    """:meth:`LiftEstimate.update` over scalars: the estimate after the sample (a kernel)."""
    if tau_s <= 0.0 or abs(rate - climb) >= LIFT_LEARN_BAND_MPS:
        return scale
    v = airspeed
    if v < 1.0:
        return scale
    sin_g = climb / v
    cos_g = math.sqrt(py_max(1.0 - sin_g * sin_g, 0.5))
    lift_n = lift_drag_with(v, alpha, A)[0]
    raw = lift_n / (A[7] * A[8] * cos_g)
    raw = py_min(py_max(raw, 1.0 / max_scale), max_scale)
    return scale + py_min(dt_s / tau_s, 1.0) * (raw - scale)


@kernel
def speed_factor_of(scale, max_scale):
    """:meth:`LiftEstimate.speed_factor` over scalars (a kernel)."""
    return math.sqrt(py_min(py_max(scale, 1.0), max_scale))
