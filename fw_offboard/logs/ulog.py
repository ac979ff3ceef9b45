"""A ULog writer, from the PX4 "ULog File Format" specification.

A ULog file is a 16-byte header (magic ``ULog\\x01\\x12\\x35``, version 1, uint64 start time in
microseconds) followed by messages, each with a 3-byte header (uint16 payload size, uint8
type). The definitions section comes first: the flag bits ('B', always first), formats
('F'), info ('I') and initial parameters ('P'). The data section follows: subscriptions
('A'), data ('D') and logged strings ('L'). Everything is little-endian and unpadded.

Files are written through `PartFile`: ``<path>.part`` while the run lasts, renamed to
`path` by `ULogWriter.close`.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from fw_offboard.logs.atomic import PartFile, StreamedFile

HEADER_MAGIC = b"ULog\x01\x12\x35"
FILE_VERSION = 1

#: ULog base types and their `struct` codes.
ULOG_TYPES: Mapping[str, str] = {
    "int8_t": "b",
    "uint8_t": "B",
    "int16_t": "h",
    "uint16_t": "H",
    "int32_t": "i",
    "uint32_t": "I",
    "int64_t": "q",
    "uint64_t": "Q",
    "float": "f",
    "double": "d",
    "bool": "?",
    "char": "c",
}

#: Log levels of 'L' messages (syslog order), stored as the ASCII digits '0'..'7'.
LOG_LEVELS: Mapping[str, int] = {
    "EMERG": ord("0"),
    "EMERGENCY": ord("0"),
    "ALERT": ord("1"),
    "CRIT": ord("2"),
    "CRITICAL": ord("2"),
    "ERR": ord("3"),
    "ERROR": ord("3"),
    "WARNING": ord("4"),
    "WARN": ord("4"),
    "NOTICE": ord("5"),
    "INFO": ord("6"),
    "DEBUG": ord("7"),
}

_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_TYPE_RE = re.compile(r"([a-z0-9_]+)(?:\[([0-9]+)\])?\Z")
_MAX_PAYLOAD = 0xFFFF
_INT32_RANGE = (-(2**31), 2**31 - 1)

_MSG_HEADER = struct.Struct("<HB")
_LOGGING_HEAD = struct.Struct("<BQ")


class ULogFormatError(ValueError):
    """A topic, field, info key, parameter or value that ULog cannot represent."""


@dataclass(frozen=True, slots=True)
class ULogField:
    """One field of a ULog topic.

    Attributes
    ----------
    type_name : str
        ULog base type, one of `ULOG_TYPES`.
    array_size : int
        0 for a scalar, N >= 1 for a fixed array ``type[N]``.
    name : str
        Field name.
    """

    type_name: str
    array_size: int
    name: str

    @property
    def ulog_type(self) -> str:
        """The type as written in the format message, e.g. ``float[4]``."""
        return f"{self.type_name}[{self.array_size}]" if self.array_size else self.type_name


@dataclass(frozen=True, slots=True)
class ULogTopic:
    """A topic added to a `ULogWriter`.

    Attributes
    ----------
    msg_id : int
        The id to pass to `ULogWriter.write`.
    name : str
        Topic (format) name.
    multi_id : int
        Instance number of the topic.
    fields : tuple of ULogField
        Fields after the implicit leading ``uint64_t timestamp``.
    """

    msg_id: int
    name: str
    multi_id: int
    fields: tuple[ULogField, ...]


def package_version() -> str:
    """The installed version of fw-offboard (else ``fw_offboard.__version__``, else
    ``"unknown"``)."""
    try:
        return metadata.version("fw-offboard")
    except metadata.PackageNotFoundError:
        import fw_offboard

        return str(getattr(fw_offboard, "__version__", "unknown"))


def parse_field(topic: str, type_str: str, name: str) -> ULogField:
    """Validate one ``(type, name)`` pair of a topic definition.

    Raises
    ------
    ULogFormatError
        If the type is not a ULog type (optionally ``[N]``, N >= 1) or the name is invalid.
    """
    m = _TYPE_RE.match(type_str) if isinstance(type_str, str) else None
    if m is None or m.group(1) not in ULOG_TYPES:
        raise ULogFormatError(f"topic {topic!r}, field {name!r}: unknown ULog type {type_str!r}")
    size = int(m.group(2)) if m.group(2) is not None else 0
    if m.group(2) is not None and not 1 <= size <= _MAX_PAYLOAD:
        raise ULogFormatError(f"topic {topic!r}, field {name!r}: array size must be >= 1")
    if not isinstance(name, str) or not _NAME_RE.match(name) or name.startswith("_padding"):
        raise ULogFormatError(f"topic {topic!r}, field {name!r}: invalid field name")
    return ULogField(m.group(1), size, name)


def _message(msg_type: str, payload: bytes) -> bytes:
    if len(payload) > _MAX_PAYLOAD:
        raise ULogFormatError(f"ULog {msg_type!r} message too long ({len(payload)} bytes)")
    return _MSG_HEADER.pack(len(payload), ord(msg_type)) + payload


def _key_value(type_str: str, key: str, value: bytes) -> bytes:
    key_bytes = f"{type_str} {key}".encode()
    if len(key_bytes) > 255:
        raise ULogFormatError(f"ULog key {key!r} too long")
    return bytes((len(key_bytes),)) + key_bytes + value


def _info_message(key: str, value: str | int) -> bytes:
    if not isinstance(key, str) or not _NAME_RE.match(key):
        raise ULogFormatError(f"info {key!r}: invalid key")
    if isinstance(value, bool) or not isinstance(value, str | int):
        raise ULogFormatError(f"info {key!r}: value must be str or int, got {value!r}")
    if isinstance(value, str):
        raw = value.encode()
        return _message("I", _key_value(f"char[{len(raw)}]", key, raw))
    if not _INT32_RANGE[0] <= value <= _INT32_RANGE[1]:
        raise ULogFormatError(f"info {key!r}: int value {value} outside int32")
    return _message("I", _key_value("int32_t", key, struct.pack("<i", value)))


def _parameter_message(name: str, value: int | float) -> bytes:
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ULogFormatError(f"parameter {name!r}: invalid name")
    if isinstance(value, bool | int):
        if not _INT32_RANGE[0] <= value <= _INT32_RANGE[1]:
            raise ULogFormatError(f"parameter {name!r}: int value {value} outside int32")
        return _message("P", _key_value("int32_t", name, struct.pack("<i", int(value))))
    if isinstance(value, float):
        return _message("P", _key_value("float", name, struct.pack("<f", value)))
    raise ULogFormatError(f"parameter {name!r}: value must be int or float, got {value!r}")


class _Packer:
    """Precompiled encoder of one topic's 'D' messages, 3-byte header included.

    The encoder is one generated function per topic that hands every value, array elements
    included, to a single `struct.Struct.pack` call: no per-call loops or dicts.
    """

    __slots__ = ("name", "fields", "pack_values")

    def __init__(self, topic: ULogTopic) -> None:
        codes, args, checks = [], [], [f"len(v) != {len(topic.fields)}"]
        for i, f in enumerate(topic.fields):
            n = f.array_size
            if f.type_name == "char":  # char[N] is one str/bytes value
                codes.append(f"{n}s" if n else "c")
                args.append(f"_enc(v[{i}])")
            elif n:
                codes.append(f"{n}{ULOG_TYPES[f.type_name]}")
                checks.append(f"len(v[{i}]) != {n}")
                args += [f"v[{i}][{j}]" for j in range(n)]
            else:
                codes.append(ULOG_TYPES[f.type_name])
                args.append(f"v[{i}]")
        packer = struct.Struct("<HBHQ" + "".join(codes))
        if packer.size - 3 > _MAX_PAYLOAD:
            raise ULogFormatError(f"topic {topic.name!r}: message larger than 65535 bytes")
        self.name = topic.name
        self.fields = topic.fields
        head = f"{packer.size - 3}, {ord('D')}, {topic.msg_id}"
        src = (
            "def pack_values(ts, v):\n"
            f"    if {' or '.join(checks)}:\n"
            "        raise _MismatchError\n"
            f"    return _pack({head}, ts, {', '.join(args)})\n"
        )
        scope: dict[str, Any] = {
            "_pack": packer.pack,
            "_enc": _encode_char,
            "_MismatchError": _MismatchError,
        }
        exec(src, scope)  # source built from validated names and ints only
        self.pack_values: Callable[[int, Sequence[object]], bytes] = scope["pack_values"]

    def pack(self, timestamp_us: int, values: Sequence[object]) -> bytes:
        try:
            return self.pack_values(timestamp_us, values)
        except (struct.error, TypeError, IndexError, _MismatchError) as exc:
            raise ULogFormatError(f"topic {self.name!r}: {self._explain(values, exc)}") from None

    def _explain(self, values: Sequence[object], exc: Exception) -> str:
        if not isinstance(exc, _MismatchError):
            return f"cannot pack values: {exc}"
        if len(values) != len(self.fields):
            return f"expected {len(self.fields)} values, got {len(values)}"
        for f, v in zip(self.fields, values, strict=True):
            if f.array_size and f.type_name != "char" and len(v) != f.array_size:  # type: ignore[arg-type]
                return f"field {f.name!r}: array of {f.array_size} expected, got {len(v)}"  # type: ignore[arg-type]
        return "values do not match the fields"


class _MismatchError(Exception):
    """Raised inside a generated encoder when a value count or array length is wrong."""


def _encode_char(value: object) -> object:
    return value.encode() if isinstance(value, str) else value


class ULogWriter(StreamedFile):
    """Stream a ULog file: definitions first, then data.

    Parameters
    ----------
    path : Path
        Final file name (written as ``<path>.part`` until `close`).
    start_timestamp_us : int
        Header timestamp: the time the log starts, in microseconds.
    info : Mapping[str, str | int], optional
        Info messages; str values are written as ``char[N]``, int values as ``int32_t``.
        ``sys_name`` (default ``"fw-offboard"``), ``ver_sw`` (default the package version)
        and ``time_ref_utc`` (default 0) are written unless given as None (which leaves a
        key out).
    parameters : Mapping[str, int | float], optional
        Initial parameters: ints as ``int32_t``, floats as ``float``.
    fsync : bool
        Whether `flush` also fsyncs.

    Raises
    ------
    LogWriteError
        If the file cannot be created.
    ULogFormatError
        If an info key or parameter cannot be represented.

    Notes
    -----
    Topics are declared with `add_topic` before any data. Each format ('F') message is
    written when its topic is added; the subscriptions ('A') of all topics are written at
    `begin_data`, which the first `write` or `log_string` calls implicitly. After that,
    `add_topic` raises, because a reader stops reading formats at the first data message.
    Timestamps should be non-decreasing per topic; this is not checked.
    """

    def __init__(
        self,
        path: Path,
        *,
        start_timestamp_us: int = 0,
        info: Mapping[str, str | int | None] | None = None,
        parameters: Mapping[str, int | float] | None = None,
        fsync: bool = True,
    ) -> None:
        if not isinstance(start_timestamp_us, int) or start_timestamp_us < 0:
            raise ULogFormatError(f"start timestamp must be an int >= 0: {start_timestamp_us!r}")
        all_info: dict[str, str | int | None] = {
            "sys_name": "fw-offboard",
            "ver_sw": package_version(),
            "time_ref_utc": 0,
        }
        all_info.update(info or {})
        kept = {k: v for k, v in all_info.items() if v is not None}  # None: leave it out
        chunks = [
            HEADER_MAGIC + bytes((FILE_VERSION,)) + struct.pack("<Q", start_timestamp_us),
            _message("B", bytes(16) + struct.pack("<3Q", 0, 0, 0)),
        ]
        chunks += [_info_message(k, v) for k, v in kept.items()]
        chunks += [_parameter_message(k, v) for k, v in (parameters or {}).items()]
        self._topics: list[ULogTopic] = []
        self._packers: list[_Packer] = []
        self._formats: dict[str, tuple[ULogField, ...]] = {}
        self._data_started = False
        self._out = PartFile(path, fsync=fsync)
        self.path = self._out.path
        self.part_path = self._out.part_path
        self._out.write(b"".join(chunks))

    @property
    def topics(self) -> tuple[ULogTopic, ...]:
        """The topics added so far, indexed by msg_id."""
        return tuple(self._topics)

    def add_topic(self, name: str, fields: Sequence[tuple[str, str]], multi_id: int = 0) -> int:
        """Declare a topic and return its msg_id for `write`.

        Parameters
        ----------
        name : str
            Topic name, ``[A-Za-z_][A-Za-z0-9_]*``.
        fields : sequence of (type, name)
            Fields after the implicit ``uint64_t timestamp``; types as in `ULOG_TYPES`,
            optionally with ``[N]``.
        multi_id : int
            Instance number (0..255). Several instances of a name must have equal fields.

        Raises
        ------
        ULogFormatError
            On an invalid or duplicate name or type, or if data writing has begun.
        """
        if self._data_started:
            raise ULogFormatError(f"topic {name!r}: topics must be added before the first write")
        if not isinstance(name, str) or not _NAME_RE.match(name):
            raise ULogFormatError(f"topic {name!r}: invalid topic name")
        if not 0 <= multi_id <= 255:
            raise ULogFormatError(f"topic {name!r}: multi_id {multi_id} outside 0..255")
        pairs = tuple(fields)
        if not all(isinstance(p, tuple | list) and len(p) == 2 for p in pairs):
            raise ULogFormatError(f"topic {name!r}: fields must be (type, name) pairs")
        parsed = tuple(parse_field(name, t, n) for t, n in pairs)
        seen = {"timestamp"}
        for f in parsed:
            if f.name in seen:
                raise ULogFormatError(f"topic {name!r}, field {f.name!r}: duplicate field name")
            seen.add(f.name)
        if any(t.name == name and t.multi_id == multi_id for t in self._topics):
            raise ULogFormatError(f"topic {name!r}: duplicate topic (multi_id {multi_id})")
        known = self._formats.get(name)
        if known is not None and known != parsed:
            raise ULogFormatError(f"topic {name!r}: instances must have the same fields")
        topic = ULogTopic(len(self._topics), name, multi_id, parsed)
        if topic.msg_id > 0xFFFF:
            raise ULogFormatError(f"topic {name!r}: too many topics")
        packer = _Packer(topic)
        if known is None:
            text = f"{name}:uint64_t timestamp;" + "".join(
                f"{f.ulog_type} {f.name};" for f in parsed
            )
            self._out.write(_message("F", text.encode()))
            self._formats[name] = parsed
        self._topics.append(topic)
        self._packers.append(packer)
        return topic.msg_id

    def begin_data(self) -> None:
        """End the definitions section: write the subscriptions of all topics. Idempotent."""
        if self._data_started:
            return
        self._data_started = True
        self._out.write(
            b"".join(
                _message("A", struct.pack("<BH", t.multi_id, t.msg_id) + t.name.encode())
                for t in self._topics
            )
        )

    def write(
        self,
        topic_id: int,
        timestamp_us: int,
        values: Sequence[float | int | bool | str | bytes | Sequence[float]],
    ) -> None:
        """Write one sample of a topic.

        Parameters
        ----------
        topic_id : int
            The msg_id from `add_topic`.
        timestamp_us : int
            Sample time in microseconds (>= 0).
        values : sequence
            One value per field, in field order, without the timestamp; numeric arrays as
            sequences of exactly N numbers, ``char[N]`` as str or bytes.

        Raises
        ------
        ULogFormatError
            If the values do not fit the topic's fields.
        LogWriteError
            On a write error.
        """
        self.write_packed(self._packers[topic_id].pack(timestamp_us, values))

    def packer(self, topic_id: int) -> Callable[[int, Sequence[object]], bytes]:
        """The packing of one topic's samples, for callers that gather a step's messages and
        write them at once (:meth:`write_packed`): ``(timestamp_us, values) -> bytes``, with
        the checks and errors of :meth:`write`.

        Parameters
        ----------
        topic_id : int
            The msg_id from `add_topic`.
        """
        return self._packers[topic_id].pack

    def write_packed(self, data: bytes) -> None:
        """Write data messages made by :meth:`packer`, as they are.

        Raises
        ------
        LogWriteError
            On a write error.
        """
        if not self._data_started:
            self.begin_data()
        self._out.write(data)

    def log_string(self, timestamp_us: int, text: str, level: str = "INFO") -> None:
        """Write a logged string ('L'); `level` is EMERG, ALERT, CRIT, ERR, WARNING,
        NOTICE, INFO or DEBUG (long forms like ERROR also accepted).

        Raises
        ------
        ULogFormatError
            On an unknown level or a negative timestamp.
        """
        code = LOG_LEVELS.get(level.upper())
        if code is None:
            raise ULogFormatError(f"unknown log level {level!r}")
        try:
            head = _LOGGING_HEAD.pack(code, timestamp_us)
        except struct.error as exc:
            raise ULogFormatError(f"log string: bad timestamp {timestamp_us!r}: {exc}") from None
        if not self._data_started:
            self.begin_data()
        self._out.write(_message("L", head + text.encode()))

    def flush(self) -> None:
        """Flush (and fsync, unless disabled): what was written is readable after a crash."""
        self._out.flush()

    def close(self) -> Path:
        """Finish the file and rename ``<path>.part`` to `path`; returns `path`. Idempotent.

        Raises
        ------
        LogWriteError
            If the file cannot be finished, or was aborted.
        """
        if not self._out.closed:
            self.begin_data()
        return self._out.commit()
