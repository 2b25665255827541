"""Null-space sub-tasks (Section VI): Psi = -k grad f(q), and dPsi/dq = -k Hessian f(q).

Every sub-task exposes `cost(q)`, `gradient(q)` (of f), `hessian(q)` (the gradient's Jacobian,
needed for the exact zetadot), a `gain` k, and `psi(q)`, `psi_jacobian(q)`. Quadratic costs
also expose `quadratic_form()`, so the controller evaluates them inside its compiled law.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ..errors import ConfigurationError


def _check_gain(gain: float, name: str) -> float:
    if not math.isfinite(gain) or gain < 0:
        raise ConfigurationError(f"{name}: gain k = {gain} must be finite and >= 0 (Psi = -k grad f)")
    return float(gain)


class SubTask:
    """A differentiable cost f(q) whose negative gradient, times `gain`, is Psi (Section VI)."""

    gain: float = 1.0
    dof: int

    def cost(self, q: np.ndarray) -> float:
        raise NotImplementedError

    def gradient(self, q: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def hessian(self, q: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def quadratic_form(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(H, c) with gain * grad f = H q - c for all q, or None when f is not quadratic."""
        return None

    def psi(self, q: np.ndarray) -> np.ndarray:
        """Psi = -k grad f (Section VI)."""
        return -self.gain * self.gradient(q)

    def psi_jacobian(self, q: np.ndarray) -> np.ndarray:
        """dPsi/dq = -k Hessian f."""
        return -self.gain * self.hessian(q)


class QuadraticSubTask(SubTask):
    """f = 1/2 q^T Q q - r^T q + const, so grad f = Q q - r and the Hessian is Q."""

    Q: np.ndarray
    r: np.ndarray
    offset: float = 0.0

    def cost(self, q: np.ndarray) -> float:
        return float(0.5 * q @ self.Q @ q - self.r @ q + self.offset)

    def gradient(self, q: np.ndarray) -> np.ndarray:
        return self.Q @ q - self.r

    def hessian(self, q: np.ndarray) -> np.ndarray:
        return self.Q.copy()

    def quadratic_form(self) -> tuple[np.ndarray, np.ndarray]:
        return self.gain * self.Q, self.gain * self.r


class NoSubTask(QuadraticSubTask):
    """Psi = 0."""

    def __init__(self, dof: int) -> None:
        self.dof = dof
        self.Q = np.zeros((dof, dof))
        self.r = np.zeros(dof)


class JointCombinationCost(QuadraticSubTask):
    """f = scale * sum over windows of (c . q[i:i+len(c)])^2; the paper's 'singularity-avoidance'
    cost f = 0.005 (q1 - 2 q2 + q3)^2 is `JointCombinationCost(3)` (Section VII.A).

    `coefficients` (default 1, -2, 1) slide over the joints: one window for 3 joints, n - 2 for n.
    Note (SPEC): it is zero at the stretched, singular pose; it smooths the posture.
    """

    def __init__(self, dof: int, scale: float = 0.005, coefficients: Sequence[float] = (1.0, -2.0, 1.0), gain: float = 1.0):
        c = np.asarray(coefficients, dtype=float)
        if c.ndim != 1 or len(c) == 0 or len(c) > dof:
            raise ConfigurationError(
                f"JointCombinationCost: {len(c)} coefficients do not fit {dof} joints; give at most {dof}"
            )
        if not math.isfinite(scale) or scale < 0:
            raise ConfigurationError(f"JointCombinationCost: scale = {scale} must be finite and >= 0")
        self.dof, self.scale, self.coefficients, self.gain = dof, float(scale), c, _check_gain(gain, "JointCombinationCost")
        windows = np.zeros((dof - len(c) + 1, dof))
        for i in range(windows.shape[0]):
            windows[i, i : i + len(c)] = c
        self.Q = 2.0 * self.scale * windows.T @ windows
        self.r = np.zeros(dof)


def _limits(lower, upper, dof: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if lower.shape != (dof,) or upper.shape != (dof,):
        raise ConfigurationError(f"{name}: limits need {dof} entries each")
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(upper > lower)):
        raise ConfigurationError(
            f"{name}: joint limits lower={lower}, upper={upper} must be finite with lower < upper; "
            "give limits in the URDF or pass lower=/upper="
        )
    return lower, upper


