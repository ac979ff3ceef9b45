"""The controller the runner steps: phases -> references -> unified law -> command.

One object with an explicit ``dt`` per step (no clock inside), in the manner of
simple-pid: the phase machine picks the targets, the outer loop shapes theta_c, the
reference filters give (u_d, theta_d, q_d) with their derivatives, and the unified law
turns them into (T, tau). The command carries every setpoint form a link may need.
"""

from __future__ import annotations

from dataclasses import dataclass

from fw_offboard.airframe import estimate_of, stall_speed_mps
from fw_offboard.config import Config
from fw_offboard.config import Reference as ReferenceConfig
from fw_offboard.guidance import GlidePath, climb_rate_command, pitch_command, plan_glide_path
from fw_offboard.law import Reference, unified_law
from fw_offboard.phases import PhaseLimits, next_phase
from fw_offboard.records import LawRecord, Phase
from fw_offboard.reference import (
    PitchReference,
    PitchSample,
    SpeedReference,
    SpeedSample,
    gaussian_pitch,
)
from fw_offboard.state import Command, VehicleState

_TAKEOFF_PHASES = (Phase.TAXI, Phase.ACCELERATION, Phase.ROTATION, Phase.CLIMB, Phase.ALTITUDE_HOLD)


@dataclass(frozen=True, slots=True)
class ControlStep:
    """What one controller step produced."""

    command: Command
    law: LawRecord
    phase: Phase
    phase_changed: bool


@dataclass(frozen=True, slots=True)
class Speeds:
    """The scenario's target airspeeds (the paper's fractions of the law's V_stall)."""

    v1_mps: float
    vr_mps: float
    vlof_mps: float
    v2_mps: float
    vref_mps: float
    vtd_mps: float

    @classmethod
    def of(cls, ref: ReferenceConfig, v_stall_mps: float) -> Speeds:
        """The speeds of reference config ``ref`` for a stall speed."""
        vs = v_stall_mps
        return cls(
            ref.v1_frac * vs,
            ref.vr_frac * vs,
            ref.vlof_frac * vs,
            ref.v2_frac * vs,
            ref.vref_frac * vs,
            ref.vtd_frac * vs,
        )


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
        self.phase_time_s = 0.0
        self.time_s = 0.0
        self.speed_ref = SpeedReference(initial.u_mps, ref.speed_tau_s)
        self.pitch_ref = PitchReference(
            initial.pitch_rad, initial.q_radps, ref.pitch_filter_omega_radps, ref.pitch_filter_zeta
        )
        self.path: GlidePath | None = None
        self._held: tuple[int, SpeedSample, PitchSample] | None = None
        if self.phase == Phase.APPROACH:
            self.path = self._plan(initial, sc.glide_intercept_m)

    def _plan(self, st: VehicleState, intercept_m: float) -> GlidePath:
        alt0 = st.alt_m if self.cfg.scenario.name == "landing" else self.cfg.scenario.target_alt_m
        return plan_glide_path(st.x_m, alt0, self.speeds.vtd_mps, self.cfg.reference, intercept_m)

    @property
    def done(self) -> bool:
        """True when the scenario has ended (stopped, or the take-off hold is over)."""
        if self.cfg.scenario.name == "takeoff":
            return (
                self.phase == Phase.ALTITUDE_HOLD
                and self.phase_time_s >= self.cfg.scenario.hold_time_s
            )
        return self.phase == Phase.STOPPED

    def _speed_target(self) -> tuple[float, float, float]:
        """(target, accel limit, decel limit) for the current phase."""
        ref, s, P = self.cfg.reference, self.speeds, Phase
        targets = {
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
        }
        decel = ref.rollout_decel_mps2 if self.phase >= P.TOUCHDOWN else ref.decel_max_mps2
        return targets[self.phase], ref.accel_max_mps2, decel

    def _pitch_command(self, st: VehicleState) -> float:
        ref, P = self.cfg.reference, Phase
        if self.phase in (P.TAXI, P.ACCELERATION, P.TOUCHDOWN, P.GROUND_ROLL, P.STOPPED):
            return 0.0
        if self.phase == P.ROTATION:
            return ref.rotation_pitch_rad
        if self.phase in (P.CLIMB, P.ALTITUDE_HOLD):
            alt_ref, slope = self.cfg.scenario.target_alt_m, 0.0
        else:
            assert self.path is not None
            alt_ref, slope = self.path.altitude_m(st.x_m)
        rate = climb_rate_command(st, alt_ref, slope, ref)
        return pitch_command(st, rate, self.airframe, self.env, ref)

    def _enter(self, phase: Phase, st: VehicleState) -> None:
        self.phase, self.phase_time_s = phase, 0.0
        if phase == Phase.APPROACH and self.path is None:
            self.path = self._plan(st, self.cfg.scenario.glide_intercept_m)
        if phase == Phase.TOUCHDOWN:
            # derotate from where the aircraft is, not from where the flare wanted it
            self.pitch_ref.reset(st.pitch_rad, min(st.q_radps, 0.0))

    def step(self, st: VehicleState) -> ControlStep:
        """One control step at measured state ``st``.

        Time comes from the state's timestamp (the autopilot's clock): the references are
        first advanced over the time since the previous step, with the samples the law was
        given then held, as the plant saw them held.
        """
        if self._held is not None:
            t_prev, speed_prev, pitch_prev = self._held
            dt_s = max(st.timestamp_us - t_prev, 0) * 1e-6
            self.speed_ref.advance(speed_prev, dt_s)
            self.pitch_ref.advance(pitch_prev, dt_s)
            self.phase_time_s += dt_s
            self.time_s += dt_s
        new = next_phase(self.phase, st, self.phase_time_s, self.limits)
        changed = new != self.phase
        if changed:
            self._enter(new, st)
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
            pitch = self.pitch_ref.sample(self._pitch_command(st))
        if self.phase == Phase.STOPPED:
            pitch = PitchSample(0.0, 0.0, 0.0)
        reference = Reference(
            speed.u_d_mps,
            speed.u_d_dot_mps2,
            pitch.pitch_d_rad,
            pitch.q_d_radps,
            pitch.q_d_dot_radps2,
        )
        out = unified_law(st, reference, self.airframe, self.env, self.cfg.law)
        thrust, tau = out.thrust_n, out.pitch_accel_radps2
        if self.phase == Phase.STOPPED:
            thrust, tau = 0.0, 0.0
        self._held = (st.timestamp_us, speed, pitch)
        sp = self.cfg.setpoint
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
