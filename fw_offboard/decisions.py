"""The decisions that keep a flight safe when the air or the airframe is not as planned:
a filtered view of the measured state for the phase machine, the rejected take-off, and the
unstable-approach check that calls a go-around or abandons the approach (``docs/law.md``,
"Decisions"). The unified law stays the inner loop; these only pick the phase.

Pure functions and one small filter, stepped with an explicit ``dt``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fw_offboard.airframe import stall_alphas, trim_alpha_of
from fw_offboard.config import Airframe, Environment, Phases
from fw_offboard.jit import kernel, kernel_values, py_max, py_min
from fw_offboard.law import law_constants
from fw_offboard.state import VehicleState, measured_updraft_mps


class DecisionFilter:
    """First-order filter of the measured altitude, speeds and climb rate (phase decisions
    only: one noisy sample must not enter the flare, or declare the aircraft stopped).

    Parameters
    ----------
    tau_s
        Time constant (``phases.decision_filter_s``); 0 passes the state through.
    """

    def __init__(self, tau_s: float) -> None:
        self.tau_s = tau_s
        self._last: VehicleState | None = None

    def step(self, st: VehicleState, dt_s: float) -> VehicleState:
        """The filtered state after ``st`` arrived ``dt_s`` after the previous one."""
        prev = self._last
        if prev is None or self.tau_s <= 0.0:
            self._last = st
            return st
        alt, gs, climb, airspeed = filtered_of(
            prev.alt_m,
            prev.ground_speed_mps,
            prev.climb_rate_mps,
            prev.airspeed_mps,
            st.alt_m,
            st.ground_speed_mps,
            st.climb_rate_mps,
            st.airspeed_mps,
            dt_s,
            self.tau_s,
        )
        # built field by field: dataclasses.replace costs more than the rest of the step
        out = VehicleState(
            timestamp_us=st.timestamp_us,
            x_m=st.x_m,
            alt_m=alt,
            ground_speed_mps=gs,
            climb_rate_mps=climb,
            u_mps=st.u_mps,
            w_mps=st.w_mps,
            pitch_rad=st.pitch_rad,
            q_radps=st.q_radps,
            airspeed_mps=airspeed,
            alpha_rad=st.alpha_rad,
            on_ground=st.on_ground,
            armed=st.armed,
            offboard=st.offboard,
            px4_mode=st.px4_mode,
            failsafe=st.failsafe,
        )
        self._last = out
        return out


@kernel
def filtered_of(alt0, gs0, climb0, airspeed0, alt, gs, climb, airspeed, dt_s, tau_s):
    """:meth:`DecisionFilter.step` over scalars: the filtered (altitude, ground speed, climb
    rate, airspeed) from the previous ones and a sample ``dt_s`` later (a kernel)."""
    a = py_min(dt_s / tau_s, 1.0) if dt_s > 0.0 else 0.0
    return (
        alt0 + a * (alt - alt0),
        gs0 + a * (gs - gs0),
        climb0 + a * (climb - climb0),
        airspeed0 + a * (airspeed - airspeed0),
    )


@kernel
def stop_distance_m(ground_speed_mps: float, mu_roll: float, g_mps2: float) -> float:
    """Distance to stop with idle thrust on friction alone (drag helps: conservative)."""
    decel = py_max(mu_roll * g_mps2, 0.05)
    return ground_speed_mps * ground_speed_mps / (2.0 * decel)


#: Why a take-off is rejected (:func:`reject_takeoff_of` codes): go on, the runway left, the time.
TAKEOFF_OK, TAKEOFF_RUNWAY, TAKEOFF_TIME = 0, 1, 2


def reject_takeoff(
    st: VehicleState,
    rolling_s: float,
    runway_length_m: float,
    mu_roll: float,
    g_mps2: float,
    ph: Phases,
) -> str | None:
    """Why the take-off must be rejected now (None to go on).

    No lift-off while the runway left is under the stop distance plus the margin, or after
    ``phases.max_takeoff_roll_s`` of rolling.
    """
    code, left = reject_takeoff_of(
        st.on_ground,
        st.x_m,
        st.ground_speed_mps,
        rolling_s,
        runway_length_m,
        mu_roll,
        g_mps2,
        ph.abort_margin_m,
        ph.max_takeoff_roll_s,
    )
    return takeoff_reason(code, left, st.x_m, rolling_s)


@kernel
def reject_takeoff_of(
    on_ground, x_m, ground_speed, rolling_s, runway_m, mu_roll, g_mps2, margin_m, max_roll_s
):
    """:func:`reject_takeoff` over scalars: (a ``TAKEOFF_*`` code, the runway left) (a kernel)."""
    if not on_ground:
        return TAKEOFF_OK, 0.0
    left = runway_m - x_m
    need = stop_distance_m(py_max(ground_speed, 0.0), mu_roll, g_mps2) + margin_m
    if left <= need:
        return TAKEOFF_RUNWAY, left
    if rolling_s >= max_roll_s:
        return TAKEOFF_TIME, left
    return TAKEOFF_OK, left


def takeoff_reason(code: int, left_m: float, x_m: float, rolling_s: float) -> str | None:
    """The words of a :func:`reject_takeoff_of` code (None: go on)."""
    if code == TAKEOFF_RUNWAY:
        return f"no lift-off with {left_m:.0f} m of runway left (x = {x_m:.0f} m)"
    if code == TAKEOFF_TIME:
        return f"no lift-off after {rolling_s:.0f} s of take-off roll"
    return None


@dataclass(frozen=True, slots=True)
class ApproachCheck:
    """The numbers an approach is checked against (resolved for one airframe)."""

    gate_m: float
    flare_height_m: float
    path_tolerance_m: float
    min_airspeed_mps: float
    max_sink_mps: float
    flare_max_sink_mps: float
    flare_max_s: float
    #: Balloon: back above the flare height by this much in the flare (defaults: off).
    balloon_m: float = float("inf")
    #: Float: still airborne this far past the planned touchdown point, above a third of
    #: the flare height (defaults: off).
    touchdown_zone_m: float = float("inf")

    def values(self) -> tuple[float, ...]:
        """The fields in order, as :func:`unstable_of` takes them."""
        return kernel_values(self)


def unstable_approach(
    st: VehicleState,
    path_alt_m: float,
    chk: ApproachCheck,
    in_flare: bool,
    flare_s: float = 0.0,
    past_touchdown_m: float = 0.0,
) -> str | None:
    """Why the approach is unstable now (None when it is fine or above the gate).

    In the approach below the gate: off the glide path, too slow, or sinking too fast. In
    the flare (above a third of the flare height, where a climb-out can still be flown):
    too slow or sinking too fast for the flare to absorb, ballooned back above the flare
    height, or floating past the touchdown zone (``past_touchdown_m``: x past the planned
    touchdown point). A landing that would be long is a go-around, as a pilot flies it.
    """
    code, a, b = unstable_of(
        st.on_ground,
        st.alt_m,
        st.climb_rate_mps,
        st.airspeed_mps,
        path_alt_m,
        chk.values(),
        in_flare,
        flare_s,
        past_touchdown_m,
    )
    return unstable_reason(code, a, b)


#: Why an approach is unstable (:func:`unstable_of` codes; 0: it is not).
(
    STABLE,
    FLARE_TOO_LONG,
    FLARE_SLOW,
    FLARE_SINK,
    FLARE_BALLOON,
    FLARE_FLOAT,
    OFF_PATH,
    APPROACH_SLOW,
    APPROACH_SINK,
) = range(9)


@kernel
def unstable_of(on_ground, alt, climb, airspeed, path_alt, chk, in_flare, flare_s, past_m):
    """:func:`unstable_approach` over scalars and :meth:`ApproachCheck.values`: (a code,
    the figures its words quote) (a kernel)."""
    gate, flare_h, path_tol, min_as, max_sink, flare_max_sink, flare_max_s, balloon, zone = chk
    if on_ground or alt > gate:
        return STABLE, 0.0, 0.0
    sink = -climb
    if in_flare:
        if flare_s > flare_max_s:  # floating: the air will not let it down
            return FLARE_TOO_LONG, flare_s, 0.0
        if alt < flare_h / 3.0:
            return STABLE, 0.0, 0.0
        if airspeed < min_as * 0.95:
            return FLARE_SLOW, airspeed, 0.0
        if sink > flare_max_sink:
            return FLARE_SINK, sink, 0.0
        if alt > flare_h + balloon:
            return FLARE_BALLOON, alt, 0.0
        if past_m > zone:
            return FLARE_FLOAT, alt, past_m
        return STABLE, 0.0, 0.0
    if abs(alt - path_alt) > path_tol:
        return OFF_PATH, alt - path_alt, 0.0
    if airspeed < min_as:
        return APPROACH_SLOW, airspeed, 0.0
    if sink > max_sink:
        return APPROACH_SINK, sink, 0.0
    return STABLE, 0.0, 0.0


#: The words of each :func:`unstable_of` code, with its figures ``a`` and ``b``.
_UNSTABLE_WORDS = {
    FLARE_TOO_LONG: "no touchdown after {a:.0f} s of flare",
    FLARE_SLOW: "airspeed {a:.2f} m/s in the flare",
    FLARE_SINK: "sink {a:.2f} m/s in the flare",
    FLARE_BALLOON: "ballooned to {a:.1f} m in the flare",
    FLARE_FLOAT: "still {a:.1f} m up, {b:.0f} m past the touchdown point",
    OFF_PATH: "{a:+.1f} m off the glide path",
    APPROACH_SLOW: "airspeed {a:.2f} m/s on the approach",
    APPROACH_SINK: "sink {a:.2f} m/s on the approach",
}


def unstable_reason(code: int, a: float, b: float) -> str | None:
    """The words of an :func:`unstable_of` code with its figures (None: stable)."""
    return None if code == STABLE else _UNSTABLE_WORDS[code].format(a=a, b=b)


class GustMeter:
    """The gust level of the air the aircraft flies through, from the measured state:
    the standard deviations of the airspeed and of the vertical air velocity about their
    slow means (``docs/law.md``, "Decisions": judging the air).

    The vertical air velocity is the climb rate over the ground minus the one through the
    air, h_dot - V sin(theta - alpha). Each is high-passed by a first-order mean of
    ``mean_tau_s`` and its square averaged over ``var_tau_s``.

    Parameters
    ----------
    mean_tau_s, var_tau_s
        Time constants of the mean and of the mean square, s.
    """

    def __init__(self, mean_tau_s: float, var_tau_s: float) -> None:
        self.mean_tau_s = mean_tau_s
        self.var_tau_s = var_tau_s
        self.time_s = 0.0
        self._mean: tuple[float, float] | None = None
        self._var = (0.0, 0.0)

    def reset(self) -> None:
        """Start measuring again."""
        self.time_s, self._mean, self._var = 0.0, None, (0.0, 0.0)

    def step(self, st: VehicleState, dt_s: float) -> None:
        """Take the measured state ``st``, ``dt_s`` after the previous one."""
        w = measured_updraft_mps(st, st.airspeed_mps)
        if self._mean is None:
            self._mean = (st.airspeed_mps, w)
            return
        self.time_s, mv, mw, vv, vw = gust_meter_of(
            self.time_s,
            *self._mean,
            *self._var,
            st.airspeed_mps,
            w,
            dt_s,
            self.mean_tau_s,
            self.var_tau_s,
        )
        self._mean, self._var = (mv, mw), (vv, vw)

    def _unbiased(self, mean_square: float) -> float:
        return unbiased_sigma(mean_square, self.time_s, self.var_tau_s)  # type: ignore[no-any-return]

    @property
    def sigma_airspeed_mps(self) -> float:
        """Standard deviation of the measured airspeed about its mean."""
        return self._unbiased(self._var[0])

    @property
    def sigma_vertical_mps(self) -> float:
        """Standard deviation of the vertical air velocity about its mean."""
        return self._unbiased(self._var[1])


@kernel
def gust_meter_of(time_s, mv, mw, vv, vw, airspeed, w, dt_s, mean_tau_s, var_tau_s):
    """:meth:`GustMeter.step` over scalars, after the first sample: (time, the two means,
    the two mean squares) (a kernel)."""
    time_s += dt_s
    a = py_min(dt_s / mean_tau_s, 1.0)
    b = py_min(dt_s / var_tau_s, 1.0)
    mv, mw = mv + a * (airspeed - mv), mw + a * (w - mw)
    dv, dw = airspeed - mv, w - mw
    return time_s, mv, mw, vv + b * (dv * dv - vv), vw + b * (dw * dw - vw)


@kernel
def unbiased_sigma(mean_square, time_s, var_tau_s):
    """A standard deviation from a mean square that started from 0 (a kernel)."""
    # divide by the weight it has gathered so far
    gathered = 1.0 - math.exp(-time_s / var_tau_s)
    return math.sqrt(mean_square / gathered) if gathered > 1e-9 else 0.0


def gust_alpha_margin_rad(airspeed_mps: float, af: Airframe, env: Environment) -> float:
    """How far the trimmed alpha at ``airspeed_mps`` is under the law's model stall angle."""
    return gust_margin_of(airspeed_mps, law_constants(af, env))  # type: ignore[no-any-return]


