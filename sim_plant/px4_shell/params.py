"""The shell's parameter server: PX4's parameter protocol over :data:`PARAMS`.

PARAM_REQUEST_LIST, PARAM_REQUEST_READ (by id or index) and PARAM_SET, each answered by
PARAM_VALUE; INT32 values use PX4's bytewise encoding. A rejected set (out of range,
non-finite, read-only) answers with the unchanged value.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from fw_offboard.config import ATTITUDE_TIME_CONSTANT_S, RATE_TIME_CONSTANT_S
from fw_offboard.mavlink.adapter import MavParamType, Message
from sim_plant.attitude_loop import AttitudeLoopGains
from sim_plant.px4_shell.fields import addressed_to, px4_round
from sim_plant.px4_shell.outputs import Outgoing
from sim_plant.telemetry import LandDetectorParams


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """A parameter: default, MAVLink type ("f" REAL32 or "i" INT32), range, writability."""

    default: float
    kind: str = "f"
    min_value: float = -math.inf
    max_value: float = math.inf
    read_only: bool = False
    doc: str = ""


#: The shell's parameters: PX4's that shape offboard behaviour, its own loop gains
#: (FW_* names where PX4 has one, SIM_* otherwise), and the plant's own (read-only).
PARAMS: dict[str, ParamSpec] = {
    "COM_OF_LOSS_T": ParamSpec(1.0, "f", 0.0, 60.0, doc="offboard proof-of-life timeout, s"),
    "COM_OBL_RC_ACT": ParamSpec(0, "i", 0, 7, doc="offboard-loss failsafe action"),
    "COM_DL_LOSS_T": ParamSpec(10, "i", 5, 300, doc="datalink loss time, s (stored only)"),
    "NAV_DLL_ACT": ParamSpec(0, "i", 0, 6, doc="datalink-loss action (stored only)"),
    "MAV_TYPE": ParamSpec(1, "i", 0, 100, doc="HEARTBEAT type (1 fixed wing)"),
    "MAV_SYS_ID": ParamSpec(1, "i", 1, 250, read_only=True, doc="system id (fixed)"),
    "MAV_COMP_ID": ParamSpec(1, "i", 1, 250, read_only=True, doc="component id (fixed)"),
    "MAV_FWDEXTSP": ParamSpec(1, "i", 0, 1, doc="accept external setpoints"),
    "FW_P_TC": ParamSpec(ATTITUDE_TIME_CONSTANT_S, "f", 0.2, 1.0, doc="attitude time constant, s"),
    "FW_P_RMAX_POS": ParamSpec(60.0, "f", 0.0, 180.0, doc="max nose-up rate, deg/s"),
    "FW_P_RMAX_NEG": ParamSpec(60.0, "f", 0.0, 180.0, doc="max nose-down rate, deg/s"),
    "SIM_PR_TC": ParamSpec(
        RATE_TIME_CONSTANT_S, "f", 0.01, 1.0, doc="pitch-rate loop time constant, s"
    ),
    "SIM_TAU_MAX": ParamSpec(20.0, "f", 0.1, 200.0, doc="pitch acceleration limit, rad/s^2"),
    "FW_AIRSPD_TRIM": ParamSpec(0.0, "f", 0.0, 40.0, doc="hold airspeed, m/s (0: 1.3 V_stall)"),
    "SIM_HOLD_KH": ParamSpec(0.15, "f", 0.0, 2.0, doc="hold: flight-path rad per m of alt error"),
    "SIM_LND_GAMMA": ParamSpec(-0.06, "f", -0.3, 0.0, doc="AUTO_LAND glide angle, rad"),
    "LNDFW_AIRSPD_MAX": ParamSpec(6.0, "f", 2.0, 30.0),
    "LNDFW_VEL_XY_MAX": ParamSpec(5.0, "f", 0.5, 10.0),
    "LNDFW_VEL_Z_MAX": ParamSpec(1.0, "f", 0.1, 20.0),
    "LNDFW_TRIG_TIME": ParamSpec(2.0, "f", 0.1, 10.0),
    "SIM_LND_ALT_MAX": ParamSpec(0.5, "f", -1.0, 100.0, doc="landed needs alt below, m (<0 off)"),
    "SIM_SPEED": ParamSpec(1.0, "f", 0.0, 1000.0, read_only=True, doc="speed factor"),
    "SIM_PHYS_DT": ParamSpec(0.005, "f", read_only=True, doc="physics step, s"),
    "SIM_MASS": ParamSpec(3.0, "f", read_only=True, doc="airframe mass, kg"),
    "SIM_T_MAX": ParamSpec(15.0, "f", read_only=True, doc="max thrust, N"),
    "SIM_WING_AREA": ParamSpec(2.0, "f", read_only=True, doc="wing area, m^2"),
    "SIM_CL_MAX": ParamSpec(1.25, "f", read_only=True, doc="max lift coefficient"),
    "SIM_MU_ROLL": ParamSpec(0.02, "f", read_only=True, doc="rolling friction"),
    "SIM_V_STALL": ParamSpec(4.39, "f", read_only=True, doc="stall speed, m/s"),
}


def _f2i_bits(value: float) -> int:
    """PX4's bytewise INT32 decoding of a PARAM_SET float."""
    try:
        return int(struct.unpack("<i", struct.pack("<f", value))[0])
    except (OverflowError, struct.error):
        return 0


