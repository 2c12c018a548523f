"""Signals mid-run: Ctrl-C prints one line and exits 130, SIGTERM exits 143, no temporary or
half-written output is left; a batch keeps its finished rows, and its worker processes die
with it, even when it is killed outright."""

import signal

import pytest

from benchmarks.hostile import signal_run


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
