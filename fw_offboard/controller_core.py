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

from fw_offboard.airframe import lift_drag_with
from fw_offboard.controller_phase import (
    decide,
    enter,
    lift_speed_factor,
    path_of,
    sigma_vertical,
)
from fw_offboard.controller_tables import (
    ST_ALPHA,
    ST_ALT,
    ST_AS,
    ST_CLIMB,
    ST_GROUND,
    ST_GS,
    ST_PITCH,
    ST_Q,
    ST_T,
    ST_U,
    ST_X,
    Konst,
    Mem,
    StepOut,
)
from fw_offboard.decisions import (
    filtered_of,
    gust_meter_of,
    gust_speed_of,
)
from fw_offboard.guidance import (
    climb_rate_of,
    flare_floor_of,
    glide_altitude,
    lift_scale_update,
    path_pitch,
)
from fw_offboard.jit import inlined_kernel, kernel, py_max, py_min
from fw_offboard.law import air_body_of, law_kernel
from fw_offboard.records import Phase
from fw_offboard.reference import (
    accel_limit,
    gaussian_of,
    pitch_advance,
    pitch_sample,
    speed_sample,
)
from fw_offboard.state import measured_updraft_of

#: Time in the altitude hold before the trim integral learns (the capture is no trim error).
TRIM_SETTLE_S = 3.0
#: The height-based flare floor sits this much above the flare path's own command: in calm
#: air the two coincide, and the lower of two noisy commands would sink more, m/s.
FLARE_FLOOR_MARGIN_MPS = 0.05
#: The lift dump waits for the mains: a sink rate under this says the runway has stopped the
#: descent (over MAVLink ``on_ground`` is a height of 2 cm, reached before the contact).
MAINS_ON_SINK_MPS = 0.05


@inlined_kernel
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
            lift = lift_drag_with(s_as, st[ST_PITCH], A)[0]
            weight = A[7] * A[8]
            power = lift >= K[Konst.TAKEOFF_POWER_LIFT_FRAC] * weight
            mem[Mem.TAKEOFF_POWER] = 1.0 if power else 0.0
    elif phase != Phase.CLIMB or seen[1] >= K[Konst.LIFTOFF_CONFIRM_M]:
        if mem[Mem.TAKEOFF_POWER] > 0.0 and phase == Phase.CLIMB:
            mem[Mem.U_D] = air_body_of(s_as, st[ST_ALPHA])[0]
        mem[Mem.TAKEOFF_POWER] = 0.0


@inlined_kernel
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


@inlined_kernel
def _speed_target(mem, K, A):
    """(target, accel limit, decel limit) for the current phase."""
    phase = int(mem[Mem.PHASE])
    v_stall = K[Konst.V_STALL]
    target = _phase_speed(phase, K)
    approach = phase == Phase.APPROACH or phase == Phase.FLARE
    if approach:  # the airframe's lift, not the model's
        target *= lift_speed_factor(mem, K)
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
            sigma_vertical(mem, K),
            K[Konst.HOLD_GUST_FACTOR],
            A,
        )
        target = py_max(target, gust)
    if approach:  # energy short: thrust for the flight path
        if phase == Phase.FLARE:
            target = py_min(target + extra, K[Konst.VREF] * lift_speed_factor(mem, K))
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


@inlined_kernel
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


