"""The layout of the controller's compiled step: its memory (:class:`Mem`), the configuration
numbers it reads (:class:`Konst`, :func:`tables`), the state tuple it takes
(:func:`state_tuple`), and the words of the decisions it takes (:func:`decision_words`).

Python only: :mod:`fw_offboard.controller_core` holds the kernels that use this layout.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from fw_offboard.airframe import stall_speed_mps
from fw_offboard.config import Airframe, Config, Environment
from fw_offboard.decisions import ApproachCheck, rough_reason, takeoff_reason, unstable_reason
from fw_offboard.guidance import path_constants
from fw_offboard.law import gain_constants, law_constants
from fw_offboard.phases import PhaseLimits
from fw_offboard.records import Phase
from fw_offboard.reference import Speeds
from fw_offboard.state import VehicleState

#: Kinds of decision (``Mem.WHY_KIND``): none, a rejected take-off, an unstable approach
#: (``WHY_CODE`` an :func:`~fw_offboard.decisions.unstable_of` code), air too rough, no headway.
WHY_NONE, WHY_TAKEOFF, WHY_UNSTABLE, WHY_ROUGH, WHY_HEADWAY = 0, 1, 2, 3, 4
#: Scenario codes (``Konst.SCENARIO``).
TAKEOFF, LANDING, MISSION = 0, 1, 2


class StepOut(NamedTuple):
    """What :func:`~fw_offboard.controller_core.controller_step` returns (kernels build and
    read it by name as well)."""

    thrust: float  #: N, within the thrust limit
    tau: float  #: pitch acceleration, rad/s^2
    q_sp: float  #: pitch-rate setpoint, rad/s
    pitch_sp: float  #: pitch setpoint, rad
    u_d: float  #: the speed reference, m/s, and its derivative
    u_d_dot: float
    pitch_d: float  #: the pitch reference, rad, its rate and acceleration
    q_d: float
    q_d_dot: float
    e1: float  #: the law's errors
    e2: float
    e3: float
    thrust_cmd: float  #: the law's thrust before the limit, N
    law_tau: float  #: the law's tau, rad/s^2
    saturated: bool
    phase: int
    changed: bool  #: the phase changed at this step
    decided: bool  #: a decision (go-around, abandon, rejected take-off) was taken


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
TAXI_CODE, APPROACH_CODE = int(Phase.TAXI), int(Phase.APPROACH)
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
    """A measured state as the kernels take it (the controller's step, the link faults'
    trigger watch): (t_us, x, alt, ground speed, climb rate, u, pitch, q, airspeed, alpha,
    on_ground as 0/1), every one a float, so a source that gives an int does not make a
    real-time loop compile the kernels again for it."""
    return (
        float(st.timestamp_us),
        float(st.x_m),
        float(st.alt_m),
        float(st.ground_speed_mps),
        float(st.climb_rate_mps),
        float(st.u_mps),
        float(st.pitch_rad),
        float(st.q_radps),
        float(st.airspeed_mps),
        float(st.alpha_rad),
        1.0 if st.on_ground else 0.0,
    )


#: Indices into a state tuple (:func:`state_tuple`).
ST_T, ST_X, ST_ALT, ST_GS, ST_CLIMB, ST_U, ST_PITCH, ST_Q, ST_AS, ST_ALPHA, ST_GROUND = range(11)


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


def abort_words(cfg: Config, mem: np.ndarray) -> str | None:
    """Why the flight was ended on purpose, if the last decision in ``mem`` ended it: a
    rejected take-off, or the approach abandoned (``UnifiedController.abort_reason``)."""
    kind = int(mem[Mem.WHY_KIND])
    if kind == WHY_TAKEOFF:
        return f"rejected take-off: {decision_words(cfg, mem)}"
    if kind != WHY_NONE and mem[Mem.ABANDONED] > 0.0:
        return f"approach abandoned ({decision_words(cfg, mem)}), holding"
    return None
