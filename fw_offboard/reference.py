"""Reference generators for the unified law: u_d and theta_d with analytic derivatives.

Each is a small filter stepped with an explicit ``dt``; its outputs and their time
derivatives are the filter's own states and state derivatives, so du_d/dt, q_d and
dq_d/dt are exact for the reference the law is given (no finite differences).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from fw_offboard.config import Reference as ReferenceConfig
from fw_offboard.jit import kernel, py_max, py_min


@dataclass(frozen=True, slots=True)
class SpeedSample:
    """u_d, its derivative and second derivative."""

    u_d_mps: float
    u_d_dot_mps2: float
    u_d_ddot_mps3: float


class SpeedReference:
    """First-order approach to a target speed with acceleration limits.

    du_d/dt = clamp((V_target - u_d) / tau, -decel_max, accel_max): smooth enough to be
    feasible for T_max, and du_d/dt is known analytically.
    """

    def __init__(self, u0_mps: float, tau_s: float) -> None:
        self.u_d_mps = u0_mps
        self.tau_s = tau_s

    def sample(self, target_mps: float, accel_max: float, decel_max: float) -> SpeedSample:
        """The reference now, for a target and limits (does not advance time)."""
        return SpeedSample(
            *speed_sample(self.u_d_mps, self.tau_s, target_mps, accel_max, decel_max)
        )

    def advance(self, sample: SpeedSample, dt_s: float) -> None:
        """Move u_d along the sampled derivative for ``dt_s`` (exact over a held step)."""
        self.u_d_mps = sample.u_d_mps + sample.u_d_dot_mps2 * dt_s


@kernel
def speed_sample(u_d, tau_s, target, accel_max, decel_max):
    """:meth:`SpeedReference.sample` over scalars: (u_d, du_d/dt, d2u_d/dt2) (a kernel)."""
    raw = (target - u_d) / tau_s
    if raw > accel_max:
        return u_d, accel_max, 0.0
    if raw < -decel_max:
        return u_d, -decel_max, 0.0
    return u_d, raw, -raw / tau_s


@dataclass(frozen=True, slots=True)
class PitchSample:
    """theta_d, q_d = dtheta_d/dt and dq_d/dt."""

    pitch_d_rad: float
    q_d_radps: float
    q_d_dot_radps2: float


class PitchReference:
    """Second-order filter from a pitch command to theta_d (states theta_d, q_d).

    dq_d/dt = omega^2 (theta_c - theta_d) - 2 zeta omega q_d.
    """

    def __init__(self, pitch0_rad: float, q0_radps: float, omega_radps: float, zeta: float):
        self.pitch_d_rad = pitch0_rad
        self.q_d_radps = q0_radps
        self.omega = omega_radps
        self.zeta = zeta

    def sample(self, pitch_cmd_rad: float) -> PitchSample:
        """The reference now for a command (does not advance time)."""
        return PitchSample(
            *pitch_sample(self.pitch_d_rad, self.q_d_radps, self.omega, self.zeta, pitch_cmd_rad)
        )

    def advance(self, sample: PitchSample, dt_s: float) -> None:
        """Integrate over ``dt_s`` with the sampled (held) dq_d/dt: exact for a held input."""
        self.pitch_d_rad, self.q_d_radps = pitch_advance(
            sample.pitch_d_rad, sample.q_d_radps, sample.q_d_dot_radps2, dt_s
        )

    def reset(self, pitch_rad: float, q_radps: float) -> None:
        """Restart the filter at a given pitch and rate."""
        self.pitch_d_rad, self.q_d_radps = pitch_rad, q_radps


@kernel
def pitch_sample(pitch_d, q_d, omega, zeta, pitch_cmd):
    """:meth:`PitchReference.sample` over scalars: (theta_d, q_d, dq_d/dt) (a kernel)."""
    w = omega
    return pitch_d, q_d, w * w * (pitch_cmd - pitch_d) - 2.0 * zeta * w * q_d


@kernel
def pitch_advance(pitch_d, q_d, q_d_dot, dt_s):
    """:meth:`PitchReference.advance` over scalars: (theta_d, q_d) after ``dt_s`` (a kernel)."""
    return pitch_d + q_d * dt_s + 0.5 * q_d_dot * (dt_s * dt_s), q_d + q_d_dot * dt_s


def gaussian_pitch(speed: SpeedSample, theta_lim_rad: float, c: float, d: float) -> PitchSample:
    """The paper's theta_d = theta_lim exp(-0.5 (V_d - c)^2 / d^2), with V_d = u_d.

    q_d and dq_d/dt follow from the chain rule on the speed reference's derivatives.
    With the printed (c, d) and V_d in m/s this stays within a few percent of theta_lim
    over the whole run (GUIDE section 5, item 5); it is offered for comparison only.
    """
    return PitchSample(
        *gaussian_of(speed.u_d_mps, speed.u_d_dot_mps2, speed.u_d_ddot_mps3, theta_lim_rad, c, d)
    )


@kernel
def gaussian_of(v, vd, vdd, theta_lim_rad, c, d):
    """:func:`gaussian_pitch` over scalars (a kernel)."""
    dv = v - c
    theta = theta_lim_rad * math.exp(-0.5 * (dv * dv) / (d * d))
    g = -(v - c) / (d * d)
    q = theta * g * vd
    qdot = q * g * vd + theta * (-1.0 / (d * d)) * vd * vd + theta * g * vdd
    return theta, q, qdot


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


def accel_limited(pitch: PitchSample, accel_max_radps2: float) -> PitchSample:
    """``pitch`` with its acceleration dq_d/dt limited to +-``accel_max_radps2`` (0: not).

    A step of a pitch command asks omega^2 x the step at once, and the law passes it on as
    tau; a link that loses the setpoints after it keeps that tau on the plant. In the
    rotation a step asked 2.6 rad/s^2 (0.4 s of it is 1 rad/s of pitch rate: a stall). The
    lift dump can use it too (``reference.derotate_pitch_accel_max_radps2``), but by default
    does not: there the runway's rate-setpoint cap does the link's part without slowing it.
    """
    if accel_max_radps2 <= 0.0:
        return pitch
    return replace(pitch, q_d_dot_radps2=accel_limit(pitch.q_d_dot_radps2, accel_max_radps2))


@kernel
def accel_limit(q_d_dot, accel_max):
    """dq_d/dt within +-``accel_max`` (0: not limited) (a kernel of :func:`accel_limited`)."""
    if accel_max <= 0.0:
        return q_d_dot
    return py_min(py_max(q_d_dot, -accel_max), accel_max)
