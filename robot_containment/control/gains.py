"""The gains Phi, Lambda, Sigma of eq. (8), defaults that transfer between arms, and a
discrete-time check.

Why absolute gains do not transfer. Along the closed loop (unsaturated, P(e) ~ e), ::

    M phi_dot = -(Sigma + C + J^T Lambda J) phi + J^T (Lambda - Phi) e,    e_dot = -e + J phi,

so the fast mode of phi = qd - zeta has rates lambda = eig(M^-1 (Sigma + J^T Lambda J)). A
controller evaluated every T seconds with the torque held in between maps phi_k to
(I - T M^-1 D) phi_k (D = Sigma + J^T Lambda J): it decays monotonically when T lambda_max <= 1,
oscillates for 1 < T lambda_max < 2 and diverges beyond 2. A light wrist (UR10's wrist 3 has
M_66 = 5.3e-4 kg m^2) with Sigma = 5 gives T lambda = 9.4 at T = 1 ms: the joint spins away.

The defaults scale with the arm (`Gains.for_robot`), at a reference configuration q_r::

    Sigma  = omega diag(M(q_r))            [N m s/rad]
    Lambda = Phi = omega diag(Lambda_x)    Lambda_x = (J M^-1 J^T)^-1 (task-space inertia) [kg]

with diag(Lambda_x) clipped to the arm's moving mass (near a singular q_r the task-space inertia
along the singular direction grows without bound, and so would the gains elsewhere),
with omega = min(omega_max, rho / (T lambda*)), lambda* = lambda_max(M^-1 (diag M + J^T diag(Lambda_x) J))
so that T lambda_max(M^-1 D) = T omega lambda* <= rho (default rho = 0.2, omega_max = 20 1/s).
Lambda = Phi cancels the e-term of the phi dynamics above, so phi decays at the rate of the
Sigma loop and the task error at the law's unit rate (zeta has unit gain on e, eq. (6)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigurationError

if TYPE_CHECKING:
    from ..model.robot import Robot

DEFAULT_BANDWIDTH = 20.0  # [1/s] omega_max of the default gains
DEFAULT_SAMPLED_MARGIN = 0.2  # rho: T lambda_max of the default gains
DISCRETE_WARNING = 1.0  # T lambda_max above which the sampled phi-mode is no longer monotone (2: unstable)
LARGEST_GAIN = 1e12  # no gain of a physical arm comes near this; beyond it the checks' arithmetic overflows


def per_entry(value: Any, size: int, name: str, what: str) -> np.ndarray:
    """`value` as `size` positive finite floats (a scalar is repeated).

    Raises:
        ConfigurationError: Wrong count, non-positive or non-finite entries.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} = {value!r} is not a number or a list of numbers", key=name,
                                 value=value) from None
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise ConfigurationError(f"{name} has {arr.size} entries; give a scalar or one value per {what} ({size})",
                                 key=name, value=value)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigurationError(f"{name} = {arr} must be positive and finite (Section IV)", key=name, value=value)
    if np.any(arr > LARGEST_GAIN):
        raise ConfigurationError(f"{name} = {arr} is beyond {LARGEST_GAIN:g}; give a value in SI units that an arm can "
                                 "use", key=name, value=value)
    return arr


