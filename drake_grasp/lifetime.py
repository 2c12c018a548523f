"""How a drake-grasp command ends when it is told to: SIGTERM unwinds like Ctrl-C.

Inside :func:`sigterm_unwinds`, SIGTERM raises :class:`Terminated` in the main thread, so
that ``finally`` blocks run (temporary files removed, a batch's table closed, its cluster
shut down) before the command exits 143. Worker processes of a batch are the cluster's:
Dask ends them when the process that started them is gone, even after a SIGKILL.

Python drops an exception raised where it cannot propagate (a garbage-collector callback, as
Dask installs, or a ``__del__``): the signal is then lost. So each signal is also recorded, and
long loops call :func:`check`, which raises it again; the dropped one is not printed.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading


class Terminated(BaseException):
    """SIGTERM arrived: unwind, then exit 143 (a BaseException, like KeyboardInterrupt, so
    that no ``except Exception`` swallows it)."""


_pending: type[BaseException] | None = None  # the signal that arrived, in case it was dropped


def _raise_terminated(signum, frame):
    global _pending
    _pending = Terminated
    raise Terminated()


def _raise_interrupted(signum, frame):
    global _pending
    _pending = KeyboardInterrupt
    raise KeyboardInterrupt()


def check() -> None:
    """Raise the signal that arrived inside :func:`sigterm_unwinds` (once), if any."""
    global _pending
    pending, _pending = _pending, None
    if pending is not None:
        raise pending()


@contextlib.contextmanager
def sigterm_unwinds():
    """SIGTERM raises :class:`Terminated` and Ctrl-C ``KeyboardInterrupt`` while inside, each
    also recorded for :func:`check` (main thread only; elsewhere a no-op)."""
    global _pending
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _pending = None
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    previous_int = signal.signal(signal.SIGINT, _raise_interrupted)
    previous_hook = sys.unraisablehook

    def unraisable(u):  # ours, dropped: check() raises it again, so say nothing of it
        if not (_pending is not None and isinstance(u.exc_value, Terminated | KeyboardInterrupt)):
            previous_hook(u)

    sys.unraisablehook = unraisable
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
        sys.unraisablehook = previous_hook
        _pending = None
