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
hooks between 1 and 3. Logging and the RK4 combination are the stepper's. At a control instant
the adaptive laws of the members that adapt (`sim/adaptive.py`) update their estimates once the
held torques are known; under continuous control
they integrate their estimates with the state (their stage values before 2, their rates after 3).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from functools import partial
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import ConfigurationError, DivergenceError, GraphError, RobotContainmentWarning, StateError
from ..kernel.binding import DIVERGED, MODE_CONTINUOUS, MODE_CONTROL, MODE_HOLD, StepperMember, log_arrays, stepper
from . import diagnosis
from .adaptive import AdaptiveMember, adaptive_law
from .integrators import Integrator, make_integrator
from .options import check_sampled
from .plant import COULOMB_VELOCITY, OdePlant, PinocchioPlant, Plant, check_plant_step
from .result import RobotLog

if TYPE_CHECKING:
    from ..control.controller import Controller
    from ..control.estimation import DerivativeEstimator
    from ..team.graph import Leader, Member, Team

CYCLE_TOLERANCE = 1e-10  # [m/s^2] agreement of guessed and actual task accelerations in a cycle
CYCLE_ITERATIONS = 50
# The smallest leader weight per follower with which cycles of 3, 5, 10 and 50 paper-sim followers
# (each led by one leader, the rest on the next follower) ran; 0.4 is refused within 1.5 ms.
CYCLE_LEADER_WEIGHT = 0.45


