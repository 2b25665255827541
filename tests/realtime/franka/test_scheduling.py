"""libfranka raises the thread that connects to SCHED_FIFO at the highest priority and never sets
it back (`realtime/franka/scheduling.py`); a process it starts afterwards inherits that. Measured
before the arm restored it: the test thread was at SCHED_FIFO 99 after connecting, and a Chromium
started later by the viewer tests spun at that priority and starved the test runner."""

import os
import subprocess
import sys
import threading

import pytest

pytest.importorskip("pylibfranka", reason="the [franka] extra is not installed")
pytest.importorskip("franky_sim", reason="the [franka] extra is not installed")

from conftest import register

from robot_containment.realtime.franka import FrankaArm, SimulatedFrankas
from robot_containment.realtime.franka.scheduling import Scheduling

CHILD = "import os; print(os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)"


def _scheduling():
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority


def _child_scheduling():
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, check=True).stdout.split()
    return int(out[0]), int(out[1])


@pytest.mark.slow
def test_a_connection_and_a_motion_leave_the_threads_scheduling_and_its_children_as_they_were():
    before = _scheduling()
    with SimulatedFrankas(1) as sim:
        register(sim.process.pid)
        with FrankaArm(sim.addresses[0]) as arm:  # realtime="ignore": no realtime scheduling wanted
            assert _scheduling() == before
            arm.start()
            arm.step()
            assert _scheduling() == before
            assert _child_scheduling() == before  # what a browser or a worker started now would run at
            arm.finish()
    assert _scheduling() == before


def test_a_threads_scheduling_is_restored_from_another_thread():
    """`Scheduling` names the thread by its native id: the arm may be closed from another thread
    than the one that connected (a time-sharing policy changed and set back, which needs no
    privilege)."""
    seen = {}
    changed, restore = threading.Event(), threading.Event()

    def worker():
        seen["scheduling"] = Scheduling.of_thread()
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
        changed.set()
        restore.wait(10)
        seen["after"] = _scheduling()

    thread = threading.Thread(target=worker)
    thread.start()
    assert changed.wait(10)
    scheduling = seen["scheduling"]
    assert os.sched_getscheduler(scheduling.thread) == os.SCHED_BATCH
    scheduling.restore()
    restore.set()
    thread.join(10)
    assert seen["after"] == (scheduling.policy, scheduling.priority) == (os.SCHED_OTHER, 0)
