"""Atomic file replacement: readers see the old complete file or the new one, never a part."""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from lipfit.errors import LipfitError
from lipfit.files.guarded import write_error


WRITE_ERRNOS = frozenset({errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EROFS, errno.EACCES,
                          errno.EPERM, errno.EISDIR, errno.ENOTDIR})
"""The system's refusals of a write that :func:`atomic_path` reports as the write's failure."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def check_target(target: str | os.PathLike[str]) -> None:
    """Refuse, before any work, an output path that cannot be written: its folder is missing or
    is not a folder, the path is a folder, or the folder is not writable."""
    out = Path(target)
    directory = out.parent  # Path("x.h5").parent is Path(".")
    if not directory.is_dir():
        what = "does not exist" if not directory.exists() else "is not a folder"
        raise LipfitError(f"cannot write '{target}': folder '{directory}' {what}")
    if out.is_dir():
        raise LipfitError(f"cannot write '{target}': it is a folder; give a file name")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise LipfitError(f"cannot write '{target}': permission denied (folder '{directory}')")


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[str]:
    """Yield a temporary path beside ``target``; on normal exit it is fsync'ed, given the usual
    permissions (0666 less the umask) and renamed over ``target``.  On any exception, including
    KeyboardInterrupt, the temporary file is removed and ``target`` is left as it was.  A process
    killed outright leaves at most a hidden ``.<name>.*.tmp`` file, never a partial ``target``.

    Every refusal by the system (a missing or read-only folder, a folder as ``target``, no
    space, a file-size limit) is a one-line :class:`LipfitError` naming ``target`` and the
    system's reason, never the temporary name."""
    check_target(target)
    out = Path(target)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    except OSError as exc:
        raise write_error(target, exc) from exc
    os.close(fd)
    try:
        try:
            yield tmp
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.chmod(tmp, 0o666 & ~_umask())
            os.replace(tmp, out)
        except OSError as exc:
            if exc.errno not in WRITE_ERRNOS:
                raise  # e.g. an input that cannot be read: not this write's failure
            raise write_error(target, exc) from exc
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
