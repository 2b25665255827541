"""The closed loop of a team, integrated with a fixed step; a `Result` of arrays (SPEC sections 3, 6).

Signals are logged at the step times t_k = k dt, k = 0..N (not at intermediate stages).
The storage function (11) is logged as V(t) = sum_k [1/2 phi^T M phi + 1/2 P^T Phi P
+ 1/2 e^T Lambda e + W_k(t)], with W_k and the dissipation integral D_k integrated as extra
states by the same integrator, so that V(t) - V(0) + sum_k D_k(t) is ~0 (the balance of (15)).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigurationError
from ..sim.integrators import Integrator, StateLayout, make_integrator
from ..team.graph import Team


@dataclass
class RobotLog:
    """One robot's signals at the step times; arrays have N + 1 rows."""

    name: str
    role: str  # "leader" or "follower"
    torque_limit: np.ndarray  # [N m]
    lower_limit: np.ndarray  # [rad]
    upper_limit: np.ndarray  # [rad]
    q: np.ndarray
    qd: np.ndarray
    X: np.ndarray  # [m]
    X_ref: np.ndarray  # [m]
    e: np.ndarray  # [m]
    edot: np.ndarray  # [m/s]
    tau_cmd: np.ndarray  # [N m]
    tau_applied: np.ndarray  # [N m]
    kinetic_storage: np.ndarray  # 1/2 phi^T M phi
    potential_storage: np.ndarray  # 1/2 P^T Phi P + 1/2 e^T Lambda e
    storage_integral: np.ndarray  # W(t)
    dissipation_integral: np.ndarray  # integral of e^T dP/de Phi P + edot^T Lambda edot
    upsilon: np.ndarray  # Theorem 1's Upsilon integrand, per step
    manipulability: np.ndarray
    damping: np.ndarray

    @property
    def storage(self) -> np.ndarray:
        """This robot's term of V(t) (eq. 11)."""
        return self.kinetic_storage + self.potential_storage + self.storage_integral


@dataclass
class Result:
    t: np.ndarray  # [s]
    robots: list[RobotLog]
    dt: float  # [s]
    integrator: str
    control_period: float | None  # [s] None for continuous-time control
    wall_time_s: float = 0.0
    leader_weights: np.ndarray | None = None  # a(t) per step, (N + 1, n_leaders)

    @property
    def V(self) -> np.ndarray:
        """The storage function (11) of the whole team."""
        return sum(r.storage for r in self.robots)

    @property
    def balance_residual(self) -> np.ndarray:
        """V(t) - V(0) + integral of the dissipation: 0 along exact solutions (15)."""
        V = self.V
        return V - V[0] + sum(r.dissipation_integral for r in self.robots)

    def robot(self, name: str) -> RobotLog:
        for r in self.robots:
            if r.name == name:
                return r
        raise KeyError(f"no robot '{name}' in this result; robots are {[r.name for r in self.robots]}")

    @property
    def leaders(self) -> list[RobotLog]:
        return [r for r in self.robots if r.role == "leader"]

    @property
    def follower(self) -> RobotLog | None:
        return next((r for r in self.robots if r.role == "follower"), None)


class ClosedLoop:
    """The team's stacked state and its derivative: [q_1, qd_1, ..., q_K, qd_K, W_1..W_K, D_1..D_K]."""

    def __init__(self, team: Team) -> None:
        self.team = team
        self.slices = []
        offset = 0
        positions, velocities = [], []
        for member in team.members:
            nq, nv = member.robot.model.nq, member.robot.dof
            qs, vs = slice(offset, offset + nq), slice(offset + nq, offset + nq + nv)
            self.slices.append((qs, vs))
            positions += list(range(qs.start, qs.stop))
            velocities += list(range(vs.start, vs.stop))
            offset += nq + nv
        K = len(team.members)
        self.storage_index = offset + np.arange(K)
        self.dissipation_index = offset + K + np.arange(K)
        self.size = offset + 2 * K
        self.layout = StateLayout(np.array(positions), np.array(velocities))
        self.held: list[np.ndarray] | None = None
        self.steps = [m.controller.step for m in team.members]
        # where each controller keeps dW/dt and the dissipation in its output buffer
        self._rates = [(m.controller._out, m.controller._layout["storage_rate"], m.controller._layout["dissipation"])
                       for m in team.members]

    def initial_state(self) -> np.ndarray:
        x = np.zeros(self.size)
        for member, (qs, vs) in zip(self.team.members, self.slices):
            x[qs], x[vs] = member.q0, member.qd0
        return x

    def states(self, x: np.ndarray):
        return [(x[qs], x[vs]) for qs, vs in self.slices]

    def derivative(self, t: float, x: np.ndarray) -> np.ndarray:
        """dx/dt with the controllers evaluated at (t, x), or the held torques if any."""
        states = self.states(x)
        qdds = self.team.commands_validated(t, states) if self.held is None else self.team.held_dynamics(states, self.held)
        xdot = np.empty_like(x)
        for (qs, vs), qdd, (_, qd), (out, rate, dissipation), w, d in zip(
            self.slices, qdds, states, self._rates, self.storage_index, self.dissipation_index
        ):
            xdot[qs] = qd
            xdot[vs] = qdd
            xdot[w] = out[rate]
            xdot[d] = out[dissipation]
        return xdot