class TeamEngine:
    """The compiled closed loop of a team (module docstring).

    Args:
        team: The `Team`.
        plants: An `OdePlant` per member (team order); None: each controller's own model
            (`PinocchioPlant.from_robot`).
        rows: Rows of the logs.
        dt: [s] The integration step.
        integrator: An `Integrator` or its name ("rk4", "heun", "euler").
        control_period: [s] The sample-and-hold period (None: continuous control); needed by
            sensor noise, control delay, command shaping and estimated accelerations.
        sensor_noise: {"q": std [rad], "qd": std [rad/s], "seed": int}: Gaussian noise on the states
            the controllers read at control instants (the plants and the logs keep the true state).
        control_delay: The torque computed at a control instant is applied `control_delay` periods
            later (the first command is applied until then).
        acted_on: The plants the members act on when they are not `plants` (stepped plants, which
            advance themselves; None for a real arm): where the adaptive laws' true parameters
            come from.
        integrate_estimates: Under continuous control, integrate the adaptive laws' estimates
            with the state (`sim/adaptive.py`; the ODE loop of `simulate`); otherwise adapting
            controllers need sample-and-hold control.

    Attributes:
        x: The state [q_1, qd_1, ..., q_K, qd_K, W_1..W_K, D_1..D_K].
        logs: One `RobotLog` per member (arrays the stepper writes).
        plants: The plant of every member.
    """

    def __init__(self, team: Team, plants: Sequence[OdePlant] | None, rows: int, dt: float,
                 integrator: str | Integrator = "rk4", *, control_period: float | None = None,
                 sensor_noise: dict[str, float] | None = None, control_delay: int = 0,
                 acted_on: Sequence[Plant | None] | None = None, integrate_estimates: bool = False) -> None:
        self.team = team
        self.integrator = make_integrator(integrator)
        self.control_period, self.dt = control_period, float(dt)
        members = team.members
        check_sampled(control_period, sensor_noise=sensor_noise is not None, control_delay=control_delay,
                      shaping=any(m.controller.shaping is not None for m in members),
                      estimated=team.leader_acceleration == "estimated")
        self.plants = list(plants) if plants is not None else [PinocchioPlant.from_robot(m.robot) for m in members]
        for member, plant in zip(members, self.plants):
            check_plant_step(plant, member.name, member.robot.joint_names, member.q0, self.dt, self.integrator)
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
        self.held_cmd = [np.zeros(m.robot.dof) for m in members]
        self.held_applied = [np.zeros(m.robot.dof) for m in members]
        self.task_velocity = [np.zeros(m.robot.task_dim) for m in members]
        self.estimate = [np.zeros(m.robot.task_dim) for m in members]
        self.shapers = [m.controller.shaping for m in members]
        self._estimators = self._make_estimators()
        self._noise = None
        if sensor_noise is not None:
            self._noise = (np.random.default_rng(int(sensor_noise.get("seed", 0))), float(sensor_noise.get("q", 0.0)),
                           float(sensor_noise.get("qd", 0.0)))
        self._delay: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in members]
        self.control_delay = int(control_delay)
        self._adapting = [k for k, m in enumerate(members) if m.controller.adaptation is not None]
        self._special = (self._noise is not None or self.control_delay > 0 or bool(self._adapting)
                         or any(s is not None for s in self.shapers))
        self.weights = {f.name: np.zeros((3, len(team.neighbours[f.name]))) for f in team.followers}
        self._views = [(self.xs[o : o + m.robot.dof], self.xs[o + m.robot.dof : o + 2 * m.robot.dof])
                       for m, o in zip(members, offsets)]
        self.hooks: list[Callable[[float], None]] = []
        specs = []
        for k, member in enumerate(members):
            specs.append(self._member_spec(k, member))
        blocks = [(tuple(b.members), b.cyclic) for b in team.blocks]
        self.stepper = stepper(specs, self.integrator, blocks, x=self.x, xs=self.xs, k=self.k,
                               storage_offset=self.storage_offset, rows=rows, dt=float(dt),
                               coulomb_velocity=COULOMB_VELOCITY)
        self._pinocchio = []
        for member, (q, qd) in zip(members, self._views):
            model, data = member.robot.model, member.robot.data
            self._pinocchio += [(pin.crba, (model, data, q)), (pin.computeGeneralizedGravity, (model, data, q)),
                                (pin.computeCoriolisMatrix, (model, data, q, qd))]
        self._aba = [[self.plants[k].dynamics(*self._views[k]) for k in b.members] for b in team.blocks]
        coupled = team.leader_acceleration == "model"
        self._blocks = [(b, calls, block.cyclic and coupled, [k for k in block.members if self._estimators[k] is not None])
                        for b, (calls, block) in enumerate(zip(self._aba, team.blocks))]
        self._warned_cycle = False
        self._exact = [all(self.plants[k].matches(team.members[k].robot.model) and k not in self._adapting
                           for k in block.members) for block in team.blocks]
        acted = list(acted_on) if acted_on is not None else self.plants
        self._integrate = integrate_estimates and control_period is None
        self.adaptive = [self._adaptive_member(k, rows, acted[k]) for k in self._adapting]
        self._integrated = self.adaptive if self._integrate else []

    def _make_estimators(self) -> list[DerivativeEstimator | None]:
        """A task-acceleration estimator for every member some follower reads with
        leader_acceleration = "estimated": filtered differences of its task velocity J qd."""
        team = self.team
        estimators: list[DerivativeEstimator | None] = [None] * len(team.members)
        if team.leader_acceleration != "estimated":
            return estimators
        from ..control.estimation import DerivativeEstimator

        read = {n for f in team.followers for n in team.neighbours[f.name]}
        for k, member in enumerate(team.members):
            if member.name in read:
                period = float(cast(float, self.control_period))  # not None: checked in __init__
                estimators[k] = DerivativeEstimator(member.robot.task_dim, period, team.acceleration_cutoff)
        return estimators

    # ------------------------------------------------------------ set-up
    def _adaptive_member(self, k: int, rows: int, plant: Plant | None) -> AdaptiveMember:
        """The adaptive law of member k acting on `plant` (`sim/adaptive.py`); its log joins the member's."""
        member, offset = self.team.members[k], self.offsets[k]
        n = member.robot.dof
        step = member.controller.step
        adaptive = AdaptiveMember(adaptive_law(member, self.control_period, self._integrate),
                                  (self.x[offset : offset + n], self.x[offset + n : offset + 2 * n]),
                                  (step.phi, step.zeta, step.zetadot), plant, rows, (*self._views[k], step.tau_applied),
                                  (np.array(self.integrator.a), np.array(self.integrator.b)), self.dt)
        self.logs[k].adaptation = adaptive.log
        return adaptive

    def _allocate_log(self, member: Member, rows: int) -> RobotLog:
        robot, ctrl = member.robot, member.controller
        n, m = robot.dof, robot.task_dim
        arrays = log_arrays(rows, n, m)
        return RobotLog(name=member.name, role=member.role, torque_limit=ctrl.torque_limit.copy(),
                        lower_limit=robot.lower_limits, upper_limit=robot.upper_limits,
                        joint_names=tuple(robot.joint_names), **cast("dict[str, Any]", arrays))

    def _member_spec(self, k: int, member: Member) -> StepperMember:
        team, plant, ref = self.team, self.plants[k], self.references[k]
        harmonic = None
        neighbours: tuple[int, ...] = ()
        weights = None
        if member.role == "leader":
            reference = cast("Leader", member).reference
            assert reference is not None  # Leader.__post_init__ checked it
            form = reference.harmonic_form()
            if form is not None:
                harmonic = np.ascontiguousarray(form, dtype=float)
            else:
                self.hooks.append(partial(reference.sample_into, out=ref))
        else:
            neighbours = tuple(team.index[n] for n in team.neighbours[member.name])
            weights = self.weights[member.name]
            schedule = team.weights[member.name]
            constant = schedule.constant_value()
            if constant is not None:
                weights[0] = constant
            else:
                self.hooks.append(partial(schedule.sample_into, out=weights))
        if member.controller.python_subtasks:
            q, qd = self._views[k]

            def python_subtasks(t: float, c: Controller = member.controller, q: np.ndarray = q, qd: np.ndarray = qd) -> None:
                c.evaluate_python_subtasks(q, qd, t)

            self.hooks.append(python_subtasks)
        return StepperMember(
            law=member.controller.law, offset=self.offsets[k], acceleration=team.leader_acceleration,
            held_cmd=self.held_cmd[k], held_applied=self.held_applied[k],
            task_velocity=self.task_velocity[k], estimate=self.estimate[k],
            tau_plant=plant.tau, ddq=plant.ddq, viscous=plant.viscous, coulomb=plant.coulomb,
            ref=ref, harmonic=harmonic, neighbours=neighbours, weights=weights, logs=self.logs[k],
        )

    # ------------------------------------------------------------ state
    def set_state(self, states: Sequence[tuple[ArrayLike, ArrayLike]]) -> None:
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
        self.set_state([(m.q0, cast(np.ndarray, m.qd0)) for m in self.team.members])  # qd0: set by Member

    # ------------------------------------------------------------ evaluation
    def evaluate(self, stage: int, t: float, mode: int) -> None:
        """One evaluation at stage `stage` of the current step, time t [s] (module docstring)."""
        st = self.stepper
        st.stage(stage, t)
        integrated = self._integrated if mode == MODE_CONTINUOUS else []
        for adaptive in integrated:  # the stage's estimates into the models before Pinocchio reads them
            adaptive.stage(stage)
        for call, args in self._pinocchio:
            call(*args)
        for hook in self.hooks:
            hook(t)
        for b, abas, cyclic, estimated in self._blocks:
            status = st.laws(b, mode)
            if status:
                self._status(b, t)
            for call, args in abas:
                call(*args)
            if cyclic:
                self._iterate_cycle(b, abas, mode, t)
            if estimated and mode == MODE_CONTROL:
                for k in estimated:
                    cast("DerivativeEstimator", self._estimators[k]).update(self.task_velocity[k], out=self.estimate[k])
        for adaptive in integrated:
            adaptive.stage_rate(stage)
        st.derivative(stage)

    def control_instant(self, t: float) -> None:
        """Stage 0 at a control instant of sample-and-hold control: the controllers read the
        (noisy) state, their commands are shaped and delayed, the adaptive laws update with the
        torques now held, then the plants get the held torques at the true state (which is what is
        logged)."""
        if not self._special:
            self.evaluate(0, t, MODE_CONTROL)
            return
        if self._noise is not None:
            rng, sigma_q, sigma_qd = self._noise
            true = self.x.copy()
            for member, offset in zip(self.team.members, self.offsets):
                n = member.robot.dof
                self.x[offset : offset + n] += sigma_q * rng.standard_normal(n)
                self.x[offset + n : offset + 2 * n] += sigma_qd * rng.standard_normal(n)
            try:
                self._control_laws(t)
            finally:
                self.x[:] = true
        else:
            self._control_laws(t)
        shaped: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # the limited torque and the law's, per member
        for k, shaper in enumerate(self.shapers):
            if shaper is not None:  # S (2) after the shaper: |held_applied| <= B
                controller = self.team.members[k].controller
                controller.shape(self.held_cmd[k], float(cast(float, self.control_period)), self.held_applied[k],
                                 shaper)  # set: __init__
                if controller.adaptive is not None and shaper.limited:
                    shaped[k] = (self.held_applied[k].copy(), controller.saturation.apply(self.held_cmd[k]))
            if self.control_delay:
                queue = self._delay[k]
                queue.append((self.held_cmd[k].copy(), self.held_applied[k].copy()))
                cmd, applied = queue.pop(0) if len(queue) > self.control_delay else queue[0]
                self.held_cmd[k][:], self.held_applied[k][:] = cmd, applied
        for k, adaptive in zip(self._adapting, self.adaptive):
            adaptive.update(self.held_applied[k])
            if k in shaped:  # a limited torque pauses the tracking step after it acts (`AdaptiveLaw.sent`)
                adaptive.law.sent(*shaped[k], delay=self.control_delay)
        self.evaluate(0, t, MODE_HOLD)

    def _control_laws(self, t: float) -> None:
        """The laws of a control instant at the state the controllers read."""
        self.evaluate(0, t, MODE_CONTROL)
        for adaptive in self.adaptive:
            adaptive.read()

    def _iterate_cycle(self, b: int, abas: list[tuple[Callable[..., Any], tuple[Any, ...]]], mode: int, t: float) -> None:
        """Newton steps on the cycle's accelerations until they agree to CYCLE_TOLERANCE (the
        stepper's `cycle`); refuses a cycle whose accelerations are not unique (module docstring)."""
        st = self.stepper
        for i in range(CYCLE_ITERATIONS):
            residual, orientation, stalled = st.cycle(b, i == 0)
            if residual <= CYCLE_TOLERANCE:
                if orientation <= 0 and self._exact[b]:
                    raise self._ill_posed(b, t, "the solution found has det(dR/dy) <= 0, so there are others")
                return
            if stalled:
                break
            if st.laws(b, mode):
                self._status(b, t)
            for call, args in abas:
                call(*args)
        if self._exact[b]:
            raise self._ill_posed(b, t, f"{CYCLE_ITERATIONS} damped Newton steps found none: the residual stalls "
                                        "between pieces of opposite orientation")
        if not self._warned_cycle:
            self._warned_cycle = True
            names = [self.team.members[k].name for k in self.team.blocks[b].members]
            warnings.warn(RobotContainmentWarning(
                f"followers {names}: the accelerations of their cycle did not agree to {CYCLE_TOLERANCE:g} m/s^2 after "
                f"{CYCLE_ITERATIONS} Newton steps at t = {t:.4f} s (the plants differ from the controllers' models); the "
                "followers' feed-forward is approximate there", robot=names[0]), stacklevel=3)

    def _ill_posed(self, b: int, t: float, finding: str) -> GraphError:
        """The error of a cycle whose accelerations are not determined by the state (`team/graph.py`)."""
        names = [self.team.members[k].name for k in self.team.blocks[b].members]
        return GraphError(
            f"followers {names} at t = {t:.6g} s: the accelerations of their cycle are not well defined ({finding}): each "
            "follower's feed-forward takes its neighbours' accelerations, which take its own, and under torque "
            "saturation this loop has a gain above 1, so the closed loop is ill-posed whatever dt; give each follower of "
            f"the cycle more weight on leaders or on followers outside the cycle ({CYCLE_LEADER_WEIGHT:g} or more ran "
            "for the paper's arms in cycles of 3 to 50), or set leader_acceleration = 'omit' or 'estimated'", robot=names[0],
            key="neighbours", value=names)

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
                    state = np.concatenate([q, qd])
                    if not np.all(np.isfinite(state)) or np.abs(state).max() > 1e6:
                        raise self._diverged([k], t, self.dt, f"robot '{member.name}' reached |q, qd| = "
                                                              f"{np.abs(state).max():.3g}") from exc
                    overflow = diagnosis.reference_overflow(member.name, self.references[k], t)
                    if overflow is not None:
                        raise StateError(overflow, robot=member.name, key="reference",
                                         value=self.references[k].copy()) from exc
                    raise

    def advance(self, t_next: float, dt: float) -> None:
        """x <- x(t + dt); raises `DivergenceError` naming the robots whose state diverged."""
        if self.stepper.advance():
            for adaptive in self._integrated:
                adaptive.finish_step()
            return
        K = len(self.team.members)

        def diverged(values: np.ndarray) -> bool:
            return bool(not np.all(np.isfinite(values)) or np.abs(values).max() >= DIVERGED)

        bad = [k for k, (m, o) in enumerate(zip(self.team.members, self.offsets))
               if diverged(self.x[o : o + 2 * m.robot.dof])
               or diverged(self.x[[self.storage_offset + k, self.storage_offset + K + k]])]
        names = [self.team.members[k].name for k in bad]
        others = f" (and {', '.join(repr(n) for n in names[1:])})" if len(names) > 1 else ""
        raise self._diverged(bad, t_next, dt, f"the state of robot '{names[0]}'{others} became non-finite or absurdly "
                                              "large")

    def _diverged(self, members: list[int], t: float, dt: float, what: str) -> DivergenceError:
        """The error of a divergence of `members` at t [s]: the cause a smaller dt does not fix
        when there is one (`sim/diagnosis.py`), else the advice to reduce dt or the gains."""
        causes = []
        for k in members:
            member = self.team.members[k]
            early = diagnosis.initial_velocity(member, dt) if t <= diagnosis.EARLY_STEPS * dt * (1 + 1e-9) else None
            causes.append(early or diagnosis.workspace(member.name, member.robot, self.references[k][0], np.array([t])))
        cause = next((c for c in causes if c is not None), None)
        advice = cause or (f"reduce the step dt (now {dt:g} s) or the gains (the controllers' DiscreteTimeWarning says "
                           "which)")
        name = self.team.members[members[0]].name if members else None
        return DivergenceError(f"the closed loop diverged at t = {t:.6g} s: {what}; {advice}", robot=name, value=dt,
                               cause="dt" if cause is None else "input")

    def log(self, row: int, held: bool) -> None:
        """Write the last stage-0 evaluation into log row `row`."""
        self.stepper.log(row, held)
        for adaptive in self.adaptive:
            adaptive.record(row)
