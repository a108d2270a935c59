"""Atomic file replacement: readers see the old complete file or the new one, never a part."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from lipfit.errors import LipfitError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[str]:
    """Yield a temporary path beside ``target``; on normal exit it is fsync'ed, given the usual
    permissions (0666 less the umask) and renamed over ``target``.  On any exception, including
    KeyboardInterrupt, the temporary file is removed and ``target`` is left as it was.  A process
    killed outright leaves at most a hidden ``.<name>.*.tmp`` file, never a partial ``target``."""
    out = Path(target)
    directory = out.parent if str(out.parent) else Path(".")
    if not directory.is_dir():
        raise LipfitError(f"cannot write '{target}': directory '{directory}' does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=directory)
    os.close(fd)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
