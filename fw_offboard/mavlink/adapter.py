"""A thin typed adapter over pymavlink (MAVLink 2, common dialect).

Everything else in the project speaks in :class:`Message` values and :class:`MavCodec`
calls; pymavlink's objects and style stay in this file. The codec is transport-free: it
turns bytes into messages (robustly: malformed input is counted, never raised) and
messages into bytes, with optional MAVLink 2 signing. :func:`open_transport` opens the
connection strings pymavlink and MAVSDK users write.
"""

from __future__ import annotations

import contextlib
import enum
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as _mav

#: MAVLink enums the project uses, re-exported by value so pymavlink stays in here.
MAV_TYPE_FIXED_WING = _mav.MAV_TYPE_FIXED_WING
MAV_TYPE_GCS = _mav.MAV_TYPE_GCS
MAV_AUTOPILOT_PX4 = _mav.MAV_AUTOPILOT_PX4
MAV_AUTOPILOT_INVALID = _mav.MAV_AUTOPILOT_INVALID


class MavCmd(enum.IntEnum):
    """MAV_CMD values the project sends or answers (from pymavlink's generated enums)."""

    DO_SET_MODE = _mav.MAV_CMD_DO_SET_MODE
    COMPONENT_ARM_DISARM = _mav.MAV_CMD_COMPONENT_ARM_DISARM
    GET_MESSAGE_INTERVAL = _mav.MAV_CMD_GET_MESSAGE_INTERVAL
    SET_MESSAGE_INTERVAL = _mav.MAV_CMD_SET_MESSAGE_INTERVAL
    REQUEST_MESSAGE = _mav.MAV_CMD_REQUEST_MESSAGE
    REQUEST_PROTOCOL_VERSION = _mav.MAV_CMD_REQUEST_PROTOCOL_VERSION
    REQUEST_AUTOPILOT_CAPABILITIES = _mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES


class MavResult(enum.IntEnum):
    """MAV_RESULT: the result of a COMMAND_ACK."""

    ACCEPTED = _mav.MAV_RESULT_ACCEPTED
    TEMPORARILY_REJECTED = _mav.MAV_RESULT_TEMPORARILY_REJECTED
    DENIED = _mav.MAV_RESULT_DENIED
    UNSUPPORTED = _mav.MAV_RESULT_UNSUPPORTED
    FAILED = _mav.MAV_RESULT_FAILED
    IN_PROGRESS = _mav.MAV_RESULT_IN_PROGRESS
    # common.xml's 6; this pymavlink's generated common lacks it
    CANCELLED = getattr(_mav, "MAV_RESULT_CANCELLED", 6)


class MavModeFlag(enum.IntFlag):
    """MAV_MODE_FLAG bits of HEARTBEAT.base_mode (and DO_SET_MODE param1)."""

    CUSTOM_MODE_ENABLED = _mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    AUTO_ENABLED = _mav.MAV_MODE_FLAG_AUTO_ENABLED
    GUIDED_ENABLED = _mav.MAV_MODE_FLAG_GUIDED_ENABLED
    STABILIZE_ENABLED = _mav.MAV_MODE_FLAG_STABILIZE_ENABLED
    SAFETY_ARMED = _mav.MAV_MODE_FLAG_SAFETY_ARMED


class MavLandedState(enum.IntEnum):
    """MAV_LANDED_STATE of EXTENDED_SYS_STATE.landed_state."""

    UNDEFINED = _mav.MAV_LANDED_STATE_UNDEFINED
    ON_GROUND = _mav.MAV_LANDED_STATE_ON_GROUND
    IN_AIR = _mav.MAV_LANDED_STATE_IN_AIR


class MavState(enum.IntEnum):
    """MAV_STATE of HEARTBEAT.system_status (the values the project sends)."""

    STANDBY = _mav.MAV_STATE_STANDBY
    ACTIVE = _mav.MAV_STATE_ACTIVE
    CRITICAL = _mav.MAV_STATE_CRITICAL
    FLIGHT_TERMINATION = _mav.MAV_STATE_FLIGHT_TERMINATION


