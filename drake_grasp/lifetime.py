"""How a worker process of drake-grasp lives and dies: with the process that started it.

Call :func:`die_with_parent` first thing in a worker (a process pool's initializer, a
cluster's worker set-up) with the parent's pid, taken in the parent before the worker starts.
"""

from __future__ import annotations

import os
import threading

PARENT_POLL_S = 0.2  # how often a worker checks that the process that started it is alive


def die_with_parent(parent: int) -> None:
    """A worker ends when the process that started it is gone (killed, even by SIGKILL):
    a thread polls the parent's pid. Ctrl-C is the parent's to handle: a terminal sends it to
    the whole process group, and the workers ignore it (the parent ends them)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if os.getppid() != parent:
        os._exit(1)

    def watch():
        import time

        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="drake-grasp-parent-watch", daemon=True).start()
