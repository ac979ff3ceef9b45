"""The controller's compiled core: one control step of :mod:`fw_offboard.controller` as a
numba kernel, so the single flight and a batch over aircraft run the same code.

The step composes the kernels of the law (:mod:`fw_offboard.law`), the references
(:mod:`fw_offboard.reference`), the phase machine (:mod:`fw_offboard.phases`), the outer
loop (:mod:`fw_offboard.guidance`) and the decisions (:mod:`fw_offboard.decisions`), in
the order :meth:`~fw_offboard.controller.UnifiedController.step` documents. Its memory
(filters, integrators, the phase, the planned path) is one float array indexed by
:class:`Mem`; the configuration numbers one float array indexed by :class:`Konst` and the
tuples the component kernels take (:class:`Tables`). A state arrives as the tuple
:func:`state_tuple` builds. Why a decision was taken comes back as codes and figures
(``WHY_*``); :mod:`fw_offboard.controller` puts them into words.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from fw_offboard.airframe import lift_drag_of, stall_speed_mps
from fw_offboard.config import Airframe, Config, Environment
from fw_offboard.decisions import (
    ApproachCheck,
    filtered_of,
    gust_meter_of,
    gust_speed_of,
    reject_takeoff_of,
    rough_air_of,
    rough_reason,
    takeoff_reason,
    unbiased_sigma,
    unstable_of,
    unstable_reason,
)
from fw_offboard.guidance import (
    climb_rate_of,
    flare_floor_of,
    glide_altitude,
    glide_plan,
    lift_scale_update,
    path_constants,
    path_pitch,
    speed_factor_of,
)
from fw_offboard.jit import kernel, py_max, py_min
from fw_offboard.law import gain_constants, law_constants, law_kernel
from fw_offboard.phases import PhaseLimits, next_phase_of
from fw_offboard.records import Phase
from fw_offboard.reference import (
    Speeds,
    accel_limit,
    gaussian_of,
    pitch_advance,
    pitch_sample,
    speed_sample,
)
from fw_offboard.state import VehicleState, measured_updraft_of

#: Time in the altitude hold before the trim integral learns (the capture is no trim error).
TRIM_SETTLE_S = 3.0
#: The flare is planned for at least this ground speed at touchdown (a headwind near the
#: touchdown airspeed would make its slope vertical), m/s.
FLARE_MIN_GROUND_SPEED_MPS = 1.0
#: The height-based flare floor sits this much above the flare path's own command: in calm
#: air the two coincide, and the lower of two noisy commands would sink more, m/s.
FLARE_FLOOR_MARGIN_MPS = 0.05
#: The lift dump waits for the mains: a sink rate under this says the runway has stopped the
#: descent (over MAVLink ``on_ground`` is a height of 2 cm, reached before the contact).
MAINS_ON_SINK_MPS = 0.05

#: Kinds of decision (``Mem.WHY_KIND``): none, a rejected take-off, an unstable approach
#: (``WHY_CODE`` an :func:`~fw_offboard.decisions.unstable_of` code), air too rough, no headway.
WHY_NONE, WHY_TAKEOFF, WHY_UNSTABLE, WHY_ROUGH, WHY_HEADWAY = 0, 1, 2, 3, 4
#: Scenario codes (``Konst.SCENARIO``).
TAKEOFF, LANDING, MISSION = 0, 1, 2


class Konst(IntEnum):
    """Indices of the configuration numbers the step reads (:func:`constants`)."""

    SCENARIO = 0
    V_STALL = 1
    V1 = 2
    VLOF = 3
    V2 = 4
    VREF = 5
    VTD = 6
    SPEED_TAU = 7
    PITCH_OMEGA = 8
    PITCH_ZETA = 9
    FLARE_OMEGA = 10
    DEROTATE_OMEGA = 11
    ROTATION_PITCH = 12
    FLARE_PITCH_MIN = 13
    FLARE_PITCH_MAX = 14
    FLARE_ENERGY_GAIN = 15
    ACCEL_MAX = 16
    DECEL_MAX = 17
    ROLLOUT_DECEL = 18
    FLARE_DECEL = 19
    DEROTATE_ACCEL_MAX = 20
    ROLLOUT_RATE_SP_MAX = 21
    ALT_GAIN = 22
    SINK_MAX = 23
    CLIMB_MAX = 24
    FLARE_SINK = 25
    FLARE_HEIGHT = 26
    GLIDE_ANGLE = 27
    LIFT_TAU = 28
    LIFT_SCALE_MAX = 29
    GAUSSIAN = 30
    TO_THETA_LIM = 31
    TO_C = 32
    TO_D = 33
    LD_THETA_LIM = 34
    LD_C = 35
    LD_D = 36
    DECISION_TAU = 37
    ROTATION_SPEED_MAX_FRAC = 38
    ROTATION_SPEED_RAMP = 39
    TAKEOFF_THRUST_FRAC = 40
    TAKEOFF_POWER_LIFT_FRAC = 41
    LIFTOFF_CONFIRM_M = 42
    ROTATION_ACCEL_MAX = 43
    ABORT_MARGIN = 44
    MAX_TAKEOFF_ROLL = 45
    CLIMB_CAPTURE = 46
    STOP_SPEED = 47
    MAX_GO_AROUNDS = 48
    MIN_HEADWAY = 49
    NO_HEADWAY_S = 50
    GUST_MEAN_TAU = 51
    GUST_VAR_TAU = 52
    GUST_SETTLE = 53
    GUST_SIGMA_FACTOR = 54
    HOLD_GUST_FACTOR = 55
    HOLD_SPEED_MAX_FRAC = 56
    TARGET_ALT = 57
    HOLD_TIME = 58
    GLIDE_INTERCEPT = 59
    RUNWAY_LENGTH = 60
    RATE_TC = 61
    ATTITUDE_TC = 62


class Mem(IntEnum):
    """Indices of the controller's memory (:func:`controller_start`)."""

    PHASE = 0
    PHASE_TIME = 1
    TIME = 2
    U_D = 3
    PITCH_D = 4
    Q_D = 5
    OMEGA = 6
    HELD = 7
    HELD_T = 8
    HS_U = 9
    HS_UD = 10
    HS_UDD = 11
    HP_TH = 12
    HP_Q = 13
    HP_QD = 14
    HAS_PATH = 15
    PATH = 16  # 8 slots: GlidePath.values()
    TRIM = 24
    LIFT_SCALE = 25
    DF_HAS = 26
    DF_ALT = 27
    DF_GS = 28
    DF_CLIMB = 29
    DF_AS = 30
    SEEN_AS = 31
    SEEN_GS = 32
    SEEN_CLIMB = 33
    GM_TIME = 34
    GM_HAS = 35
    GM_MV = 36
    GM_MW = 37
    GM_VV = 38
    GM_VW = 39
    CLIMB_CMD = 40
    FLARE_ENTRY_SINK = 41
    TD_HOLD_HAS = 42
    TD_HOLD = 43
    NO_HEADWAY = 44
    ROTATION_S = 45
    TAKEOFF_POWER = 46
    ABANDONED = 47
    GO_AROUNDS = 48
    MISSION = 49
    ABORTED = 50
    WHY_KIND = 51
    WHY_CODE = 52
    WHY_A = 53
    WHY_B = 54
    WHY_C = 55
    DECISIONS = 56  # decisions taken so far (the WHY_* slots hold the last)


