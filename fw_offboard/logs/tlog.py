"""MAVLink telemetry logs (.tlog), as written by MAVProxy, QGroundControl and pymavlink.

Each record is an 8-byte big-endian uint64 Unix time in microseconds, then one raw MAVLink
frame (v1 or v2). This module takes frames as bytes; it does not import pymavlink.
"""

from __future__ import annotations

import struct
from pathlib import Path

from fw_offboard.logs.atomic import PartFile, StreamedFile

_TIME = struct.Struct(">Q")
_MAVLINK_MAGICS = (0xFE, 0xFD)  # MAVLink 1 and MAVLink 2 start-of-frame bytes


class TlogWriter(StreamedFile):
    """Stream a .tlog file (``<path>.part`` until `close`).

    Parameters
    ----------
    path : Path
        Final file name.
    fsync : bool
        Whether `flush` also fsyncs.

    Raises
    ------
    LogWriteError
        If the file cannot be created.
    """

    def __init__(self, path: Path, *, fsync: bool = True) -> None:
        self._out = PartFile(path, fsync=fsync)
        self.path = self._out.path
        self.part_path = self._out.part_path

    def write(self, raw_frame: bytes, time_us: int) -> None:
        """Append one MAVLink frame received or sent at Unix time `time_us` (microseconds).

        Raises
        ------
        ValueError
            If `raw_frame` does not start with a MAVLink magic byte or `time_us` < 0.
        LogWriteError
            On a write error.
        """
        if not raw_frame or raw_frame[0] not in _MAVLINK_MAGICS:
            raise ValueError("tlog: frame does not start with a MAVLink magic byte")
        try:
            stamp = _TIME.pack(time_us)
        except struct.error as exc:
            raise ValueError(f"tlog: bad time_us {time_us!r}: {exc}") from None
        self._out.write(stamp + bytes(raw_frame))