class MavSeverity(enum.IntEnum):
    """MAV_SEVERITY: STATUSTEXT severity."""

    CRITICAL = _mav.MAV_SEVERITY_CRITICAL
    WARNING = _mav.MAV_SEVERITY_WARNING
    NOTICE = _mav.MAV_SEVERITY_NOTICE
    INFO = _mav.MAV_SEVERITY_INFO


class MavParamType(enum.IntEnum):
    """MAV_PARAM_TYPE: a PARAM_VALUE's param_type."""

    INT32 = _mav.MAV_PARAM_TYPE_INT32
    REAL32 = _mav.MAV_PARAM_TYPE_REAL32


class MavProtocolCapability(enum.IntFlag):
    """MAV_PROTOCOL_CAPABILITY: AUTOPILOT_VERSION capability bits."""

    MISSION_FLOAT = _mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    PARAM_FLOAT = _mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    MISSION_INT = _mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    COMMAND_INT = _mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    PARAM_ENCODE_BYTEWISE = _mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    SET_ATTITUDE_TARGET = _mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    SET_POSITION_TARGET_LOCAL_NED = _mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    MAVLINK2 = _mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2


class AttitudeTargetTypemask(enum.IntFlag):
    """ATTITUDE_TARGET_TYPEMASK: the bits of SET_ATTITUDE_TARGET.type_mask."""

    BODY_ROLL_RATE_IGNORE = _mav.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
    BODY_PITCH_RATE_IGNORE = _mav.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
    BODY_YAW_RATE_IGNORE = _mav.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
    # common.xml's 32 (use thrust_body); this pymavlink's generated common lacks it
    THRUST_BODY_SET = getattr(_mav, "ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET", 32)
    THROTTLE_IGNORE = _mav.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
    ATTITUDE_IGNORE = _mav.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE


#: MAVLink 2 HEARTBEAT.mavlink_version.
MAVLINK_VERSION = 3


class SigningKeyError(ValueError):
    """A signing-key file that is not 64 hex characters (32 bytes)."""


def load_signing_key(path: Path) -> bytes:
    """Read a MAVLink 2 signing secret: a file holding 64 hex characters."""
    try:
        text = Path(path).read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise SigningKeyError(f"{path}: cannot read signing key ({exc})") from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != 32:
        raise SigningKeyError(f"{path}: signing key must be 64 hex characters (32 bytes)")
    return key


@dataclass(frozen=True, slots=True)
class Message:
    """One decoded MAVLink message, as plain values.

    ``fields`` maps field names to values (arrays as lists, char arrays as str); ``raw`` is
    the frame as received or sent (for .tlog files); ``signed`` says whether it carried a
    valid signature.
    """

    name: str
    msg_id: int
    src_system: int
    src_component: int
    fields: dict[str, Any]
    raw: bytes
    signed: bool = False

    def __getitem__(self, key: str) -> Any:
        return self.fields[key]

    def get(self, key: str, default: Any = None) -> Any:
        """A field's value, or ``default`` if the message has no such field."""
        return self.fields.get(key, default)


@dataclass(slots=True)
class CodecStats:
    """Counts of what the decoder dropped."""

    bad_frames: int = 0
    rejected_unsigned: int = 0
    bad_signature: int = 0  # unsigned or wrongly signed frames refused by a signing codec
    decoded: int = 0
    by_reason: dict[str, int] = field(default_factory=dict)


def _to_message(m: Any, signed: bool) -> Message:
    values = {}
    for name in m.get_fieldnames():
        v = getattr(m, name)
        if isinstance(v, bytes):
            v = v.decode("ascii", "replace").rstrip("\x00")
        values[name] = v
    return Message(
        name=m.get_type(),
        msg_id=m.get_msgId(),
        src_system=m.get_srcSystem(),
        src_component=m.get_srcComponent(),
        fields=values,
        raw=bytes(m.get_msgbuf()),
        signed=signed,
    )