MEM_SIZE = 57
#: The first phases as plain numbers (a kernel stores an IntEnum member only as an int).
_TAXI, _APPROACH = int(Phase.TAXI), int(Phase.APPROACH)
PATH_SLOTS = 8


@dataclass(frozen=True, slots=True)
class Tables:
    """Everything the step reads besides its memory: the configuration numbers and the
    component kernels' tuples, built once per controller (:func:`tables`)."""

    konst: np.ndarray
    law_airframe: tuple[float, ...]
    gains: tuple[float, ...]
    path: tuple[float, ...]
    limits: tuple[float, ...]
    check: tuple[float, ...]


def constants(cfg: Config, af: Airframe, env: Environment) -> np.ndarray:
    """The numbers of ``cfg`` the step reads, indexed by :class:`Konst`; ``af`` is the
    law's airframe (its estimate)."""
    ref, ph, sc, sp = cfg.reference, cfg.phases, cfg.scenario, cfg.setpoint
    v_stall = stall_speed_mps(af, env)
    s = Speeds.of(ref, v_stall)
    k = np.zeros(len(Konst))
    values = {
        Konst.SCENARIO: {"takeoff": TAKEOFF, "landing": LANDING}.get(sc.name, MISSION),
        Konst.V_STALL: v_stall,
        Konst.V1: s.v1_mps,
        Konst.VLOF: s.vlof_mps,
        Konst.V2: s.v2_mps,
        Konst.VREF: s.vref_mps,
        Konst.VTD: s.vtd_mps,
        Konst.SPEED_TAU: ref.speed_tau_s,
        Konst.PITCH_OMEGA: ref.pitch_filter_omega_radps,
        Konst.PITCH_ZETA: ref.pitch_filter_zeta,
        Konst.FLARE_OMEGA: ref.flare_pitch_omega_radps,
        Konst.DEROTATE_OMEGA: ref.derotate_omega_radps,
        Konst.ROTATION_PITCH: ref.rotation_pitch_rad,
        Konst.FLARE_PITCH_MIN: ref.flare_pitch_min_rad,
        Konst.FLARE_PITCH_MAX: ref.flare_pitch_max_rad,
        Konst.FLARE_ENERGY_GAIN: ref.flare_energy_gain_s,
        Konst.ACCEL_MAX: ref.accel_max_mps2,
        Konst.DECEL_MAX: ref.decel_max_mps2,
        Konst.ROLLOUT_DECEL: ref.rollout_decel_mps2,
        Konst.FLARE_DECEL: ref.flare_decel_mps2,
        Konst.DEROTATE_ACCEL_MAX: ref.derotate_pitch_accel_max_radps2,
        Konst.ROLLOUT_RATE_SP_MAX: ref.rollout_rate_sp_max_radps,
        Konst.ALT_GAIN: ref.alt_gain_per_s,
        Konst.SINK_MAX: ref.sink_rate_max_mps,
        Konst.CLIMB_MAX: ref.climb_rate_mps,
        Konst.FLARE_SINK: ref.flare_sink_mps,
        Konst.FLARE_HEIGHT: ref.flare_height_m,
        Konst.GLIDE_ANGLE: ref.glide_angle_rad,
        Konst.LIFT_TAU: ref.lift_estimate_tau_s,
        Konst.LIFT_SCALE_MAX: ref.lift_scale_max,
        Konst.GAUSSIAN: float(ref.pitch_profile == "gaussian"),
        Konst.TO_THETA_LIM: ref.takeoff_theta_lim_rad,
        Konst.TO_C: ref.takeoff_c,
        Konst.TO_D: ref.takeoff_d,
        Konst.LD_THETA_LIM: ref.landing_theta_lim_rad,
        Konst.LD_C: ref.landing_c,
        Konst.LD_D: ref.landing_d,
        Konst.DECISION_TAU: ph.decision_filter_s,
        Konst.ROTATION_SPEED_MAX_FRAC: ph.rotation_speed_max_frac,
        Konst.ROTATION_SPEED_RAMP: ph.rotation_speed_ramp_mps2,
        Konst.TAKEOFF_THRUST_FRAC: ph.takeoff_thrust_frac,
        Konst.TAKEOFF_POWER_LIFT_FRAC: ph.takeoff_power_lift_frac,
        Konst.LIFTOFF_CONFIRM_M: ph.liftoff_confirm_height_m,
        Konst.ROTATION_ACCEL_MAX: ph.rotation_pitch_accel_max_radps2,
        Konst.ABORT_MARGIN: ph.abort_margin_m,
        Konst.MAX_TAKEOFF_ROLL: ph.max_takeoff_roll_s,
        Konst.CLIMB_CAPTURE: ph.climb_capture_m,
        Konst.STOP_SPEED: ph.stop_speed_mps,
        Konst.MAX_GO_AROUNDS: ph.max_go_arounds,
        Konst.MIN_HEADWAY: ph.min_headway_mps,
        Konst.NO_HEADWAY_S: ph.no_headway_s,
        Konst.GUST_MEAN_TAU: ph.gust_mean_tau_s,
        Konst.GUST_VAR_TAU: ph.gust_var_tau_s,
        Konst.GUST_SETTLE: ph.gust_settle_s,
        Konst.GUST_SIGMA_FACTOR: ph.gust_sigma_factor,
        Konst.HOLD_GUST_FACTOR: ph.hold_gust_sigma_factor,
        Konst.HOLD_SPEED_MAX_FRAC: ph.hold_speed_max_frac,
        Konst.TARGET_ALT: sc.target_alt_m,
        Konst.HOLD_TIME: sc.hold_time_s,
        Konst.GLIDE_INTERCEPT: sc.glide_intercept_m,
        Konst.RUNWAY_LENGTH: sc.runway_length_m,
        Konst.RATE_TC: sp.rate_time_constant_s,
        Konst.ATTITUDE_TC: sp.attitude_time_constant_s,
    }
    for i, v in values.items():
        k[i] = v
    return k