@kernel
def gust_margin_of(airspeed, A):
    """:func:`gust_alpha_margin_rad` over :func:`~fw_offboard.law.law_constants` (a kernel)."""
    trim = trim_alpha_of(airspeed, A[7] * A[8], A[0], A[1], A[2])
    return stall_alphas(A[1], A[2], A[3])[1] - trim


def rough_air(
    sigma_vertical_mps: float, touchdown_mps: float, factor: float, af: Airframe, env: Environment
) -> str | None:
    """Why the air is too rough to land in (None when it is not).

    A vertical gust w changes alpha by w / V. At the touchdown speed a ``factor``-sigma
    gust must stay under the stall: ``factor`` sigma_w / V_TD <= the alpha margin there.
    """
    rough, gust, margin = rough_air_of(
        sigma_vertical_mps, touchdown_mps, factor, law_constants(af, env)
    )
    return rough_reason(sigma_vertical_mps, factor, gust, margin) if rough else None


@kernel
def rough_air_of(sigma_vertical, touchdown_speed, factor, A):
    """:func:`rough_air` over scalars: (too rough, the gust's alpha, the margin) (a kernel)."""
    margin = gust_margin_of(touchdown_speed, A)
    gust = factor * sigma_vertical / touchdown_speed
    return not gust <= margin, gust, margin


def rough_reason(sigma_vertical_mps: float, factor: float, gust: float, margin: float) -> str:
    """The words of a :func:`rough_air_of` that found the air too rough."""
    return (
        f"air too rough: vertical gusts sigma {sigma_vertical_mps:.2f} m/s, {factor:g} sigma"
        f" is {gust:.3f} rad of alpha against a {margin:.3f} rad stall margin at touchdown"
    )


def gust_speed_mps(
    min_mps: float,
    max_mps: float,
    sigma_vertical_mps: float,
    factor: float,
    af: Airframe,
    env: Environment,
) -> float:
    """The lowest speed from ``min_mps`` (up to ``max_mps``) at which a ``factor``-sigma
    vertical gust keeps alpha under the stall: a gust increment for climb-out and hold."""
    return gust_speed_of(min_mps, max_mps, sigma_vertical_mps, factor, law_constants(af, env))  # type: ignore[no-any-return]


@kernel
def gust_speed_of(min_mps, max_mps, sigma_vertical, factor, A):
    """:func:`gust_speed_mps` over scalars (a kernel)."""
    v = min_mps
    while v < max_mps and factor * sigma_vertical / v > gust_margin_of(v, A):
        v += 0.1
    return py_min(v, max_mps)
