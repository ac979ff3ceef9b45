"""The sections of the one typed configuration, with the paper's tables as the documented
defaults: airframe, environment, law, estimate, references, phases, scenario, setpoint,
sim, and the real-air sections (truth, sensors, link faults, verdict). Plain frozen
dataclasses; :mod:`fw_offboard.config` loads and checks them.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, field, replace
from typing import Literal

ScenarioName = Literal["takeoff", "landing", "mission"]


@dataclass(frozen=True, slots=True)
class Airframe:
    """Airframe constants (Table I of the paper, plus the documented aerodynamic assumptions)."""

    mass_kg: float = 3.0
    wing_area_m2: float = 2.0
    cl_max: float = 1.25
    mu_roll: float = 0.02
    cl0: float = 0.23
    cl_alpha_per_rad: float = 5.61
    post_stall_slope_per_rad: float = 2.0
    cd0: float = 0.043
    oswald_e: float = 0.9
    span_m: float = 3.0
    thrust_max_n: float = 15.0
    tail_strike_pitch_rad: float = 0.26
    jyy_kgm2: float = 0.35
    cm0: float = 0.0135
    cm_alpha_per_rad: float = -2.74
    cm_q: float = -38.21
    cm_delta_e_per_rad: float = -0.99
    elevator_limit_rad: float = 0.35


#: A moment of the flight: a sim time in seconds ("12.5"), or an event the plant can see:
#: "rotation" (rolling at the rotation speed), "short_final" (descending through 5 m),
#: "flare" (descending through ``reference.flare_height_m``), "mid_flare" (through half of
#: it). "" means never.
Trigger = typing.NewType("Trigger", str)
TRIGGER_EVENTS = ("rotation", "short_final", "flare", "mid_flare")


@dataclass(frozen=True, slots=True)
class Environment:
    """Air, gravity and wind (Table I: rho and g); calm air by default.

    Wind follows ``real-air.md`` sections 2 and 3 (MIL-F-8785C): a mean wind along the
    runway, Dryden turbulence (u_g, w_g, q_g) and a discrete 1-cosine gust.
    """

    rho_kgpm3: float = 1.22
    g_mps2: float = 9.81
    #: Mean wind along the runway, + from ahead (headwind), - tailwind; with the "log"
    #: profile this is its value at 20 ft (6.1 m).
    headwind_mps: float = 0.0
    wind_profile: Literal["uniform", "log"] = "uniform"
    turbulence: Literal["none", "dryden"] = "none"
    #: Wind speed at 20 ft that sets the Dryden intensities (sigma_w = 0.1 W20).
    w20_mps: float = 0.0
    #: Seed of the turbulence (a campaign gives each run its own).
    seed: int = 0
    #: Discrete 1-cosine gust: vertical (+ up) and horizontal (+ headwind) amplitudes.
    gust_vertical_mps: float = 0.0
    gust_horizontal_mps: float = 0.0
    #: Build-up time of the gust (the 1-cosine half period).
    gust_length_s: float = 1.0
    #: "pass": up and back down again (a full 1-cosine); "hold": builds up and stays.
    gust_shape: Literal["pass", "hold"] = "pass"
    gust_at: Trigger = Trigger("")
    #: Below this height the vertical air velocity (turbulence w_g and q_g, the vertical
    #: gust) fades linearly to 0 at the runway, which lets no air through; 0 (the default)
    #: keeps MIL-F-8785C's model as ``real-air.md`` gives it, at full strength down to the
    #: runway and on it (``docs/model.md``, "Assumptions").
    updraft_fade_m: float = 0.0


@dataclass(frozen=True, slots=True)
class Truth:
    """The plant's airframe where it differs from ``[airframe]`` (what the law believes).

    Each key is an :class:`Airframe` key; unset (None) means the plant has the
    ``[airframe]`` value. ``[estimate]`` then scales the law's belief from ``[airframe]``:
    the two compose (the plant flies ``truth``, the law flies ``estimate`` of ``airframe``).
    """

    mass_kg: float | None = None
    wing_area_m2: float | None = None
    cl_max: float | None = None
    mu_roll: float | None = None
    cl0: float | None = None
    cl_alpha_per_rad: float | None = None
    post_stall_slope_per_rad: float | None = None
    cd0: float | None = None
    oswald_e: float | None = None
    span_m: float | None = None
    thrust_max_n: float | None = None
    tail_strike_pitch_rad: float | None = None
    jyy_kgm2: float | None = None
    cm0: float | None = None
    cm_alpha_per_rad: float | None = None
    cm_q: float | None = None
    cm_delta_e_per_rad: float | None = None
    elevator_limit_rad: float | None = None


@dataclass(frozen=True, slots=True)
class Sensors:
    """What the law measures: noise and latency on the state (off by default).

    The sigmas are the "typical" set of ``real-air.md`` section 4 (a small fixed-wing's
    EKF2 outputs); ``noise_scale`` multiplies all of them (0: perfect state, 1: typical).
    """

    noise_scale: float = 0.0
    alt_sigma_m: float = 0.1
    speed_sigma_mps: float = 0.2
    airspeed_sigma_mps: float = 0.2
    pitch_sigma_rad: float = 0.01
    q_sigma_radps: float = 0.02
    climb_rate_sigma_mps: float = 0.2
    #: Age of the measurement when the law gets it (estimator and link).
    latency_s: float = 0.0
    seed: int = 0


@dataclass(frozen=True, slots=True)
class LinkFaults:
    """Faults injected in-process between the controller and the plant or the socket."""

    #: Independent loss, each message in each direction.
    loss_prob: float = 0.0
    #: Two-state (Gilbert) burst loss: the long-run share of messages lost ...
    burst_loss_prob: float = 0.0
    #: ... in bursts of this mean length (messages).
    burst_length_mean: float = 5.0
    #: One-way latency, and its uniform jitter (+-).
    latency_s: float = 0.0
    jitter_s: float = 0.0
    #: An outage (nothing gets through) of this length, starting at ``outage_at``.
    outage_s: float = 0.0
    outage_at: Trigger = Trigger("")
    seed: int = 0


@dataclass(frozen=True, slots=True)
class VerdictCriteria:
    """What a safe flight is (``real-air.md`` section 6); every run is judged on these.

    A stall (alpha past the stall angle in the air) or a tail strike always fails a flight.
    """

    max_sink_mps: float = 0.6
    min_touchdown_pitch_rad: float = 0.0
    max_touchdown_pitch_rad: float = 0.2
    max_touchdown_miss_m: float = 15.0
    max_bounces: int = 1


@dataclass(frozen=True, slots=True)
class LawGains:
    """Gains and saturation of the unified law (Table II)."""

    sat_L: float = 0.9
    sat_M: float = 1.0
    k_T: float = 10.0
    k_theta: float = 3.3
    k_q: float = 2.0


@dataclass(frozen=True, slots=True)
class Estimate:
    """How the law's own airframe model differs from the plant's truth (1.0 = matched)."""

    mass_scale: float = 1.0
    cd0_scale: float = 1.0
    mu_scale: float = 1.0
    cl0_offset: float = 0.0


@dataclass(frozen=True, slots=True)
class Reference:
    """Reference trajectories: the paper's speed sets, filters, and the pitch profile.

    ``pitch_profile = "schedule"`` shapes theta_d with the outer loop (altitude hold, glide
    path, flare) through a second-order reference filter; ``"gaussian"`` is the paper's
    theta_lim exp(-0.5 (V_d - c)^2 / d^2) with its printed constants (Tables III and IV).
    """

    v1_frac: float = 0.5
    vr_frac: float = 1.1
    vlof_frac: float = 1.15
    v2_frac: float = 1.2
    vref_frac: float = 1.3
    #: Touchdown speed: 1.25 V_stall keeps the flare's alpha well below the stall in
    #: turbulence (the paper's 1.1 leaves about 0.04 rad; ``real-air.md`` section 8).
    vtd_frac: float = 1.25
    speed_tau_s: float = 1.0
    accel_max_mps2: float = 1.5
    decel_max_mps2: float = 0.4
    rollout_decel_mps2: float = 0.6
    pitch_filter_omega_radps: float = 4.0
    pitch_filter_zeta: float = 1.0
    rotation_pitch_rad: float = 0.16
    pitch_min_rad: float = -0.15
    pitch_max_rad: float = 0.30
    alpha_max_rad: float = 0.16
    #: Kept below the law's model stall angle by at least this (a gust increment).
    stall_alpha_margin_rad: float = 0.04
    climb_rate_mps: float = 1.0
    sink_rate_max_mps: float = 1.5
    alt_gain_per_s: float = 0.6
    climb_rate_gain_radpmps: float = 0.08
    #: How much of the measured updraft (climb rate over the ground minus through the air)
    #: the pitch command flies against (0: none, 1: all).
    updraft_gain: float = 0.5
    #: In the flare the nose stays at least this high: the mains touch first.
    flare_pitch_min_rad: float = 0.02
    #: ... and at most this high: under the touchdown pitch limit (verdict 0.2 rad) with a
    #: margin, so a persistent downdraft cannot pitch it onto the tail.
    flare_pitch_max_rad: float = 0.18
    #: The pitch reference is this much faster in the flare (natural frequency, rad/s): a
    #: downdraft near the ground must be met within a fraction of a second.
    flare_pitch_omega_radps: float = 8.0
    #: Integral of the climb-rate error into pitch (the trim the model gets wrong), and its
    #: limit (anti-windup).
    climb_rate_integral_gain_radpm: float = 0.15
    trim_integral_limit_rad: float = 0.08
    #: In the approach and flare: airspeed added per m/s of sink beyond the command, up to
    #: the approach speed (thrust for the flight path when the energy runs short).
    flare_energy_gain_s: float = 2.0
    #: On-line estimate of the lift the airframe needs over the law's model
    #: (``guidance.LiftEstimate``): filter time constant (0: off) and upper bound; the
    #: approach and touchdown speeds are scaled by its square root.
    lift_estimate_tau_s: float = 3.0
    lift_scale_max: float = 1.7
    #: Deceleration limit of the speed reference in the flare: the approach's headwind
    #: increment (up to 2.5 m/s) is shed within the flare's few seconds.
    flare_decel_mps2: float = 1.0
    #: Lift dump at touchdown: thrust idle and the nose brought down by a critically damped
    #: pitch reference of this natural frequency (faster than the flight one; at 12 rad/s
    #: the nose is down within about 0.3 s, asking up to the elevator's ~20 rad/s^2).
    derotate_omega_radps: float = 12.0
    #: ... with its pitch acceleration limited to this (0: not limited; the cap below
    #: does what 4 rad/s^2 here did for a lossy link, without slowing the lift dump).
    derotate_pitch_accel_max_radps2: float = 0.0
    #: The highest pitch-rate setpoint sent on the runway after touchdown (and in a
    #: rejected take-off): the law's braking of the lift dump goes out as q_sp = q + T tau,
    #: and a link that loses what follows keeps that rate; 0 still stops the rotation, at
    #: the rate loop's pace, and never asks the nose up.
    rollout_rate_sp_max_radps: float = 0.0
    glide_angle_rad: float = 0.0873
    flare_height_m: float = 1.2
    #: Design sink at touchdown (the flare's final slope): under PX4's FW_LND_FL_SINK of
    #: 0.25 m/s by what turbulence adds (the wheels touch when a downdraft sinks it most).
    flare_sink_mps: float = 0.12
    pitch_profile: Literal["schedule", "gaussian"] = "schedule"
    takeoff_theta_lim_rad: float = 0.22
    takeoff_c: float = 2.0
    takeoff_d: float = 15.0
    landing_theta_lim_rad: float = -0.15
    landing_c: float = 1.5
    landing_d: float = 11.0


@dataclass(frozen=True, slots=True)
class Phases:
    """Phase-machine thresholds, on measured airspeed, altitude and contact."""

    taxi_exit_frac: float = 0.95
    climb_capture_m: float = 1.0
    stop_speed_mps: float = 0.05
    derotate_pitch_rad: float = 0.01
    #: Phase decisions read the measured state through a first-order filter of this time
    #: constant (one noisy sample does not change the phase).
    decision_filter_s: float = 0.2
    #: No lift-off yet at rotation speed: the speed target keeps rising at this rate, up to
    #: ``rotation_speed_max_frac`` x V_stall.
    rotation_speed_ramp_mps2: float = 0.3
    rotation_speed_max_frac: float = 1.45
    #: Take-off power: near the lift-off the thrust is at least this fraction of the law's
    #: T_max (0: the law's thrust alone), so the aircraft leaves the runway accelerating on
    #: a thrust the speed noise cannot chatter; from the moment in rotation the model's lift
    #: at the pitch and the filtered airspeed reaches ``takeoff_power_lift_frac`` x the
    #: weight until the filtered altitude is above ``liftoff_confirm_height_m``.
    takeoff_thrust_frac: float = 1.0
    takeoff_power_lift_frac: float = 0.8
    liftoff_confirm_height_m: float = 0.3
    #: Rotation: the pitch reference's acceleration is limited to this (0: not limited),
    #: so a setpoint a lossy link holds asks little of the plant.
    rotation_pitch_accel_max_radps2: float = 0.6
    #: Rejected take-off: no lift-off while the runway left is less than the stop distance
    #: at friction-only deceleration plus this margin, or after this long rolling.
    abort_margin_m: float = 30.0
    max_takeoff_roll_s: float = 90.0
    #: Unstable approach below ``go_around_gate_m``: off the glide path by more than
    #: ``path_tolerance_m``, airspeed under ``min_airspeed_frac`` x V_stall, or sinking faster
    #: than ``reference.sink_rate_max_mps`` + ``sink_excess_mps``. Then a go-around to
    #: ``scenario.target_alt_m`` and a new approach, at most ``max_go_arounds`` times; past
    #: that, or when the aircraft makes no headway (ground speed under ``min_headway_mps`` for
    #: ``no_headway_s``), the approach is abandoned and the aircraft holds: verdict aborted.
    go_around_gate_m: float = 15.0
    path_tolerance_m: float = 3.0
    min_airspeed_frac: float = 1.1
    sink_excess_mps: float = 0.5
    max_go_arounds: int = 2
    #: In the flare (above a third of its height): sinking faster than this, or no
    #: touchdown after ``flare_max_s``, is a go-around too.
    flare_max_sink_mps: float = 0.8
    flare_max_s: float = 15.0
    #: A balked landing: in the flare (above a third of its height) back above the flare
    #: height by ``balloon_m``, or still airborne ``touchdown_zone_m`` past the planned
    #: touchdown point (under the verdict's 15 m miss): go around rather than land long.
    balloon_m: float = 0.3
    touchdown_zone_m: float = 8.0
    min_headway_mps: float = 1.0
    no_headway_s: float = 15.0
    #: Judging the air: the vertical air velocity (climb rate minus the one through the
    #: air) about a ``gust_mean_tau_s`` mean, its mean square over ``gust_var_tau_s``, read
    #: after ``gust_settle_s`` of flight. On the approach, a ``gust_sigma_factor``-sigma gust
    #: that would take the touchdown alpha past the stall abandons the approach (aborted).
    gust_mean_tau_s: float = 4.0
    gust_var_tau_s: float = 30.0
    gust_settle_s: float = 20.0
    gust_sigma_factor: float = 1.6
    #: Climb-out and hold after a go-around fly fast enough that a ``hold_gust_sigma_factor``
    #: -sigma gust keeps alpha under the stall, up to ``hold_speed_max_frac`` x V_stall.
    hold_gust_sigma_factor: float = 3.0
    hold_speed_max_frac: float = 2.0


@dataclass(frozen=True, slots=True)
class Scenario:
    """What to fly: take-off, landing (Table IV start) or the whole mission."""

    name: ScenarioName = "mission"
    target_alt_m: float = 20.0
    hold_time_s: float = 10.0
    landing_alt_m: float = 50.0
    landing_u_mps: float = 5.16
    glide_intercept_m: float = 20.0
    runway_after_touchdown_m: float = 150.0
    #: Runway length from the take-off start (x = 0); a flight must stop on it.
    runway_length_m: float = 800.0
    max_time_s: float = 400.0


#: PX4's rate-loop time constant the setpoint mapping assumes, s: ``tau = (q_sp - q) / this``.
#: The one source for :class:`Setpoint` and for fw-sim's shell (its SIM_PR_TC default).
RATE_TIME_CONSTANT_S = 0.1
#: PX4's attitude-loop time constant (``FW_P_TC``), s: ``q_sp = (theta_sp - theta) / this``.
#: The one source for :class:`Setpoint` and for fw-sim's shell (its FW_P_TC default).
ATTITUDE_TIME_CONSTANT_S = 0.4


@dataclass(frozen=True, slots=True)
class Setpoint:
    """How the law's (T, tau) becomes a PX4 setpoint (``docs/law.md``, "Reaching PX4").

    PX4 takes no torque over MAVLink. tau reaches it as a body pitch-rate setpoint
    ``q_sp = q + rate_time_constant_s * tau`` (its rate loop then gives dq/dt ~ tau), or as
    an attitude setpoint ``theta_sp = theta + attitude_time_constant_s * (q_sp - 0)``.
    """

    mode: Literal["rates", "attitude"] = "rates"
    rate_time_constant_s: float = RATE_TIME_CONSTANT_S
    attitude_time_constant_s: float = ATTITUDE_TIME_CONSTANT_S
    rate_hz: float = 50.0


@dataclass(frozen=True, slots=True)
class Sim:
    """Time steps: the physics step is decoupled from the control period.

    A control period is split into whole physics steps of ``physics_dt_s``, which must
    divide ``control_dt_s`` (a config error otherwise). The
    embedded run takes one RK4 step per 50 Hz period by default: its figures agree to 1e-5
    with 1 ms steps (``docs/model.md``). ``fw-sim`` steps at 5 ms (its ``--dt``) so that its
    telemetry streams can run at PX4's rates.
    """

    physics_dt_s: float = 0.02
    control_dt_s: float = 0.02

    @property
    def substeps(self) -> int:
        """Physics steps per control period (the one sub-stepping rule; checked to divide)."""
        return max(1, round(self.control_dt_s / self.physics_dt_s))


@dataclass(frozen=True, slots=True)
class Config:
    """The whole configuration of a run."""

    airframe: Airframe = field(default_factory=Airframe)
    environment: Environment = field(default_factory=Environment)
    law: LawGains = field(default_factory=LawGains)
    estimate: Estimate = field(default_factory=Estimate)
    reference: Reference = field(default_factory=Reference)
    phases: Phases = field(default_factory=Phases)
    scenario: Scenario = field(default_factory=Scenario)
    setpoint: Setpoint = field(default_factory=Setpoint)
    sim: Sim = field(default_factory=Sim)
    truth: Truth = field(default_factory=Truth)
    sensors: Sensors = field(default_factory=Sensors)
    link: LinkFaults = field(default_factory=LinkFaults)
    verdict: VerdictCriteria = field(default_factory=VerdictCriteria)


def paper_config(scenario: ScenarioName = "mission") -> Config:
    """The paper's own setup: Tables I to IV, its Gaussian pitch profile and its landing
    speed set (touchdown at 1.1 V_stall)."""
    base = Config()
    return replace(
        base,
        reference=replace(base.reference, pitch_profile="gaussian", vtd_frac=1.1),
        scenario=replace(base.scenario, name=scenario),
    )
