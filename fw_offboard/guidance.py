"""The outer loop: shapes the pitch command theta_c so the unified law stays the inner loop.

Altitude hold after climb-out, a glide path to a planned touchdown point, and a flare to a
small sink rate (GUIDE section 5, item 6). The vertical path is a function of the distance
along the runway, h_ref(x); a climb-rate command follows it and is turned into a pitch
through the law's own lift model. Pure functions of state and plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fw_offboard.airframe import lift_drag_n, stall_alpha_rad, trim_alpha_rad
from fw_offboard.config import Airframe, Environment, Reference
from fw_offboard.state import VehicleState, measured_updraft_mps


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
        if x_m <= self.intercept_x_m:
            return self.start_alt_m, 0.0
        if x_m <= self.flare_start_x_m:
            return self.start_alt_m - (x_m - self.intercept_x_m) * self.tan_glide, -self.tan_glide
        if x_m <= self.touchdown_x_m:
            amp = self.tan_glide * self.flare_lambda_m
            e = math.exp(-(x_m - self.flare_start_x_m) / self.flare_lambda_m)
            return amp * e - self.flare_offset_m, -self.tan_glide * e
        return 0.0, -self.touchdown_slope


def plan_glide_path(
    x0_m: float, alt0_m: float, touchdown_speed_mps: float, ref: Reference, intercept_m: float
) -> GlidePath:
    """Plan the path from (x0, alt0): level for ``intercept_m``, glide, flare to the runway."""
    tan_g = math.tan(ref.glide_angle_rad)
    slope_td = min(ref.flare_sink_mps / touchdown_speed_mps, 0.9 * tan_g)
    lam = ref.flare_height_m / (tan_g - slope_td)
    flare_len = lam * math.log(tan_g / slope_td)
    intercept = x0_m + intercept_m
    flare_x = intercept + (alt0_m - ref.flare_height_m) / tan_g
    return GlidePath(
        start_alt_m=alt0_m,
        intercept_x_m=intercept,
        tan_glide=tan_g,
        flare_start_x_m=flare_x,
        flare_lambda_m=lam,
        flare_offset_m=lam * slope_td,
        touchdown_x_m=flare_x + flare_len,
        touchdown_slope=slope_td,
    )


def climb_rate_command(st: VehicleState, alt_ref_m: float, dalt_dx: float, ref: Reference) -> float:
    """Climb-rate command: path feed-forward plus altitude feedback, within limits."""
    cmd = st.ground_speed_mps * dalt_dx + ref.alt_gain_per_s * (alt_ref_m - st.alt_m)
    return min(max(cmd, -ref.sink_rate_max_mps), ref.climb_rate_mps)


def flare_climb_floor_mps(alt_m: float, entry_sink_mps: float, ref: Reference) -> float:
    """The least sink the flare commands at a height: from the sink at flare entry down to
    ``flare_sink_mps`` at the runway, linear in height (PX4's flare shape).

    The flare path h_ref(x) sinks at the ground speed times its slope: in a strong headwind
    the ground speed at touchdown is small and the path alone would float (a 5 m/s headwind
    at 5.5 m/s airspeed leaves 0.5 m/s over the ground). Flown through the air, the flare
    comes down in the same few seconds whatever the wind.
    """
    s_td = ref.flare_sink_mps
    s_e = max(entry_sink_mps, s_td)
    frac = min(max(alt_m / ref.flare_height_m, 0.0), 1.0)
    return -(s_td + (s_e - s_td) * frac)


def alpha_limit_rad(af: Airframe, ref: Reference) -> float:
    """The largest alpha the outer loop asks for: ``alpha_max_rad``, and at least
    ``stall_alpha_margin_rad`` below the law's model stall angle."""
    return min(ref.alpha_max_rad, stall_alpha_rad(af)[1] - ref.stall_alpha_margin_rad)


def _unlimited_pitch(
    st: VehicleState, climb_rate_cmd_mps: float, af: Airframe, env: Environment, ref: Reference
) -> float:
    v = max(st.airspeed_mps, 1.0)
    # the climb rate over the ground is the air's plus the air mass's own (an updraft): fly
    # the path relative to the air that gives the commanded one over the ground
    updraft = ref.updraft_gain * measured_updraft_mps(st, v)
    gamma_c = math.asin(min(max((climb_rate_cmd_mps - updraft) / v, -0.5), 0.5))
    alpha = trim_alpha_rad(v, af.mass_kg * env.g_mps2 * math.cos(gamma_c), af, env)
    return gamma_c + alpha + ref.climb_rate_gain_radpmps * (climb_rate_cmd_mps - st.climb_rate_mps)


def _limited_pitch(theta: float, st: VehicleState, af: Airframe, ref: Reference) -> float:
    theta = min(theta, st.pitch_rad - st.alpha_rad + alpha_limit_rad(af, ref))
    return min(max(theta, ref.pitch_min_rad), ref.pitch_max_rad)


#: The trim integral learns only from climb-rate errors smaller than this, m/s.
TRIM_LEARN_BAND_MPS = 0.3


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
        ref = self.ref
        raw = _unlimited_pitch(st, climb_rate_cmd_mps, af, env, ref) + self.trim_rad
        theta = _limited_pitch(raw, st, af, ref)
        free = _limited_pitch(raw + 1e-6, st, af, ref)  # would more trim move the command?
        err = climb_rate_cmd_mps - st.climb_rate_mps
        if pitch_floor_rad is not None and theta <= pitch_floor_rad:
            theta = pitch_floor_rad
            free = theta if err < 0.0 else theta + 1.0  # less trim would not move it
        learn = learn and abs(err) < TRIM_LEARN_BAND_MPS
        if learn and (free > theta or err * self.trim_rad < 0.0):  # not limited, or unwinding
            lim = ref.trim_integral_limit_rad
            step = ref.climb_rate_integral_gain_radpm * err * dt_s
            self.trim_rad = min(max(self.trim_rad + step, -lim), lim)
        return theta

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
        if self.tau_s <= 0.0 or abs(climb_rate_cmd_mps - st.climb_rate_mps) >= LIFT_LEARN_BAND_MPS:
            return
        v = st.airspeed_mps
        if v < 1.0:
            return
        cos_g = math.sqrt(max(1.0 - (st.climb_rate_mps / v) ** 2, 0.5))
        lift_n = lift_drag_n(v, st.alpha_rad, af, env)[0]
        raw = lift_n / (af.mass_kg * env.g_mps2 * cos_g)
        raw = min(max(raw, 1.0 / self.max_scale), self.max_scale)
        self.scale += min(dt_s / self.tau_s, 1.0) * (raw - self.scale)

    def speed_factor(self) -> float:
        """sqrt(s), never under 1: an airframe with more lift keeps the model's speeds (its
        true stall angle may be lower than the model's)."""
        return math.sqrt(min(max(self.scale, 1.0), self.max_scale))
