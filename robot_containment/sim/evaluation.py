"""A team's laws evaluated for a loop of the user's own: a simulator of theirs, or real robots.

`simulate` integrates a team itself. A user loop instead measures (or integrates) the states and
asks, at every cycle, for the torques::

    evaluator = TeamEvaluator(team, control_period=1e-3)
    for k in range(cycles):
        states = [robot.read() for robot in robots]          # (q [rad], qd [rad/s]) in team order
        torques = evaluator.compute_torques(k * 1e-3, states)
        for robot, tau in zip(robots, torques):
            robot.send(tau)

One call evaluates every member in the team's evaluation order (leaders, then the followers'
strongly connected components, `team/graph.py`): a follower's references are formed from its
neighbours' task points and velocities at the given states and, with
`leader_acceleration = "model"`, from their accelerations J qdd + Jdot qd, qdd being what the
neighbours' plants do under the torques just computed (eq. (1) of the controllers' own models
by default: a real robot's acceleration is not measured). The same compiled evaluation as the
simulation's (`sim/engine.py`) does it, so a user loop and `simulate` agree to rounding.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigurationError
from ..kernel.binding import MODE_CONTINUOUS
from ..validate import positive
from .engine import TeamEngine
from .kinds import team_plants
from .plant import OdePlant

if TYPE_CHECKING:
    from ..team.graph import Member, Team

DEFAULT_PERIOD = 1e-3  # [s] the evaluation step of continuous control (it times nothing there)


class TeamEvaluator:
    """Every member's torque for the measured states of a user loop (module docstring).

    Args:
        team: The `Team`.
        plants: {member name: `OdePlant`} whose forward dynamics give the "model" accelerations
            of those members (e.g. a plant with the real arm's friction); the others use their
            controllers' models.
        control_period: [s] Sample-and-hold control at this period: the commands are shaped
            (command shapers), and "estimated" neighbour accelerations are differenced over it;
            each call is then one control instant. None: continuous control (every call
            evaluates the laws as they are, no shaping).

    Raises:
        ConfigurationError: A bad period, a plant that does not fit its member, or a team that
            needs sample-and-hold control without a period (shapers, "estimated").
    """

    def __init__(self, team: Team, *, plants: Mapping[str, OdePlant] | None = None,
                 control_period: float | None = None) -> None:
        if control_period is not None:
            control_period = positive(control_period, "control_period")
        ode = []
        for member, plant in zip(team.members, team_plants(team, plants, "pinocchio", DEFAULT_PERIOD)):
            if not isinstance(plant, OdePlant):
                raise ConfigurationError(f"robot '{member.name}': the evaluation needs an OdePlant (forward dynamics) for "
                                         f"its model accelerations, got {type(plant).__name__}", robot=member.name,
                                         key="plants")
            ode.append(plant)
        self.team, self.control_period = team, control_period
        self._engine = TeamEngine(team, ode, 1, control_period or DEFAULT_PERIOD, control_period=control_period)

    @property
    def members(self) -> list[Member]:
        """The team's members, in the order of the states and torques."""
        return self.team.members

    def commands(self, t: float, states: Sequence[tuple[ArrayLike, ArrayLike]]) -> list[np.ndarray]:
        """Evaluate every controller and plant at time t [s] for the states [(q [rad], qd [rad/s]),
        ...] in team order.

        Returns:
            Each member's joint acceleration qdd [rad/s^2] from its plant under the torque it
            gets. The references are then in `references()`, the torques in `applied_torques()`
            and each controller's `step`.

        Raises:
            ConfigurationError: Not one state per member.
            StateError: A state of the wrong size or not finite (named).
        """
        engine = self._engine
        saved = engine.x.copy()
        engine.set_state(states)
        try:
            if self.control_period is None:
                engine.evaluate(0, float(t), MODE_CONTINUOUS)
            else:
                engine.control_instant(float(t))
        finally:
            engine.x[:] = saved
        return [np.array(p.ddq) for p in engine.plants]

    def compute_torques(self, t: float, states: Sequence[tuple[ArrayLike, ArrayLike]]) -> list[np.ndarray]:
        """The torques [N m] to apply to every member at time t [s] for the measured states
        [(q, qd), ...] (team order): `commands`, then `applied_torques`."""
        self.commands(t, states)
        return self.applied_torques()

    def applied_torques(self) -> list[np.ndarray]:
        """The torques [N m] of the last evaluation: S(tau_cmd) (2), shaped and held under
        sample-and-hold control (copies)."""
        if self.control_period is None:
            return [m.controller.step.tau_applied.copy() for m in self.team.members]
        return [h.copy() for h in self._engine.held_applied]

    def references(self) -> list[np.ndarray]:
        """Each member's (X_ref [m], Xd_ref [m/s], Xdd_ref [m/s^2]) rows of the last evaluation (copies)."""
        return [r.copy() for r in self._engine.references]
