"""Signals mid-run: Ctrl-C prints one line and exits 130, SIGTERM exits 143, no temporary or
half-written output is left; a batch keeps its finished rows, and its worker processes die
with it, even when it is killed outright."""

import os
import signal

import pytest

from benchmarks.hostile import signal_run
from drake_grasp import lifetime


@pytest.mark.parametrize(
    "sig, to_group, code, line",
    [
        (signal.SIGINT, True, 130, "drake-grasp: interrupted"),  # Ctrl-C: the whole foreground group
        (signal.SIGTERM, False, 143, "drake-grasp: terminated"),
    ],
)
def test_signal_mid_plan(tmp_path, sig, to_group, code, line):
    run = signal_run(tmp_path, sig, group=to_group, batch=False)
    assert run.returncode != 0, "the plan finished before the signal"
    assert run.returncode == code, run.said
    assert run.said == [line]
    assert run.leftovers == []  # no plan, no temporary file


@pytest.mark.parametrize(
    "sig, to_group, code, what",
    [(signal.SIGINT, True, 130, "interrupted"), (signal.SIGTERM, False, 143, "terminated")],
)
def test_signal_mid_batch(tmp_path, sig, to_group, code, what):
    run = signal_run(tmp_path, sig, group=to_group, batch=True)
    assert run.returncode != 0, "the batch finished before the signal"
    assert run.workers, "no worker process was running"
    assert run.returncode == code, run.said
    assert len(run.said) == 1 and run.said[0].startswith(f"drake-grasp: {what}; the finished rows are in")
    assert "run the same command again" in run.said[0]
    assert run.survivors == [], "a worker outlived its parent"
    assert run.leftovers == [] and run.rows >= 1


def test_batch_workers_die_when_the_parent_is_killed(tmp_path):
    run = signal_run(tmp_path, signal.SIGKILL, group=False, batch=True)
    assert run.workers and run.returncode == -signal.SIGKILL
    assert run.survivors == [], "a worker outlived its parent killed by SIGKILL"
    assert run.rows >= 1  # the rows written before the kill stay


class _SignalsInDel:
    """Sends a signal from ``__del__``, where Python drops what the handler raises (as in the
    garbage-collector callbacks Dask installs)."""

    def __init__(self, sig):
        self.sig = sig

    def __del__(self):
        os.kill(os.getpid(), self.sig)


@pytest.mark.parametrize(
    "sig, exc", [(signal.SIGTERM, lifetime.Terminated), (signal.SIGINT, KeyboardInterrupt)]
)
def test_a_signal_dropped_where_it_cannot_propagate_is_raised_again(sig, exc, capsys):
    with lifetime.sigterm_unwinds():
        obj = _SignalsInDel(sig)
        del obj  # the handler's exception is dropped here
        with pytest.raises(exc):
            lifetime.check()
        lifetime.check()  # once: nothing more is pending
    assert capsys.readouterr().err == ""  # the dropped one is not printed
    lifetime.check()  # outside: a no-op
