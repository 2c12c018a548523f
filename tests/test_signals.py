"""Signals mid-run with worker processes: Ctrl-C prints one line and exits 130, SIGTERM exits
143, and the workers die with their parent, even when it is killed outright; no temporary
or half-written output is left."""

import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import OBJECTS


def _children(pid):
    """Pids of the live processes whose parent is ``pid``."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(entry))
    return out


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


# The command line, with four times the ball's candidates (finer sections and rays), so that
# the run is still in its IK stage when the signal comes.
LONG_RUN = """
import functools, sys
import drake_grasp
drake_grasp.PlanOptions = functools.partial(drake_grasp.PlanOptions, alpha_step_deg=5.0, beta_step_deg=2.5)
from drake_grasp.cli import main
sys.exit(main())
"""


def _start(tmp_path):
    """A plan with two workers, stopped once its worker is busy."""
    out = tmp_path / "ball.plan.json"
    args = [sys.executable, "-c", LONG_RUN, "plan", str(OBJECTS / "ball.obj"), "--workers", "2",
            "--no-motion", "--quiet", "--out", str(out)]  # fmt: skip
    err = open(tmp_path.parent / f"{tmp_path.name}.stderr", "w+")  # read back by the test
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)
    proc.err = err
    deadline = time.monotonic() + 120
    while not _children(proc.pid):
        assert proc.poll() is None, _stderr(proc)
        assert time.monotonic() < deadline, "no worker started"
        time.sleep(0.05)
    time.sleep(0.5)  # the worker builds its station and starts solving
    return proc, _children(proc.pid), out


def _stderr(proc):
    proc.err.seek(0)
    return proc.err.read()


def _gone(pids, within=5.0):
    deadline = time.monotonic() + within
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return not any(_alive(p) for p in pids)


@pytest.mark.parametrize(
    "sig, to_group, code, line",
    [
        (signal.SIGINT, True, 130, "drake-grasp: interrupted"),  # Ctrl-C: the whole foreground group
        (signal.SIGTERM, False, 143, "drake-grasp: terminated"),
    ],
)
def test_signal_mid_run(tmp_path, sig, to_group, code, line):
    proc, workers, _ = _start(tmp_path)
    assert workers
    if proc.poll() is not None:
        pytest.skip("the plan finished before the signal")
    if to_group:
        os.killpg(proc.pid, sig)
    else:
        os.kill(proc.pid, sig)
    proc.wait(timeout=60)
    err = _stderr(proc)
    assert proc.returncode == code, err
    assert err.strip().splitlines() == [line]
    assert _gone(workers), "a worker outlived its parent"
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no plan, no temporary file


def test_workers_die_when_the_parent_is_killed(tmp_path):
    proc, workers, _ = _start(tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    assert _gone(workers, within=10.0), "a worker outlived its parent killed by SIGKILL"
