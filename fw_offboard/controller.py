"""The controller the runner steps: phases -> references -> unified law -> command.

One object with an explicit ``dt`` per step (no clock inside), in the manner of
simple-pid: the phase machine picks the targets, the outer loop shapes theta_c, the
reference filters give (u_d, theta_d, q_d) with their derivatives, and the unified law
turns them into (T, tau). The command carries every setpoint form a link may need.

The step itself is the compiled kernel :func:`fw_offboard.controller_core.controller_step`
(the same code a batch of aircraft runs); this class is its typed edge: it keeps the
kernel's memory, builds the records, and puts the decisions into words.
"""

from __future__ import annotations

from dataclasses import dataclass

from fw_offboard.airframe import estimate_of, stall_speed_mps
from fw_offboard.config import Config
from fw_offboard.controller_core import controller_step_values
from fw_offboard.controller_phase import controller_done, controller_start
from fw_offboard.controller_tables import (
    PATH_SLOTS,
    WHY_TAKEOFF,
    Mem,
    StepOut,
    abort_words,
    decision_words,
    new_memory,
    state_tuple,
    tables,
)
from fw_offboard.guidance import GlidePath
from fw_offboard.records import LawRecord, Phase
from fw_offboard.reference import Speeds
from fw_offboard.state import Command, VehicleState


@dataclass(frozen=True, slots=True)
class ControlStep:
    """What one controller step produced."""

    command: Command
    law: LawRecord
    phase: Phase
    phase_changed: bool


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
        self.v_stall_mps = stall_speed_mps(self.airframe, self.env)
        self.speeds = Speeds.of(cfg.reference, self.v_stall_mps)
        t = tables(cfg, self.airframe, self.env)
        self._konst = t.konst
        self._tables = (t.law_airframe, t.gains, t.path, t.limits, t.check)
        self._mem = new_memory()
        controller_start(self._mem, state_tuple(initial), self._konst)
        self._thrust_max_n = self.airframe.thrust_max_n
        #: Why the flight was deliberately ended early (rejected take-off, approach
        #: abandoned): the runner ends the run "aborted: <reason>" once :attr:`done`.
        self.abort_reason: str | None = None
        #: Go-arounds flown, and the reasons.
        self.go_arounds: list[str] = []

    @property
    def phase(self) -> Phase:
        """The phase now."""
        return Phase(int(self._mem[Mem.PHASE]))

    @property
    def path(self) -> GlidePath | None:
        """The planned glide path of the current (or last) approach; None before any."""
        if self._mem[Mem.HAS_PATH] == 0.0:
            return None
        return GlidePath(*self._mem[Mem.PATH : Mem.PATH + PATH_SLOTS].tolist())

    @property
    def done(self) -> bool:
        """True when the scenario has ended (stopped, the take-off hold is over, or the
        approach was abandoned and the aircraft has held for the hold time)."""
        return bool(controller_done(self._mem, self._konst))

    def _put_in_words(self) -> None:
        if int(self._mem[Mem.WHY_KIND]) != WHY_TAKEOFF:
            self.go_arounds.append(decision_words(self.cfg, self._mem))
        self.abort_reason = abort_words(self.cfg, self._mem) or self.abort_reason

    def step(self, st: VehicleState) -> ControlStep:
        """One control step at measured state ``st``.

        Time comes from the state's timestamp (the autopilot's clock): the references are
        first advanced over the time since the previous step, with the samples the law was
        given then held, as the plant saw them held.
        """
        values = controller_step_values(self._mem, state_tuple(st), self._konst, *self._tables)
        out = StepOut(*values)
        if out.decided:
            self._put_in_words()
        command = Command(
            timestamp_us=st.timestamp_us,
            thrust_n=out.thrust,
            throttle=out.thrust / self._thrust_max_n,
            pitch_accel_radps2=out.tau,
            pitch_rate_sp_radps=out.q_sp,
            pitch_sp_rad=out.pitch_sp,
        )
        law = LawRecord(
            timestamp=st.timestamp_us,
            phase=out.phase,
            u_d_mps=out.u_d,
            u_d_dot_mps2=out.u_d_dot,
            pitch_d_rad=out.pitch_d,
            q_d_radps=out.q_d,
            q_d_dot_radps2=out.q_d_dot,
            e1=out.e1,
            e2=out.e2,
            e3=out.e3,
            thrust_cmd_n=out.thrust_cmd,
            pitch_accel_cmd_radps2=out.law_tau,
            thrust_saturated=int(out.saturated),
        )
        return ControlStep(command, law, Phase(out.phase), out.changed)


def warm_up() -> None:
    """Load the controller's compiled kernels (and the airframe's) now, with a throwaway
    step of a default controller: a real-time loop (``fly``) calls it before it opens the
    link, so its first control step does not stall on loading them (about 30 ms here)."""
    from fw_offboard.airframe import warm_up_kernels
    from fw_offboard.config import Config

    warm_up_kernels()
    st = VehicleState(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, True)
    UnifiedController(Config(), st).step(st)