def phase_limits(cfg: Config, speeds: Speeds) -> PhaseLimits:
    """The phase machine's numbers for ``cfg`` at the law's ``speeds``."""
    sc, ph, ref = cfg.scenario, cfg.phases, cfg.reference
    return PhaseLimits(
        v1_mps=speeds.v1_mps,
        vr_mps=speeds.vr_mps,
        taxi_exit_frac=ph.taxi_exit_frac,
        target_alt_m=sc.target_alt_m,
        climb_capture_m=ph.climb_capture_m,
        hold_time_s=sc.hold_time_s,
        flare_height_m=ref.flare_height_m,
        derotate_pitch_rad=ph.derotate_pitch_rad,
        stop_speed_mps=ph.stop_speed_mps,
        mission=sc.name == "mission",
    )


def approach_check(cfg: Config, v_stall_mps: float) -> ApproachCheck:
    """The numbers an approach of ``cfg`` is checked against, at the law's stall speed."""
    ph, ref = cfg.phases, cfg.reference
    return ApproachCheck(
        gate_m=ph.go_around_gate_m,
        flare_height_m=ref.flare_height_m,
        path_tolerance_m=ph.path_tolerance_m,
        min_airspeed_mps=ph.min_airspeed_frac * v_stall_mps,
        max_sink_mps=ref.sink_rate_max_mps + ph.sink_excess_mps,
        flare_max_sink_mps=ph.flare_max_sink_mps,
        flare_max_s=ph.flare_max_s,
        balloon_m=ph.balloon_m,
        touchdown_zone_m=ph.touchdown_zone_m,
    )


def tables(cfg: Config, af: Airframe, env: Environment) -> Tables:
    """The step's :class:`Tables` for ``cfg``, with ``af`` the law's airframe."""
    v_stall = stall_speed_mps(af, env)
    return Tables(
        konst=constants(cfg, af, env),
        law_airframe=law_constants(af, env),
        gains=gain_constants(cfg.law),
        path=path_constants(cfg.reference),
        limits=phase_limits(cfg, Speeds.of(cfg.reference, v_stall)).values(),
        check=approach_check(cfg, v_stall).values(),
    )


def state_tuple(st: VehicleState) -> tuple[float, ...]:
    """A measured state as the step takes it: (t_us, x, alt, ground speed, climb rate, u,
    pitch, q, airspeed, alpha, on_ground as 0/1)."""
    return (
        float(st.timestamp_us),
        st.x_m,
        st.alt_m,
        st.ground_speed_mps,
        st.climb_rate_mps,
        st.u_mps,
        st.pitch_rad,
        st.q_radps,
        st.airspeed_mps,
        st.alpha_rad,
        1.0 if st.on_ground else 0.0,
    )


