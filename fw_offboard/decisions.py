"""The decisions that keep a flight safe when the air or the airframe is not as planned:
a filtered view of the measured state for the phase machine, the rejected take-off, and the
unstable-approach check that calls a go-around or abandons the approach (``docs/law.md``,
"Decisions"). The unified law stays the inner loop; these only pick the phase.

Pure functions and one small filter, stepped with an explicit ``dt``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fw_offboard.airframe import stall_alpha_rad, trim_alpha_rad
from fw_offboard.config import Airframe, Environment, Phases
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
        a = min(dt_s / self.tau_s, 1.0) if dt_s > 0.0 else 0.0

        # built field by field: dataclasses.replace costs more than the rest of the step
        out = VehicleState(
            timestamp_us=st.timestamp_us,
            x_m=st.x_m,
            alt_m=prev.alt_m + a * (st.alt_m - prev.alt_m),
            ground_speed_mps=prev.ground_speed_mps
            + a * (st.ground_speed_mps - prev.ground_speed_mps),
            climb_rate_mps=prev.climb_rate_mps + a * (st.climb_rate_mps - prev.climb_rate_mps),
            u_mps=st.u_mps,
            w_mps=st.w_mps,
            pitch_rad=st.pitch_rad,
            q_radps=st.q_radps,
            airspeed_mps=prev.airspeed_mps + a * (st.airspeed_mps - prev.airspeed_mps),
            alpha_rad=st.alpha_rad,
            on_ground=st.on_ground,
            armed=st.armed,
            offboard=st.offboard,
            px4_mode=st.px4_mode,
            failsafe=st.failsafe,
        )
        self._last = out
        return out


def stop_distance_m(ground_speed_mps: float, mu_roll: float, g_mps2: float) -> float:
    """Distance to stop with idle thrust on friction alone (drag helps: conservative)."""
    decel = max(mu_roll * g_mps2, 0.05)
    return ground_speed_mps * ground_speed_mps / (2.0 * decel)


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
    if not st.on_ground:
        return None
    left = runway_length_m - st.x_m
    need = stop_distance_m(max(st.ground_speed_mps, 0.0), mu_roll, g_mps2) + ph.abort_margin_m
    if left <= need:
        return f"no lift-off with {left:.0f} m of runway left (x = {st.x_m:.0f} m)"
    if rolling_s >= ph.max_takeoff_roll_s:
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
    if st.on_ground or st.alt_m > chk.gate_m:
        return None
    sink = -st.climb_rate_mps
    if in_flare:
        if flare_s > chk.flare_max_s:  # floating: the air will not let it down
            return f"no touchdown after {flare_s:.0f} s of flare"
        if st.alt_m < chk.flare_height_m / 3.0:
            return None
        if st.airspeed_mps < chk.min_airspeed_mps * 0.95:
            return f"airspeed {st.airspeed_mps:.2f} m/s in the flare"
        if sink > chk.flare_max_sink_mps:
            return f"sink {sink:.2f} m/s in the flare"
        if st.alt_m > chk.flare_height_m + chk.balloon_m:
            return f"ballooned to {st.alt_m:.1f} m in the flare"
        if past_touchdown_m > chk.touchdown_zone_m:
            return f"still {st.alt_m:.1f} m up, {past_touchdown_m:.0f} m past the touchdown point"
        return None
    if abs(st.alt_m - path_alt_m) > chk.path_tolerance_m:
        return f"{st.alt_m - path_alt_m:+.1f} m off the glide path"
    if st.airspeed_mps < chk.min_airspeed_mps:
        return f"airspeed {st.airspeed_mps:.2f} m/s on the approach"
    if sink > chk.max_sink_mps:
        return f"sink {sink:.2f} m/s on the approach"
    return None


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
        self.time_s += dt_s
        a = min(dt_s / self.mean_tau_s, 1.0)
        b = min(dt_s / self.var_tau_s, 1.0)
        (mv, mw), (vv, vw) = self._mean, self._var
        mv, mw = mv + a * (st.airspeed_mps - mv), mw + a * (w - mw)
        dv, dw = st.airspeed_mps - mv, w - mw
        self._mean = (mv, mw)
        self._var = (vv + b * (dv * dv - vv), vw + b * (dw * dw - vw))

    def _unbiased(self, mean_square: float) -> float:
        # the mean square starts from 0: divide by the weight it has gathered so far
        gathered = 1.0 - math.exp(-self.time_s / self.var_tau_s)
        return math.sqrt(mean_square / gathered) if gathered > 1e-9 else 0.0

    @property
    def sigma_airspeed_mps(self) -> float:
        """Standard deviation of the measured airspeed about its mean."""
        return self._unbiased(self._var[0])

    @property
    def sigma_vertical_mps(self) -> float:
        """Standard deviation of the vertical air velocity about its mean."""
        return self._unbiased(self._var[1])


def gust_alpha_margin_rad(airspeed_mps: float, af: Airframe, env: Environment) -> float:
    """How far the trimmed alpha at ``airspeed_mps`` is under the law's model stall angle."""
    trim = trim_alpha_rad(airspeed_mps, af.mass_kg * env.g_mps2, af, env)
    return stall_alpha_rad(af)[1] - trim


def rough_air(
    sigma_vertical_mps: float, touchdown_mps: float, factor: float, af: Airframe, env: Environment
) -> str | None:
    """Why the air is too rough to land in (None when it is not).

    A vertical gust w changes alpha by w / V. At the touchdown speed a ``factor``-sigma
    gust must stay under the stall: ``factor`` sigma_w / V_TD <= the alpha margin there.
    """
    margin = gust_alpha_margin_rad(touchdown_mps, af, env)
    gust = factor * sigma_vertical_mps / touchdown_mps
    if gust <= margin:
        return None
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
    v = min_mps
    while v < max_mps and factor * sigma_vertical_mps / v > gust_alpha_margin_rad(v, af, env):
        v += 0.1
    return min(v, max_mps)
