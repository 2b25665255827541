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

import numpy as np

from .controller import Controller
from .errors import ConfigurationError
from .references import Reference, Weights

LeaderAcceleration = Literal["model", "omit"]


@dataclass
class Member:
    """A robot of the team with its controller and initial state."""

    name: str
    controller: Controller
    q0: np.ndarray
    qd0: np.ndarray | None = None

    def __post_init__(self) -> None:
        robot = self.controller.robot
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
        n = len(self.leaders)
        self._XL = np.zeros((n, self.task_dim))
        self._XdL = np.zeros((n, self.task_dim))
        self._XddL = np.zeros((n, self.task_dim))

    @property
    def roles(self) -> list[str]:
        return ["leader"] * len(self.leaders) + (["follower"] if self.follower else [])

    def commands(self, t: float, states, qdd_out, references_out=None) -> None:
        """Evaluate the controllers (leaders first) and the plant (ABA) at time t.

        states         -- list of (q, qd) per member
        qdd_out        -- list of arrays receiving each member's joint acceleration
        references_out -- optional list of (3, task_dim) arrays receiving each reference
        """
        for z, leader in enumerate(self.leaders):
            q, qd = states[z]
            x, xd, xdd = leader.reference.sample(t)
            tau = leader.controller.compute(q, qd, x, xd, xdd).tau_applied
            qdd_out[z][:] = leader.robot.forward_dynamics(q, qd, tau)
            if references_out is not None:
                references_out[z][0], references_out[z][1], references_out[z][2] = x, xd, xdd
            if self.follower is not None:
                self._leader_task_state(z, leader.robot, qd, qdd_out[z])
        if self.follower is None:
            return
        k = len(self.leaders)
        a, ad, add = self.follower.weights.sample(t)
        x = a @ self._XL
        xd = ad @ self._XL + a @ self._XdL
        xdd = add @ self._XL + 2.0 * (ad @ self._XdL) + a @ self._XddL
        q, qd = states[k]
        tau = self.follower.controller.compute(q, qd, x, xd, xdd).tau_applied
        qdd_out[k][:] = self.follower.robot.forward_dynamics(q, qd, tau)
        if references_out is not None:
            references_out[k][0], references_out[k][1], references_out[k][2] = x, xd, xdd

    def held_dynamics(self, states, torques, qdd_out) -> None:
        """The plant under torques held since the last control instant (sample-and-hold)."""
        for member, (q, qd), tau, qdd in zip(self.members, states, torques, qdd_out):
            qdd[:] = member.robot.forward_dynamics(q, qd, tau)

    def _leader_task_state(self, z: int, robot, qd: np.ndarray, qdd: np.ndarray) -> None:
        """X_L, Xd_L = J qd, Xdd_L = J qdd + Jdot qd from the terms the leader's controller just used."""
        J, Jd = robot._J6[robot.rows], robot._dJ6[robot.rows]
        self._XL[z] = robot._X
        self._XdL[z] = J @ qd
        self._XddL[z] = Jd @ qd
        if self.leader_acceleration == "model":
            self._XddL[z] += J @ qdd