class MavCodec:
    """MAVLink 2 encoder and robust decoder for one system/component id.

    Parameters
    ----------
    source_system, source_component
        The ids this side sends as.
    signing_key
        A 32-byte secret: outgoing frames are signed, and incoming unsigned or wrongly
        signed frames are dropped and counted (unless ``accept_unsigned``).
    resync
        After a frame that fails its check, rescan from the byte after its false start, so
        real frames behind garbage are not lost (default). With False the failed frame's
        bytes are dropped, as pymavlink and the MAVLink C library do: a lockstep peer that
        already stepped for a lost frame must not get it late.
    """

    def __init__(
        self,
        source_system: int,
        source_component: int,
        signing_key: bytes | None = None,
        *,
        accept_unsigned: bool = False,
        link_id: int = 0,
        resync: bool = True,
    ) -> None:
        self._mav = _mav.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
        self._mav.robust_parsing = True
        self._initial_expected_length = self._mav.expected_length
        self.resync = resync
        self.stats = CodecStats()
        self.signing = signing_key is not None
        if signing_key is not None:
            s = self._mav.signing
            s.secret_key = signing_key
            s.sign_outgoing = True
            s.link_id = link_id
            s.timestamp = int((max(time.time(), 1420070400) - 1420070400) * 100_000)
            s.allow_unsigned_callback = (lambda _mav, _id: True) if accept_unsigned else None
            self._mav.check_signature = _timestamp_safe_check(self._mav)

    @property
    def source_system(self) -> int:
        return self._mav.srcSystem

    def encode(self, name: str, **values: Any) -> bytes:
        """Build one frame of message ``name`` (e.g. ``"HEARTBEAT"``) from field values."""
        cls = _mav.mavlink_map[_MSG_IDS[name]]
        msg = cls(**values)
        return bytes(msg.pack(self._mav))

    def reset_parser(self) -> None:
        """Forget any partial frame held from earlier input.

        For datagram transports (UDP), where a frame never spans datagrams: call it before
        each datagram so that a truncated frame cannot swallow the start of the next one.
        """
        self._mav.buf = bytearray()
        self._mav.buf_index = 0
        self._mav.expected_length = _mav.HEADER_LEN_V1 + 2

    def _parse(self, data: bytes) -> list[Any]:
        """pymavlink's ``parse_buffer``, with a resync that loses no real frame.

        On a frame that fails its check, pymavlink drops every byte the (false) header
        claimed, and with them the real frames garbage had run into. Here the parser is
        rewound to the byte after the false start and scans on from there, as the MAVLink C
        library does. A badly signed frame is whole and is not rescanned.
        """
        mav = self._mav
        out: list[Any] = []
        chunk = data
        while True:
            start = mav.buf_index
            try:
                m = mav.parse_char(chunk)
            except Exception as exc:  # pymavlink trips over some garbage: skip one byte
                self.stats.bad_frames += 1
                reason = type(exc).__name__
                self.stats.by_reason[reason] = self.stats.by_reason.get(reason, 0) + 1
                mav.buf_index = start + 1
                mav.expected_length = self._initial_expected_length
                chunk = b""
                continue
            chunk = b""
            if m is None:
                return out
            kind = m.get_type()
            if kind.startswith("UNKNOWN_") and self.resync:
                # an id this dialect lacks: its CRC cannot be checked, so it may be a false
                # start that swallowed real frames; count it, and scan on from the next byte
                self.stats.bad_frames += 1
                self.stats.by_reason["unknown id"] = self.stats.by_reason.get("unknown id", 0) + 1
                mav.buf_index -= len(m.get_msgbuf()) - 1
                continue
            out.append(m)
            if kind == "BAD_DATA":
                bad = getattr(m, "data", b"") or b""
                reason = str(getattr(m, "reason", "")).lower()
                whole = any(w in reason for w in ("prefix", "signature", "unsigned"))
                if self.resync and len(bad) > 1 and not whole:
                    mav.buf_index -= len(bad) - 1

    def decode(self, data: bytes) -> list[Message]:
        """All complete messages in ``data`` (which may split or join frames).

        Malformed frames, CRC errors, unknown ids and signature failures are counted in
        :attr:`stats` and skipped; this never raises on bad input.
        """
        out: list[Message] = []
        sig = self._mav.signing
        before = (sig.reject_count, sig.badsig_count)
        try:
            msgs = self._parse(data)
        except Exception as exc:  # pymavlink raises assorted errors on garbage
            self.stats.bad_frames += 1
            reason = type(exc).__name__
            self.stats.by_reason[reason] = self.stats.by_reason.get(reason, 0) + 1
            self._mav.buf = bytearray()
            self._mav.buf_index = 0
            msgs = []
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                reason = str(getattr(m, "reason", "")).lower()
                if "unsigned" in reason or "signature" in reason:
                    self.stats.bad_signature += 1
                else:
                    self.stats.bad_frames += 1
                self.stats.by_reason[reason[:40]] = self.stats.by_reason.get(reason[:40], 0) + 1
                continue
            signed = bool(getattr(m, "_signed", False))
            try:
                out.append(_to_message(m, signed))
            except Exception:  # a frame pymavlink decoded but cannot describe
                self.stats.bad_frames += 1
                continue
            self.stats.decoded += 1
        self.stats.rejected_unsigned += sig.reject_count - before[0]
        return out


