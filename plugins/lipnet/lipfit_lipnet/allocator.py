"""Keep freed memory in the process while training on the CPU.

A full-batch training step allocates and frees the same few hundred-kilobyte tensors thousands
of times.  glibc's malloc serves blocks above its mmap threshold (128 KiB at first) with fresh
pages; by default the threshold adapts upwards once such blocks are freed, but setting any
malloc tunable turns that off, and Dask's nanny starts every worker of `lipfit sweep` with
MALLOC_TRIM_THRESHOLD_=65536.  There every step faulted its tensors' pages in again (on the
paper's example about 1,650 page faults a step, a third of the time in the kernel).  Setting
the mmap threshold to glibc's largest value and the trim threshold to 1 GiB keeps those pages
for reuse wherever the fit runs (figures in docs/performance.md).  It changes where memory comes
from, not any result.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

_M_TRIM_THRESHOLD = -1  # mallopt parameters (malloc.h)
_M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 << 20  # glibc's largest allowed value on 64-bit systems
TRIM_THRESHOLD = 1 << 30
_applied: bool | None = None


def retain_freed_memory() -> bool:
    """Set glibc's malloc to keep freed memory (once per process); True when set, False where
    the C library is not glibc (nothing is changed there)."""
    global _applied
    if _applied is None:
        _applied = False
        if sys.platform.startswith("linux"):
            try:
                libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
                mallopt = libc.mallopt
            except (OSError, AttributeError):  # musl and others have no mallopt
                return False
            mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
            _applied = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1 and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
    return _applied
