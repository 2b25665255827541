"""The bounded-input task-space controller of eq. (6)-(8) for one robot (SPEC section 2).

    controller = Controller(robot, phi=1.0, lam=1.0, sigma=1.0, torque_limit=20.0,
                            subtask=JointCombinationCost(robot.dof))
    step = controller.compute(q, qd, x_ref, xd_ref, xdd_ref)
    send(step.tau_applied)

The same class drives leaders and followers: only the reference differs.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigurationError, GravityBoundWarning, SingularityError, SingularityWarning, StateError
from ..control.kernel.law import P_M, SCALARS, config_vector, control_law, output_layout, workspace_size
from ..control.nonlinearity import Atan, Nonlinearity
from ..model.robot import Robot
from ..control.saturation import Saturation
from ..control.subtasks import NoSubTask, SubTask, SubTaskSum


_ndarray, _float = np.ndarray, np.dtype(np.float64)


@dataclass(frozen=True)
class SingularityPolicy:
    """Damped least squares that fades in near singular J J^T.

    Away from singularities the law is exactly the paper's. When the manipulability
    w = sqrt(det(J J^T)) [m^epsilon] falls below `threshold`, J J^T is replaced by
    J J^T + mu^2 I with mu^2 = max_damping^2 (1 - w^2 / threshold^2): 0 at the threshold,
    max_damping^2 at a singularity, differentiable in time (its rate enters zetadot exactly).
    A `SingularityWarning` naming the state is issued the first time. With `max_damping = 0`
    the controller raises `SingularityError` instead (below `threshold`).
    """

    threshold: float = 1e-3  # [m^epsilon]
    max_damping: float = 0.05  # [m]

    def __post_init__(self) -> None:
        if not (self.threshold > 0 and math.isfinite(self.threshold)):
            raise ConfigurationError(f"SingularityPolicy: threshold = {self.threshold} must be > 0")
        if not (self.max_damping >= 0 and math.isfinite(self.max_damping)):
            raise ConfigurationError(f"SingularityPolicy: max_damping = {self.max_damping} must be >= 0")


def _per_entry(value, size: int, name: str, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise ConfigurationError(f"{name} has {arr.size} entries; give a scalar or one value per {what} ({size})")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigurationError(f"{name} = {arr} must be positive and finite (Section IV)")
    return arr


class ControlStep:
    """The signals of one `Controller.compute` call, as views on the controller's buffer.

    The arrays are overwritten by the next call: `copy()` keeps them.
    tau_cmd (8), tau_applied = S(tau_cmd) (2), e, edot (5), zeta, zetadot (6), phi = qd - zeta,
    delta (Delta of (8)), psi (the sub-task vector); scalars listed in `law.SCALARS`.
    """

    def __init__(self, buffer: np.ndarray, layout: dict) -> None:
        self._buffer, self._layout = buffer, layout
        for name in ("tau_cmd", "tau_applied", "e", "edot", "zeta", "zetadot", "phi", "delta", "psi"):
            setattr(self, name, buffer[layout[name]])

    def copy(self) -> dict[str, np.ndarray | float]:
        """A dict of copies of every signal."""
        signals = {k: getattr(self, k).copy() for k in ("tau_cmd", "tau_applied", "e", "edot", "zeta", "zetadot", "phi", "delta", "psi")}
        signals.update({k: getattr(self, k) for k in SCALARS if k != "finite"})
        return signals


def _scalar(name: str) -> property:
    return property(lambda self: float(self._buffer[self._layout[name]]), doc=f"The scalar signal '{name}'.")


for _name in SCALARS:
    setattr(ControlStep, _name, _scalar(_name))


class Controller:
    """Eq. (6)-(8) with saturation (2) for one robot.

    robot        -- the `Robot` (its Pinocchio model is the controller's model)
    phi          -- Phi, positive, scalar or one per task axis
    lam          -- Lambda, positive, scalar or one per task axis
    sigma        -- Sigma, positive, scalar or one per joint
    torque_limit -- B [N m], scalar or per joint; None takes the URDF effort limits
    nonlinearity -- P (default `Atan(1)`)
    subtask      -- null-space `SubTask` (default none)
    singularity  -- `SingularityPolicy`
    """

    def __init__(
        self,
        robot: Robot,
        *,
        phi=1.0,
        lam=1.0,
        sigma=1.0,
        torque_limit=None,
        nonlinearity: Nonlinearity | None = None,
        subtask: SubTask | None = None,
        singularity: SingularityPolicy | None = None,
    ) -> None:
        if not isinstance(robot, Robot):
            raise ConfigurationError(f"Controller needs a Robot, got {type(robot).__name__}; build one with Robot.load(...)")
        self.robot = robot
        n, m = robot.dof, robot.task_dim
        self.phi = _per_entry(phi, m, "phi (Phi)", "task axis")
        self.lam = _per_entry(lam, m, "lam (Lambda)", "task axis")
        self.sigma = _per_entry(sigma, n, "sigma (Sigma)", "joint")
        if torque_limit is None:
            limits = robot.effort_limits
            if not np.all(np.isfinite(limits)) or np.any(limits <= 0):
                raise ConfigurationError(
                    f"robot '{robot.name}': the URDF effort limits {limits} are not all positive; "
                    "pass torque_limit=<scalar or per-joint list> [N m]"
                )
        else:
            limits = _per_entry(torque_limit, n, "torque_limit (B) [N m]", "joint")
        self.saturation = Saturation(limits)
        self.nonlinearity = nonlinearity or Atan(1.0)
        if not isinstance(self.nonlinearity, Nonlinearity):
            raise ConfigurationError("nonlinearity must be a Nonlinearity (e.g. Atan(b)) or a CustomNonlinearity")
        self.subtask = subtask or NoSubTask(n)
        if self.subtask.dof != n:
            raise ConfigurationError(f"the sub-task is for {self.subtask.dof} joints, robot '{robot.name}' has {n}")
        self.singularity = singularity or SingularityPolicy()
        (H, c), self._python_subtasks = self._split_subtask(self.subtask)
        self._user_p = not isinstance(self.nonlinearity, Atan)
        b = np.full(m, self.nonlinearity.b if isinstance(self.nonlinearity, Atan) else 1.0)
        self._cfg = config_vector(
            robot.rows, self.phi, self.lam, b, self.sigma, limits, H, c, self._user_p,
            self.singularity.max_damping**2, self.singularity.threshold**2,
        )
        self._layout = output_layout(n, m)
        self._out = np.zeros(self._layout["size"])
        self._psi_extra = np.zeros((n + 1, n))
        self._user_values = np.zeros((2, m))
        self._zero_task = np.zeros(m)
        self._shape_q, self._shape_v, self._shape_x = (robot.model.nq,), (n,), (m,)
        self._work = np.zeros(workspace_size(n, m))
        self._ptrs = self._addresses()
        self.step = ControlStep(self._out, self._layout)
        self._warned_singular = False
        self._check_gravity_bound()

    def _addresses(self) -> np.ndarray:
        """Sizes and addresses of the buffers the kernel reads and writes (see `law.control_law`).

        M and C are Pinocchio's own column-major buffers, refreshed in place by CRBA and
        computeCoriolisMatrix; the frames' placements likewise. References are kept on `self`
        so that every address stays valid for the controller's lifetime.
        """
        robot, data = self.robot, self.robot.data
        self._frames = robot.frame_buffers()
        buffers = [(data.M, "F"), (data.C, "F"), (data.g, "C"), (robot._X, "C"), (self._cfg, "C"), (self._out, "C"),
                   (self._psi_extra, "C"), (self._user_values, "C"), (self._work, "C")]
        for rotation, translation, offset in self._frames:
            buffers += [(rotation, "F"), (translation, "C"), (offset, "C")]
        for array, order in buffers:
            if array.dtype != np.float64 or not array.flags[f"{order}_CONTIGUOUS"]:
                raise ConfigurationError(
                    f"a Pinocchio buffer has an unexpected memory layout ({array.shape}, {array.dtype}); this "
                    "Pinocchio version is not supported by the compiled law: please report it"
                )
        self._buffers = buffers
        header = [robot.dof, robot.task_dim, len(robot.frame_ids), self._cfg.size, self._out.size, self._work.size]
        assert len(header) == P_M
        return np.array(header + [a.ctypes.data for a, _ in buffers], dtype=np.int64)

    @staticmethod
    def _split_subtask(subtask: SubTask):
        if isinstance(subtask, SubTaskSum):
            return subtask.split()
        form = subtask.quadratic_form()
        if form is not None:
            return form, []
        return (np.zeros((subtask.dof, subtask.dof)), np.zeros(subtask.dof)), [(1.0, subtask)]

    def _check_gravity_bound(self) -> None:
        from ..analysis.metrics import max_gravity_torque

        omega = max_gravity_torque(self.robot)
        low = np.flatnonzero(omega >= self.saturation.limits)
        if low.size:
            names = [self.robot.joint_names[i] for i in low]
            warnings.warn(
                f"robot '{self.robot.name}': torque bound B {self.saturation.limits[low]} N m is not above the "
                f"largest gravity torque {np.round(omega[low], 3)} N m of joints {names}; the paper's "
                "condition Omega < B fails and the arm may not hold itself up: raise torque_limit",
                GravityBoundWarning,
                stacklevel=3,
            )

    @property
    def torque_limit(self) -> np.ndarray:
        """B [N m]."""
        return self.saturation.limits

    def compute(self, q, qd, x_ref, xd_ref=None, xdd_ref=None) -> ControlStep:
        """Commanded torque (8) and applied torque (2) for the state (q, qd) and the reference
        (X_ref [m], Xd_ref [m/s], Xdd_ref [m/s^2]); None derivatives are zero.

        Also leaves the robot's X, J, Jdot, M, C, G at this state (one call of each algorithm).
        """
        if xd_ref is None:
            xd_ref = self._zero_task
        if xdd_ref is None:
            xdd_ref = self._zero_task
        if not (type(q) is _ndarray and type(qd) is _ndarray and type(x_ref) is _ndarray
                and type(xd_ref) is _ndarray and type(xdd_ref) is _ndarray
                and q.shape == self._shape_q and qd.shape == self._shape_v and x_ref.shape == self._shape_x
                and xd_ref.shape == self._shape_x and xdd_ref.shape == self._shape_x
                and q.dtype == _float and qd.dtype == _float and x_ref.dtype == _float
                and xd_ref.dtype == _float and xdd_ref.dtype == _float):
            q, qd = self._as_vector(q, self._shape_q, "q"), self._as_vector(qd, self._shape_v, "qd")
            x_ref = self._as_vector(x_ref, self._shape_x, "x_ref")
            xd_ref = self._as_vector(xd_ref, self._shape_x, "xd_ref")
            xdd_ref = self._as_vector(xdd_ref, self._shape_x, "xdd_ref")
        return self.compute_validated(q, qd, x_ref, xd_ref, xdd_ref)

    def compute_validated(self, q, qd, x_ref, xd_ref, xdd_ref) -> ControlStep:
        """`compute` for inputs known to be float64 vectors of the right sizes (the simulation's
        own buffers); non-finite values are still caught."""
        robot = self.robot
        robot.evaluate_terms(q, qd)
        if self._python_subtasks:
            self._evaluate_python_subtasks(q)
        if self._user_p:
            e = robot.task_position(q) - x_ref
            self._user_values[0] = self.nonlinearity.value(e)
            self._user_values[1] = self.nonlinearity.derivative(e)
        if control_law(self._ptrs, robot._J6, robot._dJ6, q, qd, x_ref, xd_ref, xdd_ref):
            self._handle_exception(q, qd, x_ref, xd_ref, xdd_ref)
        return self.step

    def _as_vector(self, value, shape, label):
        """`value` as a float64 vector of `shape`; a clear error otherwise (cheap when it already is)."""
        if type(value) is np.ndarray and value.shape == shape and value.dtype == np.float64:
            return value
        arr = np.ascontiguousarray(value, dtype=float)
        if arr.shape != shape:
            robot = self.robot
            if label.startswith("x"):
                raise StateError(
                    f"robot '{robot.name}': the reference (X, Xd, Xdd) needs {shape[0]} entries each "
                    f"(task axes '{robot.task_axes}' of {list(robot.task_frames)}), got {label} of shape {arr.shape}"
                )
            raise StateError(
                f"robot '{robot.name}': {label} has shape {arr.shape}, expected {shape} (joints {robot.joint_names})"
            )
        return arr

    def _evaluate_python_subtasks(self, q) -> None:
        self._psi_extra[:] = 0.0
        for weight, task in self._python_subtasks:
            self._psi_extra[0] += weight * task.psi(q)
            self._psi_extra[1:] += weight * task.psi_jacobian(q)

    def _handle_exception(self, q, qd, x_ref, xd_ref, xdd_ref) -> None:
        name = self.robot.name
        state = f"q = {np.array2string(np.asarray(q), precision=4)}"
        manip = self.step.manipulability
        if self._out[-1] == 1.0 and self.singularity.max_damping > 0.0:  # damped, finite
            if not self._warned_singular:
                self._warned_singular = True
                warnings.warn(
                    f"robot '{name}': near-singular task Jacobian at {state} (manipulability {manip:.2e} < "
                    f"{self.singularity.threshold:.1e}); damping J J^T with mu^2 = {self.step.damping:.2e}",
                    SingularityWarning,
                    stacklevel=3,
                )
            return
        for label, vec in (("q", q), ("qd", qd), ("x_ref", x_ref), ("xd_ref", xd_ref), ("xdd_ref", xdd_ref)):
            if not np.all(np.isfinite(vec)):
                raise StateError(f"robot '{name}': {label} has non-finite entries: {np.asarray(vec)}")
        if self.singularity.max_damping == 0.0 or manip < self.singularity.threshold:
            raise SingularityError(
                f"robot '{name}': J J^T is singular at {state} (manipulability {manip:.2e}); use a "
                "SingularityPolicy with max_damping > 0 or keep the arm away from this pose"
            )
        raise StateError(f"robot '{name}': the control law produced non-finite torques at {state}")