# indices into a state tuple
_T, _X, _ALT, _GS, _CLIMB, _U, _PITCH, _Q, _AS, _ALPHA, _GROUND = range(11)


@kernel
def _path(mem):
    p = Mem.PATH
    return (
        mem[p],
        mem[p + 1],
        mem[p + 2],
        mem[p + 3],
        mem[p + 4],
        mem[p + 5],
        mem[p + 6],
        mem[p + 7],
    )


@kernel
def _speed_factor(mem, K):
    return speed_factor_of(mem[Mem.LIFT_SCALE], K[Konst.LIFT_SCALE_MAX])


@kernel
def _plan(mem, x, alt, K):
    # the flare's slope at touchdown is the design sink over the ground speed then: in a
    # headwind (measured now) less than the airspeed
    landing = K[Konst.SCENARIO] == LANDING
    alt0 = alt if landing or mem[Mem.GO_AROUNDS] > 0.0 else K[Konst.TARGET_ALT]
    head = mem[Mem.SEEN_AS] - mem[Mem.SEEN_GS]  # filtered
    vtd = K[Konst.VTD] * _speed_factor(mem, K)
    ground_td = py_max(vtd - head, FLARE_MIN_GROUND_SPEED_MPS)
    path = glide_plan(
        x,
        alt0,
        ground_td,
        K[Konst.GLIDE_ANGLE],
        K[Konst.FLARE_SINK],
        K[Konst.FLARE_HEIGHT],
        K[Konst.GLIDE_INTERCEPT],
    )
    for i in range(PATH_SLOTS):
        mem[Mem.PATH + i] = path[i]
    mem[Mem.HAS_PATH] = 1.0


@kernel
def controller_start(mem, st, K):
    """Fill ``mem`` for a controller that starts at measured state ``st`` (a kernel)."""
    mem[:] = 0.0
    landing = K[Konst.SCENARIO] == LANDING
    mem[Mem.PHASE] = _APPROACH if landing else _TAXI
    mem[Mem.U_D] = st[_U]
    mem[Mem.PITCH_D] = st[_PITCH]
    mem[Mem.Q_D] = st[_Q]
    mem[Mem.OMEGA] = K[Konst.PITCH_OMEGA]
    mem[Mem.LIFT_SCALE] = 1.0
    mem[Mem.SEEN_AS] = st[_AS]
    mem[Mem.SEEN_GS] = st[_GS]
    mem[Mem.SEEN_CLIMB] = st[_CLIMB]
    mem[Mem.MISSION] = 1.0 if K[Konst.SCENARIO] == MISSION else 0.0
    if landing:
        _plan(mem, st[_X], st[_ALT], K)


@kernel
def controller_done(mem, K):
    """True when the scenario has ended: stopped, the take-off hold is over, or the approach
    was abandoned and the aircraft has held for the hold time (a kernel)."""
    phase = int(mem[Mem.PHASE])
    if phase == Phase.STOPPED and mem[Mem.ABORTED] > 0.0:  # a rejected take-off
        return True
    holding = phase == Phase.ALTITUDE_HOLD and mem[Mem.PHASE_TIME] >= K[Konst.HOLD_TIME]
    if mem[Mem.ABANDONED] > 0.0 or K[Konst.SCENARIO] == TAKEOFF:
        return holding
    return phase == Phase.STOPPED


@kernel
def _sigma_vertical(mem, K):
    return unbiased_sigma(mem[Mem.GM_VW], mem[Mem.GM_TIME], K[Konst.GUST_VAR_TAU])


@kernel
def _why(mem, kind, code, a, b, c):
    mem[Mem.DECISIONS] += 1.0
    mem[Mem.WHY_KIND] = kind
    mem[Mem.WHY_CODE] = code
    mem[Mem.WHY_A] = a
    mem[Mem.WHY_B] = b
    mem[Mem.WHY_C] = c


@kernel
def _rolling(phase):
    return phase == Phase.TAXI or phase == Phase.ACCELERATION or phase == Phase.ROTATION


@kernel
def _approach(phase):
    return phase == Phase.APPROACH or phase == Phase.FLARE


