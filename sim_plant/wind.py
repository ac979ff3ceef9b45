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
- Optionally (``environment.updraft_fade_m`` > 0) the vertical air (w_g, q_g and the vertical
  gust) fades linearly to 0 at the runway below that height. MIL-F-8785C is a model of the
  air an aircraft flies through: it holds its scales at their 10 ft values below 10 ft and
  says nothing of the surface, where the ground lets no air through. Off by default.
"""

from __future__ import annotations

import math

import numpy as np

from fw_offboard.airframe import stall_speed_mps
from fw_offboard.config import Airframe, Config, Environment, trigger_height_m, trigger_time_s
from fw_offboard.jit import kernel, py_max, py_min
from sim_plant.constants import FT_M
from sim_plant.dryden import Dryden, dryden_advance
from sim_plant.dynamics import WindSample

#: Roughness length of the log profile (MIL-F-8785C terminal phase), m.
Z0_M = 0.15 * FT_M
#: The profile's reference height (20 ft) and its floor (3 ft), m.
H20_M = 20.0 * FT_M
H_PROFILE_MIN_M = 3.0 * FT_M
#: Steps of turbulence noise drawn at once (one generator call per block, not per step).
NORMALS_BLOCK = 512

# The wind's state, a block of a host's array from an offset: the gust (started, its start
# time s, a last height kept, that height m), then the Dryden filters' unit-variance states
# (u; w/q: three) and their W20. A block of the host's array and not an array of its own:
# numba counts a reference in and out for each array a kernel is given, at every step.
WS_G_ON, WS_G_T0, WS_G_HAS_ALT, WS_G_ALT = range(4)
WS_TB_U, WS_TB_W0, WS_TB_W1, WS_TB_W2, WS_TB_W20 = range(4, 9)
WS_SIZE = 9
#: Gust start events (in the wind's numbers): none or a time, rotation speed, a height crossed.
GUST_NONE, GUST_ROTATION, GUST_HEIGHT = 0, 1, 2
# The wind's numbers (``W``, :func:`wind_numbers`): the headwind at 20 ft, log profile on,
# turbulence on, span, gust on, the gust's start event (``GUST_*``), its height, the
# rotation speed, the gust's length, hold shape, vertical and horizontal amplitudes, the
# height of the vertical air's fade to the runway (0: none).
W_HEAD, W_LOG, W_TURB, W_SPAN, W_GUST, W_EVENT, W_EVENT_ALT, W_VR = range(8)
W_GUST_S, W_HOLD, W_GUST_UP, W_GUST_HEAD, W_FADE = range(8, 13)
#: Four standard normals for a step without turbulence (not read).
NO_NORMALS = (0.0, 0.0, 0.0, 0.0)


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


def wind_numbers(cfg: Config, airframe: Airframe) -> tuple[float, ...]:
    """The wind's numbers for :func:`wind_of` (``W``, in the order of the ``W_*`` indices).

    Parameters
    ----------
    cfg
        The run's configuration (``environment.*``; the flare height and rotation speed for
        the gust's events).
    airframe
        The plant's airframe (span for q_g; stall speed for the "rotation" event).
    """
    env = cfg.environment
    event = env.gust_at if _gust_start_s(cfg) is None and env.gust_at else ""
    code = GUST_NONE if not event else GUST_ROTATION if event == "rotation" else GUST_HEIGHT
    return (
        env.headwind_mps,
        1.0 if env.wind_profile == "log" else 0.0,
        1.0 if env.turbulence == "dryden" and env.w20_mps > 0.0 else 0.0,
        airframe.span_m,
        1.0 if env.gust_vertical_mps != 0.0 or env.gust_horizontal_mps != 0.0 else 0.0,
        float(code),
        trigger_height_m(cfg, event),
        cfg.reference.vr_frac * stall_speed_mps(airframe, env),
        env.gust_length_s,
        1.0 if env.gust_shape == "hold" else 0.0,
        env.gust_vertical_mps,
        env.gust_horizontal_mps,
        env.updraft_fade_m,
    )


def _gust_start_s(cfg: Config) -> float | None:
    return trigger_time_s("environment.gust_at", cfg.environment.gust_at)


def wind_start(cfg: Config, airframe: Airframe, rng: np.random.Generator) -> np.ndarray:
    """The wind's state (``WS_SIZE``) at the run's start: the gust's start time when it is
    given as one, and the Dryden filters' first state, drawn from ``rng`` (four normals).

    Parameters
    ----------
    cfg, airframe
        As for :func:`wind_numbers`.
    rng
        The turbulence's generator (``environment.seed``); drawn only with turbulence.
    """
    env, sc = cfg.environment, cfg.scenario
    st = np.zeros(WS_SIZE)
    start = _gust_start_s(cfg)
    if start is not None:
        st[WS_G_ON], st[WS_G_T0] = 1.0, start
    if env.turbulence == "dryden" and env.w20_mps > 0.0:
        alt0 = sc.landing_alt_m if sc.name == "landing" else 0.0
        v0 = sc.landing_u_mps if sc.name == "landing" else 0.0
        z = rng.standard_normal((1, 4))
        turb = Dryden(env.w20_mps, airframe.span_m, np.array([alt0]), np.array([v0]), z)
        st[WS_TB_U], st[WS_TB_W20] = turb.x_u[0], turb.w20_mps[0]
        st[WS_TB_W0], st[WS_TB_W1], st[WS_TB_W2] = turb.x_w[0]
    return st


@kernel
def wind_of(st, o, t_s, alt, on_ground, airspeed, dt_s, W, z):  # type: ignore[no-untyped-def]
    """The wind of one physics step starting at ``t_s``: (headwind, updraft, q_g), in this
    order: the mean profile, the turbulence (advanced by ``dt_s`` with the four standard
    normals ``z``), the gust (armed by its event), then the vertical air's fade near the
    runway when it is on. ``st[o:o + WS_SIZE]`` is the wind's state, updated; ``W`` the
    wind's numbers (:func:`wind_numbers`)."""
    head = mean_headwind_of(W[W_HEAD], W[W_LOG] > 0.0, alt)
    up = 0.0
    q_g = 0.0
    if W[W_TURB] > 0.0:
        x_u, x0, x1, x2, u_g, w_g, q_g = dryden_advance(
            st[o + WS_TB_U],
            st[o + WS_TB_W0],
            st[o + WS_TB_W1],
            st[o + WS_TB_W2],
            alt,
            airspeed,
            dt_s,
            z[0],
            z[1],
            z[2],
            z[3],
            st[o + WS_TB_W20],
            W[W_SPAN],
        )
        st[o + WS_TB_U], st[o + WS_TB_W0], st[o + WS_TB_W1], st[o + WS_TB_W2] = x_u, x0, x1, x2
        head -= u_g  # u_g: air moving along +x (body x ~ horizontal here), i.e. a tailwind
        up -= w_g
    if W[W_GUST] > 0.0:
        if st[o + WS_G_ON] == 0.0 and W[W_EVENT] != GUST_NONE:
            if W[W_EVENT] == GUST_ROTATION:
                hit = on_ground and airspeed >= W[W_VR]
            else:
                prev_alt = st[o + WS_G_ALT]
                hit = (
                    st[o + WS_G_HAS_ALT] > 0.0
                    and prev_alt > W[W_EVENT_ALT] >= alt
                    and not on_ground
                )
            if hit:
                st[o + WS_G_ON], st[o + WS_G_T0] = 1.0, t_s
        if st[o + WS_G_ON] > 0.0:
            g = gust_value_of(t_s - st[o + WS_G_T0], W[W_GUST_S], W[W_HOLD] > 0.0)
            head += g * W[W_GUST_HEAD]
            up += g * W[W_GUST_UP]
    st[o + WS_G_HAS_ALT], st[o + WS_G_ALT] = 1.0, alt
    if W[W_FADE] > 0.0:  # the runway lets no air through
        fade = py_min(py_max(alt / W[W_FADE], 0.0), 1.0)
        up *= fade
        q_g *= fade
    return head, up, q_g


