"""The controller the runner steps: phases -> references -> unified law -> command.

One object with an explicit ``dt`` per step (no clock inside), in the manner of
simple-pid: the phase machine picks the targets, the outer loop shapes theta_c, the
reference filters give (u_d, theta_d, q_d) with their derivatives, and the unified law
turns them into (T, tau). The command carries every setpoint form a link may need.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from fw_offboard.airframe import estimate_of, lift_drag_n, stall_speed_mps
from fw_offboard.config import Config
from fw_offboard.decisions import (
    ApproachCheck,
    DecisionFilter,
    GustMeter,
    gust_speed_mps,
    reject_takeoff,
    rough_air,
    unstable_approach,
)
from fw_offboard.guidance import (
    FlightPathLoop,
    GlidePath,
    LiftEstimate,
    climb_rate_command,
    flare_climb_floor_mps,
    plan_glide_path,
)
from fw_offboard.law import Reference, unified_law
from fw_offboard.phases import PhaseLimits, next_phase
from fw_offboard.records import LawRecord, Phase
from fw_offboard.reference import (
    PitchReference,
    PitchSample,
    SpeedReference,
    Speeds,
    SpeedSample,
    accel_limited,
    gaussian_pitch,
)
from fw_offboard.state import Command, VehicleState

_TAKEOFF_PHASES = (Phase.TAXI, Phase.ACCELERATION, Phase.ROTATION, Phase.CLIMB, Phase.ALTITUDE_HOLD)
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
_ROLLING_TAKEOFF = (Phase.TAXI, Phase.ACCELERATION, Phase.ROTATION)
#: Slowing to a stop on the runway: speed over the ground.
_ROLL_OUT = (Phase.TOUCHDOWN, Phase.GROUND_ROLL, Phase.STOPPED, Phase.REJECTED_TAKEOFF)
#: On the runway with thrust idle: after touchdown, and stopping a rejected take-off.
_RUNWAY_IDLE = (Phase.TOUCHDOWN, Phase.GROUND_ROLL, Phase.REJECTED_TAKEOFF)
#: Phases with the nose on the runway and thrust to idle or the law's roll-out.
_NOSE_DOWN = (
    Phase.TAXI,
    Phase.ACCELERATION,
    Phase.TOUCHDOWN,
    Phase.GROUND_ROLL,
    Phase.STOPPED,
    Phase.REJECTED_TAKEOFF,
)


@dataclass(frozen=True, slots=True)
class ControlStep:
    """What one controller step produced."""

    command: Command
    law: LawRecord
    phase: Phase
    phase_changed: bool


def start_phase(scenario: str) -> Phase:
    """The first phase of a scenario."""
    return Phase.APPROACH if scenario == "landing" else Phase.TAXI


class UnifiedController:
    """Take-off and landing with the unified law, stepped by the runner.

    Parameters
    ----------
    cfg
        The run's configuration; the law uses ``estimate_of(cfg.airframe, cfg.estimate)``.
    initial
        The first measured state, which initialises the reference filters (and, for the
        landing scenario, the planned glide path).
    """

    def __init__(self, cfg: Config, initial: VehicleState) -> None:
        self.cfg = cfg
        self.airframe = estimate_of(cfg.airframe, cfg.estimate)
        self.env = cfg.environment
        ref = cfg.reference
        self.v_stall_mps = stall_speed_mps(self.airframe, self.env)
        self.speeds = Speeds.of(ref, self.v_stall_mps)
        s, P = self.speeds, Phase
        #: Each phase's nominal speed target.
        self._phase_speeds = {
            P.TAXI: s.v1_mps,
            P.ACCELERATION: s.vlof_mps,
            P.ROTATION: s.vlof_mps,
            P.CLIMB: s.v2_mps,
            P.ALTITUDE_HOLD: s.v2_mps,
            P.APPROACH: s.vref_mps,
            P.FLARE: s.vtd_mps,
            P.TOUCHDOWN: 0.0,
            P.GROUND_ROLL: 0.0,
            P.STOPPED: 0.0,
            P.GO_AROUND: s.v2_mps,
            P.REJECTED_TAKEOFF: 0.0,
        }
        sc, ph = cfg.scenario, cfg.phases
        self.limits = PhaseLimits(
            v1_mps=self.speeds.v1_mps,
            vr_mps=self.speeds.vr_mps,
            taxi_exit_frac=ph.taxi_exit_frac,
            target_alt_m=sc.target_alt_m,
            climb_capture_m=ph.climb_capture_m,
            hold_time_s=sc.hold_time_s,
            flare_height_m=ref.flare_height_m,
            derotate_pitch_rad=ph.derotate_pitch_rad,
            stop_speed_mps=ph.stop_speed_mps,
            mission=sc.name == "mission",
        )
        self.phase = start_phase(sc.name)
        self._seen = initial  # the filtered state the last decisions were taken on
        self.phase_time_s = 0.0
        self.time_s = 0.0
        self.speed_ref = SpeedReference(initial.u_mps, ref.speed_tau_s)
        self.pitch_ref = PitchReference(
            initial.pitch_rad, initial.q_radps, ref.pitch_filter_omega_radps, ref.pitch_filter_zeta
        )
        self.path: GlidePath | None = None
        self._held: tuple[int, SpeedSample, PitchSample] | None = None
        self.path_loop = FlightPathLoop(ref)
        self.lift = LiftEstimate(ref.lift_estimate_tau_s, ref.lift_scale_max)
        self.decision_filter = DecisionFilter(ph.decision_filter_s)
        self.check = ApproachCheck(
            gate_m=ph.go_around_gate_m,
            flare_height_m=ref.flare_height_m,
            path_tolerance_m=ph.path_tolerance_m,
            min_airspeed_mps=ph.min_airspeed_frac * self.v_stall_mps,
            max_sink_mps=ref.sink_rate_max_mps + ph.sink_excess_mps,
            flare_max_sink_mps=ph.flare_max_sink_mps,
            flare_max_s=ph.flare_max_s,
            balloon_m=ph.balloon_m,
            touchdown_zone_m=ph.touchdown_zone_m,
        )
        #: Why the flight was deliberately ended early (rejected take-off, approach
        #: abandoned): the runner ends the run "aborted: <reason>" once :attr:`done`.
        self.abort_reason: str | None = None
        #: Go-arounds flown, and the reasons.
        self.go_arounds: list[str] = []
        self._abandoned = False
        self.gust_meter = GustMeter(ph.gust_mean_tau_s, ph.gust_var_tau_s)
        self._climb_cmd_mps = 0.0
        self._flare_entry_sink_mps = 0.0
        #: Pitch held from the touchdown decision until the mains are on (None: they are).
        self._touchdown_hold_rad: float | None = None
        self._no_headway_s = 0.0
        self._rotation_s = 0.0  # time rolling at rotation without flying away
        self._takeoff_power = False  # from rotation until the lift-off is confirmed
        if self.phase == Phase.APPROACH:
            self.path = self._plan(initial, sc.glide_intercept_m)

    def _plan(self, st: VehicleState, intercept_m: float) -> GlidePath:
        sc = self.cfg.scenario
        alt0 = st.alt_m if sc.name == "landing" or self.go_arounds else sc.target_alt_m
        # the flare's slope at touchdown is the design sink over the ground speed then: in
        # a headwind (measured now) less than the airspeed
        head = self._seen.airspeed_mps - self._seen.ground_speed_mps  # filtered
        vtd = self.speeds.vtd_mps * self.lift.speed_factor()
        ground_td = max(vtd - head, FLARE_MIN_GROUND_SPEED_MPS)
        return plan_glide_path(st.x_m, alt0, ground_td, self.cfg.reference, intercept_m)

    @property
    def done(self) -> bool:
        """True when the scenario has ended (stopped, the take-off hold is over, or the
        approach was abandoned and the aircraft has held for the hold time)."""
        if self.phase == Phase.STOPPED and self.abort_reason:  # a rejected take-off
            return True
        if self._abandoned:
            return (
                self.phase == Phase.ALTITUDE_HOLD
                and self.phase_time_s >= self.cfg.scenario.hold_time_s
            )
        if self.cfg.scenario.name == "takeoff":
            return (
                self.phase == Phase.ALTITUDE_HOLD
                and self.phase_time_s >= self.cfg.scenario.hold_time_s
            )
        return self.phase == Phase.STOPPED

    def _speed_target(self) -> tuple[float, float, float]:
        """(target, accel limit, decel limit) for the current phase."""
        ref, s, P = self.cfg.reference, self.speeds, Phase
        target = self._phase_speeds[self.phase]
        if self.phase in (P.APPROACH, P.FLARE):  # the airframe's lift, not the model's
            target *= self.lift.speed_factor()
        ph = self.cfg.phases
        if self.phase in (P.ROTATION, P.CLIMB):  # no lift-off yet: more speed, up to a limit
            top = ph.rotation_speed_max_frac * self.v_stall_mps
            ramped = s.vlof_mps + ph.rotation_speed_ramp_mps2 * self._rotation_s
            target = max(target, min(ramped, top))
        excess = max(0.0, self._climb_cmd_mps - self._seen.climb_rate_mps)
        extra = ref.flare_energy_gain_s * excess
        if self.phase in (P.CLIMB, P.ALTITUDE_HOLD, P.GO_AROUND):  # short of lift: more speed
            target += min(extra, 0.25 * self.v_stall_mps)
        if self.phase in (P.ALTITUDE_HOLD, P.GO_AROUND) and self.go_arounds:
            target = max(target, self._gust_speed_mps())
        if self.phase in (P.APPROACH, P.FLARE):  # energy short: thrust for the flight path
            if self.phase == P.FLARE:
                target = min(target + extra, s.vref_mps * self.lift.speed_factor())
            else:  # and half the headwind on the approach, so it still gets somewhere
                head = max(0.0, self._seen.airspeed_mps - self._seen.ground_speed_mps)
                target = target + min(extra, 0.1 * self.v_stall_mps) + min(0.5 * head, 2.5)
        ground = self.phase in (P.TOUCHDOWN, P.GROUND_ROLL, P.STOPPED, P.REJECTED_TAKEOFF)
        decel = ref.rollout_decel_mps2 if ground else ref.decel_max_mps2
        if self.phase == P.FLARE:  # shed a headwind increment before the wheels touch
            decel = max(decel, ref.flare_decel_mps2)
        return target, ref.accel_max_mps2, decel

    def _gust_speed_mps(self) -> float:
        """Climb-out and hold speed after a go-around: with a gust increment."""
        ph = self.cfg.phases
        return gust_speed_mps(
            self.speeds.v2_mps,
            ph.hold_speed_max_frac * self.v_stall_mps,
            self.gust_meter.sigma_vertical_mps,
            ph.hold_gust_sigma_factor,
            self.airframe,
            self.env,
        )

    def _rough_air(self) -> str | None:
        """Why the air is too rough to land in, once the gust meter has settled."""
        ph = self.cfg.phases
        if self.gust_meter.time_s < ph.gust_settle_s:
            return None
        sigma = self.gust_meter.sigma_vertical_mps
        return rough_air(sigma, self.speeds.vtd_mps, ph.gust_sigma_factor, self.airframe, self.env)

    def _pitch_command(self, st: VehicleState, dt_s: float) -> float:
        ref, P = self.cfg.reference, Phase
        if self.phase == P.TOUCHDOWN and self._touchdown_hold_rad is not None:
            if st.climb_rate_mps < -MAINS_ON_SINK_MPS:  # still descending onto the mains
                return self._touchdown_hold_rad
            self._touchdown_hold_rad = None
        if self.phase in _NOSE_DOWN:
            return 0.0
        if self.phase == P.ROTATION:
            return ref.rotation_pitch_rad
        if self.phase in (P.CLIMB, P.ALTITUDE_HOLD, P.GO_AROUND):
            alt_ref, slope = self.cfg.scenario.target_alt_m, 0.0
        else:
            assert self.path is not None
            alt_ref, slope = self.path.altitude_m(st.x_m)
        rate = climb_rate_command(st, alt_ref, slope, ref)
        if self.phase == P.FLARE:  # never float: nearly the height-based flare's sink
            least = flare_climb_floor_mps(st.alt_m, self._flare_entry_sink_mps, ref)
            rate = min(rate, least + FLARE_FLOOR_MARGIN_MPS)
        self._climb_cmd_mps = rate
        steady = self.phase in (P.APPROACH, P.FLARE) or (
            self.phase == P.ALTITUDE_HOLD and self.phase_time_s >= TRIM_SETTLE_S
        )
        if steady and self.phase != P.FLARE:  # the flare decelerates and rotates
            self.lift.update(st, rate, self.airframe, self.env, dt_s)
        floor = ref.flare_pitch_min_rad if self.phase == P.FLARE else None
        theta = self.path_loop.command(
            st, rate, self.airframe, self.env, dt_s, learn=steady, pitch_floor_rad=floor
        )
        if self.phase == P.FLARE:  # under the touchdown pitch limit
            theta = min(theta, ref.flare_pitch_max_rad)
        return theta

    def _update_takeoff_power(self, st: VehicleState, seen: VehicleState) -> None:
        """Take-off power from near the lift-off until the filtered altitude confirms it
        (``phases.takeoff_*``); then the speed reference restarts from the measured airspeed,
        so the law takes over without a thrust step."""
        ph = self.cfg.phases
        if ph.takeoff_thrust_frac <= 0.0:
            return
        if self.phase == Phase.ROTATION:
            if not self._takeoff_power:
                # near the lift-off only (earlier would only add speed): the model's lift
                # at the filtered airspeed and the pitch, against the weight
                lift = lift_drag_n(seen.airspeed_mps, st.pitch_rad, self.airframe, self.env)[0]
                weight = self.airframe.mass_kg * self.env.g_mps2
                self._takeoff_power = lift >= ph.takeoff_power_lift_frac * weight
        elif self.phase != Phase.CLIMB or seen.alt_m >= ph.liftoff_confirm_height_m:
            if self._takeoff_power and self.phase == Phase.CLIMB:
                self.speed_ref.u_d_mps = seen.airspeed_mps * math.cos(st.alpha_rad)
            self._takeoff_power = False

    def _enter(self, phase: Phase, st: VehicleState) -> None:
        self.phase, self.phase_time_s = phase, 0.0
        if phase == Phase.APPROACH and (self.path is None or self.go_arounds):
            self.path = self._plan(st, self.cfg.scenario.glide_intercept_m)
            self._no_headway_s = 0.0
        if phase == Phase.FLARE:
            self._flare_entry_sink_mps = max(-self._climb_cmd_mps, 0.0)
        if phase == Phase.ALTITUDE_HOLD:
            self.path_loop.reset()  # the climb ran on the pitch limit: nothing to keep
        ref = self.cfg.reference
        self.pitch_ref.omega = {  # the flare and the lift dump: faster pitch
            Phase.FLARE: ref.flare_pitch_omega_radps,
            Phase.TOUCHDOWN: ref.derotate_omega_radps,
        }.get(phase, ref.pitch_filter_omega_radps)
        if phase in (Phase.TOUCHDOWN, Phase.GROUND_ROLL):
            # derotate from where the aircraft is, not from where the flare wanted it; at
            # touchdown fast (lift dump), then at the flight filter's pace
            # at touchdown from the measured rate too: a reference that starts at q_d = 0
            # while the nose still rises leaves the (slow) feedback to take the rest off; in
            # the ground roll from rest: the nose is on its gear, and a reference carrying
            # the rate it met the gear with would run below it and pull the nose up after
            q0 = st.q_radps if phase == Phase.TOUCHDOWN else 0.0
            self.pitch_ref.reset(st.pitch_rad, q0)
        if phase == Phase.TOUCHDOWN:
            self._touchdown_hold_rad = st.pitch_rad
            # the roll-out tracks the speed over the ground: start it there, not at the
            # flare's airspeed (in a headwind that gap made the law add thrust on the runway)
            self.speed_ref.u_d_mps = min(self.speed_ref.u_d_mps, st.u_mps)

    def _decide(self, st: VehicleState, seen: VehicleState, dt_s: float) -> Phase:
        """The next phase: the nominal machine, then the safety decisions over it."""
        P, ph, sc = Phase, self.cfg.phases, self.cfg.scenario
        new = next_phase(self.phase, seen, self.phase_time_s, self.limits)
        if self.phase == P.GO_AROUND:
            if st.on_ground:  # the wheels are on before the climb-out: it has landed
                return P.TOUCHDOWN
            if seen.alt_m >= sc.target_alt_m - ph.climb_capture_m:
                return P.ALTITUDE_HOLD
            return P.GO_AROUND
        if self.phase == P.REJECTED_TAKEOFF:
            return P.STOPPED if seen.ground_speed_mps <= ph.stop_speed_mps else self.phase
        if self.phase == P.ALTITUDE_HOLD and self._abandoned:
            return self.phase  # holding: no further approach
        if self.phase == P.CLIMB and st.on_ground and self.phase_time_s > 0.5:
            new = P.ROTATION  # back on the runway (too little lift or thrust): roll on
        if self.phase in _ROLLING_TAKEOFF and new in _ROLLING_TAKEOFF:
            rolling = self.time_s
            af = self.airframe
            why = reject_takeoff(seen, rolling, sc.runway_length_m, af.mu_roll, self.env.g_mps2, ph)
            if why:
                self.abort_reason = f"rejected take-off: {why}"
                return P.REJECTED_TAKEOFF
        if self.phase in (P.APPROACH, P.FLARE) and new in (P.APPROACH, P.FLARE):
            assert self.path is not None
            if seen.ground_speed_mps < ph.min_headway_mps:
                self._no_headway_s += dt_s
            else:
                self._no_headway_s = 0.0
            why = None
            rough = self._rough_air() if self.phase == P.APPROACH else None
            if rough:  # judged before the flare: a go-around is still easily flown
                why = rough
                self._abandoned = True
            elif self._no_headway_s >= ph.no_headway_s:
                why = f"no headway ({seen.ground_speed_mps:.2f} m/s over the ground)"
                self._abandoned = True
            else:
                path_alt = self.path.altitude_m(seen.x_m)[0]
                flare = self.phase == P.FLARE
                past = seen.x_m - self.path.touchdown_x_m
                why = unstable_approach(
                    seen, path_alt, self.check, flare, self.phase_time_s, past_touchdown_m=past
                )
            if why:
                self.go_arounds.append(why)
                if len(self.go_arounds) > ph.max_go_arounds:
                    self._abandoned = True
                if self._abandoned:
                    self.abort_reason = f"approach abandoned ({why}), holding"
                self.limits = replace(self.limits, mission=not self._abandoned)
                return P.GO_AROUND
        return new

    def step(self, st: VehicleState) -> ControlStep:
        """One control step at measured state ``st``.

        Time comes from the state's timestamp (the autopilot's clock): the references are
        first advanced over the time since the previous step, with the samples the law was
        given then held, as the plant saw them held.
        """
        dt_s = 0.0
        if self._held is not None:
            t_prev, speed_prev, pitch_prev = self._held
            dt_s = max(st.timestamp_us - t_prev, 0) * 1e-6
            self.speed_ref.advance(speed_prev, dt_s)
            self.pitch_ref.advance(pitch_prev, dt_s)
            self.phase_time_s += dt_s
            self.time_s += dt_s
            if self.phase == Phase.ROTATION:
                self._rotation_s += dt_s
        seen = self.decision_filter.step(st, dt_s)
        self._seen = seen
        if not st.on_ground:
            self.gust_meter.step(seen, dt_s)
        new = self._decide(st, seen, dt_s)
        changed = new != self.phase
        if changed:
            self._enter(new, st)
        self._update_takeoff_power(st, seen)
        target, acc, dec = self._speed_target()
        speed = self.speed_ref.sample(target, acc, dec)
        ref = self.cfg.reference
        if ref.pitch_profile == "gaussian":
            if self.phase in _TAKEOFF_PHASES:
                lim, c, d = ref.takeoff_theta_lim_rad, ref.takeoff_c, ref.takeoff_d
            else:
                lim, c, d = ref.landing_theta_lim_rad, ref.landing_c, ref.landing_d
            pitch = gaussian_pitch(speed, lim, c, d)
        else:
            pitch = self.pitch_ref.sample(self._pitch_command(st, dt_s))
            if self.phase == Phase.ROTATION:
                pitch = accel_limited(pitch, self.cfg.phases.rotation_pitch_accel_max_radps2)
            elif self.phase == Phase.TOUCHDOWN:
                pitch = accel_limited(pitch, ref.derotate_pitch_accel_max_radps2)
        if self.phase == Phase.STOPPED:
            pitch = PitchSample(0.0, 0.0, 0.0)
        reference = Reference(
            speed.u_d_mps,
            speed.u_d_dot_mps2,
            pitch.pitch_d_rad,
            pitch.q_d_radps,
            pitch.q_d_dot_radps2,
        )
        out = unified_law(
            st,
            reference,
            self.airframe,
            self.env,
            self.cfg.law,
            on_ground_speed=self.phase in _ROLL_OUT,
        )
        thrust, tau = out.thrust_n, out.pitch_accel_radps2
        sp = self.cfg.setpoint
        if self.phase == Phase.STOPPED:
            thrust, tau = 0.0, 0.0
        elif self.phase in _RUNWAY_IDLE:
            # idle: lift dump at touchdown, and no speed (lift) back on the runway, where a
            # gust can still lift the aircraft at pitch 0; or stopping a rejected take-off
            thrust = 0.0
            # and no nose-up rate setpoint: a lossy link kept one (the law braking the lift
            # dump, q_sp = q + T tau = +1.2 rad/s) into 0.5 rad of pitch and a tail strike
            q_sp_max = self.cfg.reference.rollout_rate_sp_max_radps
            tau = min(tau, (q_sp_max - st.q_radps) / sp.rate_time_constant_s)
        elif self._takeoff_power:
            thrust = max(thrust, self.cfg.phases.takeoff_thrust_frac * self.airframe.thrust_max_n)
        self._held = (st.timestamp_us, speed, pitch)
        q_sp = st.q_radps + sp.rate_time_constant_s * tau
        command = Command(
            timestamp_us=st.timestamp_us,
            thrust_n=thrust,
            throttle=thrust / self.airframe.thrust_max_n,
            pitch_accel_radps2=tau,
            pitch_rate_sp_radps=q_sp,
            pitch_sp_rad=st.pitch_rad + sp.attitude_time_constant_s * q_sp,
        )
        law = LawRecord(
            timestamp=st.timestamp_us,
            phase=int(self.phase),
            u_d_mps=reference.u_d_mps,
            u_d_dot_mps2=reference.u_d_dot_mps2,
            pitch_d_rad=reference.pitch_d_rad,
            q_d_radps=reference.q_d_radps,
            q_d_dot_radps2=reference.q_d_dot_radps2,
            e1=out.e1,
            e2=out.e2,
            e3=out.e3,
            thrust_cmd_n=out.thrust_cmd_n,
            pitch_accel_cmd_radps2=out.pitch_accel_radps2,
            thrust_saturated=int(out.saturated),
        )
        return ControlStep(command, law, self.phase, changed)
