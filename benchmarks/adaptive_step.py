"""The adaptive law's cost: its step and its closed loop against their Pinocchio floors.

    python benchmarks/adaptive_step.py [--rounds 15]

Timed interleaved in one process (`run.interleaved`: A B A B ..., medians of the per-round ratio).
- floor of an adaptive step: the step's floor (`run.floor_call`) plus the calls the update needs:
  computeJointTorqueRegressor twice (Y of `model/regressor.py`), computeKineticEnergyRegressor and
  computePotentialEnergyRegressor (the energy balance);
- our adaptive step: `Controller(robot, adaptation=Adaptation()).compute` (the law, the friction
  feed-forward, the update with its projection) along the states of a closed-loop run (a 3 cm
  circle, 1 ms sample-and-hold): consecutive states, as the update meets them (random states make
  every energy balance a jump far outside the parameter set, the projection's worst case);
- floor of the closed loop: `run.loop_floor` (RK4, four stages) plus the update's calls once per
  control instant; ours: `simulate` of one adaptive leader under sample-and-hold control at 1 ms,
  on a plant that is its model and on one that is not (masses and inertias x 1.2, viscous friction
  0.1 N m s/rad): there the estimates move to the parameter set's boundary and stay on it, and
  every update's projection has to bring them back.
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin
from run import arm, floor_call, interleaved, loop_floor, random_states, repeat

from robot_containment import Adaptation, Controller
from robot_containment.control import Harmonic
from robot_containment.sim.loop import simulate
from robot_containment.sim.perturbation import perturbed_model
from robot_containment.sim.plant import PinocchioPlant
from robot_containment.team.graph import Leader, Team


def update_floor(robot: Any) -> Callable[..., None]:
    """The Pinocchio calls of one update (module docstring)."""
    m, d = robot.model, robot.model.createData()
    step = floor_call(robot)
    torque, kinetic, potential = (pin.computeJointTorqueRegressor, pin.computeKineticEnergyRegressor,
                                  pin.computePotentialEnergyRegressor)

    def call(q: np.ndarray, qd: np.ndarray, *_: Any) -> None:
        step(q, qd)
        torque(m, d, q, qd, qd)
        torque(m, d, q, qd, qd)
        kinetic(m, d, q, qd)
        potential(m, d, q)

    return call


def trajectory(team: Team, reference: Harmonic) -> list[tuple[np.ndarray, ...]]:
    """(q, qd, X_ref, Xd_ref, Xdd_ref) at the control instants of a 0.5 s closed-loop run of `team`."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = simulate(team, 0.5, 1e-3, control_period=1e-3)
    log = result.robots[0]
    return [(q, qd, *reference.sample(t)) for q, qd, t in zip(log.q, log.qd, result.t)]


def adaptive_controller(robot: Any, options: dict[str, Any], q0: np.ndarray) -> Controller:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Controller(robot, q_reference=q0, adaptation=Adaptation(), **options)


def bench(name: str, rounds: int) -> str:
    """One arm's row (module docstring)."""
    robot, options = arm(name)
    q0 = random_states(robot, 1)[0][0]
    reference = Harmonic(robot.task_position(q0), [0.03] * robot.task_dim, 1.0)

    def team() -> Team:
        return Team([Leader("L", adaptive_controller(robot, options, q0), q0, reference=reference)])

    states = trajectory(team(), reference)
    controller = adaptive_controller(robot, options, q0)
    per_round = len(states)
    step = interleaved(repeat(controller.compute, states, per_round), repeat(update_floor(robot), states, per_round),
                       rounds)

    def loop(plants: dict[str, PinocchioPlant] | None = None) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            simulate(team(), 1.0, 1e-3, control_period=1e-3, plants=plants)

    heavier = perturbed_model(robot.model, mass_scale=1.2, inertia_scale=1.2)

    def unlike() -> None:
        loop({"L": PinocchioPlant(heavier, name="L", viscous_friction=0.1)})

    stages, updates = loop_floor(team(), 1001, 4), update_floor(robot)

    def floor() -> None:
        stages()
        for k in range(1001):
            updates(*states[k % len(states)][:2])

    closed = interleaved(loop, floor, max(3, rounds // 5))
    other = interleaved(unlike, floor, max(3, rounds // 5))
    return (f"| {name} | {step['ours_s'] / per_round * 1e6:.0f} | {step['floor_s'] / per_round * 1e6:.0f} | "
            f"{step['ratio_median']:.1f} ({step['ratio_min']:.1f}-{step['ratio_max']:.1f}) | {closed['ours_s']:.2f} | "
            f"{closed['floor_s']:.3f} | {closed['ratio_median']:.1f} | {other['ours_s']:.2f} | {other['ratio_median']:.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=15)
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # random states trip the guards' warnings; timing only here
    print("| arm | adaptive step [us] | its floor [us] | ratio (median, min-max) | closed loop, 1 s [s] | its floor [s] "
          "| ratio | closed loop, plant unlike the model [s] | ratio |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in ("planar-3", "ur5", "panda"):
        print(bench(name, args.rounds), flush=True)


if __name__ == "__main__":
    main()
