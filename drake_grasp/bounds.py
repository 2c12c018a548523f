"""Bounds on memory and time: nothing a user gives may take the machine down (docs/method.md,
"Bounds").

Native code run on a user's geometry can need far more memory or time than the file's size
suggests (a convex decomposition's cost depends on the shape). Two mechanisms bound every
plan:

- **Isolated steps.** A step whose cost its input does not bound (the convex decomposition,
  the simplification of a large mesh) runs in a child process, :func:`run_isolated`, under a
  memory limit (the data segment, where the system enforces one, and a watch of the child's
  resident size) and a time limit (the parent's clock, and a CPU limit the child sets on
  itself, so that it ends even if its parent is killed). A child that exceeds either, or
  crashes, raises :class:`~drake_grasp.errors.ResourceLimitError` naming the step; the caller
  falls back where it can.
- **The ceiling.** Everything else runs in the plan's own process, in :func:`step` blocks
  that name it, under :func:`memory_ceiling` (``--max-memory``): past the ceiling an
  allocation fails, and the step that ran turns the ``MemoryError`` into a
  ``ResourceLimitError`` naming itself. A child's limit is never more than what the ceiling
  leaves.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .errors import OptionsError, ResourceLimitError

GB = 1024**3
HEADROOM = GB // 2  # the least a ceiling leaves above what the process holds (numeric libraries' buffers)
WORKER = Path(__file__).with_name("native_worker.py")
POLL_S = 0.02  # how often the parent looks at a child

_ceiling: int | None = None  # the data-segment ceiling in force [bytes], None: none
_child_peak = 0  # the largest resident size of a child since reset_child_peak() [bytes]


def gb(n: float) -> str:
    return f"{n / GB:.3g} GB"


# -- the plan's own process -------------------------------------------------------------------
def held() -> int:
    """The process's data segment now [bytes]: private writable memory (heap and anonymous
    maps), what the ceiling limits; its resident size where the system does not say."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[5]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        import psutil

        return int(psutil.Process().memory_info().rss)


@contextlib.contextmanager
def memory_ceiling(limit: float | None):
    """Allocations past ``limit`` bytes of the process's data segment fail while inside
    (``MemoryError``, which :func:`step` names). None: no ceiling. A ceiling already lower
    stays. Where the system does not enforce data limits (not Linux), only the isolated
    steps are bounded.

    Raises:
        OptionsError: the limit leaves less than ``HEADROOM`` above what the process holds
            already (the numeric libraries allocate buffers of their own on first use, and
            some stop the process when they cannot).
    """
    global _ceiling
    if limit is None:
        yield
        return
    if isinstance(limit, bool) or not isinstance(limit, int | float) or not np.isfinite(limit) or limit <= 0:
        raise OptionsError(f"the memory ceiling must be a positive number of bytes, got {limit!r}")
    now = held()
    if limit < now + HEADROOM:
        raise OptionsError(
            f"--max-memory {gb(limit)} is too little: the program holds {gb(now)} before planning; "
            f"give at least {gb(now + HEADROOM)}"
        )
    import resource

    which = getattr(resource, "RLIMIT_DATA", None)
    previous = _ceiling
    saved = resource.getrlimit(which) if which is not None else None
    if saved is not None:
        soft, hard = saved
        new = int(limit)
        if soft != resource.RLIM_INFINITY:
            new = min(new, soft)
        if hard != resource.RLIM_INFINITY:
            new = min(new, hard)
        try:
            resource.setrlimit(which, (new, hard))
        except (ValueError, OSError):
            saved = None
        limit = new
    _ceiling = int(limit) if previous is None else min(int(limit), previous)
    try:
        yield
    finally:
        _ceiling = previous
        if saved is not None:
            resource.setrlimit(which, saved)


@contextlib.contextmanager
def step(name: str):
    """A step of the plan in this process, named for errors: a ``MemoryError`` inside
    becomes a :class:`ResourceLimitError` (kind ``memory``) that names it. Nested steps:
    the innermost names the error."""
    try:
        yield
    except MemoryError:
        limit = _ceiling
        if limit is not None:
            why = f"{name} needed more memory than the {gb(limit)} the plan may hold (--max-memory)"
        else:
            why = f"{name} ran out of memory"
        raise ResourceLimitError(why, step=name, kind="memory", limit=limit) from None


