"""Atomic file output: a file appears under its final name only when it is complete.

Small files (`atomic_write_text`, `atomic_write_bytes`) are written whole to ``<name>.part``,
fsynced and renamed. Streamed files use `PartFile`, which writes ``<name>.part`` as data
arrives and renames it on `PartFile.commit`. A run that crashes or is aborted leaves only
the ``.part`` file: its data can be inspected, but it never looks complete.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from types import TracebackType
from typing import Self

PART_SUFFIX = ".part"


class LogWriteError(OSError):
    """A log file could not be created, written or renamed.

    ``errno`` is the underlying error number (e.g. ``ENOSPC``); the message names the path.
    """


def part_path(path: Path) -> Path:
    """The temporary name (``<name>.part``, same folder) a file is written under."""
    path = Path(path)
    return path.with_name(path.name + PART_SUFFIX)


def _error(action: str, path: Path, exc: OSError) -> LogWriteError:
    reason = exc.strerror or str(exc) or type(exc).__name__
    return LogWriteError(exc.errno, f"cannot {action} {path}: {reason}")


def _fsync_dir(folder: Path) -> None:
    """Make a rename durable (POSIX); a no-op where folders cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write `data` to `path` atomically (``<name>.part``, fsync, ``os.replace``).

    Parameters
    ----------
    path : Path
        Final file name. Its folder must exist.
    data : bytes
        Whole file content.

    Raises
    ------
    LogWriteError
        If the file cannot be written or renamed; the ``.part`` file is removed.
    """
    path = Path(path)
    tmp = part_path(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise _error("write", path, exc) from exc
    _fsync_dir(path.parent)


def atomic_write_text(path: Path, text: str, encoding: str = "utf-8") -> None:
    """Write `text` to `path` atomically; see `atomic_write_bytes`.

    Parameters
    ----------
    path : Path
        Final file name. Its folder must exist.
    text : str
        Whole file content.
    encoding : str
        Text encoding.
    """
    atomic_write_bytes(path, text.encode(encoding))


class PartFile:
    """A binary file streamed to ``<path>.part`` and renamed to `path` on `commit`.

    Parameters
    ----------
    path : Path
        Final file name. Its folder must exist.
    fsync : bool
        Default for `flush`: also ``os.fsync`` so the data survives a crash of the
        machine, not only of the process.
    buffer_size : int
        Size of the write buffer in bytes.

    Raises
    ------
    LogWriteError
        If ``<path>.part`` cannot be created.

    Notes
    -----
    `abort` keeps the ``.part`` file: the data of a failed or crashed run stays inspectable
    (a ULog ``.part`` is readable by pyulog up to the last flush), while its name says it is
    incomplete. Used as a context manager, the file is committed on a normal exit and
    aborted when an exception escapes.
    """

    def __init__(self, path: Path, *, fsync: bool = True, buffer_size: int = 1 << 16) -> None:
        self.path = Path(path)
        self.part_path = part_path(self.path)
        self.fsync = fsync
        try:
            self._file = open(self.part_path, "wb", buffering=buffer_size)  # noqa: SIM115
        except OSError as exc:
            raise _error("create", self.part_path, exc) from exc
        self.closed = False
        self.committed = False

    def write(self, data: bytes) -> None:
        """Append `data` (buffered; see `flush`).

        Raises
        ------
        LogWriteError
            On a write error (e.g. ``ENOSPC``, disk full).
        """
        try:
            self._file.write(data)
        except OSError as exc:
            raise _error("write", self.part_path, exc) from exc

    def flush(self, fsync: bool | None = None) -> None:
        """Hand buffered data to the OS, and fsync it if `fsync` (default: the instance's).

        Raises
        ------
        LogWriteError
            On a write or sync error.
        """
        try:
            self._file.flush()
            if self.fsync if fsync is None else fsync:
                os.fsync(self._file.fileno())
        except OSError as exc:
            raise _error("flush", self.part_path, exc) from exc

    def commit(self) -> Path:
        """Flush, fsync, close and rename ``<path>.part`` to `path`; returns `path`.

        Idempotent once committed.

        Raises
        ------
        LogWriteError
            If the data cannot be flushed or the file renamed (the ``.part`` file is kept),
            or the file was aborted.
        """
        if self.committed:
            return self.path
        if self.closed:
            raise LogWriteError(f"cannot commit {self.path}: already aborted")
        try:
            self.flush(fsync=True)
            self._close()
            os.replace(self.part_path, self.path)
        except OSError as exc:
            self._close_quietly()
            if isinstance(exc, LogWriteError):
                raise
            raise _error("rename", self.part_path, exc) from exc
        self.committed = True
        _fsync_dir(self.path.parent)
        return self.path

    def abort(self, remove: bool = False) -> None:
        """Close without renaming; keep the ``.part`` file unless `remove`. Never raises."""
        if not self.closed:
            with contextlib.suppress(OSError, ValueError):
                self._file.flush()
            self._close_quietly()
        if remove:
            with contextlib.suppress(OSError):
                self.part_path.unlink(missing_ok=True)

    def _close(self) -> None:
        self.closed = True
        self._file.close()

    def _close_quietly(self) -> None:
        self.closed = True
        with contextlib.suppress(OSError):
            self._file.close()

    def __enter__(self) -> PartFile:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self.closed:
            return
        if exc_type is None:
            self.commit()
        else:
            self.abort()


class StreamedFile:
    """Base of the streamed log writers (ULog, .tlog, CSV): one :class:`PartFile` in
    ``self._out``, renamed to its final name by :meth:`close`, and context management
    that closes on success and aborts on an exception."""

    _out: PartFile

    def flush(self) -> None:
        """Flush (and fsync, unless disabled) what was written so far."""
        self._out.flush()

    def close(self) -> Path:
        """Finish the file: rename ``<path>.part`` to its path; returns it. Idempotent.

        Raises
        ------
        LogWriteError
            If the file cannot be finished, or was aborted.
        """
        return self._out.commit()

    def abort(self) -> None:
        """Close without renaming: only ``<path>.part`` remains. Never raises."""
        self._out.abort()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
