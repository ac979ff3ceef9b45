"""What a flight log says about itself: who wrote it (``ver_sw`` as the git commit,
``ver_hw``, ``sys_uuid``) and the names of the logged phase numbers."""

from __future__ import annotations

import functools
import re
import subprocess
import uuid
from pathlib import Path

from fw_offboard.records import Phase

__all__ = ["git_commit", "identity_info", "phase_info", "phase_name"]


def phase_name(number: int) -> str:
    """The name of a logged phase number (the number itself if `Phase` has no such member)."""
    try:
        return Phase(number).name
    except ValueError:
        return str(number)


def phase_info() -> dict[str, str]:
    """ULog info ``fw_phase_<number>`` = name, one per `Phase` member."""
    return {f"fw_phase_{p.value}": p.name for p in Phase}


@functools.cache
def git_commit() -> str | None:
    """The git commit hash of the checkout the package runs from, or None (not a checkout,
    no git)."""
    root = Path(__file__).resolve().parents[2]
    try:
        done = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    sha = done.stdout.strip()
    return sha if done.returncode == 0 and re.fullmatch(r"[0-9a-f]{40}", sha) else None


def identity_info(side: str) -> dict[str, str | int | None]:
    """``ver_sw`` (the git commit; None drops it, rather than a version Flight Review would
    link as a commit), ``ver_hw``, ``sys_uuid`` and ``ver_data_format`` (2: SensorGps in
    degrees) of a log written by `side`."""
    return {
        "ver_sw": git_commit(),
        "ver_hw": f"FW_OFFBOARD_{side.upper()}",
        "sys_uuid": uuid.uuid5(uuid.NAMESPACE_URL, f"fw-offboard/{side}").hex,
        "ver_data_format": 2,
    }
