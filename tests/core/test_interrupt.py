"""lipfit.runtime.interrupt: the first Ctrl-C is deferred to the next poll, a second one interrupts at
once, and a request nobody polled is raised when the block ends (never lost)."""

import os
import signal

import pytest

from lipfit.runtime.interrupt import check_interrupt, deferred_sigint, interrupt_requested


def test_first_sigint_waits_for_the_poll():
    with pytest.raises(KeyboardInterrupt), deferred_sigint():
        os.kill(os.getpid(), signal.SIGINT)
        assert interrupt_requested()  # still running: the loop decides when to stop
        check_interrupt()
    assert not interrupt_requested()


def test_second_sigint_interrupts_at_once():
    reached = []
    with pytest.raises(KeyboardInterrupt), deferred_sigint():
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)
        reached.append(True)  # never reached
    assert reached == []


def test_unpolled_request_is_raised_at_the_end_and_handler_restored():
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt), deferred_sigint():
        os.kill(os.getpid(), signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before
    with deferred_sigint():  # a clean block raises nothing
        check_interrupt()


HELD = """
import os, signal
import numpy as np
from scipy.spatial import cKDTree
from lipfit.runtime.interrupt import signals_wait
signal.signal(signal.SIGINT, signal.default_int_handler)  # a background job may inherit SIG_IGN
x = np.random.default_rng(0).random((20_000, 3))
reached = False
try:
    with signals_wait():
        os.kill(os.getpid(), signal.SIGINT)
        cKDTree(x).query(x, k=4, workers=2)  # threads that must not take the signal
        reached = True
except KeyboardInterrupt:
    print("interrupted after the block" if reached else "interrupted inside the block")
"""


def test_a_signal_waits_until_the_native_threads_are_done():
    """Inside signals_wait a SIGINT is held back (native worker threads started there inherit the
    block); it is delivered, as a KeyboardInterrupt, once the block ends.  In a child process: the
    block applies to the main thread, which a pytest-xdist worker's test may not run in."""
    import subprocess
    import sys

    # one BLAS thread: no thread older than the block to take the signal instead
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-c", HELD], capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0 and r.stdout.strip() == "interrupted after the block", r.stdout + r.stderr
