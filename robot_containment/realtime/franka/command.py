"""The torque a Franka is sent: the bound B on the total joint torque, gravity removed, rate limited.

The robot adds its own gravity compensation G(q) to the torque it is sent, and checks the rate of
what it is sent (1000 N m/s per joint). The controller's output is the *total* joint torque, so
for each cycle k, with the measured q_k (docs: mathematics, "A real arm's command")::

    u_k   = S_B(tau_k)                           the total torque, clipped to [-B, B] (eq. 2)
    w*_k  = u_k - G(q_k)                         what the robot must add to its G(q_k)
    w_k   = R(S_L(w*_k))                         TorqueRateLimiter: |w_k - a_k| <= r T
    sent: w_k;  the joints then carry w_k + G(q_k)

where a_k is the command the robot reports it applied last (libfranka's tau_J_d), or w_{k-1}
when none is given: as libfranka's `limitRate`, the step is taken from what the robot uses, so a
command that arrived late (the robot held the one before) or was replaced by the next one never
lets the robot's torque jump by more than r T per period.

S_L clips to the largest torque the robot accepts in a command (L, the URDF's effort limits by
default: franky-sim clips at +-87 / +-12 N m). The total stays within B exactly whenever the rate
limiter is inactive. When it acts, the total lies between a_k + G(q_k) and u_k, so
|w_k + G(q_k)| <= B holds as long as gravity changed by less than r T since the command a_k (an
arm would need |dG/dq qd| > 1000 N m/s); S_L moves the total towards G, so it keeps the bound
whenever |G| <= B. Where |G_i(q)| > B_i, no total torque within B holds the joint up: u_i = +-B_i,
the robot is sent B_i - G_i and the joint sinks until |G_i| < B_i (the paper's condition
Omega < B, `GravityBoundWarning`, rules this out).

The rate limiter advances by one robot period T per command, also after states were skipped.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ... import validate
from ...control.shaping import TorqueRateLimiter
from ...errors import ConfigurationError, StateError
from ...model.robot import Robot

PERIOD = 1e-3
"""[s] The robot's control period (FCI runs at 1 kHz)."""
MAX_TORQUE_RATE = 1000.0
"""[N m/s] The largest torque rate a Franka accepts per joint."""


class TorqueCommand:
    """Turns the total joint torque the controller wants into the torque a Franka is sent.

    Args:
        robot: The arm's model (its gravity is what the robot is assumed to add).
        torque_limit: B [N m] on the total joint torque, scalar or per joint; None: the URDF's
            effort limits.
        command_limit: L [N m], the largest commanded torque the robot accepts, scalar or per joint;
            None: the URDF's effort limits.
        max_rate: r [N m/s] per joint (the robot's 1000 N m/s by default).

    Raises:
        ConfigurationError: A non-positive bound or rate, a size that does not fit the robot, or a
            B above a joint's effort limit.
    """

    def __init__(self, robot: Robot, *, torque_limit: ArrayLike | None = None, command_limit: ArrayLike | None = None,
                 max_rate: ArrayLike = MAX_TORQUE_RATE) -> None:
        self.robot = robot
        effort = robot.effort_limits
        self.limiter = TorqueRateLimiter(effort if command_limit is None else command_limit, max_rate=max_rate,
                                         dof=robot.dof)
        self._bound = effort.copy() if torque_limit is None else validate.scalar_or_vector(
            torque_limit, "torque_limit", robot.dof, positive=True)
        above = np.flatnonzero(self._bound > effort * (1 + 1e-12))
        if above.size:
            j = int(above[0])
            raise ConfigurationError(
                f"robot '{robot.name}': torque_limit {self._bound[j]:g} N m on joint '{robot.joint_names[j]}' is above "
                f"its effort limit {effort[j]:g} N m, the most the robot's joint applies, so |tau| <= B would not be "
                "what the arm gets; give at most the effort limits (the default)", robot=robot.name,
                joint=robot.joint_names[j], key="torque_limit", value=float(self._bound[j]))
        self.gravity = np.zeros(robot.dof)  # G(q) of the last command [N m]
        self.total = np.zeros(robot.dof)  # u, S_B of the last torque asked for [N m]
        self.sent = np.zeros(robot.dof)  # w, the last command [N m]

    @property
    def torque_limit(self) -> np.ndarray:
        """B [N m] per joint (a copy)."""
        return self._bound.copy()

    @property
    def command_limit(self) -> np.ndarray:
        """L [N m] per joint (a copy)."""
        return self.limiter.torque_limit

    def reset(self) -> None:
        """Start from zero added torque (the robot holding only its gravity), as at a motion's start."""
        self.limiter.reset()
        self.sent[:] = 0.0

    def command(self, tau: np.ndarray, q: np.ndarray, applied: np.ndarray | None = None) -> np.ndarray:
        """The torque to send [N m] for the total joint torque `tau` [N m] at the measured q [rad].

        Args:
            tau: The total joint torque the controller wants [N m].
            q: The measured joint positions [rad].
            applied: The command the robot applied last (its tau_J_d) [N m]; None: the last one sent.

        Returns:
            `self.sent` (overwritten by the next call).

        Raises:
            StateError: `tau` has the wrong size or a non-finite entry (the limiter is unchanged).
        """
        tau = np.asarray(tau, dtype=float)
        if tau.shape != self.sent.shape or not np.all(np.isfinite(tau)):
            raise StateError(f"robot '{self.robot.name}': the torque to send is {tau} (shape {tau.shape}); give "
                             f"{self.robot.dof} finite values [N m]", robot=self.robot.name, value=tau)
        np.clip(tau, -self._bound, self._bound, out=self.total)
        self.gravity[:] = self.robot.gravity(q)
        self._start_from(applied)
        return self.limiter.apply(self.total - self.gravity, PERIOD, out=self.sent)

    def ramp_to_zero(self, applied: np.ndarray | None = None) -> np.ndarray:
        """The next command on the way to zero at the rate limit, from `applied` (see `command`).

        Returns:
            `self.sent`; all zero once the ramp has arrived.
        """
        self._start_from(applied)
        return self.limiter.apply(np.zeros_like(self.sent), PERIOD, out=self.sent)

    def _start_from(self, applied: np.ndarray | None) -> None:
        if applied is not None:
            self.limiter.reset(applied)