@inlined_kernel
def _pitch_command(mem, st, dt_s, K, A, R):
    phase = int(mem[Mem.PHASE])
    if phase == Phase.TOUCHDOWN and mem[Mem.TD_HOLD_HAS] > 0.0:
        if st[ST_CLIMB] < -MAINS_ON_SINK_MPS:  # still descending onto the mains
            return mem[Mem.TD_HOLD]
        mem[Mem.TD_HOLD_HAS] = 0.0
    if _nose_down(phase):
        return 0.0
    if phase == Phase.ROTATION:
        return K[Konst.ROTATION_PITCH]
    if phase == Phase.CLIMB or phase == Phase.ALTITUDE_HOLD or phase == Phase.GO_AROUND:
        alt_ref, slope = K[Konst.TARGET_ALT], 0.0
    else:
        alt_ref, slope = glide_altitude(path_of(mem), st[ST_X])
    rate = climb_rate_of(
        st[ST_GS],
        st[ST_ALT],
        alt_ref,
        slope,
        K[Konst.ALT_GAIN],
        K[Konst.SINK_MAX],
        K[Konst.CLIMB_MAX],
    )
    flare = phase == Phase.FLARE
    if flare:  # never float: nearly the height-based flare's sink
        least = flare_floor_of(
            st[ST_ALT], mem[Mem.FLARE_ENTRY_SINK], K[Konst.FLARE_SINK], K[Konst.FLARE_HEIGHT]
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
            st[ST_AS],
            st[ST_ALPHA],
            st[ST_CLIMB],
            rate,
            dt_s,
            A,
        )
    theta, mem[Mem.TRIM] = path_pitch(
        st[ST_AS],
        st[ST_ALPHA],
        st[ST_PITCH],
        st[ST_CLIMB],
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


@inlined_kernel
def _seen(mem, st, dt_s, K):
    """The decision filter's view of ``st``: (x, alt, ground speed, climb rate, airspeed)."""
    alt, gs, climb, airspeed = st[ST_ALT], st[ST_GS], st[ST_CLIMB], st[ST_AS]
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
    return st[ST_X], alt, gs, climb, airspeed


@inlined_kernel
def _gust_meter(mem, st, seen, dt_s, K):
    airspeed = seen[4]
    w = measured_updraft_of(seen[3], st[ST_PITCH], st[ST_ALPHA], airspeed)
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


@inlined_kernel
def controller_step(mem, st, K, A, G, R, L, chk):
    """One control step at measured state ``st`` (:func:`state_tuple`), updating ``mem``.

    Time comes from the state's timestamp (the autopilot's clock): the references are first
    advanced over the time since the previous step, with the samples the law was given then
    held, as the plant saw them held. Returns a :class:`StepOut` (a kernel).
    """
    dt_s = 0.0
    decisions = mem[Mem.DECISIONS]
    if mem[Mem.HELD] > 0.0:
        dt_s = py_max(st[ST_T] - mem[Mem.HELD_T], 0.0) * 1e-6
        mem[Mem.U_D] = mem[Mem.HS_U] + mem[Mem.HS_UD] * dt_s
        mem[Mem.PITCH_D], mem[Mem.Q_D] = pitch_advance(
            mem[Mem.HP_TH], mem[Mem.HP_Q], mem[Mem.HP_QD], dt_s
        )
        mem[Mem.PHASE_TIME] += dt_s
        mem[Mem.TIME] += dt_s
        if int(mem[Mem.PHASE]) == Phase.ROTATION:
            mem[Mem.ROTATION_S] += dt_s
    on_ground = st[ST_GROUND] > 0.0
    seen = _seen(mem, st, dt_s, K)
    if not on_ground:
        _gust_meter(mem, st, seen, dt_s, K)
    new = decide(mem, st, seen, dt_s, K, A, L, chk)
    changed = new != int(mem[Mem.PHASE])
    if changed:
        enter(mem, new, st, K)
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
    u = st[ST_U] if (runway_idle or stopped) else air_body_of(st[ST_AS], st[ST_ALPHA])[0]
    out = law_kernel(
        u,
        st[ST_AS],
        st[ST_ALPHA],
        st[ST_PITCH],
        st[ST_Q],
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
        tau = py_min(tau, (K[Konst.ROLLOUT_RATE_SP_MAX] - st[ST_Q]) / rate_tc)
    elif mem[Mem.TAKEOFF_POWER] > 0.0:
        thrust = py_max(thrust, K[Konst.TAKEOFF_THRUST_FRAC] * A[10])
    mem[Mem.HELD] = 1.0
    mem[Mem.HELD_T] = st[ST_T]
    mem[Mem.HS_U], mem[Mem.HS_UD], mem[Mem.HS_UDD] = u_d, u_d_dot, u_d_ddot
    mem[Mem.HP_TH], mem[Mem.HP_Q], mem[Mem.HP_QD] = th_d, q_d, q_d_dot
    q_sp = st[ST_Q] + rate_tc * tau
    return StepOut(
        thrust,
        tau,
        q_sp,
        st[ST_PITCH] + K[Konst.ATTITUDE_TC] * q_sp,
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


@kernel
def controller_step_values(mem, st, K, A, G, R, L, chk):
    """:func:`controller_step` for a Python caller: its :class:`StepOut` as a plain tuple.

    numba hands a named tuple to Python by calling its class, and a Ctrl-C whose handler
    runs in that call crashed the process (SIGSEGV in 3 of 60 interrupted ``sim`` runs);
    a plain tuple is built without Python code (a kernel).
    """
    return controller_step(mem, st, K, A, G, R, L, chk)[:]
