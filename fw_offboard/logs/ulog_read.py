"""Reading ULogs for the log tools: pyulog (PX4's own reader), one-line errors."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


class LogToolError(Exception):
    """A user-facing error of the log tools (printed as one line)."""


def plain(value: Any) -> Any:
    """A numpy scalar as a plain Python value (others unchanged).

    Parameters
    ----------
    value
        A value read from a log.
    """
    return value.item() if hasattr(value, "item") else value


def read_ulog(path: Path, topics: Sequence[str] | None = None, *, header_only: bool = False) -> Any:
    """A ULog read with pyulog (``pyulog.ULog``), keeping only `topics` if given.

    Parameters
    ----------
    path
        A ULog file (the project's or PX4's, ``.part`` included).
    topics
        Topic names to read (default: all).
    header_only
        Read the definitions section only (info, initial parameters, formats): the data
        section, nearly all of the file, is skipped.

    Raises
    ------
    LogToolError
        When pyulog is missing or cannot read the file.
    """
    try:
        from pyulog import ULog
    except ImportError:  # pragma: no cover - pyulog is installed with the test extras
        raise LogToolError("reading ULog files needs pyulog (pip install pyulog)") from None
    try:
        return ULog(str(path), list(topics) if topics else None, parse_header_only=header_only)
    except Exception as exc:  # pyulog raises assorted errors on bad files
        raise LogToolError(f"{path}: not a readable ULog ({exc})") from None


def topic_arrays(ulog: Any, name: str) -> dict[str, np.ndarray] | None:
    """The fields of topic `name` (instance 0) as arrays, or None if the log has none.

    Parameters
    ----------
    ulog
        A log from `read_ulog`.
    name
        The topic name.
    """
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0:
            return {k: np.asarray(v) for k, v in d.data.items()}
    return None
