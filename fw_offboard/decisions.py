"""The decisions that keep a flight safe when the air or the airframe is not as planned:
a filtered view of the measured state for the phase machine, the rejected take-off, and the
unstable-approach check that calls a go-around or abandons the approach (``docs/law.md``,
"Decisions"). The unified law stays the inner loop; these only pick the phase.

Pure functions and one small filter, stepped with an explicit ``dt``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from fw_offboard.config import Phases
from fw_offboard.state import VehicleState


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

        def f(new: float, old: float) -> float:
            return old + a * (new - old)

        out = replace(
            st,
            alt_m=f(st.alt_m, prev.alt_m),
            airspeed_mps=f(st.airspeed_mps, prev.airspeed_mps),
            ground_speed_mps=f(st.ground_speed_mps, prev.ground_speed_mps),
            climb_rate_mps=f(st.climb_rate_mps, prev.climb_rate_mps),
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


def unstable_approach(
    st: VehicleState, path_alt_m: float, chk: ApproachCheck, in_flare: bool, flare_s: float = 0.0
) -> str | None:
    """Why the approach is unstable now (None when it is fine or above the gate).

    In the approach below the gate: off the glide path, too slow, or sinking too fast. In
    the flare (above a third of the flare height, where a climb-out can still be flown):
    too slow or sinking too fast for the flare to absorb.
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
        return None
    if abs(st.alt_m - path_alt_m) > chk.path_tolerance_m:
        return f"{st.alt_m - path_alt_m:+.1f} m off the glide path"
    if st.airspeed_mps < chk.min_airspeed_mps:
        return f"airspeed {st.airspeed_mps:.2f} m/s on the approach"
    if sink > chk.max_sink_mps:
        return f"sink {sink:.2f} m/s on the approach"
    return None