@kernel
def _decide(mem, st, seen, dt_s, K, A, L, chk):
    """The next phase: the nominal machine, then the safety decisions over it."""
    phase = int(mem[Mem.PHASE])
    s_x, s_alt, s_gs, s_climb, s_as = seen
    new = next_phase_of(
        phase,
        s_as,
        s_alt,
        s_gs,
        st[_PITCH],
        st[_GROUND] > 0.0,
        mem[Mem.PHASE_TIME],
        L,
        mem[Mem.MISSION] > 0.0,
    )
    on_ground = st[_GROUND] > 0.0
    if phase == Phase.GO_AROUND:
        if on_ground:  # the wheels are on before the climb-out: it has landed
            return Phase.TOUCHDOWN
        if s_alt >= K[Konst.TARGET_ALT] - K[Konst.CLIMB_CAPTURE]:
            return Phase.ALTITUDE_HOLD
        return Phase.GO_AROUND
    if phase == Phase.REJECTED_TAKEOFF:
        return Phase.STOPPED if s_gs <= K[Konst.STOP_SPEED] else phase
    if phase == Phase.ALTITUDE_HOLD and mem[Mem.ABANDONED] > 0.0:
        return phase  # holding: no further approach
    if phase == Phase.CLIMB and on_ground and mem[Mem.PHASE_TIME] > 0.5:
        new = Phase.ROTATION  # back on the runway (too little lift or thrust): roll on
    if _rolling(phase) and _rolling(new):
        rolling = mem[Mem.TIME]
        code, left = reject_takeoff_of(
            on_ground,
            s_x,
            s_gs,
            rolling,
            K[Konst.RUNWAY_LENGTH],
            A[9],
            A[8],
            K[Konst.ABORT_MARGIN],
            K[Konst.MAX_TAKEOFF_ROLL],
        )
        if code != 0:
            _why(mem, WHY_TAKEOFF, code, left, s_x, rolling)
            mem[Mem.ABORTED] = 1.0
            return Phase.REJECTED_TAKEOFF
    if _approach(phase) and _approach(new):
        if s_gs < K[Konst.MIN_HEADWAY]:
            mem[Mem.NO_HEADWAY] += dt_s
        else:
            mem[Mem.NO_HEADWAY] = 0.0
        kind = WHY_NONE
        rough, sigma, gust, margin = False, 0.0, 0.0, 0.0
        if phase == Phase.APPROACH and mem[Mem.GM_TIME] >= K[Konst.GUST_SETTLE]:
            sigma = _sigma_vertical(mem, K)
            rough, gust, margin = rough_air_of(sigma, K[Konst.VTD], K[Konst.GUST_SIGMA_FACTOR], A)
        if rough:  # judged before the flare: a go-around is still easily flown
            _why(mem, WHY_ROUGH, 0, sigma, gust, margin)
            kind = WHY_ROUGH
            mem[Mem.ABANDONED] = 1.0
        elif mem[Mem.NO_HEADWAY] >= K[Konst.NO_HEADWAY_S]:
            _why(mem, WHY_HEADWAY, 0, s_gs, 0.0, 0.0)
            kind = WHY_HEADWAY
            mem[Mem.ABANDONED] = 1.0
        else:
            path = _path(mem)
            path_alt = glide_altitude(path, s_x)[0]
            flare = phase == Phase.FLARE
            past = s_x - path[6]
            code, a, b = unstable_of(
                on_ground, s_alt, s_climb, s_as, path_alt, chk, flare, mem[Mem.PHASE_TIME], past
            )
            if code != 0:
                _why(mem, WHY_UNSTABLE, code, a, b, 0.0)
                kind = WHY_UNSTABLE
        if kind != WHY_NONE:
            mem[Mem.GO_AROUNDS] += 1.0
            if mem[Mem.GO_AROUNDS] > K[Konst.MAX_GO_AROUNDS]:
                mem[Mem.ABANDONED] = 1.0
            if mem[Mem.ABANDONED] > 0.0:
                mem[Mem.ABORTED] = 1.0
            mem[Mem.MISSION] = 0.0 if mem[Mem.ABANDONED] > 0.0 else 1.0
            return Phase.GO_AROUND
    return new


@kernel
def _enter(mem, phase, st, K):
    mem[Mem.PHASE] = phase
    mem[Mem.PHASE_TIME] = 0.0
    if phase == Phase.APPROACH and (mem[Mem.HAS_PATH] == 0.0 or mem[Mem.GO_AROUNDS] > 0.0):
        _plan(mem, st[_X], st[_ALT], K)
        mem[Mem.NO_HEADWAY] = 0.0
    if phase == Phase.FLARE:
        mem[Mem.FLARE_ENTRY_SINK] = py_max(-mem[Mem.CLIMB_CMD], 0.0)
    if phase == Phase.ALTITUDE_HOLD:
        mem[Mem.TRIM] = 0.0  # the climb ran on the pitch limit: nothing to keep
    # the flare and the lift dump: faster pitch
    if phase == Phase.FLARE:
        mem[Mem.OMEGA] = K[Konst.FLARE_OMEGA]
    elif phase == Phase.TOUCHDOWN:
        mem[Mem.OMEGA] = K[Konst.DEROTATE_OMEGA]
    else:
        mem[Mem.OMEGA] = K[Konst.PITCH_OMEGA]
    if phase == Phase.TOUCHDOWN or phase == Phase.GROUND_ROLL:
        # derotate from where the aircraft is, not from where the flare wanted it; at
        # touchdown fast (lift dump), then at the flight filter's pace
        # at touchdown from the measured rate too: a reference that starts at q_d = 0
        # while the nose still rises leaves the (slow) feedback to take the rest off; in
        # the ground roll from rest: the nose is on its gear, and a reference carrying
        # the rate it met the gear with would run below it and pull the nose up after
        mem[Mem.PITCH_D] = st[_PITCH]
        mem[Mem.Q_D] = st[_Q] if phase == Phase.TOUCHDOWN else 0.0
    if phase == Phase.TOUCHDOWN:
        mem[Mem.TD_HOLD_HAS] = 1.0
        mem[Mem.TD_HOLD] = st[_PITCH]
        # the roll-out tracks the speed over the ground: start it there, not at the
        # flare's airspeed (in a headwind that gap made the law add thrust on the runway)
        mem[Mem.U_D] = py_min(mem[Mem.U_D], st[_U])


