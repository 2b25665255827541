"""The closed loop with stepped plants (`SteppedPlant`: MuJoCo, a real robot): sample-and-hold control.

At every step t_k = k dt the plants' states are read into the team's state; at control instants
the controllers compute their torques (the followers' "model" accelerations of their
neighbours come from the controllers' own Pinocchio models, as on hardware), which are held
until the next instant; each plant then advances by dt with its own integrator (or its own
clock), contacts and joint limits. The storage integrals W and D are accumulated by the
rectangle rule from the controllers' rates at the steps, so the balance of (15) is only an O(dt)
estimate here (it is reported, not used to flag the run). Every plant's `finish` is called when
the loop ends, also when it fails.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from ..kernel.binding import MODE_HOLD
from .engine import TeamEngine
from .plant import check_plant_step
from .result import Result

if TYPE_CHECKING:
    from .loop import Run
    from .plant import SteppedPlant


def simulate_stepping(run: Run, plants: Sequence[SteppedPlant]) -> Result:
    """The loop of the module docstring for the checked options `run` (see `sim.loop.simulate`),
    one plant per member in team order. The `Result`'s integrator is the plants' kind and own
    integrator, e.g. "mujoco (implicitfast)"."""
    team, timing = run.team, run.timing
    steps, dt, ratio = timing.steps, timing.dt, timing.ratio
    assert ratio is not None  # sample-and-hold: checked by sim.loop
    engine = TeamEngine(team, None, len(run.logged), dt, "euler", control_period=timing.control_period,
                        sensor_noise=run.sensor_noise, control_delay=timing.control_delay, acted_on=plants)
    engine.initial_state()
    label = "+".join(sorted({f"{p.kind} ({p.integrator})" if p.integrator else p.kind for p in plants}))
    record = run.recorder(engine, integrator=label, order=1, balance_exact=False,
                          balance_note="the plants integrate themselves; W and D are rectangle-rule estimates")
    views = [(engine.x[o : o + m.robot.dof], engine.x[o + m.robot.dof : o + 2 * m.robot.dof])
             for m, o in zip(team.members, engine.offsets)]
    for plant, member in zip(plants, team.members):
        check_plant_step(plant, member.name, member.robot.joint_names, member.q0, dt, engine.integrator)
    try:
        for plant, member in zip(plants, team.members):
            plant.reset(member.q0, member.qd0)
        for k in range(steps + 1):
            t = k * dt
            for plant, (q, qd) in zip(plants, views):
                q[:], qd[:] = plant.read()
            instant = k % ratio == 0
            if instant:
                engine.control_instant(t)
            else:
                engine.evaluate(0, t, MODE_HOLD)
            record(k, t, True)
            if k == steps:
                break
            for plant, torque in zip(plants, engine.held_applied):
                if instant:  # the held torques change only at control instants
                    plant.set_torque(torque)
                plant.advance(dt)
            engine.advance(t + dt, dt)  # the storage integrals (the states are read from the plants)
    finally:
        for plant in plants:
            plant.finish()
    return record.result