class WindField:
    """The run's wind for a Python host: :func:`wind_of` on its own state, sampled once per
    physics step (the compiled mission calls the same kernel on its host's array).

    Parameters
    ----------
    cfg
        The run's configuration (``environment.*``; the flare height and rotation speed
        for the gust's events).
    airframe
        The plant's airframe (span for q_g; stall speed for the "rotation" event).
    """

    def __init__(self, cfg: Config, airframe: Airframe) -> None:
        self.numbers = wind_numbers(cfg, airframe)
        self.rng = np.random.default_rng(cfg.environment.seed)
        self.state = wind_start(cfg, airframe, self.rng)
        self._turbulent = self.numbers[W_TURB] > 0.0
        self._z: list[tuple[float, ...]] = []  # standard normals drawn ahead, in blocks
        self._z_next = 0
        if not self.calm:  # a calm plant has no wind field and never samples it
            # load the kernel now, on a scratch state: fw-sim's first physics step is real time
            wind_of(self.state.copy(), 0, 0.0, 0.0, True, 0.0, 0.001, self.numbers, NO_NORMALS)

    @property
    def calm(self) -> bool:
        """True when the wind is a constant headwind (no turbulence and no gust)."""
        W = self.numbers
        return W[W_LOG] == 0.0 and W[W_TURB] == 0.0 and W[W_GUST] == 0.0

    def sample(
        self, t_s: float, alt_m: float, on_ground: bool, airspeed_mps: float, dt_s: float
    ) -> WindSample:
        """The wind for the step starting at ``t_s`` (advancing the turbulence by ``dt_s``)."""
        z = self._normals() if self._turbulent else NO_NORMALS
        head, up, q_g = wind_of(
            self.state,
            0,
            float(t_s),
            float(alt_m),
            bool(on_ground),
            float(airspeed_mps),
            float(dt_s),
            self.numbers,
            z,
        )
        return WindSample(head, up, q_g)

    def _normals(self) -> tuple[float, ...]:
        """The next step's four standard normals, from a block drawn ahead (the generator
        fills its output in order, so the stream is the one-by-one draw's)."""
        i = self._z_next
        if i >= len(self._z):
            self._z = [tuple(r) for r in self.rng.standard_normal((NORMALS_BLOCK, 4)).tolist()]
            i = 0
        self._z_next = i + 1
        return self._z[i]