class JointLimitCost(QuadraticSubTask):
    """Eq. (19): f = 1/2 sum_j ((q_j - q_mid_j) / (q_max_j - q_min_j))^2, q_mid the range's centre."""

    def __init__(self, lower: Sequence[float], upper: Sequence[float], gain: float = 1.0):
        self.dof = len(lower)
        self.lower, self.upper = _limits(lower, upper, self.dof, "JointLimitCost")
        self.gain = _check_gain(gain, "JointLimitCost")
        span2 = (self.upper - self.lower) ** 2
        mid = 0.5 * (self.lower + self.upper)
        self.Q = np.diag(1.0 / span2)
        self.r = mid / span2
        self.offset = float(0.5 * np.sum(mid**2 / span2))

    @classmethod
    def from_robot(cls, robot, gain: float = 1.0) -> "JointLimitCost":
        return cls(robot.lower_limits, robot.upper_limits, gain)


class JointLimitBarrierCost(SubTask):
    """A limit cost whose gradient grows without bound towards the limits:
    f = sum_j span_j^2 / (4 (q_max_j - q_j)(q_j - q_min_j)), minimal (= 1 per joint) at mid-range.

    Within `margin` (fraction of the span) of a limit, and beyond it, f continues as the
    second-order Taylor polynomial taken at that point, so Psi stays finite if a joint overshoots.
    """

    def __init__(self, lower: Sequence[float], upper: Sequence[float], gain: float = 1.0, margin: float = 0.02):
        self.dof = len(lower)
        self.lower, self.upper = _limits(lower, upper, self.dof, "JointLimitBarrierCost")
        self.gain = _check_gain(gain, "JointLimitBarrierCost")
        if not 0 < margin < 0.5:
            raise ConfigurationError(f"JointLimitBarrierCost: margin = {margin} must be in (0, 0.5)")
        self.span = self.upper - self.lower
        self.q_low = self.lower + margin * self.span
        self.q_high = self.upper - margin * self.span

    def _terms(self, q: np.ndarray):
        u, v = self.upper - q, q - self.lower
        p, s = u * v, v - u
        R2 = self.span**2
        return R2 / (4 * p), R2 * s / (4 * p**2), R2 * (p + s**2) / (2 * p**3)

    def _evaluate(self, q: np.ndarray):
        q = np.asarray(q, dtype=float)
        anchor = np.clip(q, self.q_low, self.q_high)
        f, g, h = self._terms(anchor)
        d = q - anchor
        return f + g * d + 0.5 * h * d**2, g + h * d, h

    def cost(self, q):
        return float(np.sum(self._evaluate(q)[0]))

    def gradient(self, q):
        return self._evaluate(q)[1]

    def hessian(self, q):
        return np.diag(self._evaluate(q)[2])

    @classmethod
    def from_robot(cls, robot, gain: float = 1.0, margin: float = 0.02) -> "JointLimitBarrierCost":
        return cls(robot.lower_limits, robot.upper_limits, gain, margin)


