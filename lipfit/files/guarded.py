"""Writes that fail cleanly: one error naming the user's path, never a crash.

A full disk, a file-size limit or a permission refused mid-write ends in one
:class:`~lipfit.errors.LipfitError` naming the path the user gave.

The HDF5 library does not survive a failed write well: after one, closing the file retries the
flush, and under ``RLIMIT_FSIZE`` h5py 3 has been seen to crash the process.  So lipfit's HDF5
writers do not let HDF5 touch the disk: :class:`GuardedFile` is the file object h5py writes
through.  Its first failed write is recorded and every later one is absorbed (the temporary file
is deleted anyway), so HDF5 closes normally; :func:`raise_if_failed` then reports the failure.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import IO, Any

import h5py

from lipfit.errors import LipfitError


def write_error(target: str | os.PathLike[str] | None, exc: OSError) -> LipfitError:
    """The one-line error for a write to ``target`` (None: stdout) that the system refused."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    where = "stdout" if target is None or str(target) == "-" else f"'{target}'"
    return LipfitError(f"cannot write {where}: {reason}")


class GuardedFile:
    """A binary file for h5py (``h5py.File(GuardedFile(fh), ...)``) that records the first
    :class:`OSError` of a write or flush instead of raising it into HDF5."""

    def __init__(self, raw: IO[bytes]):
        self.raw = raw
        self.error: OSError | None = None

    def _guard(self, op: str, *args: Any) -> Any:
        if self.error is not None:
            return None
        try:
            return getattr(self.raw, op)(*args)
        except OSError as exc:
            self.error = exc
            return None

    def write(self, data: Any) -> int:
        view = memoryview(data).cast("B")
        done = 0
        while self.error is None and done < len(view):  # a write may stop short at a limit
            wrote = self._guard("write", view[done:])
            if self.error is None and not wrote:
                self.error = OSError(errno.EIO, "the write made no progress")
            done += wrote or 0
        return len(view)

    def truncate(self, size: int | None = None) -> int:
        self._guard("truncate", size)
        return 0 if size is None else size

    def flush(self) -> None:
        self._guard("flush")

    def seek(self, offset: int, whence: int = 0) -> int:
        return self.raw.seek(offset, whence)

    def tell(self) -> int:
        return self.raw.tell()

    def readinto(self, buffer: Any) -> int:
        return self.raw.readinto(buffer)  # type: ignore[attr-defined]

    def read(self, size: int = -1) -> bytes:
        return self.raw.read(size)

    def raise_if_failed(self, target: str | os.PathLike[str] | None) -> None:
        if self.error is not None:
            raise write_error(target, self.error) from self.error


@contextmanager
def hdf5_writer(tmp: str, target: str | os.PathLike[str], **kwargs: Any) -> Iterator[h5py.File]:
    """An ``h5py.File`` open for writing at ``tmp`` (a temporary path for ``target``), closed on
    exit; a write the system refused raises, after the close, the error naming ``target``.  An
    exception from the body wins over a write failure only when no write failed (a failed write
    usually causes it)."""
    with open(tmp, "w+b", buffering=0) as fh:  # unbuffered: a refused write fails at once
        guard = GuardedFile(fh)
        try:
            with h5py.File(guard, "w", **kwargs) as f:
                yield f
        except Exception:
            guard.raise_if_failed(target)
            raise
        guard.raise_if_failed(target)
        try:
            os.fsync(fh.fileno())
        except OSError as exc:
            raise write_error(target, exc) from exc
