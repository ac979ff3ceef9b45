"""The air the plant flies in: mean wind, Dryden turbulence and a discrete gust.

Facts and sources: ``real-air.md`` sections 2 and 3 (MIL-F-8785C). Along the runway only
(the plant is longitudinal): a headwind (+ from ahead), an updraft (+ up) and a pitch-rate
gust q_g, held constant over one physics step.

- Mean wind: uniform, or the MIL-F-8785C log profile ``W(h) = W20 ln(h / z0) / ln(20 ft /
  z0)``, z0 = 0.15 ft, held at its 3 ft value below 3 ft (``environment.headwind_mps`` is the
  value at 20 ft).
- Dryden turbulence, low altitude: :class:`~sim_plant.dryden.Dryden` (one compiled kernel
  stepping a batch of aircraft).
- A 1-cosine gust (vertical and horizontal amplitudes, build-up time d): "pass" is
  ``(v/2)(1 - cos(pi t / d))`` over 2 d and then nothing; "hold" builds up over d and stays.
  It starts at ``environment.gust_at``: a time, or an event the plant sees (descending
  through 5 m, through the flare height or half of it; rotation speed on the ground).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from fw_offboard.airframe import stall_speed_mps
from fw_offboard.config import Airframe, Config, Environment, trigger_time_s
from fw_offboard.jit import kernel, py_max
from sim_plant.constants import FT_M
from sim_plant.dynamics import WindSample

if TYPE_CHECKING:
    from sim_plant.dryden import Dryden

#: Roughness length of the log profile (MIL-F-8785C terminal phase), m.
Z0_M = 0.15 * FT_M
#: The profile's reference height (20 ft) and its floor (3 ft), m.
H20_M = 20.0 * FT_M
H_PROFILE_MIN_M = 3.0 * FT_M
#: Descending through this height is the "short_final" event.
SHORT_FINAL_M = 5.0
#: Steps of turbulence noise drawn at once (one generator call per block, not per step).
NORMALS_BLOCK = 512


def mean_headwind_mps(env: Environment, alt_m: float) -> float:
    """The mean wind at height ``alt_m`` (uniform, or the log profile through 20 ft)."""
    return mean_headwind_of(env.headwind_mps, env.wind_profile == "log", alt_m)  # type: ignore[no-any-return]


@kernel
def mean_headwind_of(headwind_mps: float, log_profile: bool, alt_m: float) -> float:
    """:func:`mean_headwind_mps` of the wind at 20 ft and the profile (a kernel)."""
    if not log_profile or headwind_mps == 0.0:
        return headwind_mps
    h = py_max(alt_m, H_PROFILE_MIN_M)
    return headwind_mps * math.log(h / Z0_M) / math.log(H20_M / Z0_M)


def gust_value(t_since_s: float, length_s: float, shape: str) -> float:
    """The 1-cosine gust's fraction of its amplitude ``t_since_s`` after it starts."""
    return gust_value_of(t_since_s, length_s, shape == "hold")  # type: ignore[no-any-return]


@kernel
def gust_value_of(t_since_s: float, length_s: float, hold: bool) -> float:
    """:func:`gust_value`, ``hold`` for the shape that builds up and stays (a kernel)."""
    if t_since_s <= 0.0:
        return 0.0
    if hold and t_since_s >= length_s:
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
            from sim_plant.dryden import Dryden  # compiled: loaded only for turbulence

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
        self._alt, self._speed = np.zeros(1), np.zeros(1)
        self._z = np.empty((0, 4))  # standard normals drawn ahead, in blocks
        self._z_next = 0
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
            self._alt[0], self._speed[0] = alt_m, airspeed_mps
            u_g, w_g, q_g = self.turbulence.step_one(self._alt, self._speed, dt_s, self._normals())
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

    def _normals(self) -> np.ndarray:
        """The next step's four standard normals, a (1, 4) view of a block drawn ahead
        (the generator fills its output in order, so the stream is the one-by-one draw's)."""
        i = self._z_next
        if i >= self._z.shape[0]:
            self._z, i = self.rng.standard_normal((NORMALS_BLOCK, 4)), 0
        self._z_next = i + 1
        return self._z[i : i + 1]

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