class ManipulabilityCost(SubTask):
    """f = -w(q), w = sqrt(det(J J^T)) (Yoshikawa), for the robot's task Jacobian.

    grad w_i = w/2 tr(A^-1 dA/dq_i) with dJ/dq_i from Pinocchio's Jacobian time variation along
    the unit velocity e_i (exact). The Hessian is a central difference of that exact gradient
    (step 1e-6 rad, error ~1e-11): the one place where the package differentiates numerically.
    """

    def __init__(self, robot, gain: float = 1.0, step: float = 1e-6):
        import pinocchio as pin

        self._pin = pin
        self.robot, self.dof, self.gain, self.step = robot, robot.dof, _check_gain(gain, "ManipulabilityCost"), step
        self._data = robot.model.createData()

    def _jacobians(self, q: np.ndarray):
        pin, m, d, r = self._pin, self.robot.model, self._data, self.robot
        n = self.dof
        J = np.zeros((r.task_dim, n))
        dJ = np.zeros((n, r.task_dim, n))
        k = len(r.task_axes)
        eye = np.eye(n)
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        for f, fid in enumerate(r.frame_ids):
            J[k * f : k * f + k] = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[r.axis_rows]
        for i in range(n):
            pin.computeJointJacobiansTimeVariation(m, d, q, eye[i])
            for f, fid in enumerate(r.frame_ids):
                dJ6 = pin.getFrameJacobianTimeVariation(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
                dJ[i, k * f : k * f + k] = dJ6[r.axis_rows]
        return J, dJ

    def cost(self, q):
        J, _ = self._jacobians(q)
        return -math.sqrt(max(np.linalg.det(J @ J.T), 0.0))

    def gradient(self, q):
        J, dJ = self._jacobians(np.asarray(q, dtype=float))
        A = J @ J.T
        w = math.sqrt(max(np.linalg.det(A), 0.0))
        Ainv = np.linalg.inv(A)
        dA = dJ @ J.T + np.swapaxes(dJ @ J.T, 1, 2)
        return -0.5 * w * np.einsum("ij,kji->k", Ainv, dA)

    def hessian(self, q):
        q = np.asarray(q, dtype=float)
        H = np.empty((self.dof, self.dof))
        for i in range(self.dof):
            dq = np.zeros(self.dof)
            dq[i] = self.step
            H[:, i] = (self.gradient(q + dq) - self.gradient(q - dq)) / (2 * self.step)
        return 0.5 * (H + H.T)


class CallableSubTask(SubTask):
    """A user cost given by its gradient and Hessian functions of q (and optionally the cost)."""

    def __init__(
        self,
        dof: int,
        gradient: Callable[[np.ndarray], np.ndarray],
        hessian: Callable[[np.ndarray], np.ndarray],
        cost: Callable[[np.ndarray], float] | None = None,
        gain: float = 1.0,
    ):
        self.dof, self._gradient, self._hessian, self._cost = dof, gradient, hessian, cost
        self.gain = _check_gain(gain, "CallableSubTask")
        q = np.zeros(dof)
        g, h = np.asarray(gradient(q), dtype=float), np.asarray(hessian(q), dtype=float)
        if g.shape != (dof,) or h.shape != (dof, dof):
            raise ConfigurationError(
                f"CallableSubTask: gradient gave shape {g.shape} and hessian {h.shape}; expected ({dof},) and ({dof}, {dof})"
            )

    def cost(self, q):
        if self._cost is None:
            raise ConfigurationError("CallableSubTask: no cost function was given")
        return float(self._cost(q))

    def gradient(self, q):
        return np.asarray(self._gradient(q), dtype=float)

    def hessian(self, q):
        return np.asarray(self._hessian(q), dtype=float)


class SubTaskSum(SubTask):
    """f = sum_i w_i k_i f_i, with gain 1 (each member keeps its own gain)."""

    def __init__(self, tasks: Sequence[SubTask], weights: Sequence[float] | None = None):
        if not tasks:
            raise ConfigurationError("SubTaskSum: give at least one sub-task")
        weights = [1.0] * len(tasks) if weights is None else list(weights)
        if len(weights) != len(tasks) or any((not math.isfinite(w)) or w < 0 for w in weights):
            raise ConfigurationError("SubTaskSum: one finite weight >= 0 per sub-task")
        dofs = {t.dof for t in tasks}
        if len(dofs) != 1:
            raise ConfigurationError(f"SubTaskSum: sub-tasks are for different joint counts {sorted(dofs)}")
        self.tasks, self.weights, self.dof, self.gain = list(tasks), weights, dofs.pop(), 1.0

    def cost(self, q):
        return sum(w * t.gain * t.cost(q) for w, t in zip(self.weights, self.tasks))

    def gradient(self, q):
        return sum(w * t.gain * t.gradient(q) for w, t in zip(self.weights, self.tasks))

    def hessian(self, q):
        return sum(w * t.gain * t.hessian(q) for w, t in zip(self.weights, self.tasks))

    def split(self) -> tuple[tuple[np.ndarray, np.ndarray], list[tuple[float, SubTask]]]:
        """The summed quadratic form of the quadratic members, and the (weight, task) others."""
        H, c = np.zeros((self.dof, self.dof)), np.zeros(self.dof)
        others = []
        for w, t in zip(self.weights, self.tasks):
            form = t.quadratic_form()
            if form is None:
                others.append((w, t))
            else:
                H += w * form[0]
                c += w * form[1]
        return (H, c), others

    def quadratic_form(self):
        (H, c), others = self.split()
        return (H, c) if not others else None
