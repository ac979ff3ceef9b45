"""The phase side of the controller's compiled step: where it starts, the next phase (the
nominal machine, then the safety decisions over it), what entering a phase resets, the
planned approach, and when the scenario is done. Kernels on the step's memory
(:class:`~fw_offboard.controller_tables.Mem`), called by
:func:`~fw_offboard.controller_core.controller_step`.
"""

from __future__ import annotations

from fw_offboard.controller_tables import (
    APPROACH_CODE,
    LANDING,
    MISSION,
    PATH_SLOTS,
    ST_ALT,
    ST_AS,
    ST_CLIMB,
    ST_GROUND,
    ST_GS,
    ST_PITCH,
    ST_Q,
    ST_U,
    ST_X,
    TAKEOFF,
    TAXI_CODE,
    WHY_HEADWAY,
    WHY_NONE,
    WHY_ROUGH,
    WHY_TAKEOFF,
    WHY_UNSTABLE,
    Konst,
    Mem,
)
from fw_offboard.decisions import (
    reject_takeoff_of,
    rough_air_of,
    unbiased_sigma,
    unstable_of,
)
from fw_offboard.guidance import (
    glide_altitude,
    glide_plan,
    speed_factor_of,
)
from fw_offboard.jit import inlined_kernel, py_max, py_min
from fw_offboard.phases import next_phase_of
from fw_offboard.records import Phase

#: The flare is planned for at least this ground speed at touchdown (a headwind near the
#: touchdown airspeed would make its slope vertical), m/s.
FLARE_MIN_GROUND_SPEED_MPS = 1.0


@inlined_kernel
def path_of(mem):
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


@inlined_kernel
def lift_speed_factor(mem, K):
    return speed_factor_of(mem[Mem.LIFT_SCALE], K[Konst.LIFT_SCALE_MAX])


@inlined_kernel
def plan_approach(mem, x, alt, K):
    # the flare's slope at touchdown is the design sink over the ground speed then: in a
    # headwind (measured now) less than the airspeed
    landing = K[Konst.SCENARIO] == LANDING
    alt0 = alt if landing or mem[Mem.GO_AROUNDS] > 0.0 else K[Konst.TARGET_ALT]
    head = mem[Mem.SEEN_AS] - mem[Mem.SEEN_GS]  # filtered
    vtd = K[Konst.VTD] * lift_speed_factor(mem, K)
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


@inlined_kernel
def controller_start(mem, st, K):
    """Fill ``mem`` for a controller that starts at measured state ``st`` (a kernel)."""
    mem[:] = 0.0
    landing = K[Konst.SCENARIO] == LANDING
    mem[Mem.PHASE] = APPROACH_CODE if landing else TAXI_CODE
    mem[Mem.U_D] = st[ST_U]
    mem[Mem.PITCH_D] = st[ST_PITCH]
    mem[Mem.Q_D] = st[ST_Q]
    mem[Mem.OMEGA] = K[Konst.PITCH_OMEGA]
    mem[Mem.LIFT_SCALE] = 1.0
    mem[Mem.SEEN_AS] = st[ST_AS]
    mem[Mem.SEEN_GS] = st[ST_GS]
    mem[Mem.SEEN_CLIMB] = st[ST_CLIMB]
    mem[Mem.MISSION] = 1.0 if K[Konst.SCENARIO] == MISSION else 0.0
    if landing:
        plan_approach(mem, st[ST_X], st[ST_ALT], K)


@inlined_kernel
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


@inlined_kernel
def sigma_vertical(mem, K):
    return unbiased_sigma(mem[Mem.GM_VW], mem[Mem.GM_TIME], K[Konst.GUST_VAR_TAU])


@inlined_kernel
def _why(mem, kind, code, a, b, c):
    mem[Mem.DECISIONS] += 1.0
    mem[Mem.WHY_KIND] = kind
    mem[Mem.WHY_CODE] = code
    mem[Mem.WHY_A] = a
    mem[Mem.WHY_B] = b
    mem[Mem.WHY_C] = c


@inlined_kernel
def _rolling(phase):
    return phase == Phase.TAXI or phase == Phase.ACCELERATION or phase == Phase.ROTATION


@inlined_kernel
def _approach(phase):
    return phase == Phase.APPROACH or phase == Phase.FLARE


@inlined_kernel
def decide(mem, st, seen, dt_s, K, A, L, chk):
    """The next phase: the nominal machine, then the safety decisions over it."""
    phase = int(mem[Mem.PHASE])
    s_x, s_alt, s_gs, s_climb, s_as = seen
    new = next_phase_of(
        phase,
        s_as,
        s_alt,
        s_gs,
        st[ST_PITCH],
        st[ST_GROUND] > 0.0,
        mem[Mem.PHASE_TIME],
        L,
        mem[Mem.MISSION] > 0.0,
    )
    on_ground = st[ST_GROUND] > 0.0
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
            sigma = sigma_vertical(mem, K)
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
            path = path_of(mem)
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


@inlined_kernel
def enter(mem, phase, st, K):
    mem[Mem.PHASE] = phase
    mem[Mem.PHASE_TIME] = 0.0
    if phase == Phase.APPROACH and (mem[Mem.HAS_PATH] == 0.0 or mem[Mem.GO_AROUNDS] > 0.0):
        plan_approach(mem, st[ST_X], st[ST_ALT], K)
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
        mem[Mem.PITCH_D] = st[ST_PITCH]
        mem[Mem.Q_D] = st[ST_Q] if phase == Phase.TOUCHDOWN else 0.0
    if phase == Phase.TOUCHDOWN:
        mem[Mem.TD_HOLD_HAS] = 1.0
        mem[Mem.TD_HOLD] = st[ST_PITCH]
        # the roll-out tracks the speed over the ground: start it there, not at the
        # flare's airspeed (in a headwind that gap made the law add thrust on the runway)
        mem[Mem.U_D] = py_min(mem[Mem.U_D], st[ST_U])
