"""Deferred Ctrl-C for long-running loops.

Inside :func:`deferred_sigint` the first SIGINT only sets a flag; a training loop polls it with
:func:`check_interrupt` at a step boundary and stops there, so the state it saves is exactly the
state after a whole step and ``--resume`` continues as if nothing had happened.  A second SIGINT
raises :class:`KeyboardInterrupt` at once (for a plugin that never polls).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator

_requested = False


def interrupt_requested() -> bool:
    """True once a deferred SIGINT has arrived (and not yet been consumed)."""
    return _requested


def check_interrupt() -> None:
    """Raise KeyboardInterrupt if a deferred SIGINT arrived (consuming it); call it between whole
    steps."""
    global _requested
    if _requested:
        _requested = False
        raise KeyboardInterrupt


def _handler(signum: int, frame: object) -> None:
    global _requested
    if _requested:
        raise KeyboardInterrupt
    _requested = True
    sys.stderr.write("\ninterrupt: stopping after the current step (Ctrl-C again to stop at once)\n")
    sys.stderr.flush()


@contextlib.contextmanager
def deferred_sigint() -> Iterator[None]:
    """Defer SIGINT to the next :func:`check_interrupt` while the block runs (main thread only;
    elsewhere the block runs with the default behaviour).  A request still pending when the block
    ends (its loop never polled) is raised as KeyboardInterrupt, so it is never lost."""
    global _requested
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, _handler)
    _requested = False
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        pending, _requested = _requested, False
    if pending:
        raise KeyboardInterrupt


@contextlib.contextmanager
def signals_wait() -> Iterator[None]:
    """SIGINT and SIGTERM blocked in this thread while native worker threads run (scipy's
    threaded kd-tree queries): threads started inside the block inherit the mask, so none of them
    takes the signal.  A signal that arrives meanwhile waits until the block ends, or goes to a
    thread started before it (a BLAS pool), and Python raises KeyboardInterrupt in the main
    thread as usual.  Without it a Ctrl-C landing in such a call could end the process with a
    segmentation fault instead of exit code 130.  A no-op off the main thread or where the
    platform has no pthread_sigmask."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