def _timestamp_safe_check(mav: Any) -> Any:
    """pymavlink's signature check, without its lock-out: a failed check keeps the stream time.

    pymavlink records a stream's timestamp *before* it checks the signature, so one wrongly
    signed frame with a future timestamp makes every later valid frame of that
    (link, system, component) stream "old". The MAVLink C library updates the timestamp only
    after the signature matched; this restores it when the check fails.
    """
    check = mav.check_signature
    stamps = mav.signing.stream_timestamps

    def checked(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        key = (msgbuf[-13], src_system, src_component) if len(msgbuf) >= 13 else None
        before = stamps.get(key)
        ok = check(msgbuf, src_system, src_component)
        if not ok and key is not None:
            if before is None:
                stamps.pop(key, None)
            else:
                stamps[key] = before
        return ok

    return checked


_MSG_IDS: dict[str, int] = {cls.msgname: mid for mid, cls in _mav.mavlink_map.items()}


def message_id(name: str) -> int:
    """The numeric id of a MAVLink message name."""
    return _MSG_IDS[name]


def enum_value(name: str) -> int:
    """The value of a MAVLink enum entry such as ``"MAV_CMD_DO_SET_MODE"``."""
    return int(getattr(_mav, name))


class Transport:
    """A byte pipe from a connection string (udpin, udpout, tcp, tcpin, serial).

    Built on ``mavutil.mavlink_connection`` for the parsing of the string and the
    sockets, but only its raw ``recv``/``write`` are used: decoding is :class:`MavCodec`'s.
    """

    def __init__(self, url: str, baud: int = 921600) -> None:
        device = url
        if url.startswith("serial:"):
            parts = url.split(":")
            device = parts[1]
            if len(parts) > 2:
                baud = int(parts[2])
        from pymavlink import mavutil  # ~0.1 s to import: only where a connection is opened

        try:
            self._conn = mavutil.mavlink_connection(
                device, baud=baud, source_system=255, autoreconnect=True
            )
        except (OSError, ValueError) as exc:
            raise ConnectionError(f"{url}: cannot open ({exc})") from None
        self.url = url
        #: UDP carries whole frames per datagram; streams (TCP, serial) may split them.
        self.datagram = url.split(":", 1)[0] in ("udp", "udpin", "udpout", "udpbcast")

    def read(self) -> bytes:
        """Bytes available now (possibly empty); never blocks for long."""
        try:
            data = self._conn.recv(65535)
        except (OSError, ConnectionError):
            return b""
        return bytes(data or b"")

    def read_messages(self, codec: MavCodec) -> list[Message]:
        """Read what is available now and decode it with ``codec``.

        On a datagram transport the parser restarts for every datagram, so a truncated or
        corrupt datagram cannot swallow the frame in the next one.
        """
        data = self.read()
        if not data:
            return []
        if self.datagram:
            codec.reset_parser()
        return codec.decode(data)

    def write(self, data: bytes) -> None:
        """Send bytes (dropped silently when a UDP peer is not known yet)."""
        with contextlib.suppress(OSError):  # ConnectionError is an OSError
            self._conn.write(data)

    def fileno(self) -> int | None:
        """The underlying descriptor, for select()."""
        port = getattr(self._conn, "port", None)
        fd = getattr(port, "fileno", None)
        return fd() if callable(fd) else None

    def close(self) -> None:
        """Close the connection."""
        self._conn.close()