# -- isolated steps ---------------------------------------------------------------------------
def resident_peak(pid: int) -> int | None:
    """The high-water mark of a process's resident memory since its program started [bytes]
    (Linux; None elsewhere). Not the kernel's ``ru_maxrss`` of a child, which counts the
    resident memory of the parent that forked it."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def child_peak() -> int:
    """The largest resident size [bytes] of an isolated step since :func:`reset_child_peak`
    (watched while it ran)."""
    return _child_peak


def reset_child_peak() -> None:
    global _child_peak
    _child_peak = 0


def run_isolated(
    step_name: str, job: str, arrays: dict, params: dict, *, memory: int, seconds: float
) -> dict:
    """``job`` of :mod:`drake_grasp.native_worker` on ``arrays`` (numpy arrays by name) and
    ``params`` (JSON), in a child process of at most ``memory`` bytes (less if the ceiling
    leaves less) and ``seconds`` of wall time; returns the job's arrays.

    Raises:
        ResourceLimitError: the child ran out of memory (kind ``memory``) or time
            (``time``), or crashed or failed (``crashed``); the message names the step.
    """
    global _child_peak
    if _ceiling is not None:
        memory = min(memory, max(_ceiling - held(), 0))
    memory = int(memory)
    with tempfile.TemporaryDirectory(prefix="drake-grasp-") as tmp:
        request, result, log = Path(tmp, "request.npz"), Path(tmp, "result.npz"), Path(tmp, "stderr.txt")
        with step(f"preparing {step_name}"):
            np.savez(request, params=np.array(json.dumps(params)), **arrays)
        cpu = int(2 * seconds) + 5  # the child's own end, should its parent die first
        cmd = [sys.executable, "-I", str(WORKER), job, str(request), str(result), str(memory), str(cpu)]
        with open(log, "wb") as err:
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err)
        killed, reaped, peak = None, None, 0
        deadline = time.monotonic() + seconds
        try:
            import psutil

            watch = psutil.Process(proc.pid)
            while reaped is None:
                pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
                if pid:
                    reaped = status, usage
                    break
                with contextlib.suppress(psutil.Error, OSError, ValueError):
                    peak = max(peak, resident_peak(proc.pid) or 0, watch.memory_info().rss)
                    if watch.memory_info().rss > memory:
                        killed = "memory"
                if time.monotonic() > deadline:
                    killed = "time"
                if killed:
                    proc.kill()
                    reaped = os.wait4(proc.pid, 0)[1:]
                else:
                    time.sleep(POLL_S)
        finally:
            if reaped is None:  # interrupted: the child goes too
                proc.kill()
                reaped = os.wait4(proc.pid, 0)[1:]
        status, _ = reaped
        proc.returncode = os.waitstatus_to_exitcode(status)
        _child_peak = max(_child_peak, peak)
        code = proc.returncode
        if killed is None and code == 0 and result.is_file():
            with step(f"reading what {step_name} made"), np.load(result) as data:
                return {k: data[k] for k in data.files}
        kind, why = _failure(killed, code, log, memory, seconds)
        raise ResourceLimitError(f"{step_name} {why}", step=step_name, kind=kind, limit=memory)


def _failure(killed: str | None, code: int, log: Path, memory: int, seconds: float) -> tuple:
    """``(kind, words)`` of a child that did not finish."""
    from .native_worker import EXIT_MEMORY

    if killed == "time" or code == -getattr(signal, "SIGXCPU", -1):
        return "time", f"ran past its {seconds:g} s bound"
    if killed == "memory" or code == EXIT_MEMORY:
        return "memory", f"needed more than its {gb(memory)} memory bound"
    if code < 0:
        name = signal.Signals(-code).name if -code in signal.valid_signals() else f"signal {-code}"
        return "crashed", f"crashed ({name}: at its {gb(memory)} memory bound, or a fault of its own)"
    lines = log.read_text(errors="replace").strip().splitlines() if log.is_file() else []
    return "crashed", f"failed (exit {code}: {lines[-1] if lines else 'no message'})"
