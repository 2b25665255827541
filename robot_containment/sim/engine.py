"""The team's closed loop as one compiled integrator with Pinocchio called from a tight loop.

Per evaluation (an RK4 stage, or one call of `Team.commands`):
1. the compiled stepper forms the stage state and the analytic references;
2. Python calls crba, computeGeneralizedGravity and computeCoriolisMatrix for every robot on
   views of the stage state (each algorithm once per robot);
3. per block of the team's evaluation order, the stepper evaluates the laws (the followers'
   references from their neighbours' task points, velocities and accelerations), and Python calls
   `aba` for the block's plants; a cyclic block repeats laws + aba under the stepper's Newton
   update until the neighbours' accelerations agree to `CYCLE_TOLERANCE`;
4. the stepper stores the stage derivative.
Python-evaluated pieces (user references, time-varying weights, non-quadratic sub-tasks) run as
hooks between 1 and 3. Logging and the RK4 combination are the stepper's.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from ..control.kernel.binding import LOG_NAMES, stepper
from ..errors import ConfigurationError, DivergenceError, RobotContainmentWarning, StateError
from .integrators import Integrator, make_integrator
from .plant import COULOMB_VELOCITY, PinocchioPlant
from .result import RobotLog

CYCLE_TOLERANCE = 1e-10  # [m/s^2] agreement of guessed and actual task accelerations in a cycle
CYCLE_ITERATIONS = 50
MODE_CONTINUOUS, MODE_CONTROL, MODE_HOLD = 0, 1, 2


class TeamEngine:
    """The compiled closed loop of a team (module docstring).

    Args:
        team: The `Team`.
        rows: Rows of the logs.
        dt: [s] The integration step.
        integrator: An `Integrator` or its name ("rk4", "heun", "euler").

    Attributes:
        x: The state [q_1, qd_1, ..., q_K, qd_K, W_1..W_K, D_1..D_K].
        logs: One `RobotLog` per member (arrays the stepper writes).
        plants: The plant of every member.
    """

    def __init__(self, team: Any, rows: int, dt: float, integrator: "str | Integrator" = "rk4") -> None:
        self.team = team
        self.integrator = make_integrator(integrator)
        members = team.members
        self.plants = [m.plant if m.plant is not None else PinocchioPlant.from_robot(m.robot) for m in members]
        for member, plant in zip(members, self.plants):
            if not isinstance(plant, PinocchioPlant):
                raise ConfigurationError(f"robot '{member.name}': the integrator needs a PinocchioPlant (ODE plant), "
                                         f"got {type(plant).__name__}", robot=member.name, key="plant")
        offsets, offset = [], 0
        for member in members:
            offsets.append(offset)
            offset += 2 * member.robot.dof
        K = len(members)
        self.offsets = offsets
        self.storage_offset = offset
        self.size = offset + 2 * K
        self.x = np.zeros(self.size)
        self.xs = np.zeros(self.size)
        self.k = np.zeros((self.integrator.stages, self.size))
        self.logs = [self._allocate_log(m, rows) for m in members]
        self.references = [np.zeros((3, m.robot.task_dim)) for m in members]
        self.weights = {f.name: np.zeros((3, len(team.neighbours[f.name]))) for f in team.followers}
        self._views = [(self.xs[o : o + m.robot.dof], self.xs[o + m.robot.dof : o + 2 * m.robot.dof])
                       for m, o in zip(members, offsets)]
        self.hooks: list[Callable[[float], None]] = []
        specs = []
        for k, member in enumerate(members):
            specs.append(self._member_spec(k, member))
        blocks = tuple((tuple(b.members), b.cyclic) for b in team.blocks)
        self.stepper = stepper({
            "members": tuple(specs), "state_size": self.size, "rows": rows, **self.integrator.kernel_spec(),
            "storage_offset": self.storage_offset, "dt": float(dt), "coulomb_velocity": COULOMB_VELOCITY,
            "x": self.x, "xs": self.xs, "k": self.k, "blocks": blocks,
        })
        self._pinocchio = []
        for member, (q, qd) in zip(members, self._views):
            model, data = member.robot.model, member.robot.data
            self._pinocchio += [(pin.crba, (model, data, q)), (pin.computeGeneralizedGravity, (model, data, q)),
                                (pin.computeCoriolisMatrix, (model, data, q, qd))]
        self._aba = [[(pin.aba, (self.plants[k].model, self.plants[k].data, *self._views[k], self.plants[k].tau))
                      for k in b.members] for b in team.blocks]
        self._all_aba = [call for calls in self._aba for call in calls]
        self._blocks = [(b, calls, block.cyclic) for b, (calls, block) in enumerate(zip(self._aba, team.blocks))]
        self._warned_cycle = False

    # ------------------------------------------------------------ set-up
    def _allocate_log(self, member: Any, rows: int) -> RobotLog:
        robot, ctrl = member.robot, member.controller
        n, m = robot.dof, robot.task_dim
        widths = {"q": n, "qd": n, "tau_cmd": n, "tau_applied": n, "limit_active": n, "X": m, "X_ref": m, "e": m,
                  "edot": m}
        arrays = {name: np.zeros((rows, widths[name])) if name in widths else np.zeros(rows) for name in LOG_NAMES}
        return RobotLog(name=member.name, role=member.role, torque_limit=ctrl.torque_limit.copy(),
                        lower_limit=robot.lower_limits, upper_limit=robot.upper_limits, **arrays)

    def _member_spec(self, k: int, member: Any) -> dict[str, Any]:
        team, plant, ref = self.team, self.plants[k], self.references[k]
        harmonic = None
        neighbours: tuple[int, ...] = ()
        weights = None
        if member.role == "leader":
            form = member.reference.harmonic_form()
            if form is not None:
                harmonic = np.ascontiguousarray(form, dtype=float)
            else:
                self.hooks.append(lambda t, r=member.reference, out=ref: r.sample_into(t, out))
        else:
            neighbours = tuple(team.index[n] for n in team.neighbours[member.name])
            weights = self.weights[member.name]
            schedule = team.weights[member.name]
            constant = schedule.constant_value()
            if constant is not None:
                weights[0] = constant
            else:
                self.hooks.append(lambda t, w=schedule, out=weights: w.sample_into(t, out))
        if member.controller.python_subtasks:
            q, qd = self._views[k]
            self.hooks.append(lambda t, c=member.controller, q=q, qd=qd: c.evaluate_python_subtasks(q, qd, t))
        log = self.logs[k]
        return {
            "law": member.controller.law.law, "offset": self.offsets[k],
            "acceleration": 0 if team.leader_acceleration == "model" else 1,
            "tau_plant": plant.tau, "ddq": plant.ddq, "viscous": plant.viscous, "coulomb": plant.coulomb,
            "ref": ref, "harmonic": harmonic, "neighbours": neighbours, "weights": weights,
            "logs": tuple(getattr(log, name) for name in LOG_NAMES),
        }

    # ------------------------------------------------------------ state
    def set_state(self, states: Sequence[tuple[Any, Any]]) -> None:
        """Write [(q, qd), ...] (team order) into the state, validated."""
        members = self.team.members
        if len(states) != len(members):
            raise ConfigurationError(f"{len(states)} states for {len(members)} robots {[m.name for m in members]}",
                                     value=len(states))
        for member, offset, (q, qd) in zip(members, self.offsets, states):
            member.robot.check_state(q, qd)
            n = member.robot.dof
            self.x[offset : offset + n] = q
            self.x[offset + n : offset + 2 * n] = qd

    def initial_state(self) -> None:
        """The members' q0, qd0 and zero storage integrals."""
        self.x[:] = 0.0
        self.set_state([(m.q0, m.qd0) for m in self.team.members])

    # ------------------------------------------------------------ evaluation
    def evaluate(self, stage: int, t: float, mode: int) -> None:
        """One evaluation at stage `stage` of the current step, time t [s] (module docstring)."""
        st = self.stepper
        st.stage(stage, t)
        for call, args in self._pinocchio:
            call(*args)
        for hook in self.hooks:
            hook(t)
        for b, abas, cyclic in self._blocks:
            status = st.laws(b, mode)
            if status:
                self._status(b, t)
            for call, args in abas:
                call(*args)
            if cyclic:
                self._iterate_cycle(b, abas, mode, t)
        st.derivative(stage)

    def hold(self, stage: int, t: float) -> None:
        """A stage between control instants: the held torques, no controller evaluation."""
        st = self.stepper
        st.stage(stage, t)
        st.held()
        for call, args in self._all_aba:
            call(*args)
        st.derivative(stage)

    def _iterate_cycle(self, b: int, abas: list, mode: int, t: float) -> None:
        st = self.stepper
        for _ in range(CYCLE_ITERATIONS):
            if st.cycle(b) <= CYCLE_TOLERANCE:
                return
            if st.laws(b, mode):
                self._status(b, t)
            for call, args in abas:
                call(*args)
        if not self._warned_cycle:
            self._warned_cycle = True
            names = [self.team.members[k].name for k in self.team.blocks[b].members]
            warnings.warn(RobotContainmentWarning(
                f"followers {names}: the accelerations of their cycle did not agree to {CYCLE_TOLERANCE:g} m/s^2 after "
                f"{CYCLE_ITERATIONS} Newton steps at t = {t:.4f} s (torques saturate or the plant differs from the "
                "model); the followers' feed-forward is approximate there", robot=names[0]), stacklevel=3)

    def _status(self, b: int, t: float) -> None:
        for k in self.team.blocks[b].members:
            member = self.team.members[k]
            ctrl = member.controller
            status = int(ctrl.law.signal("status"))
            if status:
                q, qd = self._views[k]
                try:
                    ctrl.handle_status(status, q, qd, self.references[k], t)
                except StateError as exc:
                    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
                        raise DivergenceError(str(exc), robot=member.name) from exc
                    raise

    def advance(self, t_next: float, dt: float) -> None:
        """x <- x(t + dt); raises `DivergenceError` naming the robots whose state diverged."""
        if self.stepper.advance():
            return
        bad = [m.name for m, o in zip(self.team.members, self.offsets)
               if not np.all(np.isfinite(self.x[o : o + 2 * m.robot.dof]))]
        raise DivergenceError(
            f"the closed loop diverged at t = {t_next:.6g} s: the state of robot '{bad[0]}'"
            f"{' (and ' + ', '.join(repr(b) for b in bad[1:]) + ')' if len(bad) > 1 else ''} became non-finite; "
            f"reduce the step dt (now {dt:g} s) or the gains", robot=bad[0] if bad else None, value=dt)

    def log(self, row: int, held: bool) -> None:
        """Write the last stage-0 evaluation into log row `row`."""
        self.stepper.log(row, held)

    # ------------------------------------------------------------ user calls
    def commands(self, t: float, states: Sequence[tuple[Any, Any]]) -> list[np.ndarray]:
        """Every member's qdd [rad/s^2] at time t for the states (the team's `commands`)."""
        saved = self.x.copy()
        self.set_state(states)
        try:
            self.evaluate(0, float(t), MODE_CONTINUOUS)
        finally:
            self.x[:] = saved
        return [np.array(p.ddq) for p in self.plants]

    def references_copy(self) -> list[np.ndarray]:
        """Each member's (X_ref, Xd_ref, Xdd_ref) of the last evaluation."""
        return [r.copy() for r in self.references]