def _allocate_logs(team: Team, steps: int) -> list[RobotLog]:
    logs = []
    rows = steps + 1
    for member, role in zip(team.members, team.roles):
        robot, ctrl = member.robot, member.controller
        n, m = robot.dof, robot.task_dim
        logs.append(
            RobotLog(
                name=member.name, role=role, torque_limit=ctrl.torque_limit.copy(),
                lower_limit=robot.lower_limits, upper_limit=robot.upper_limits,
                q=np.zeros((rows, robot.model.nq)), qd=np.zeros((rows, n)), X=np.zeros((rows, m)),
                X_ref=np.zeros((rows, m)), e=np.zeros((rows, m)), edot=np.zeros((rows, m)),
                tau_cmd=np.zeros((rows, n)), tau_applied=np.zeros((rows, n)),
                kinetic_storage=np.zeros(rows), potential_storage=np.zeros(rows),
                storage_integral=np.zeros(rows), dissipation_integral=np.zeros(rows),
                upsilon=np.zeros(rows), manipulability=np.zeros(rows), damping=np.zeros(rows),
            )
        )
    return logs


def _log(loop: ClosedLoop, logs: list[RobotLog], k: int, x: np.ndarray, held_cmd) -> None:
    for i, (log, member, (qs, vs), step, ref) in enumerate(
        zip(logs, loop.team.members, loop.slices, loop.steps, loop.team.references)
    ):
        log.q[k], log.qd[k] = x[qs], x[vs]
        log.X[k] = member.robot._X
        log.X_ref[k] = ref[0]
        log.e[k], log.edot[k] = step.e, step.edot
        if held_cmd is None:
            log.tau_cmd[k], log.tau_applied[k] = step.tau_cmd, step.tau_applied
        else:
            log.tau_cmd[k], log.tau_applied[k] = held_cmd[i], loop.held[i]
        log.kinetic_storage[k] = step.kinetic_storage
        log.potential_storage[k] = step.potential_storage
        log.storage_integral[k] = x[loop.storage_index[i]]
        log.dissipation_integral[k] = x[loop.dissipation_index[i]]
        log.upsilon[k] = step.upsilon
        log.manipulability[k] = step.manipulability
        log.damping[k] = step.damping


def simulate(
    team: Team,
    duration: float,
    dt: float = 1e-3,
    integrator: str | Integrator = "rk4",
    control_period: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_step: Callable[[int, float, Result], None] | None = None,
    callback_every: int = 1,
) -> Result:
    """Integrate the team's closed loop from t = 0 to `duration` [s] with step `dt` [s].

    integrator     -- 'rk4' (default; controller at every stage) or 'euler' (semi-implicit)
    control_period -- sample-and-hold digital control: the torque computed every
                      `control_period` [s] (a multiple of dt) is held in between
    progress       -- called as progress(k, N) about every 1 % of the steps
    on_step        -- called as on_step(k, t_k, result) every `callback_every` steps
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise ConfigurationError(f"dt = {dt} s must be > 0")
    if not (duration > 0 and math.isfinite(duration)):
        raise ConfigurationError(f"duration = {duration} s must be > 0")
    steps = int(round(duration / dt))
    if abs(steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise ConfigurationError(f"duration {duration} s is not a whole number of steps dt = {dt} s; adjust one")
    ratio = None
    if control_period is not None:
        ratio = int(round(control_period / dt))
        if ratio < 1 or abs(ratio * dt - control_period) > 1e-9 * control_period:
            raise ConfigurationError(
                f"control period {control_period} s must be a whole multiple of dt = {dt} s (e.g. {max(ratio, 1) * dt:g})"
            )
    stepper = make_integrator(integrator) if isinstance(integrator, str) else integrator
    loop = ClosedLoop(team)
    logs = _allocate_logs(team, steps)
    t_grid = np.arange(steps + 1) * dt
    result = Result(t=t_grid, robots=logs, dt=dt, integrator=stepper.name, control_period=control_period)
    weights = team.follower.weights if team.follower is not None else None
    if weights is not None:
        result.leader_weights = np.zeros((steps + 1, weights.count))
    report_every = max(1, steps // 100)
    held_cmd = None
    x = loop.initial_state()
    start = time.perf_counter()
    for k in range(steps + 1):
        t = t_grid[k]
        loop.held = None
        k1 = loop.derivative(t, x)
        if ratio is not None:
            if k % ratio == 0:  # a control instant: k1 already used the torques latched here
                held_cmd = [s.tau_cmd.copy() for s in loop.steps]
                held = [s.tau_applied.copy() for s in loop.steps]
                loop.held = held
            else:
                loop.held = held
                k1 = loop.derivative(t, x)
        _log(loop, logs, k, x, held_cmd)
        if weights is not None:
            result.leader_weights[k] = weights.sample(t)[0]
        if on_step is not None and k % callback_every == 0:
            on_step(k, t, result)
        if progress is not None and (k % report_every == 0 or k == steps):
            progress(k, steps)
        if k == steps:
            break
        x = stepper.step(loop.derivative, t, x, dt, k1, loop.layout)
        if not np.all(np.isfinite(x)):
            raise FloatingPointError(f"the closed loop diverged at t = {t_grid[k + 1]:.4f} s (non-finite state)")
    result.wall_time_s = time.perf_counter() - start
    return result