def _i2f_bits(value: int) -> float:
    """PX4's bytewise INT32 encoding into PARAM_VALUE's float."""
    return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])


def loop_gains(p: Mapping[str, float]) -> AttitudeLoopGains:
    """The pitch loops' gains from the parameters (FW_P_TC, SIM_PR_TC, FW_P_RMAX_*, SIM_TAU_MAX)."""
    return AttitudeLoopGains(
        attitude_time_constant_s=p["FW_P_TC"],
        rate_time_constant_s=p["SIM_PR_TC"],
        pitch_rate_max_pos_radps=math.radians(p["FW_P_RMAX_POS"]),
        pitch_rate_max_neg_radps=math.radians(p["FW_P_RMAX_NEG"]),
        tau_max_radps2=p["SIM_TAU_MAX"],
    )


def land_detector_params(p: Mapping[str, float]) -> LandDetectorParams:
    """The land detector's thresholds from the parameters (LNDFW_*, SIM_LND_ALT_MAX)."""
    return LandDetectorParams(
        p["LNDFW_AIRSPD_MAX"],
        p["LNDFW_VEL_XY_MAX"],
        p["LNDFW_VEL_Z_MAX"],
        p["LNDFW_TRIG_TIME"],
        p["SIM_LND_ALT_MAX"],
    )


class ParamServer:
    """The parameter values and PX4's parameter protocol over them.

    Parameters
    ----------
    fixed : mapping of str to float
        Values the shell sets from its own configuration (ids, the plant's read-only
        figures), over the :data:`PARAMS` defaults.
    overrides : mapping of str to float, optional
        The user's initial values, applied last and unchecked (read-only ones included).
    on_change : callable, optional
        Called after every accepted :meth:`set`, so the owner can refresh what it derives.

    Raises
    ------
    KeyError
        An override names no parameter of :data:`PARAMS`.
    """

    def __init__(
        self,
        fixed: Mapping[str, float],
        overrides: Mapping[str, float] | None = None,
        on_change: Callable[[], None] | None = None,
    ) -> None:
        #: Current values by name (the shell's ``params``).
        self.values: dict[str, float] = {n: s.default for n, s in PARAMS.items()}
        self.values.update(fixed)
        for name, value in (overrides or {}).items():
            if name not in PARAMS:
                raise KeyError(f"unknown parameter {name}")
            self.values[name] = value
        #: Names in PARAM_VALUE index order.
        self.names = sorted(PARAMS)
        self._on_change = on_change

    def set(self, name: str, value: float) -> bool:
        """Set a parameter (as PARAM_SET would); False if refused.

        Parameters
        ----------
        name : str
            Parameter id.
        value : float
            New value; INT32 parameters keep its integer part.

        Returns
        -------
        bool
            Whether the value was taken (known, writable, finite and in range).
        """
        spec = PARAMS.get(name)
        if spec is None or spec.read_only or not math.isfinite(value):
            return False
        if spec.kind == "i":
            value = int(value)
        if not spec.min_value <= value <= spec.max_value:
            return False
        self.values[name] = value
        if self._on_change is not None:
            self._on_change()
        return True

    def value_message(self, name: str) -> Outgoing:
        """PARAM_VALUE of one parameter (INT32 bytewise-encoded)."""
        spec = PARAMS[name]
        value = self.values[name]
        if spec.kind == "i":
            wire, ptype = _i2f_bits(int(value)), MavParamType.INT32
        else:
            wire, ptype = float(value), MavParamType.REAL32
        return Outgoing(
            "PARAM_VALUE",
            {
                "param_id": name,
                "param_value": wire,
                "param_type": int(ptype),
                "param_count": len(self.names),
                "param_index": self.names.index(name),
            },
        )

    def on_request_list(self, msg: Message, system_id: int, component_id: int) -> list[Outgoing]:
        """PARAM_REQUEST_LIST: every PARAM_VALUE, in index order."""
        if not addressed_to(msg, system_id, component_id):
            return []
        return [self.value_message(n) for n in self.names]

    def on_request_read(self, msg: Message, system_id: int, component_id: int) -> list[Outgoing]:
        """PARAM_REQUEST_READ: one PARAM_VALUE by index, or by id when the index is -1."""
        if not addressed_to(msg, system_id, component_id):
            return []
        index = px4_round(msg.get("param_index"), -1)
        if index == -1:
            name = str(msg.get("param_id") or "")
            return [self.value_message(name)] if name in PARAMS else []
        if 0 <= index < len(self.names):
            return [self.value_message(self.names[index])]
        return []

    def on_set(self, msg: Message, system_id: int, component_id: int) -> list[Outgoing]:
        """PARAM_SET: set the value if allowed, and answer with the value now held."""
        if not addressed_to(msg, system_id, component_id):
            return []
        name = str(msg.get("param_id") or "")
        spec = PARAMS.get(name)
        if spec is None:
            return []
        raw = msg.get("param_value")
        if not isinstance(raw, float | int):
            return [self.value_message(name)]
        if px4_round(msg.get("param_type"), 0) == MavParamType.INT32:
            value: float = _f2i_bits(raw)
        else:
            value = float(raw)
        self.set(name, value)
        return [self.value_message(name)]
