"""`FrankaLoop`: a `Controller` or a whole `Team` on Franka arms, one thread, on the robots' clock::

    with FrankaArm("127.0.0.2") as arm:
        controller = Controller(arm.robot)
        loop = FrankaLoop(controller, arm, reference=Circle(center, 0.03, plane="xy", rate=1.0))
        log = loop.run(duration=5.0)
    print(log.summary())

libfranka's calls block (readOnce waits for the next state, about 1 ms) and hold the GIL, so the
loop has no deadlines and no sleeps of its own: each cycle reads the next state of every arm in
turn, evaluates the target once at the robot time t (the sum of the first arm's `Duration`s since
the motion started; never the wall clock), and answers every arm with its command
(`FrankaArm.write`: the total torque within B, the robot's gravity removed, the rate limited).
Several arms are interleaved in this one thread, leaders and followers of a team alike.

Targets are those of `ControlLoop` (`as_loop_target`): a `Controller` with `reference=`, a
team-like object with `compute_torques(t, states)`, or a `LoopTarget`. Before the motions start
the target is evaluated once on the last states read (t = 0), so that the compiled law and a
team's evaluation are loaded before the robots wait for commands (`warm_up=False` skips that for
a target with memory, e.g. a filter, that must not see the extra call).

An adaptive controller's energy balance (`control/adaptation/law.py`) starts with the motions
(the warm-up's torque is never applied), and each cycle it is given the torque the robot reports
it applied over the period before (`FrankaArm.applied_torque`: its tau_J_d plus the gravity the
command was sent without) in place of the one computed: the rate limit, the robot's clipping and
a command the robot missed make them differ. Where the rate limit or the clip changes the torque
sent, the law's tracking step after the robot applied it is left out (`AdaptiveLaw.sent`; the
robot applies a command over the period after the next state, COMMAND_DELAY).

A row of the log is a cycle whose commands were all sent (a late cycle's row has no command).
Ending the run (the log is kept in every case, as `loop.log` and in `log_path` when given):

- the duration or the number of cycles reached, or `stop()`: every arm ramps to zero added torque
  at the rate limit and ends its motion (`motion_finished`);
- Ctrl-C (KeyboardInterrupt): the same, and the log is returned (`stop_reason`);
- a late cycle: a state that came more than `late_after` seconds of robot time after the one
  before (this process was too slow; the robot held the previous command that long): the same,
  `stop_reason = "late"`;
- a lost connection or a motion the robot aborted: the other arms ramp down, the failed one is
  sent zero torque with `motion_finished` once, and `RobotInterfaceError` is raised (one line
  naming the address), after the log is complete;
- any other exception (a wrong torque from the target, ...): the arms ramp down and it is re-raised.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ... import validate
from ...errors import ConfigurationError, RobotInterfaceError, StateError
from .. import LoopTarget, as_loop_target
from .arm import FrankaArm, finish_motions
from .command import PERIOD
from .log import FrankaLog, Recorder, check_log_path

LATE_AFTER = 0.02
"""[s] of robot time between two states after which a cycle is late (20 periods)."""
COMMAND_DELAY = 1
"""[periods] The robot applies a command over the period after the next state (the state after
next reports it as tau_J_d; measured on franky-sim)."""


def check_late_after(value: Any, key: str = "late_after") -> float:
    """`late_after` [s] of robot time: longer than the robots' cycle (a state comes every PERIOD,
    so a shorter bound would call every cycle late).

    Raises:
        ConfigurationError: Not a number, or not above PERIOD (keyed `key`).
    """
    late = validate.positive(value, key, hint="[s] of robot time, e.g. 0.02")
    if late <= PERIOD * (1 + 1e-9):
        raise validate.invalid(key, f"{late:g} s is not longer than the robots' {PERIOD:g} s cycle, so every cycle "
                                    f"would be late; give e.g. {LATE_AFTER:g} ({round(LATE_AFTER / PERIOD)} cycles)", value)
    return late


class FrankaLoop:
    """Runs a target over Franka arms on the robots' clock (module docstring).

    Args:
        target: A `Controller` (with `reference=`), a team-like object with
            `compute_torques(t, states)`, or a `LoopTarget`.
        arms: The `FrankaArm` of a controller, or one arm per team member (in the team's order).
        reference: The reference of a `Controller` target.
        late_after: [s] of robot time between two states after which the cycle is late and the run ends.
        log_path: Write the log to this .npz file at the end of every run (checked now).
        warm_up: Evaluate the target once at t = 0 before the motions start.

    Raises:
        ConfigurationError: A bad target, arms that do not fit it, a bad option or log path.
    """

    def __init__(self, target: Any, arms: FrankaArm | Sequence[FrankaArm], *, reference: Any = None,
                 late_after: float = LATE_AFTER, log_path: str | os.PathLike[str] | None = None,
                 warm_up: bool = True) -> None:
        self.arms: list[FrankaArm] = [arms] if isinstance(arms, FrankaArm) else list(arms)
        if not self.arms or not all(isinstance(a, FrankaArm) for a in self.arms):
            raise ConfigurationError("FrankaLoop needs a FrankaArm, or one FrankaArm per team member", key="arms",
                                     value=arms)
        addresses = [a.address for a in self.arms]
        if len(set(addresses)) != len(addresses):
            raise ConfigurationError(f"the arms' addresses {addresses} repeat; give each robot once", key="arms",
                                     value=addresses)
        self.target: LoopTarget = as_loop_target(target, reference, [a.dof for a in self.arms])
        self._controllers = self.target.controllers()  # told what was applied (module docstring)
        dofs = [a.dof for a in self.arms]
        if self.target.dofs != dofs:
            raise ConfigurationError(f"the target drives robots of {self.target.dofs} joints and the arms have {dofs}; "
                                     "give one arm per robot, in the team's order", key="arms", value=dofs)
        if len(self._controllers) != len(dofs):
            raise ConfigurationError(f"the target's controllers() gives {len(self._controllers)} entries for "
                                     f"{len(dofs)} robots; return one per robot (None where it has no Controller)",
                                     key="target", value=len(self._controllers))
        self.late_after = check_late_after(late_after)
        self.log_path = check_log_path(log_path) if log_path is not None else None
        self.warm_up = bool(warm_up)
        self._stop_requested = False
        self.log: FrankaLog | None = None

    def stop(self) -> None:
        """End the running loop after the current cycle (the arms then ramp down)."""
        self._stop_requested = True

    def run(self, duration: float | None = None, *, cycles: int | None = None) -> FrankaLog:
        """Run until `duration` [s] of robot time, `cycles` cycles, `stop()`, Ctrl-C or a late cycle.

        Args:
            duration: Cycles run while the robot time t < duration [s]; None: no limit.
            cycles: The number of cycles to run (each answers one state per arm).

        Returns:
            The `FrankaLog` (also `self.log`).

        Raises:
            ConfigurationError: A bad duration or cycle count.
            RobotInterfaceError: A robot was lost or aborted the motion (after the log is complete).
            StateError: The target returned a torque of the wrong size or with non-finite entries.
        """
        limit_t = math.inf if duration is None else validate.positive(duration, "duration", hint="[s], e.g. 5.0")
        limit_k = math.inf if cycles is None else validate.integer(cycles, "cycles", minimum=1)
        self._stop_requested = False
        log = FrankaLog(rate_hz=1.0 / PERIOD, watchdog="finish", late_after=self.late_after / PERIOD,
                        addresses=[a.address for a in self.arms])
        self.log = log
        recorder = Recorder()
        error: BaseException | None = None
        try:
            if self.warm_up:
                self.target.compute_torques(0.0, [a.read() for a in self.arms])
            for arm in self.arms:
                arm.start()
            for controller in self._controllers:  # the warm-up's torque was never applied
                if controller is not None and controller.adaptive is not None:
                    controller.adaptive.restart()
            log.stop_reason = self._cycles(limit_t, limit_k, recorder)
        except KeyboardInterrupt:
            log.stop_reason = "KeyboardInterrupt"
        except RobotInterfaceError as exc:
            log.stop_reason, log.error, error = "robot failed", str(exc), exc
        except BaseException as exc:
            log.stop_reason, error = f"exception: {type(exc).__name__}", exc
        finally:
            recorder.finish(log, len(self.arms))
            try:
                log.ramp_cycles = finish_motions(self.arms)
            except RobotInterfaceError as exc:
                log.error = log.error or str(exc)
                error = error or exc
            if self.log_path is not None:
                self._save(log, error)
        if error is not None:
            raise error
        return log

    def _save(self, log: FrankaLog, error: BaseException | None) -> None:
        assert self.log_path is not None
        try:
            log.save(self.log_path)
        except Exception as failure:
            if error is None:
                raise
            error.add_note(f"FrankaLoop: writing the log to {self.log_path} failed too: {failure}")

    def _cycles(self, limit_t: float, limit_k: float, recorder: Recorder) -> str:
        arms, target = self.arms, self.target
        clock = time.perf_counter
        start_wall = clock()
        k = 0
        while k < limit_k and not self._stop_requested:
            for arm in arms:
                arm.step()
            wake = clock()
            t = arms[0].time
            if t >= limit_t:
                return "completed"
            states = [arm.read() for arm in arms]
            late = k > 0 and max(arm.elapsed for arm in arms) > self.late_after
            if late:
                torques = [np.full(arm.dof, np.nan) for arm in arms]
                ready = done = wake
            else:
                for arm, controller in zip(arms, self._controllers):  # what the robot applied since
                    if controller is not None and controller.adaptive is not None and k > 0:
                        controller.adaptive.held(arm.applied_torque)
                torques = self._checked(target.compute_torques(t, states))
                ready = clock()
                for arm, tau, controller in zip(arms, torques, self._controllers, strict=True):
                    sent = arm.write(tau)
                    if controller is not None and controller.adaptive is not None:  # the rate limit's deficit
                        controller.adaptive.sent(sent + arm.command.gravity, delay=COMMAND_DELAY)
                done = clock()
            self._record(recorder, k, t, wake - start_wall, ready - wake, done - wake, late, states, torques)
            if late:
                return "late"
            k += 1
        return "stopped" if self._stop_requested else "completed"

    def _record(self, recorder: Recorder, k: int, t: float, wake: float, compute: float, busy: float, late: bool,
                states: list[tuple[np.ndarray, np.ndarray]], torques: list[np.ndarray]) -> None:
        row: dict[str, Any] = {"cycle": round(t / PERIOD), "t": t, "wake": wake, "latency": busy, "compute": compute,
                               "busy": busy, "late": late, "skipped": max(arm.skipped for arm in self.arms)}
        for i, (arm, (q, qd), tau) in enumerate(zip(self.arms, states, torques)):
            state = arm.state
            row.update({f"q/{i}": q, f"qd/{i}": qd, f"tau_computed/{i}": tau, f"tau_sent/{i}": arm.command.sent,
                        f"robot_time/{i}": arm.time, f"pose/{i}": arm.pose, f"tau_J/{i}": state.tau_J,
                        f"tau_J_d/{i}": state.tau_J_d, f"gravity/{i}": arm.command.gravity})
        recorder.put(row)

    def _checked(self, torques: Any) -> list[np.ndarray]:
        try:
            returned = [np.asarray(tau, dtype=float) for tau in torques]
        except (TypeError, ValueError):
            returned = []
        if len(returned) != len(self.arms):
            raise StateError(f"the target returned {len(returned)} torques for {len(self.arms)} arms; compute_torques "
                             "must return one array per robot", value=len(returned))
        for arm, tau in zip(self.arms, returned):
            if tau.shape != (arm.dof,) or not np.all(np.isfinite(tau)):
                raise StateError(f"robot at {arm.address}: the target returned the torque {tau}; give {arm.dof} finite "
                                 "values [N m]", robot=arm.robot.name, value=tau)
        return returned
