"""A fixed-rate loop for user code: read the state, compute the torques, send them.

Example::

    loop = ControlLoop(controller, read_state, send_torque, rate_hz=1000.0, reference=circle)
    log = loop.run(duration=5.0)
    print(log.summary())

Each cycle k has the absolute deadline t_0 + k T (T = 1 / rate_hz; no drift: the deadlines do
not depend on how long earlier cycles took). At the deadline the loop calls `read_state()`,
the target's `compute_torques(k T, states)` and `send_torque(...)`. The time handed to the
target is the cycle's nominal time k T (references are sampled on the grid); the log keeps the
measured times.

Timing and the watchdog
-----------------------
- *latency*: the time from the deadline to the moment the torque is ready (waking up, reading
  the state, computing). A cycle is **late** when its latency exceeds `late_after * T`; its
  torque is stale and the watchdog policy replaces it (watchdog.py: "hold" or "zero").
- *skipped*: when a cycle overruns so much that later deadlines are more than `late_after * T`
  in the past, those cycles are not run (no burst of catch-up commands); the next cycle runs at
  the first deadline that still can be met, and the log counts the deadlines skipped, those
  after the last cycle of `run(cycles=N)` included (loop_log.py: `cycles + skipped_deadlines`
  is the number of deadlines that passed).
- *period*: the time between consecutive wake-ups; *jitter* = period - T (per skipped deadline
  one more T is expected).

Stopping
--------
On Ctrl-C (KeyboardInterrupt, raised anywhere: in `read_state`, in the target, while waiting)
the loop sends zero torque and returns the log (`stop_reason = "KeyboardInterrupt"`). On any
other exception it sends zero torque and re-raises; the partial log is `loop.log`. At the end of
a normal run it also sends zero torque (a torque held after the loop ended is never safe to
assume). `loop.stop()` (e.g. from another thread or from the user's functions) ends the run
after the current cycle.

Targets (targets.py): a `Controller` with `reference=`, a team-like object with
`compute_torques(t, states)`, or any `LoopTarget`. An adaptive controller's energy balance
(`control/adaptation/law.py`) starts with the run and is given the torque sent (shaped, or the
watchdog's), not the one computed; a torque the shaper's limit or the watchdog held off the law's
leaves the next tracking step out (`AdaptiveLaw.sent`).

Warm up before `run()`: the first `Controller.compute` loads the compiled law (tens to hundreds
of milliseconds), which would make the first cycle late and skip the deadlines after it; call
the controller once on the initial state first.

The clock and the sleep function are injectable (`clock=`, `sleep=`) so tests and simulations
can run the loop deterministically on a fake clock.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .. import validate
from ..control.shaping import CommandShaper
from ..errors import ConfigurationError, StateError
from .loop_log import LoopLog, Recorder
from .targets import as_loop_target
from .watchdog import Policy, Watchdog

__all__ = ["ControlLoop"]

MAX_PREALLOCATED = 1 << 20  # log rows allocated up front for a run of known length (more grow on demand)


class ControlLoop:
    """Calls `read_state`, the target and `send_torque` at a fixed rate (module docstring).

    Args:
        target: A `Controller` (with `reference=`), a team-like object with
            `compute_torques(t, states)`, or a `LoopTarget`.
        read_state: Returns (q, qd) for one controller, a list of (q, qd) for a team.
        send_torque: Receives the torque (one array, or a list for a team) [N m]; it gets copies.
        rate_hz: The loop rate [Hz]: a finite number > 0 (not a boolean).
        reference: The reference of a `Controller` target.
        watchdog: "hold" (send the previous torque again) or "zero" on a late cycle.
        late_after: A cycle is late when its torque is ready more than late_after * T after its
            deadline; 0 < late_after <= 1.
        shaping: Optional `CommandShaper` per robot (or one for a single robot), applied to the
            computed torque with dt = the time since the previous torque was sent; it is not
            advanced on late cycles (reset to zero under the "zero" policy). For a robot driven
            by a `Controller` it needs that controller's bound B, and S of (2) follows it
            (`Controller.shape`).
        dofs: The number of joints per robot of a team-like target without `members`.
        busy_wait_s: Sleep until this long before each deadline, then spin on the clock (better
            wake-up precision, costs CPU; needs a clock that advances by itself). Default 0.
        clock: Returns the time [s] (monotonic); default `time.perf_counter`.
        sleep: Sleeps for a duration [s]; default `time.sleep`.

    Raises:
        ConfigurationError: A bad rate, policy, threshold, target or shaper.
    """

    def __init__(
        self,
        target: Any,
        read_state: Callable[[], Any],
        send_torque: Callable[[Any], Any],
        rate_hz: float,
        *,
        reference: Any = None,
        watchdog: Policy = "hold",
        late_after: float = 0.5,
        shaping: CommandShaper | Sequence[CommandShaper | None] | None = None,
        dofs: Sequence[int] | None = None,
        busy_wait_s: float = 0.0,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], Any] = time.sleep,
    ) -> None:
        rate = validate.positive(rate_hz, "rate_hz", hint="the loop rate [Hz], e.g. rate_hz=1000.0")
        spin = validate.non_negative(busy_wait_s, "busy_wait_s", hint="a time [s] before each deadline, e.g. 0.0002")
        if not (callable(read_state) and callable(send_torque) and callable(clock) and callable(sleep)):
            raise ConfigurationError("read_state, send_torque, clock and sleep must be callables", key="read_state")
        self.target = as_loop_target(target, reference, dofs)
        self.read_state, self.send_torque = read_state, send_torque
        self.rate_hz, self.period = rate, 1.0 / rate
        self.dofs = self.target.dofs
        self.guard = Watchdog(watchdog, late_after, self.period, self.dofs, shaping, self.target.controllers())
        self.watchdog, self.late_after, self.busy_wait_s = watchdog, self.guard.late_after, spin
        self.shaping = self.guard.shaping
        self._clock, self._sleep = clock, sleep
        self._computed = [np.zeros(n) for n in self.dofs]
        self._stop_requested = False
        self.log: LoopLog | None = None

    def stop(self) -> None:
        """Ask the running loop to end after the current cycle (zero torque is then sent)."""
        self._stop_requested = True

    # ------------------------------------------------------------------ run
    def run(self, duration: float | None = None, *, cycles: int | None = None) -> LoopLog:
        """Run until `duration` [s] (cycles k with k T < duration), `cycles` cycles, `stop()` or Ctrl-C.

        Args:
            duration: How long to run [s]; None: until stopped (with `cycles` None too).
            cycles: The number of cycle slots (deadlines) to run, skipped ones included: the log's
                `deadlines` is this number, its `cycles` those run.

        Returns:
            The `LoopLog` (also kept as `self.log`).

        Raises:
            ConfigurationError: A bad duration or cycle count.
            StateError: The target returned a torque of the wrong size or with non-finite entries
                (after zero torque was sent).
            Exception: Whatever `read_state`, the target or `send_torque` raised, after zero
                torque was sent.
        """
        limit = self._cycle_limit(duration, cycles)
        self._stop_requested = False
        self.guard.reset()
        for controller in self.guard.controllers:  # a warm-up's torque was never applied
            if controller is not None and controller.adaptive is not None:
                controller.adaptive.restart()
        log = LoopLog(rate_hz=self.rate_hz, watchdog=self.watchdog, late_after=self.late_after)
        self.log = log
        recorder = Recorder(min(limit, MAX_PREALLOCATED) if limit is not None else 4096)
        try:
            self._cycles(limit, recorder)
            log.stop_reason = "stopped" if self._stop_requested else "completed"
        except KeyboardInterrupt:
            log.stop_reason = "KeyboardInterrupt"
            recorder.finish(log)
            self._send_zero(None)
            return log
        except BaseException as exc:
            log.stop_reason = f"exception: {type(exc).__name__}"
            recorder.finish(log)
            self._send_zero(exc)
            raise
        recorder.finish(log)
        self._send_zero(None)
        return log

    def _cycle_limit(self, duration: float | None, cycles: int | None) -> int | None:
        if cycles is not None:
            return validate.integer(cycles, "cycles", minimum=1)
        if duration is None:
            return None
        seconds = validate.positive(duration, "duration", hint="how long to run [s], e.g. duration=5.0")
        return max(1, math.ceil(seconds * self.rate_hz - 1e-9))

    def _wait_until(self, deadline: float) -> None:
        clock, sleep, spin = self._clock, self._sleep, self.busy_wait_s
        while True:
            remaining = deadline - clock()
            if remaining <= 0.0:
                return
            if remaining > spin:
                sleep(remaining - spin)

    def _cycles(self, limit: int | None, recorder: Recorder) -> None:
        clock, T, guard = self._clock, self.period, self.guard
        target, single = self.target, self.target.single
        t0 = clock()
        k, skipped = 0, 0
        while (limit is None or k < limit) and not self._stop_requested:
            deadline = t0 + k * T
            self._wait_until(deadline)
            wake = clock()
            raw = self.read_state()
            states = [raw] if single else list(raw)
            start = clock()
            torques = target.compute_torques(k * T, states)
            ready = clock()
            self._store_computed(torques)
            late = guard.is_late(ready - deadline)
            sent = guard.torques(k, self._computed, late)
            for controller, torque, shaper in zip(guard.controllers, sent, guard.shaping):  # the adaptive laws
                if controller is not None and controller.adaptive is not None:
                    controller.adaptive.held(torque)  # the balance: what is sent
                    if late or (shaper is not None and shaper.limited):  # a torque held off the law's
                        controller.adaptive.sent(torque)
            copies = [s.copy() for s in sent]
            self.send_torque(copies[0] if single else copies)
            done = clock()
            recorder.put(
                {"cycle": k, "t": k * T, "wake": wake - t0, "latency": ready - deadline, "compute": ready - start,
                 "busy": done - wake, "late": late, "skipped": skipped},
                states, self._computed, sent,
            )
            # the next deadline that can still be met; the ones in between are skipped
            k_next = k + 1
            behind = clock() - (t0 + k_next * T) - guard.threshold
            if behind > 0.0:
                k_next += math.ceil(behind / T)
            recorder.passed(k_next if limit is None else min(k_next, limit))
            skipped = k_next - k - 1
            k = k_next

    def _store_computed(self, torques: Any) -> None:
        try:
            returned = list(torques)
        except TypeError:
            returned = [None]
        if len(returned) != len(self.dofs):
            raise StateError(f"the target returned {len(returned)} torques for {len(self.dofs)} robots; "
                             "compute_torques must return one array per robot", value=len(returned))
        for i, (tau, buffer) in enumerate(zip(returned, self._computed)):
            arr = np.asarray(tau, dtype=float)
            if arr.shape != buffer.shape:
                raise StateError(f"robot {i}: the target returned a torque of shape {arr.shape}, expected "
                                 f"{buffer.shape}", value=arr)
            if not np.all(np.isfinite(arr)):
                raise StateError(f"robot {i}: the target returned non-finite torques {arr}; zero torque was sent",
                                 value=arr)
            buffer[:] = arr

    def _send_zero(self, error: BaseException | None) -> None:
        """Send zero torque; a second Ctrl-C during the send is retried once. A failure is raised
        (or noted on `error`, which the caller re-raises)."""
        self.guard.zero()
        zero = [np.zeros(n) for n in self.dofs]
        payload = zero[0] if self.target.single else zero
        for attempt in range(2):
            try:
                self.send_torque(payload)
                return
            except KeyboardInterrupt:
                if attempt == 1:
                    raise
            except Exception as failure:
                if error is None:
                    raise
                error.add_note(f"ControlLoop: sending zero torque after the error failed too: {failure!r}")
                return