@dataclass(frozen=True)
class Gains:
    """Phi, Lambda (one per task axis) and Sigma (one per joint) of eq. (8).

    Attributes:
        phi: Phi = diag(phi) [N], multiplies dP/de P(e).
        lam: Lambda = diag(lam) [N s/m], multiplies edot.
        sigma: Sigma = diag(sigma) [N m s/rad], multiplies phi = qd - zeta.
    """

    phi: np.ndarray
    lam: np.ndarray
    sigma: np.ndarray

    @classmethod
    def for_robot(
        cls,
        robot: Robot,
        control_period: float = 1e-3,
        *,
        q: np.ndarray | None = None,
        bandwidth: float = DEFAULT_BANDWIDTH,
        margin: float = DEFAULT_SAMPLED_MARGIN,
    ) -> Gains:
        """Gains that scale with the arm's inertia and the control period (module docstring).

        Args:
            robot: The `Robot`.
            control_period: [s] The period at which the controller is evaluated (or the simulation step).
            q: The reference configuration [rad] (default: `robot.reference_configuration()`).
            bandwidth: [1/s] omega_max, the Sigma loop's rate when the period allows it.
            margin: rho, the largest T lambda_max(M^-1 (Sigma + J^T Lambda J)) allowed.

        Returns:
            The `Gains`.

        Raises:
            ConfigurationError: A non-positive period, bandwidth or margin.
        """
        for label, value in (("control_period", control_period), ("bandwidth", bandwidth), ("margin", margin)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigurationError(f"Gains.for_robot: {label} = {value!r} must be a positive number", key=label,
                                         value=value)
        q = robot.reference_configuration() if q is None else np.asarray(q, dtype=float)
        M = robot.mass_matrix(q)
        J = robot.task_jacobian(q)
        inertia = np.diag(M).copy()
        moving_mass = float(sum(robot.model.inertias[j].mass for j in range(1, robot.model.njoints)))
        task_inertia = np.minimum(np.diag(task_space_inertia(M, J)), max(moving_mass, 1e-9))
        D = np.diag(inertia) + J.T @ np.diag(task_inertia) @ J
        rate = float(np.max(np.real(np.linalg.eigvals(np.linalg.solve(M, D)))))
        omega = min(bandwidth, margin / (control_period * rate))
        return cls(phi=omega * task_inertia, lam=omega * task_inertia, sigma=omega * inertia)


def task_space_inertia(M: np.ndarray, J: np.ndarray, regularisation: float = 1e-6) -> np.ndarray:
    """Lambda_x = (J M^-1 J^T)^-1 [kg], regularised near singular configurations."""
    inverse = J @ np.linalg.solve(M, J.T)
    scale = max(float(np.trace(inverse)) / len(inverse), 1e-300)
    return np.linalg.inv(inverse + regularisation * scale * np.eye(len(inverse)))


@dataclass(frozen=True)
class SampledStability:
    """The sampled-time check of a controller (module docstring).

    Attributes:
        period: [s] T.
        rate: [1/s] lambda_max(M^-1 (Sigma + J^T Lambda J)) at the reference configuration.
        product: T * rate (monotone <= 1 < oscillatory < 2 < unstable).
        joint: Index of the joint that dominates the fastest mode.
        safe_scale: The factor on every sigma that brings T lambda_max to 0.5 (Lambda kept); 0 when
            Lambda alone exceeds it (then lower lam).
        safe_sigma: [N m s/rad] That joint's sigma times `safe_scale`.
    """

    period: float
    rate: float
    product: float
    joint: int
    safe_scale: float
    safe_sigma: float

    @property
    def stable(self) -> bool:
        """False when the sampled phi-mode is oscillatory or unstable (T lambda > 1)."""
        return self.product <= DISCRETE_WARNING


def _fastest_rate(M: np.ndarray, D: np.ndarray) -> tuple[float, np.ndarray]:
    values, vectors = np.linalg.eig(np.linalg.solve(M, D))
    k = int(np.argmax(np.real(values)))
    return float(np.real(values[k])), np.real(vectors[:, k])


def sampled_stability(M: np.ndarray, J: np.ndarray, gains: Gains, period: float, target: float = 0.5) -> SampledStability:
    """The fastest mode of the sampled phi dynamics for the gains at (M, J), and the uniform
    scale of Sigma that brings T lambda_max to `target` (bisection; lambda grows with the scale)."""
    task = J.T @ np.diag(gains.lam) @ J
    rate, vector = _fastest_rate(M, np.diag(gains.sigma) + task)
    joint = int(np.argmax(vector**2 * np.diag(M)))
    if period * _fastest_rate(M, task)[0] >= target:
        scale = 0.0
    elif period * rate <= target:
        scale = 1.0
    else:
        low, high = 0.0, 1.0
        for _ in range(60):
            middle = 0.5 * (low + high)
            if period * _fastest_rate(M, middle * np.diag(gains.sigma) + task)[0] > target:
                high = middle
            else:
                low = middle
        scale = low
    return SampledStability(period, rate, period * rate, joint, scale, scale * float(gains.sigma[joint]))
