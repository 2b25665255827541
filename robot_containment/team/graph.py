"""Leaders and a follower: who tracks what, and the order of evaluation (SPEC section 2).

Each leader z tracks its own desired trajectory X_dz(t). The follower tracks
X_ref = sum_z a_z X_Lz of the leaders' *actual* task positions, with
Xd_ref = sum (ad_z X_Lz + a_z Xd_Lz) and Xdd_ref = sum (add_z X_Lz + 2 ad_z Xd_Lz + a_z Xdd_Lz),
where Xdd_L = J_L qdd_L + Jdot_L qd_L uses the leaders' accelerations at the same instant:
leaders are evaluated first.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numba
import numpy as np

from ..control.controller import Controller
from ..errors import ConfigurationError
from ..control.references import Reference
from .weights import Weights
from ..model.robot import Robot

LeaderAcceleration = Literal["model", "omit"]


@dataclass
class Member:
    """A robot of the team with its controller and initial state."""

    name: str
    controller: Controller
    q0: np.ndarray
    qd0: np.ndarray | None = None
    plant: Robot | None = None  # the simulated robot; None: the controller's own model

    def __post_init__(self) -> None:
        robot = self.controller.robot
        if self.plant is None:
            self.plant = robot
        elif (self.plant.model.nq, self.plant.dof) != (robot.model.nq, robot.dof):
            raise ConfigurationError(
                f"'{self.name}': the plant has nq={self.plant.model.nq}, nv={self.plant.dof}; its controller's model "
                f"nq={robot.model.nq}, nv={robot.dof}; give a plant of the same arm"
            )
        self.q0 = np.asarray(self.q0, dtype=float)
        self.qd0 = np.zeros(robot.dof) if self.qd0 is None else np.asarray(self.qd0, dtype=float)
        robot.check_state(self.q0, self.qd0)

    @property
    def robot(self):
        return self.controller.robot


@dataclass
class Leader(Member):
    reference: Reference | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.reference is None or self.reference.dim != self.robot.task_dim:
            got = None if self.reference is None else self.reference.dim
            raise ConfigurationError(
                f"leader '{self.name}': its reference has dimension {got}, its task space {self.robot.task_dim} "
                f"(axes '{self.robot.task_axes}'); give a desired path of that dimension"
            )


@dataclass
class Follower(Member):
    weights: Weights | None = None


@dataclass
class Team:
    """Leaders and an optional follower.

    leader_acceleration -- how the follower's Xdd_ref gets the leaders' accelerations:
        "model": Xdd_L = J_L qdd_L + Jdot_L qd_L with qdd_L from the plant model (exact, the
                 paper's simulation; on hardware it needs a model of the leaders);
        "omit":  Xdd_L = Jdot_L qd_L (no acceleration measurement needed; the follower's
                 zetadot is then inexact and its containment error does not vanish while the
                 leaders accelerate).
    """

    leaders: list[Leader]
    follower: Follower | None = None
    leader_acceleration: LeaderAcceleration = "model"
    members: list[Member] = field(init=False)

    def __post_init__(self) -> None:
        if not self.leaders:
            raise ConfigurationError("a team needs at least one leader")
        names = [m.name for m in self.leaders] + ([self.follower.name] if self.follower else [])
        if len(set(names)) != len(names):
            raise ConfigurationError(f"robot names {names} must be unique")
        if self.leader_acceleration not in ("model", "omit"):
            raise ConfigurationError(f"leader_acceleration = '{self.leader_acceleration}'; use 'model' or 'omit'")
        self.members = list(self.leaders) + ([self.follower] if self.follower else [])
        if self.follower is not None:
            dims = {m.robot.task_dim for m in self.members}
            if len(dims) != 1:
                raise ConfigurationError(
                    f"leaders' and follower's task spaces have dimensions {[m.robot.task_dim for m in self.members]}; "
                    "containment needs one task dimension for all"
                )
            weights = self.follower.weights
            if weights is None or weights.count != len(self.leaders):
                got = None if weights is None else weights.count
                raise ConfigurationError(
                    f"follower '{self.follower.name}': {got} weights for {len(self.leaders)} leaders; give one weight per leader"
                )
        self.task_dim = self.members[0].robot.task_dim
        self.references = [np.zeros((3, m.robot.task_dim)) for m in self.members]
        # per leader, the calls of the hot path looked up once
        self._leader_calls = [
            (leader.reference.sample_into, leader.controller.compute_validated, leader.plant.forward_dynamics,
             leader.robot, ref, ref[0], ref[1], ref[2])
            for leader, ref in zip(self.leaders, self.references)
        ]
        self._weights = np.zeros((3, len(self.leaders)))


    @property
    def roles(self) -> list[str]:
        return ["leader"] * len(self.leaders) + (["follower"] if self.follower else [])

    def commands(self, t: float, states) -> list[np.ndarray]:
        """Evaluate the controllers (leaders first) and the plant (ABA) at time t.

        states -- list of (q, qd) per member (team order). Returns each member's joint
        acceleration; each member's reference (X_ref, Xd_ref, Xdd_ref) is left in `references[k]`.
        """
        if len(states) != len(self.members):
            raise ConfigurationError(f"{len(states)} states for {len(self.members)} robots {[m.name for m in self.members]}")
        checked = []
        for member, (q, qd) in zip(self.members, states):
            ctrl = member.controller
            checked.append((ctrl._as_vector(q, ctrl._shape_q, "q"), ctrl._as_vector(qd, ctrl._shape_v, "qd")))
        return self.commands_validated(t, checked)

    def commands_validated(self, t: float, states) -> list[np.ndarray]:
        """`commands` for states known to be float64 vectors of the right sizes (the simulation's)."""
        follower = self.follower
        qdds = []
        if follower is not None:
            follower_ref = self.references[-1]
            follower_ref[:] = 0.0
            weights = self._weights
            follower.weights.sample_into(t, weights)
            use_qdd = self.leader_acceleration == "model"
        for z, ((q, qd), (sample_into, compute, forward_dynamics, robot, ref, x, xd, xdd)) in enumerate(
            zip(states, self._leader_calls)
        ):
            sample_into(t, ref)
            tau = compute(q, qd, x, xd, xdd).tau_applied
            qdd = forward_dynamics(q, qd, tau)
            qdds.append(qdd)
            if follower is not None:
                _add_weighted_leader(robot._J6, robot._dJ6, robot.rows, robot._X, qd, qdd, weights, z, use_qdd, follower_ref)
        if follower is not None:
            q, qd = states[-1]
            tau = follower.controller.compute_validated(q, qd, follower_ref[0], follower_ref[1], follower_ref[2]).tau_applied
            qdds.append(follower.plant.forward_dynamics(q, qd, tau))
        return qdds

    def held_dynamics(self, states, torques) -> list[np.ndarray]:
        """The plant under torques held since the last control instant (sample-and-hold)."""
        return [m.plant.forward_dynamics(q, qd, tau) for m, (q, qd), tau in zip(self.members, states, torques)]


@numba.njit(cache=True)
def _add_weighted_leader(J6, dJ6, rows, X, qd, qdd, weights, z, use_qdd, ref):
    """Add leader z's share to the follower's reference rows (X_ref, Xd_ref, Xdd_ref):
    a X_L, ad X_L + a Xd_L, add X_L + 2 ad Xd_L + a Xdd_L, with (a, ad, add) = weights[:, z],
    Xd_L = J qd and Xdd_L = Jdot qd (+ J qdd when the leaders' accelerations come from the model)."""
    a, ad, add = weights[0, z], weights[1, z], weights[2, z]
    for i in range(X.shape[0]):
        r = rows[i]
        velocity = 0.0
        acceleration = 0.0
        for j in range(qd.shape[0]):
            velocity += J6[r, j] * qd[j]
            acceleration += dJ6[r, j] * qd[j]
            if use_qdd:
                acceleration += J6[r, j] * qdd[j]
        ref[0, i] += a * X[i]
        ref[1, i] += ad * X[i] + a * velocity
        ref[2, i] += add * X[i] + 2.0 * ad * velocity + a * acceleration