@kernel
def _update_takeoff_power(mem, st, seen, K, A):
    """Take-off power from near the lift-off until the filtered altitude confirms it; then
    the speed reference restarts from the measured airspeed, so the law takes over without
    a thrust step."""
    if K[Konst.TAKEOFF_THRUST_FRAC] <= 0.0:
        return
    phase = int(mem[Mem.PHASE])
    s_as = seen[4]
    if phase == Phase.ROTATION:
        if mem[Mem.TAKEOFF_POWER] == 0.0:
            # near the lift-off only (earlier would only add speed): the model's lift at
            # the filtered airspeed and the pitch, against the weight
            lift = lift_drag_of(s_as, st[_PITCH], A[0], A[1], A[2], A[3], A[4], A[5], A[6])[0]
            weight = A[7] * A[8]
            power = lift >= K[Konst.TAKEOFF_POWER_LIFT_FRAC] * weight
            mem[Mem.TAKEOFF_POWER] = 1.0 if power else 0.0
    elif phase != Phase.CLIMB or seen[1] >= K[Konst.LIFTOFF_CONFIRM_M]:
        if mem[Mem.TAKEOFF_POWER] > 0.0 and phase == Phase.CLIMB:
            mem[Mem.U_D] = s_as * math.cos(st[_ALPHA])
        mem[Mem.TAKEOFF_POWER] = 0.0


@kernel
def _phase_speed(phase, K):
    """Each phase's nominal speed target."""
    if phase == Phase.TAXI:
        return K[Konst.V1]
    if phase == Phase.ACCELERATION or phase == Phase.ROTATION:
        return K[Konst.VLOF]
    if phase == Phase.CLIMB or phase == Phase.ALTITUDE_HOLD or phase == Phase.GO_AROUND:
        return K[Konst.V2]
    if phase == Phase.APPROACH:
        return K[Konst.VREF]
    if phase == Phase.FLARE:
        return K[Konst.VTD]
    return 0.0


@kernel
def _speed_target(mem, K, A):
    """(target, accel limit, decel limit) for the current phase."""
    phase = int(mem[Mem.PHASE])
    v_stall = K[Konst.V_STALL]
    target = _phase_speed(phase, K)
    approach = phase == Phase.APPROACH or phase == Phase.FLARE
    if approach:  # the airframe's lift, not the model's
        target *= _speed_factor(mem, K)
    if phase == Phase.ROTATION or phase == Phase.CLIMB:  # no lift-off yet: more speed
        top = K[Konst.ROTATION_SPEED_MAX_FRAC] * v_stall
        ramped = K[Konst.VLOF] + K[Konst.ROTATION_SPEED_RAMP] * mem[Mem.ROTATION_S]
        target = py_max(target, py_min(ramped, top))
    excess = py_max(0.0, mem[Mem.CLIMB_CMD] - mem[Mem.SEEN_CLIMB])
    extra = K[Konst.FLARE_ENERGY_GAIN] * excess
    holding = phase == Phase.ALTITUDE_HOLD or phase == Phase.GO_AROUND
    if phase == Phase.CLIMB or holding:  # short of lift: more speed
        target += py_min(extra, 0.25 * v_stall)
    if holding and mem[Mem.GO_AROUNDS] > 0.0:  # climb-out and hold: a gust increment
        gust = gust_speed_of(
            K[Konst.V2],
            K[Konst.HOLD_SPEED_MAX_FRAC] * v_stall,
            _sigma_vertical(mem, K),
            K[Konst.HOLD_GUST_FACTOR],
            A,
        )
        target = py_max(target, gust)
    if approach:  # energy short: thrust for the flight path
        if phase == Phase.FLARE:
            target = py_min(target + extra, K[Konst.VREF] * _speed_factor(mem, K))
        else:  # and half the headwind on the approach, so it still gets somewhere
            head = py_max(0.0, mem[Mem.SEEN_AS] - mem[Mem.SEEN_GS])
            target = target + py_min(extra, 0.1 * v_stall) + py_min(0.5 * head, 2.5)
    ground = (
        phase == Phase.TOUCHDOWN
        or phase == Phase.GROUND_ROLL
        or phase == Phase.STOPPED
        or phase == Phase.REJECTED_TAKEOFF
    )
    decel = K[Konst.ROLLOUT_DECEL] if ground else K[Konst.DECEL_MAX]
    if phase == Phase.FLARE:  # shed a headwind increment before the wheels touch
        decel = py_max(decel, K[Konst.FLARE_DECEL])
    return target, K[Konst.ACCEL_MAX], decel


@kernel
def _nose_down(phase):
    """Phases with the nose on the runway and thrust to idle or the law's roll-out."""
    return (
        phase == Phase.TAXI
        or phase == Phase.ACCELERATION
        or phase == Phase.TOUCHDOWN
        or phase == Phase.GROUND_ROLL
        or phase == Phase.STOPPED
        or phase == Phase.REJECTED_TAKEOFF
    )


