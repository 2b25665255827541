"""The closed loop with plants that integrate themselves (MuJoCo): sample-and-hold control.

At every step t_k = k dt the plants' states are read into the team's state; at control instants
the controllers compute their torques (the followers' "model" accelerations of their
neighbours come from the controllers' own Pinocchio models, as on hardware), which are held
until the next instant; each plant then advances one step dt with its own integrator, contacts
and joint limits. The storage integrals W and D are accumulated by the rectangle rule from the
controllers' rates at the steps, so the balance of (15) is only an O(dt) estimate here (it is
reported, not used to flag the run).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from ..errors import ConfigurationError
from .engine import MODE_HOLD, TeamEngine
from .recording import RunRecorder
from .result import Result

if TYPE_CHECKING:
    from ..team.graph import Team
    from .mujoco_plant import MujocoPlant


def mujoco_plants(team: Team, dt: float) -> list[MujocoPlant]:
    """A `MujocoPlant` for every member, built from the robot's own source (file, text or
    example_robot_data name), joints and base placement, at timestep dt with MuJoCo's RK4.

    Raises:
        ConfigurationError: A robot was not loaded from a URDF (no source), or has a perturbed plant.
    """
    from .mujoco_plant import MujocoPlant

    plants = []
    for member in team.members:
        robot = member.robot
        if robot.source is None:
            raise ConfigurationError(f"robot '{member.name}': a MuJoCo plant is built from the robot's URDF, and this "
                                     "robot was built from a pinocchio.Model; load it with Robot.load(...)",
                                     robot=member.name, key="plant")
        if member.plant is not None:
            raise ConfigurationError(f"robot '{member.name}': plant perturbations ([plant] tables) apply to the "
                                     "Pinocchio plant only; remove them to simulate in MuJoCo", robot=member.name,
                                     key="plant")
        plants.append(MujocoPlant(robot.source, robot=robot, locked_configuration=robot.locked_configuration,
                                  timestep=dt, integrator="rk4"))
    return plants


def simulate_stepping(team: Team, plants: Sequence[MujocoPlant], steps: int, dt: float, ratio: int, logged: list[int],
                      *, sensor_noise: dict[str, float] | None = None, control_delay: int = 0,
                      progress: Callable[[int, int], None] | None = None,
                      on_step: Callable[[int, float, Result], None] | None = None, callback_every: int = 1,
                      log_every: int = 1, label: str = "mujoco") -> Result:
    """The loop of the module docstring over `steps` steps (see `sim.loop.simulate`)."""
    engine = TeamEngine(team, len(logged), dt, "euler", control_period=ratio * dt, sensor_noise=sensor_noise,
                        control_delay=control_delay)
    engine.initial_state()
    for plant, member in zip(plants, team.members):
        plant.reset(member.q0, member.qd0)
    record = RunRecorder(engine, logged, steps, dt, progress=progress, on_step=on_step, callback_every=callback_every,
                         integrator=label, control_period=ratio * dt, log_every=log_every, order=1,
                         balance_exact=False,
                         balance_note="the plants integrate themselves; W and D are rectangle-rule estimates")
    offsets = engine.offsets
    for k in range(steps + 1):
        t = k * dt
        for plant, member, offset in zip(plants, team.members, offsets):
            n = member.robot.dof
            engine.x[offset : offset + n] = plant.q
            engine.x[offset + n : offset + 2 * n] = plant.qd
        instant = k % ratio == 0
        if instant:
            engine.control_instant(t)
        else:
            engine.evaluate(0, t, MODE_HOLD)
        record(k, t, True)
        if k == steps:
            break
        for plant, torque in zip(plants, engine.held_applied):
            if instant:  # the held torques change only here; MuJoCo keeps qfrc_applied between steps
                plant.set_torque(torque)
            plant.step(1)
        engine.advance(t + dt, dt)  # the storage integrals (the states are read from the plants)
    return record.result
