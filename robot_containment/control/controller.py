"""The bounded-input task-space controller of eq. (6)-(8) for one robot (docs/specification.rst, "The law").

Example::

    robot = Robot.load("panda", "panda_hand_tcp", "xyz", locked_joints=[...])
    controller = Controller(robot)                      # gains sized for a 1 ms loop, limits kept
    step = controller.compute(q, qd, x_ref, xd_ref, xdd_ref)
    send(step.tau_applied)                              # S(tau_cmd) of (2); step.tau_cmd is (8)

Defaults from the start state. Without `q_reference` the controller is sized at the state it
starts from: the first `compute` (or `reset(q)`, or the q0 of a team member) fixes q_reference
to that q, and the posture the default sub-task holds, the default gains (`Gains.for_robot`)
and the sampled-time check are evaluated there. `reset()` forgets it: the next start state
sizes them again. With `q_reference` given they are fixed at construction. Pinocchio's
neutral configuration is never used.

The same class drives leaders and followers: only the reference differs. The law itself is the
compiled kernel (`kernel/`); this class validates, owns the constants, calls
Pinocchio's algorithms (crba, computeGeneralizedGravity, computeCoriolisMatrix: each once per
step) and turns the kernel's status into errors and warnings.

Joint-limit guard (default on for joints with finite URDF limits). Near a limit the guard makes
the joint a task row of highest priority: when joint j is beyond its boundary b_j (a margin
inside the limit) and the law without the guard would move it further out, the law is solved
with column j of J removed and zeta_j = -(q_j - b_j), and the torque gains the row's term
-(dP(e_j) Phi_j P(e_j) + Lambda_j qd_j) with e_j = q_j - b_j. While the reduced Jacobian has full
rank the task is still tracked exactly and the paper's storage function, extended by the limit
rows, decreases between guard switches (the guarantee of Theorem 1 holds for the extended task);
at a switch V jumps by the logged `storage_jump`. When the reduced task is singular (task and
limit conflict) the limit wins: the task rows are damped, and a `JointLimitWarning` names the joint.

Velocity guard (the same guard, on for joints with a positive finite URDF velocity limit v_j).
When the reference velocity zeta_j of a free joint would exceed v_bar_j = speed_fraction v_j
(0.8 by default) in magnitude, joint j becomes a velocity row: the law is solved with column j
of J removed and zeta_j = sign(zeta_j) v_bar_j (constant, so zetadot_j = 0 exactly), until no
free joint exceeds its bound. The task equation J zeta = Xd_ref - e still holds while the reduced
Jacobian has full rank, so the storage function decreases between switches exactly as without
the row (a velocity row adds no term to V), and V jumps at a switch by the logged
`storage_jump`. qd follows zeta through the Sigma loop (phi = qd - zeta decays), so the joint
velocity stays near v_bar_j, below the URDF limit by the margin 1 - speed_fraction. The rows are
chosen anew at every control instant from zeta without them; `step.limit_active` is +-2 there.
A torque-rate limit is not in a URDF: `rate_limit=` names it (e.g. "franka").
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any, cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import validate
from ..errors import (
    ConfigurationError,
    StateError,
)
from ..kernel.binding import LawBinding
from ..model.robot import Robot
from .adaptation import Adaptation, AdaptiveLaw, ParameterEstimate
from .defaults import RATE_LIMITS, default_singularity_policy, default_subtask, rate_limit_of
from .defaults import checked as _checked
from .diagnostics import WarningMemory, at_time, check_gravity_bound, check_sampled_stability, one_line, report_status
from .gains import Gains, SampledStability, deprecated_phi, per_entry
from .inputs import normalised_inputs
from .nonlinearity import Atan, Nonlinearity
from .policies import JointLimitGuard, SingularityPolicy
from .saturation import Saturation
from .shaping import CommandShaper, ShapingChain, TorqueRateLimiter
from .step import SCALARS, SIGNALS, ControlStep
from .subtasks import SubTask

_STARTED_ATTRIBUTES = frozenset({"phi_gain", "lam", "sigma", "subtask", "singularity", "python_subtasks", "law", "step",
                                 "sampled_stability", "_q", "_qd", "_ref", "_evaluate"})


class Controller:
    """Eq. (6)-(8) with saturation (2) and the joint-limit guard, for one robot.

    Args:
        robot: The `Robot` (its Pinocchio model is the controller's model).
        gains: A `Gains`; default `Gains.for_robot(robot, control_period, q=q_reference)`.
        phi_gain: Phi, positive, scalar or one per task axis (overrides `gains`).
        lam: Lambda, positive, scalar or one per task axis (overrides `gains`).
        sigma: Sigma, positive, scalar or one per joint (overrides `gains`).
        torque_limit: B [N m], scalar or per joint; None takes the URDF effort limits.
        nonlinearity: P (default `Atan(1)`).
        subtask: The null-space `SubTask`; None: `default_subtask` (hold the posture q_reference).
        singularity: The `SingularityPolicy`; None: `default_singularity_policy` (1e-3, a tenth of
            the typical manipulability for small arms).
        limit_guard: A `JointLimitGuard`, True (the default guard), False (none); None: the default
            guard when the robot has joints with finite position or velocity limits.
        control_period: [s] The period at which `compute` is called (or the simulation step):
            sizes the default gains and the discrete-time check.
        shaping: A `CommandShaper` (torque-rate limit, low-pass filter, ...) with this
            controller's bound B, applied after (8) at every `compute` with dt = control_period:
            `step.tau_applied` is then S(shaped torque), within B, and `step.storage_rate` uses it
            (see control/shaping.py for what this does to the storage-function argument).
        rate_limit: [N m/s] A torque-rate limit, scalar or per joint, or the name of a robot type
            whose torque interface has one (`RATE_LIMITS`: "franka" 1000 N m/s): the command then
            goes through a `TorqueRateLimiter` with this controller's B (before `shaping` when both
            are given). None: no rate limit; a URDF names none, and the simulated plants accept any
            rate, so only the user can say that the real interface refuses faster torques.
        q_reference: [rad] The configuration at which the default gains and posture and the
            sampled-time check are evaluated, within the joint limits. None (the default): the start
            state, i.e. the q of the first `compute`, of `reset(q)` or of the team member the
            controller drives (module docstring); `q_reference` is None until then.
        adaptation: An `Adaptation`: the model terms M zetadot + C zeta + G of (8) come from
            parameters estimated at every `compute` (`control/adaptation/law.py`), held in the
            controller's own copy of the robot (`Robot.copy`; `parameters`). None: the URDF's.
        phi: Deprecated keyword of `phi_gain` (a `DeprecationWarning`); `phi` is the signal
            qd - zeta (`ControlStep.phi`).

    Raises:
        ConfigurationError: A gain, bound or option is invalid (the message names it).

    Warns:
        DiscreteTimeWarning: A gain makes the sampled loop oscillatory or unstable at
            `control_period` (names the joint and a safe value); issued at the start state.
        GravityBoundWarning: A torque bound is below the largest gravity torque of its joint.
    """

    phi_gain: np.ndarray
    lam: np.ndarray
    sigma: np.ndarray
    subtask: SubTask
    singularity: SingularityPolicy
    python_subtasks: list[tuple[float, SubTask]]
    law: LawBinding
    step: ControlStep
    sampled_stability: SampledStability

    def __init__(
        self,
        robot: Robot,
        *,
        gains: Gains | None = None,
        phi_gain: ArrayLike | None = None,
        lam: ArrayLike | None = None,
        sigma: ArrayLike | None = None,
        torque_limit: ArrayLike | None = None,
        nonlinearity: Nonlinearity | None = None,
        subtask: SubTask | None = None,
        singularity: SingularityPolicy | None = None,
        limit_guard: JointLimitGuard | bool | None = None,
        control_period: float = 1e-3,
        q_reference: ArrayLike | None = None,
        shaping: CommandShaper | None = None,
        rate_limit: ArrayLike | str | None = None,
        adaptation: Adaptation | None = None,
        phi: ArrayLike | None = None,
    ) -> None:
        phi_gain = deprecated_phi(phi_gain, phi, "Controller")
        if not isinstance(robot, Robot):
            raise ConfigurationError(f"Controller needs a Robot, got {type(robot).__name__}; build one with "
                                     "Robot.load(...)", value=type(robot).__name__)
        if adaptation is not None and not isinstance(adaptation, Adaptation):
            raise ConfigurationError(f"robot '{robot.name}': adaptation must be an Adaptation(...), got "
                                     f"{type(adaptation).__name__}", robot=robot.name, key="adaptation")
        self.adaptation = adaptation
        self.adaptive: AdaptiveLaw | None = None
        if adaptation is not None:
            robot = robot.copy()  # the estimates live in the controller's model, not in the caller's robot
        self.robot = robot
        self.control_period = _checked(robot, validate.positive, control_period, "control_period",
                                       hint="the period [s] at which compute is called, e.g. 0.001")
        n, m = robot.dof, robot.task_dim
        fixed_reference = None
        if q_reference is not None:
            robot.check_state(q_reference)
            fixed_reference = _checked(robot, validate.within_limits, np.asarray(q_reference, dtype=float),
                                       "q_reference", robot.lower_limits, robot.upper_limits, robot.joint_names)
        self.q_reference: np.ndarray | None = None
        self._fixed_reference = fixed_reference
        given = {"phi_gain": phi_gain, "lam": lam, "sigma": sigma}
        if gains is not None:
            given = {k: v if v is not None else getattr(gains, k) for k, v in given.items()}
        sizes = {"phi_gain": (m, "task axis"), "lam": (m, "task axis"), "sigma": (n, "joint")}
        self._given_gains = {k: None if v is None else _checked(robot, per_entry, v, k, *sizes[k])
                             for k, v in given.items()}
        self.saturation = Saturation(self._torque_limits(torque_limit), robot=robot.name)
        self.nonlinearity = nonlinearity if nonlinearity is not None else Atan(1.0)
        if not isinstance(self.nonlinearity, Nonlinearity):
            raise ConfigurationError("nonlinearity must be a Nonlinearity (e.g. Atan(b)) or a CustomNonlinearity",
                                     robot=robot.name, key="nonlinearity")
        if subtask is not None and not isinstance(subtask, SubTask):
            raise ConfigurationError(f"subtask must be a SubTask, got {type(subtask).__name__}",
                                     robot=robot.name, key="subtask")
        if subtask is not None and subtask.dof != n:
            raise ConfigurationError(f"the sub-task is for {subtask.dof} joints, robot '{robot.name}' has {n}",
                                     robot=robot.name, key="subtask", value=subtask.dof)
        self._given_subtask, self._given_singularity = subtask, singularity
        for key, value in (*self._given_gains.items(), ("subtask", subtask), ("singularity", singularity)):
            if value is not None:  # what is given is known before the start state
                setattr(self, key, value)
        self.shaping = shaping
        if rate_limit is not None:
            limiter = TorqueRateLimiter(self.saturation.limits, rate_limit_of(robot, rate_limit))
            self.shaping = limiter if shaping is None else ShapingChain([limiter, shaping])
        if limit_guard is None:
            velocity = np.array(robot.model.velocityLimit, dtype=float)
            limit_guard = bool(np.any(robot.bounded) or np.any(np.isfinite(velocity) & (velocity > 0)))
        if limit_guard is True:
            limit_guard = JointLimitGuard()
        self.limit_guard: JointLimitGuard | None = limit_guard or None
        self._model, self._data = robot.model, robot.data
        self._zero_task = np.zeros(m)
        self._bind: Callable[..., int] = self._start_and_bind
        if fixed_reference is not None:
            self._start(fixed_reference)
        check_gravity_bound(self)

    # ------------------------------------------------------------ the start state
    @property
    def started(self) -> bool:
        """True once q_reference is known (given, or the start state) and the law is built."""
        return self.q_reference is not None

    def reset(self, q: ArrayLike | None = None) -> None:
        """Start again from the state `q` [rad], or (None) from the state of the next `compute`.

        Without a `q_reference` given at construction, the posture held and the default gains
        are sized at that start state (module docstring); with one they stay. The shaper (if
        any) restarts from zero torque, the once-per-run warnings (singularity, joint and
        velocity limits) are issued again, and an adaptive law starts a new run (its estimates
        and its gain kept: `AdaptiveLaw.restart`).

        Raises:
            StateError: `q` has the wrong size or non-finite entries.
        """
        if self._shaping is not None:
            self._shaping.reset()
        if self._fixed_reference is not None:
            self.warned = WarningMemory()
            if q is not None:
                self.robot.check_state(q)
            if self.adaptive is not None:
                self.adaptive.restart()
            return
        self.q_reference = None
        self._bind = self._start_and_bind
        if q is not None:
            self._start(self._start_configuration(q))

    def sized_at(self, q: ArrayLike) -> tuple[Gains, SingularityPolicy]:
        """The gains and the damping policy in use when the controller runs from `q` [rad]: its
        own once started, else those `reset(q)` would size there (what was given kept).

        Raises:
            StateError: `q` has the wrong size or non-finite entries.
        """
        if self.started:
            return self.gains, self.singularity
        return self._sized(self._start_configuration(q))

    def _sized(self, q: np.ndarray) -> tuple[Gains, SingularityPolicy]:
        """The given gains and policy, the defaults sized at `q` [rad] for the others."""
        given = self._given_gains
        defaults = None
        if any(v is None for v in given.values()):
            defaults = Gains.for_robot(self.robot, self.control_period, q=q)
        gains = Gains(*(v if v is not None else getattr(defaults, k) for k, v in given.items()))
        return gains, self._given_singularity or default_singularity_policy(self.robot)

    def _start_configuration(self, q: ArrayLike) -> np.ndarray:
        """A measured start state as the configuration to size at: checked, and moved into the
        joint limits when it starts outside them (the posture held must lie within them)."""
        self.robot.check_state(q)
        return np.clip(np.asarray(q, dtype=float), self.robot.lower_limits, self.robot.upper_limits)

    def _start_and_bind(self, q: Any, qd: Any, x_ref: Any, xd_ref: Any, xdd_ref: Any) -> int:
        """The first `compute`'s bind: the inputs checked as `compute` checks them, the controller
        started at this q, then the inputs bound."""
        values = normalised_inputs(self.robot, q, qd, x_ref, xd_ref, xdd_ref)
        if not np.all(np.isfinite(values[0])):
            raise StateError(f"robot '{self.robot.name}': q has non-finite entries: {values[0]}; the controller starts "
                             "at the first state it is given", robot=self.robot.name, key="q", value=values[0].tolist())
        self._start(self._start_configuration(values[0]))
        return self._bind(*values)

    def _start(self, q: np.ndarray) -> None:
        """Size everything that depends on the start configuration at `q` [rad] (within the joint
        limits) and build the compiled law."""
        robot = self.robot
        gains, self.singularity = self._sized(q)
        self.q_reference = q
        self.phi_gain, self.lam, self.sigma = gains.phi_gain, gains.lam, gains.sigma
        self.subtask = self._given_subtask or default_subtask(robot, q)
        (H, c), self.python_subtasks = self.subtask.split()
        self.law = LawBinding(robot.task, robot.data, self._constants(H, c), self._nonlinearity_callback())
        self.step = ControlStep(self.law)
        self._bind, self._evaluate = self.law.bind, self.law.evaluate
        self._q, self._qd, self._ref = self.law.q, self.law.qd, self.law.ref
        self.warned = WarningMemory()
        self.sampled_stability = check_sampled_stability(self)
        if self.adaptation is not None:  # sized at the first start; the estimates outlive a reset
            if self.adaptive is None:
                self.adaptive = AdaptiveLaw(self.adaptation, robot, self.sigma, self.torque_limit, q, self.control_period)
            self.adaptive.restart()
            self.adaptive.bind(self.law.friction)

    def __getattr__(self, name: str) -> Any:
        if name in _STARTED_ATTRIBUTES and "robot" in self.__dict__:
            robot = self.__dict__["robot"].name
            raise StateError(f"robot '{robot}': Controller.{name} is sized at the start state, which is not known yet; "
                             "call compute(...) or reset(q0) first, or give q_reference=q0", robot=robot, key=name)
        raise AttributeError(f"'{type(self).__name__}' object has no attribute '{name}'")

    # ------------------------------------------------------------ set-up
    def _torque_limits(self, torque_limit: ArrayLike | None) -> np.ndarray:
        robot = self.robot
        if torque_limit is not None:
            return cast(np.ndarray, _checked(robot, per_entry, torque_limit, "torque_limit", robot.dof, "joint"))
        limits = robot.effort_limits
        bad = [name for name, b in zip(robot.joint_names, limits) if not (np.isfinite(b) and b > 0)]
        if bad:
            raise ConfigurationError(
                f"robot '{robot.name}': the URDF effort limits of joints {bad} are not positive ({limits.tolist()}); "
                "pass torque_limit=<scalar or per-joint list> [N m]",
                robot=robot.name, joint=bad[0], key="torque_limit", value=limits.tolist())
        return limits

    def _constants(self, H: np.ndarray, c: np.ndarray) -> dict[str, Any]:
        robot, n = self.robot, self.robot.dof
        b = self.nonlinearity.atan_scale()
        if self.limit_guard is not None:
            lower, upper = self.limit_guard.boundaries(robot.lower_limits, robot.upper_limits)
            guard_gain = self.limit_guard.gain * self.sigma
            speed = self.limit_guard.speeds(np.array(robot.model.velocityLimit, dtype=float))
        else:
            lower, upper, guard_gain = np.full(n, -np.inf), np.full(n, np.inf), np.ones(n)
            speed = np.full(n, np.inf)
        return {
            "phi": self.phi_gain, "lam": self.lam, "b": np.full(robot.task_dim, 1.0 if b is None else b),
            "sigma": self.sigma, "limits": self.saturation.limits, "H": H, "c": c,
            "guard_lower": lower, "guard_upper": upper, "guard_gain": guard_gain, "guard_speed": speed,
            "mu_max2": self.singularity.max_damping**2, "det_threshold": self.singularity.threshold**2,
        }

    def _nonlinearity_callback(self) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None:
        if self.nonlinearity.atan_scale() is not None:
            return None
        p = self.nonlinearity
        return lambda e: (p.value(e), p.derivative(e))

    # ------------------------------------------------------------ properties
    @property
    def gains(self) -> Gains:
        """The gains in use."""
        return Gains(self.phi_gain, self.lam, self.sigma)

    @property
    def phi(self) -> np.ndarray:
        """Deprecated alias of `phi_gain` (a `DeprecationWarning`); `ControlStep.phi` is the signal."""
        warnings.warn("Controller.phi is deprecated: the gain Phi is Controller.phi_gain", DeprecationWarning,
                      stacklevel=2)
        return self.phi_gain

    @property
    def torque_limit(self) -> np.ndarray:
        """B [N m]."""
        return self.saturation.limits

    @property
    def shaping(self) -> CommandShaper | None:
        """The `CommandShaper` of the output path, or None; set only to one that `check_shaper` accepts."""
        return self._shaping

    @shaping.setter
    def shaping(self, shaper: CommandShaper | None) -> None:
        if shaper is not None:
            self.check_shaper(shaper)
        self._shaping = shaper

    def check_shaper(self, shaper: CommandShaper) -> None:
        """Refuse a shaper that cannot feed this robot within B: not a `CommandShaper`, another joint
        count, or a bound (its own or a chain member's) that is not exactly this controller's B.

        Raises:
            ConfigurationError: Naming the shaper, both bounds and the fix.
        """
        name, n = self.robot.name, self.robot.dof
        if not isinstance(shaper, CommandShaper):
            raise ConfigurationError(f"robot '{name}': shaping must be a CommandShaper (TorqueRateLimiter, LowPassFilter, "
                                     f"...), got {type(shaper).__name__}", robot=name, key="shaping")
        if shaper.dof != n:
            raise ConfigurationError(f"robot '{name}': the shaper is for {shaper.dof} joints, the robot has {n}",
                                     robot=name, key="shaping", value=shaper.dof)
        odd = shaper.bound_mismatch(self.saturation.limits)
        if odd is not None:
            kind = type(odd).__name__
            raise ConfigurationError(
                f"robot '{name}': the {kind} has the bound B = {odd.torque_limit.tolist()} N m, the controller "
                f"B = {self.saturation.limits.tolist()} N m; build it with the controller's bound, e.g. "
                f"{kind}(controller.torque_limit, ...)", robot=name, key="shaping", value=odd.torque_limit.tolist(),
                controller_bound=self.saturation.limits.tolist())

    def shape(self, tau_cmd: np.ndarray, dt: float, out: np.ndarray, shaper: CommandShaper | None = None) -> np.ndarray:
        """u = S(shaper(tau_cmd)) [N m] into `out`: the command (8) through `shaper` (default:
        `shaping`) over `dt` [s], then the saturation (2), so that |u| <= B whatever the shaper does.
        The one output path of a shaped torque (`compute`, the simulation engine, `ControlLoop`)."""
        cast(CommandShaper, shaper or self._shaping).apply(tau_cmd, dt, out=out)
        return self.saturation.apply(out, out=out)

    # ------------------------------------------------------------ the step
    def compute(self, q: ArrayLike, qd: ArrayLike, x_ref: ArrayLike, xd_ref: ArrayLike | None = None,
                xdd_ref: ArrayLike | None = None, *, t: float = 0.0) -> ControlStep:
        """Commanded torque (8) and applied torque (2) for the state (q [rad], qd [rad/s]) and the
        reference (X_ref [m], Xd_ref [m/s], Xdd_ref [m/s^2]); None derivatives are zero. `t` [s]
        is the time for time-varying sub-tasks.

        Returns:
            The `ControlStep` (views overwritten by the next call).

        Raises:
            StateError: An input has the wrong size, is complex or is not finite (named).
            SingularityError: J J^T is singular and the policy refuses to damp.
        """
        if xd_ref is None:
            xd_ref = self._zero_task
        if xdd_ref is None:
            xdd_ref = self._zero_task
        if self._bind(q, qd, x_ref, xd_ref, xdd_ref):
            self._bind_normalised(q, qd, x_ref, xd_ref, xdd_ref)
        model, data, q_in, qd_in = self._model, self._data, self._q, self._qd
        pin.crba(model, data, q_in)
        pin.computeGeneralizedGravity(model, data, q_in)
        pin.computeCoriolisMatrix(model, data, q_in, qd_in)
        if self.python_subtasks:
            self.evaluate_python_subtasks(q_in, qd_in, t)
        status = self._evaluate()
        if status:
            self.handle_status(status, q_in, qd_in, self._ref)
        if self._shaping is not None:
            self._shape()
        adaptive = self.adaptive
        if adaptive is not None:  # the estimates for the next period (`control/adaptation/law.py`)
            step = self.step
            adaptive.update(q_in, qd_in, step.phi, step.zeta, step.zetadot, step.tau_applied)
            if self._shaping is not None and self._shaping.limited:
                adaptive.sent(step.tau_applied, law=self.saturation.apply(step.tau_cmd))
        return self.step

    @property
    def parameters(self) -> ParameterEstimate | None:
        """The adaptive law's current estimates (a copy), or None without adaptation (or before the start)."""
        return self.adaptive.estimate() if self.adaptive is not None else None

    def reset_adaptation(self) -> None:
        """The estimates back to the URDF's parameters and the adaptation gain to its initial value."""
        if self.adaptive is not None:
            self.adaptive.reset()

    def _shape(self) -> None:
        """The shaped torque as the applied one, and the storage rate -phi^T (u - Delta) with it."""
        step = self.step
        self.shape(step.tau_cmd, self.control_period, step.tau_applied)
        self.law.signal("storage_rate")[...] = -float(step.phi @ (step.tau_applied - step.delta))

    def _bind_normalised(self, q: ArrayLike, qd: ArrayLike, x_ref: ArrayLike, xd_ref: ArrayLike, xdd_ref: ArrayLike) -> None:
        robot = self.robot
        if self._bind(*normalised_inputs(self.robot, q, qd, x_ref, xd_ref, xdd_ref)):  # pragma: no cover - normalised arrays bind
            raise StateError(f"robot '{robot.name}': the inputs cannot be read as float64 vectors", robot=robot.name)

    def evaluate_python_subtasks(self, q: np.ndarray, qd: np.ndarray, t: float) -> None:
        """Psi and Psi_dot of the sub-tasks that are not quadratic, into the law's buffer.

        Raises:
            StateError: A sub-task gave a non-finite value at a finite state (the sub-task is named).
        """
        extra = self.law.psi_extra
        extra[:] = 0.0
        for weight, task in self.python_subtasks:
            psi, psi_rate = task.psi_and_rate(q, qd, t)
            extra[0] += weight * psi
            extra[1] += weight * psi_rate
        if not math.isfinite(extra.sum()) and math.isfinite(q.sum() + qd.sum()):  # a non-finite state: the kernel's
            found = next((f for _, task in self.python_subtasks if (f := task.non_finite(q, qd, t))), None)
            what = f"the sub-task {found}" if found else "the sub-tasks' Psi overflows (their weighted sum)"
            raise StateError(f"robot '{self.robot.name}'{at_time(t)}: {what} at q = {one_line(q)}; "
                             "make its functions finite there", robot=self.robot.name, key="subtask", value=q.tolist())

    def handle_status(self, status: int, q: np.ndarray, qd: np.ndarray, ref: np.ndarray, t: float | None = None) -> None:
        """Errors and warnings for a non-zero kernel status (`diagnostics.report_status`)."""
        report_status(self, status, q, qd, ref, t)

    def __repr__(self) -> str:
        return f"Controller(robot='{self.robot.name}', dof={self.robot.dof}, task_dim={self.robot.task_dim})"


__all__ = ["RATE_LIMITS", "SCALARS", "SIGNALS", "ControlStep", "Controller", "JointLimitGuard", "SingularityPolicy",
           "default_singularity_policy", "default_subtask"]