@kernel
def _pitch_command(mem, st, dt_s, K, A, R):
    phase = int(mem[Mem.PHASE])
    if phase == Phase.TOUCHDOWN and mem[Mem.TD_HOLD_HAS] > 0.0:
        if st[_CLIMB] < -MAINS_ON_SINK_MPS:  # still descending onto the mains
            return mem[Mem.TD_HOLD]
        mem[Mem.TD_HOLD_HAS] = 0.0
    if _nose_down(phase):
        return 0.0
    if phase == Phase.ROTATION:
        return K[Konst.ROTATION_PITCH]
    if phase == Phase.CLIMB or phase == Phase.ALTITUDE_HOLD or phase == Phase.GO_AROUND:
        alt_ref, slope = K[Konst.TARGET_ALT], 0.0
    else:
        alt_ref, slope = glide_altitude(_path(mem), st[_X])
    rate = climb_rate_of(
        st[_GS], st[_ALT], alt_ref, slope, K[Konst.ALT_GAIN], K[Konst.SINK_MAX], K[Konst.CLIMB_MAX]
    )
    flare = phase == Phase.FLARE
    if flare:  # never float: nearly the height-based flare's sink
        least = flare_floor_of(
            st[_ALT], mem[Mem.FLARE_ENTRY_SINK], K[Konst.FLARE_SINK], K[Konst.FLARE_HEIGHT]
        )
        rate = py_min(rate, least + FLARE_FLOOR_MARGIN_MPS)
    mem[Mem.CLIMB_CMD] = rate
    steady = (phase == Phase.APPROACH or flare) or (
        phase == Phase.ALTITUDE_HOLD and mem[Mem.PHASE_TIME] >= TRIM_SETTLE_S
    )
    if steady and not flare:  # the flare decelerates and rotates
        mem[Mem.LIFT_SCALE] = lift_scale_update(
            mem[Mem.LIFT_SCALE],
            K[Konst.LIFT_TAU],
            K[Konst.LIFT_SCALE_MAX],
            st[_AS],
            st[_ALPHA],
            st[_CLIMB],
            rate,
            dt_s,
            A,
        )
    theta, mem[Mem.TRIM] = path_pitch(
        st[_AS],
        st[_ALPHA],
        st[_PITCH],
        st[_CLIMB],
        rate,
        mem[Mem.TRIM],
        dt_s,
        steady,
        flare,
        K[Konst.FLARE_PITCH_MIN] if flare else 0.0,
        A,
        R,
    )
    if flare:  # under the touchdown pitch limit
        theta = py_min(theta, K[Konst.FLARE_PITCH_MAX])
    return theta


@kernel
def _seen(mem, st, dt_s, K):
    """The decision filter's view of ``st``: (x, alt, ground speed, climb rate, airspeed)."""
    alt, gs, climb, airspeed = st[_ALT], st[_GS], st[_CLIMB], st[_AS]
    tau = K[Konst.DECISION_TAU]
    if mem[Mem.DF_HAS] > 0.0 and tau > 0.0:
        alt, gs, climb, airspeed = filtered_of(
            mem[Mem.DF_ALT],
            mem[Mem.DF_GS],
            mem[Mem.DF_CLIMB],
            mem[Mem.DF_AS],
            alt,
            gs,
            climb,
            airspeed,
            dt_s,
            tau,
        )
    mem[Mem.DF_HAS] = 1.0
    mem[Mem.DF_ALT], mem[Mem.DF_GS], mem[Mem.DF_CLIMB], mem[Mem.DF_AS] = alt, gs, climb, airspeed
    mem[Mem.SEEN_AS], mem[Mem.SEEN_GS], mem[Mem.SEEN_CLIMB] = airspeed, gs, climb
    return st[_X], alt, gs, climb, airspeed


@kernel
def _gust_meter(mem, st, seen, dt_s, K):
    airspeed = seen[4]
    w = measured_updraft_of(seen[3], st[_PITCH], st[_ALPHA], airspeed)
    if mem[Mem.GM_HAS] == 0.0:
        mem[Mem.GM_HAS], mem[Mem.GM_MV], mem[Mem.GM_MW] = 1.0, airspeed, w
        return
    out = gust_meter_of(
        mem[Mem.GM_TIME],
        mem[Mem.GM_MV],
        mem[Mem.GM_MW],
        mem[Mem.GM_VV],
        mem[Mem.GM_VW],
        airspeed,
        w,
        dt_s,
        K[Konst.GUST_MEAN_TAU],
        K[Konst.GUST_VAR_TAU],
    )
    mem[Mem.GM_TIME], mem[Mem.GM_MV], mem[Mem.GM_MW], mem[Mem.GM_VV], mem[Mem.GM_VW] = out


