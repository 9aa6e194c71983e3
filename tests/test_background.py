"""``training.background``: a function called in a forked, low-priority child."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from tendon_walker_env.runs import layout
from tendon_walker_env.training import background as bg

pytestmark = pytest.mark.skipif(not bg.AVAILABLE, reason="needs os.fork")


def test_the_child_returns_what_the_call_returns_from_the_state_at_the_fork():
    state = {"weights": np.arange(5.0)}
    forked = bg.start(lambda: (state["weights"] * 2, os.getpid(), _priority()), "doubling")
    state["weights"] = np.zeros(5)  # the parent goes on; the child keeps its copy
    doubled, pid, priority = forked.result()
    np.testing.assert_array_equal(doubled, np.arange(5.0) * 2)
    assert pid == forked.pid != os.getpid()
    if hasattr(os, "SCHED_IDLE"):
        assert priority == ("policy", os.SCHED_IDLE)
    else:
        assert priority == ("nice", min(os.nice(0) + bg.NICE, 19))  # the kernel caps it
    assert forked.done()


def _priority():
    if hasattr(os, "SCHED_IDLE"):
        return ("policy", os.sched_getscheduler(0))
    return ("nice", os.nice(0))


def test_a_result_larger_than_a_pipe_buffer_arrives_whole():
    big = np.random.default_rng(0).normal(size=200_000)  # 1.6 MB, far over 64 KiB
    forked = bg.start(lambda: big, "a large result")
    while not forked.done():  # drained while polled, so the child never blocks for good
        time.sleep(0.001)
    np.testing.assert_array_equal(forked.result(), big)


def test_an_error_in_the_child_is_raised_in_the_parent_with_its_traceback():
    def fails():
        raise layout.RunDirWriteError("runs/x/best/model.zip: No space left on device")

    forked = bg.start(fails, "the evaluation at 128 steps")
    with pytest.raises(layout.RunDirWriteError, match="No space left") as raised:
        forked.result()
    (note,) = raised.value.__notes__
    assert "the evaluation at 128 steps" in note and "in fails" in note


class _Unpicklable(Exception):
    def __reduce__(self):
        raise TypeError("not today")


def test_an_error_that_does_not_pickle_arrives_as_its_traceback():
    def fails():
        raise _Unpicklable("a lock inside")

    with pytest.raises(bg.BackgroundError, match=r"(?s)a failing call failed.*a lock inside"):
        bg.start(fails, "a failing call").result()


def test_a_child_that_dies_without_a_result_is_an_error():
    forked = bg.start(lambda: os._exit(3), "a dying call")
    with pytest.raises(bg.BackgroundError, match="died without a result"):
        forked.result()


def test_kill_stops_a_running_child_and_reaps_it():
    forked = bg.start(lambda: time.sleep(60), "a long call")
    assert not forked.done()
    forked.kill()
    forked.kill()  # idempotent
    with pytest.raises(ChildProcessError):
        os.waitpid(forked.pid, 0)  # already reaped


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux's")
def test_the_child_dies_with_its_parent():
    """A training killed mid-evaluation leaves no child behind to write into its run."""
    script = (
        "import time; from tendon_walker_env.training import background as bg\n"
        "forked = bg.start(lambda: time.sleep(60), 'orphan')\n"
        "print(forked.pid, flush=True); time.sleep(60)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            state = open(f"/proc/{child}/stat").read().rpartition(")")[2].split()[0]
        except FileNotFoundError:
            return
        if state == "Z":  # dead, awaiting its reaper
            return
        time.sleep(0.01)
    pytest.fail(f"the child {child} outlived its parent")
