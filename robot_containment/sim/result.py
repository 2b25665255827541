"""The logged signals of a run (docs/specification.rst, "What a run reports"): a `RobotLog` per robot in a `Result`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

import numpy as np


@dataclass
class AdaptationLog:
    """An adaptive robot's estimates at the logged step times (`sim/adaptive.py`); arrays have one
    row per logged step.

    Attributes:
        names: The entries of theta (`sim.adaptive.parameter_names`).
        theta: (rows, p) theta_hat, the estimate the controller's model holds from that time on.
        nominal: (p,) The URDF's values (where `Controller.reset_adaptation` starts).
        true: (p,) The plant's values, or None when they are not known (`note` says why).
        note: Why `true` is None; "" when it is known.
        plant_kinetic_storage: (rows,) 1/2 phi^T M_plant(q) phi [J] with the plant's own M (NaN
            when `true` is None).
        parameter_storage: (rows,) 1/2 (theta_hat - theta)^T P^-1 (theta_hat - theta) [J], P the
            adaptation gain (NaN when `true` is None).
        inside: (rows,) Whether theta_hat lies in the parameter set Theta.
        updates: The updates of the run (one per control instant).
        pulls: Updates whose projection needed the fallback pull (`ParameterSet.project`).
        caveat: Why V_a is not a storage of this run although `true` is known (the plant has
            terms the law does not estimate, such as friction), "" when it is.
    """

    names: tuple[str, ...]
    theta: np.ndarray
    nominal: np.ndarray
    true: np.ndarray | None
    note: str
    plant_kinetic_storage: np.ndarray
    parameter_storage: np.ndarray
    inside: np.ndarray
    updates: int = 0
    pulls: int = 0
    caveat: str = ""


@dataclass
class RobotLog:
    """One robot's signals at the logged step times; arrays have one row per logged step."""

    name: str
    role: str  # "leader" or "follower"
    torque_limit: np.ndarray  # [N m]
    lower_limit: np.ndarray  # [rad]
    upper_limit: np.ndarray  # [rad]
    q: np.ndarray  # [rad]
    qd: np.ndarray  # [rad/s]
    X: np.ndarray  # [m]
    X_ref: np.ndarray  # [m]
    e: np.ndarray  # [m]
    edot: np.ndarray  # [m/s]
    tau_cmd: np.ndarray  # [N m] (8), the held command under sample-and-hold
    tau_applied: np.ndarray  # [N m] S(tau_cmd) (2), or the held torque
    kinetic_storage: np.ndarray  # 1/2 phi^T M phi
    potential_storage: np.ndarray  # 1/2 P^T Phi P + 1/2 e^T Lambda e (limit rows included)
    storage_integral: np.ndarray  # W(t)
    dissipation_integral: np.ndarray  # integral of e^T dP/de Phi P + edot^T Lambda edot
    upsilon: np.ndarray  # Theorem 1's Upsilon integrand
    manipulability: np.ndarray  # sqrt(det(J J^T)) [m^eps]
    damping: np.ndarray  # mu^2 [m^2]
    limit_active: np.ndarray  # -1 / 0 / +1 per joint: the limit guard's rows
    storage_jump: np.ndarray  # V jump at a limit-guard switch
    status: np.ndarray  # kernel status bits
    joint_names: tuple[str, ...] = ()  # the joints, in the order of q
    adaptation: AdaptationLog | None = None  # the estimates, for a controller with an adaptive law

    @property
    def storage(self) -> np.ndarray:
        """This robot's term of V(t) (eq. 11)."""
        return self.kinetic_storage + self.potential_storage + self.storage_integral


@dataclass
class Result:
    """A run: the logged times and one `RobotLog` per robot (team order)."""

    t: np.ndarray  # [s]
    robots: list[RobotLog]
    dt: float  # [s]
    integrator: str
    control_period: float | None  # [s]; None for continuous-time control
    wall_time_s: float = 0.0
    weights: dict[str, np.ndarray] = field(default_factory=dict)  # follower -> a(t) over its neighbours
    neighbours: dict[str, tuple[str, ...]] = field(default_factory=dict)  # follower -> neighbour names
    log_every: int = 1
    order: int = 1  # the integrator's order of accuracy
    balance_exact: bool = True  # False when (15) does not hold exactly: a plant unlike the model, self-integrating plants
    balance_note: str = ""  # why, when not exact

    @property
    def V(self) -> np.ndarray:
        """The storage function (11) of the whole team."""
        return cast(np.ndarray, sum(r.storage for r in self.robots))  # a sum of arrays is an array

    @property
    def storage_jumps(self) -> np.ndarray:
        """The cumulative jump of V at limit-guard switches."""
        return np.cumsum(sum(r.storage_jump for r in self.robots))

    @property
    def balance_residual(self) -> np.ndarray:
        """V(t) - V(0) + integral of the dissipation - jumps at guard switches: 0 along exact solutions (15)."""
        V, jumps = self.V, self.storage_jumps
        return V - V[0] + sum(r.dissipation_integral for r in self.robots) - (jumps - jumps[0])

    def robot(self, name: str) -> RobotLog:
        """The log of robot `name`."""
        for r in self.robots:
            if r.name == name:
                return r
        raise KeyError(f"no robot '{name}' in this result; robots are {[r.name for r in self.robots]}")

    @property
    def leaders(self) -> list[RobotLog]:
        """The leaders' logs."""
        return [r for r in self.robots if r.role == "leader"]

    @property
    def followers(self) -> list[RobotLog]:
        """The followers' logs."""
        return [r for r in self.robots if r.role == "follower"]

    @property
    def follower(self) -> RobotLog | None:
        """The follower's log when there is exactly one (the paper's form), else None."""
        followers = self.followers
        return followers[0] if len(followers) == 1 else None