@kernel
def controller_step(mem, st, K, A, G, R, L, chk):
    """One control step at measured state ``st`` (:func:`state_tuple`), updating ``mem``.

    Time comes from the state's timestamp (the autopilot's clock): the references are first
    advanced over the time since the previous step, with the samples the law was given then
    held, as the plant saw them held. Returns (thrust N, tau, pitch-rate setpoint, pitch
    setpoint; u_d, du_d/dt, theta_d, q_d, dq_d/dt; e1, e2, e3, the law's thrust before the
    limit, the law's tau, saturated; phase, phase changed, a decision taken) (a kernel).
    """
    dt_s = 0.0
    decisions = mem[Mem.DECISIONS]
    if mem[Mem.HELD] > 0.0:
        dt_s = py_max(st[_T] - mem[Mem.HELD_T], 0.0) * 1e-6
        mem[Mem.U_D] = mem[Mem.HS_U] + mem[Mem.HS_UD] * dt_s
        mem[Mem.PITCH_D], mem[Mem.Q_D] = pitch_advance(
            mem[Mem.HP_TH], mem[Mem.HP_Q], mem[Mem.HP_QD], dt_s
        )
        mem[Mem.PHASE_TIME] += dt_s
        mem[Mem.TIME] += dt_s
        if int(mem[Mem.PHASE]) == Phase.ROTATION:
            mem[Mem.ROTATION_S] += dt_s
    on_ground = st[_GROUND] > 0.0
    seen = _seen(mem, st, dt_s, K)
    if not on_ground:
        _gust_meter(mem, st, seen, dt_s, K)
    new = _decide(mem, st, seen, dt_s, K, A, L, chk)
    changed = new != int(mem[Mem.PHASE])
    if changed:
        _enter(mem, new, st, K)
    _update_takeoff_power(mem, st, seen, K, A)
    target, acc, dec = _speed_target(mem, K, A)
    u_d, u_d_dot, u_d_ddot = speed_sample(mem[Mem.U_D], K[Konst.SPEED_TAU], target, acc, dec)
    phase = int(mem[Mem.PHASE])
    if K[Konst.GAUSSIAN] > 0.0:
        takeoff = phase <= Phase.ALTITUDE_HOLD  # taxi to the altitude hold
        lim = K[Konst.TO_THETA_LIM] if takeoff else K[Konst.LD_THETA_LIM]
        c = K[Konst.TO_C] if takeoff else K[Konst.LD_C]
        d = K[Konst.TO_D] if takeoff else K[Konst.LD_D]
        th_d, q_d, q_d_dot = gaussian_of(u_d, u_d_dot, u_d_ddot, lim, c, d)
    else:
        cmd = _pitch_command(mem, st, dt_s, K, A, R)
        th_d, q_d, q_d_dot = pitch_sample(
            mem[Mem.PITCH_D], mem[Mem.Q_D], mem[Mem.OMEGA], K[Konst.PITCH_ZETA], cmd
        )
        if phase == Phase.ROTATION:
            q_d_dot = accel_limit(q_d_dot, K[Konst.ROTATION_ACCEL_MAX])
        elif phase == Phase.TOUCHDOWN:
            q_d_dot = accel_limit(q_d_dot, K[Konst.DEROTATE_ACCEL_MAX])
    if phase == Phase.STOPPED:
        th_d, q_d, q_d_dot = 0.0, 0.0, 0.0
    stopped = phase == Phase.STOPPED
    runway_idle = (
        phase == Phase.TOUCHDOWN or phase == Phase.GROUND_ROLL or phase == Phase.REJECTED_TAKEOFF
    )
    # on the runway the roll-out stops over the ground, whatever the wind
    u = st[_U] if (runway_idle or stopped) else st[_AS] * math.cos(st[_ALPHA])
    out = law_kernel(
        u,
        st[_AS],
        st[_ALPHA],
        st[_PITCH],
        st[_Q],
        on_ground,
        u_d,
        u_d_dot,
        th_d,
        q_d,
        q_d_dot,
        A,
        G,
    )
    thrust_cmd, thrust, tau, e1, e2, e3, saturated, _ground = out
    law_tau = tau
    rate_tc = K[Konst.RATE_TC]
    if stopped:
        thrust, tau = 0.0, 0.0
    elif runway_idle:
        # idle: lift dump at touchdown, and no speed (lift) back on the runway, where a
        # gust can still lift the aircraft at pitch 0; or stopping a rejected take-off
        thrust = 0.0
        # and no nose-up rate setpoint: a lossy link kept one (the law braking the lift
        # dump, q_sp = q + T tau = +1.2 rad/s) into 0.5 rad of pitch and a tail strike
        tau = py_min(tau, (K[Konst.ROLLOUT_RATE_SP_MAX] - st[_Q]) / rate_tc)
    elif mem[Mem.TAKEOFF_POWER] > 0.0:
        thrust = py_max(thrust, K[Konst.TAKEOFF_THRUST_FRAC] * A[10])
    mem[Mem.HELD] = 1.0
    mem[Mem.HELD_T] = st[_T]
    mem[Mem.HS_U], mem[Mem.HS_UD], mem[Mem.HS_UDD] = u_d, u_d_dot, u_d_ddot
    mem[Mem.HP_TH], mem[Mem.HP_Q], mem[Mem.HP_QD] = th_d, q_d, q_d_dot
    q_sp = st[_Q] + rate_tc * tau
    return (
        thrust,
        tau,
        q_sp,
        st[_PITCH] + K[Konst.ATTITUDE_TC] * q_sp,
        u_d,
        u_d_dot,
        th_d,
        q_d,
        q_d_dot,
        e1,
        e2,
        e3,
        thrust_cmd,
        law_tau,
        saturated,
        int(phase),
        changed,
        mem[Mem.DECISIONS] != decisions,
    )


def new_memory() -> np.ndarray:
    """A controller's memory, empty (:func:`controller_start` fills it)."""
    return np.zeros(MEM_SIZE)


def decision_words(cfg: Config, mem: np.ndarray) -> str:
    """The last decision :func:`controller_step` took (``Mem.WHY_*`` in ``mem``) in words."""
    kind, code = int(mem[Mem.WHY_KIND]), int(mem[Mem.WHY_CODE])
    a, b, c = float(mem[Mem.WHY_A]), float(mem[Mem.WHY_B]), float(mem[Mem.WHY_C])
    if kind == WHY_TAKEOFF:
        return takeoff_reason(code, a, b, c) or ""
    if kind == WHY_ROUGH:
        return rough_reason(a, cfg.phases.gust_sigma_factor, b, c)
    if kind == WHY_HEADWAY:
        return f"no headway ({a:.2f} m/s over the ground)"
    return unstable_reason(code, a, b) or ""
