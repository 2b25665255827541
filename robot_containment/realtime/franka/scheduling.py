"""The calling thread's scheduling policy, which libfranka changes and never sets back.

Constructing a libfranka ``Robot`` sets the calling thread to SCHED_FIFO at the highest priority
whenever the process may (root, or a realtime group), whatever its ``RealtimeConfig``: ``kIgnore``
only stops it from failing where that is not allowed. A thread left there runs before everything
else on its core whenever it is busy, and every process it starts afterwards inherits the policy
(a browser, a study's workers, a simulator). Measured on a 2-core machine: after a Franka test had
connected, Chromium and its Playwright driver ran at SCHED_FIFO 99, spun, and starved the test
runner, its timeout thread included, until the run was killed.

So `FrankaArm` keeps the thread's scheduling from before the connection (`Scheduling.of_thread`)
and restores it: at once for ``realtime="ignore"`` (no realtime scheduling is wanted: a simulated
robot's process must not be preempted by the controller's loop), and when the arm is closed for
``realtime="enforce"`` (the loop keeps libfranka's priority while the arm is in use).
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass


@dataclass(frozen=True)
class Scheduling:
    """A thread's scheduling policy and priority (Linux; elsewhere nothing is read or set).

    Attributes:
        thread: The thread's native id.
        policy: Its policy (``os.SCHED_OTHER``, ``os.SCHED_FIFO``, ...), or None where the platform
            has no per-thread scheduling calls.
        priority: Its static priority (0 for the time-sharing policies).
    """

    thread: int
    policy: int | None
    priority: int

    @classmethod
    def of_thread(cls) -> Scheduling:
        """The calling thread's scheduling."""
        thread = threading.get_native_id()
        if not hasattr(os, "sched_getscheduler"):
            return cls(thread, None, 0)
        return cls(thread, os.sched_getscheduler(thread), os.sched_getparam(thread).sched_priority)

    def restore(self) -> None:
        """Set the thread back to this policy and priority (lowering a priority is always allowed;
        a thread that has ended is left alone)."""
        if self.policy is None:
            return
        try:
            os.sched_setscheduler(self.thread, self.policy, os.sched_param(self.priority))
        except ProcessLookupError:
            pass
