"""How a drake-grasp command ends when it is told to: SIGTERM unwinds like Ctrl-C.

Inside :func:`sigterm_unwinds`, SIGTERM raises :class:`Terminated` in the main thread, so
that ``finally`` blocks run (temporary files removed, a batch's table closed, its cluster
shut down) before the command exits 143. Worker processes of a batch are the cluster's:
Dask ends them when the process that started them is gone, even after a SIGKILL.
"""

from __future__ import annotations

import contextlib
import signal
import threading


class Terminated(BaseException):
    """SIGTERM arrived: unwind, then exit 143 (a BaseException, like KeyboardInterrupt, so
    that no ``except Exception`` swallows it)."""


def _raise_terminated(signum, frame):
    raise Terminated()


@contextlib.contextmanager
def sigterm_unwinds():
    """SIGTERM raises :class:`Terminated` while inside (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
