"""The eleven arms of `tests/test_any_arm.py` when the arm is not its URDF, with `Adaptation()`.

Each plant has every body's mass and rotational inertia scaled by a factor drawn in [0.7, 1.3]
(seeded per arm), a payload of 20 % of the arm's moving mass at the task frame (a 2 cm ball the
URDF does not know), and viscous friction 0.1 N m s/rad on every joint. The controller is the
default one with `adaptation=Adaptation()` (nothing else given), evaluated every 1 ms with the
torque held in between, tracking the 3 cm circle of `test_any_arm` about its start point.
Measured on all eleven (`benchmarks/any_arm_table.py --adaptive` prints the README's table, with
the same runs without adaptation): the RMS of |e| over 10-20 s goes from 70-640 mm to 0.2-12 mm.
The suite runs three of them (each pair of runs costs 5-20 s): UR5, below 1 mm; the Panda, below
10 mm and at least 20 times better than without adaptation; and so101, whose first link is excited
2e7 times less than its last (the adaptation gain's weakest-body floor, without which it diverged
to 0.5 m), below 10 mm and 20 times better. On all three the estimates stay in the parameter set
and |tau| <= B at every step. The gain's cap leaves a margin for a real loop's delay: UR5 with the
torque applied three periods after the state it was computed from still tracks below 1 mm, where
four times the gain loses it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
from test_any_arm import ARMS, STEP, ArmCase, circle_reference

from robot_containment import Adaptation, Controller, Leader, Robot, Team
from robot_containment.control.adaptation.law import default_energy_noise
from robot_containment.sim.loop import simulate
from robot_containment.sim.plant import PinocchioPlant
from robot_containment.sim.result import RobotLog

DURATION = 20.0  # [s]
LATE = 10.0  # [s] the RMS error is taken over the last LATE seconds (10-20 s)
MASS_SPREAD = 0.3  # masses and inertias x [1 - spread, 1 + spread]
PAYLOAD = 0.2  # of the moving mass, at the task frame
VISCOUS = 0.1  # [N m s/rad]
TOLERANCE = 1e-3  # [m] RMS of |e| over the last LATE seconds
TRUSTED_BALANCE = 0.03  # energy_noise in units of its default: a balance as exact as this simulator's


def trusted_balance(robot: Robot) -> Adaptation:
    """`Adaptation()` with the energy balance weighed as exact: energy_noise TRUSTED_BALANCE times
    its default (`default_energy_noise`), a least-squares weight about 1100 times the default's."""
    return Adaptation(energy_noise=TRUSTED_BALANCE * default_energy_noise(robot.model))


def real_arm(robot: Robot, seed: int) -> PinocchioPlant:
    """The arm as it is (module docstring): a plant unlike the robot's model."""
    model = pin.Model(robot.model)
    rng = np.random.default_rng(seed)
    moving = 0.0
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        moving += inertia.mass
        scale = rng.uniform(1 - MASS_SPREAD, 1 + MASS_SPREAD)
        model.inertias[j] = pin.Inertia(inertia.mass * scale, inertia.lever, inertia.inertia * scale)
    frame = model.frames[robot.frame_ids[0]]
    payload = PAYLOAD * moving
    ball = pin.Inertia(payload, frame.placement.translation, np.eye(3) * 0.4 * payload * 0.02**2)
    model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + ball
    return PinocchioPlant(model, name=robot.name, viscous_friction=VISCOUS)


@dataclass
class AdaptiveRun:
    case: ArmCase
    log: RobotLog
    t: np.ndarray
    rms: float  # [m] RMS of |e| over the last `late` seconds


def run_real_arm(case: ArmCase, robot: Robot, adaptation: Adaptation | None, duration: float = DURATION,
                 control_delay: int = 0, late: float = LATE) -> AdaptiveRun:
    """The circle of `test_any_arm` on `real_arm`, with or without adaptation, the torque applied
    `control_delay` periods after the state it was computed from; the RMS error over the last
    `late` seconds."""
    q0 = np.array(case.q0)
    options = {} if case.torque_limit is None else {"torque_limit": list(case.torque_limit)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the gravity warnings of test_any_arm, checked there
        controller = Controller(robot, q_reference=q0, adaptation=adaptation, **options)
        team = Team([Leader(case.name, controller, q0, reference=circle_reference(robot, q0))])
        seed = sorted(ARMS).index(case.name)
        result = simulate(team, duration, STEP, control_period=STEP, control_delay=control_delay,
                          plants={case.name: real_arm(robot, seed)})
    log, t = result.robots[0], result.t
    window = t >= t[-1] - late
    rms = float(np.sqrt(np.mean(np.sum(log.e[window] ** 2, axis=1))))
    return AdaptiveRun(case, log, t, rms)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "tolerance"), [("ur5", TOLERANCE), ("panda", 10 * TOLERANCE), ("so101", 10 * TOLERANCE)])
def test_adaptation_tracks_the_circle_on_an_arm_that_is_not_its_urdf(name, tolerance):
    case = ARMS[name]
    robot = case.load(load_geometry=False)
    run = run_real_arm(case, robot, Adaptation())
    assert run.rms < tolerance, (name, run.rms)
    assert run.log.adaptation is not None and run.log.adaptation.inside.all()
    assert np.all(np.abs(run.log.tau_applied) <= run.log.torque_limit * (1 + 1e-12))
    plain = run_real_arm(case, robot, None)
    assert plain.rms > 20 * run.rms, (name, plain.rms, run.rms)


@pytest.mark.slow
def test_the_default_adaptation_gain_leaves_a_margin_for_the_loops_delay():
    """The cap of the adaptation bandwidth (`control/adaptation/law.py`: T omega_a^2 / omega <= 0.25,
    half the stability limit 1 / (1 + d) of a loop with d = 1 period of delay) holds up to three
    periods: UR5 under the gradient law (the loop the cap is for) with every torque applied three
    periods after the state it was computed from tracks below 1 mm over the last 5 of 10 s
    (measured 0.08 mm, as without delay), where four
    times the gain loses the circle (measured 103 mm; it made the simulated FR3 over libfranka
    diverge)."""
    case = ARMS["ur5"]
    robot = case.load(load_geometry=False)
    run = run_real_arm(case, robot, Adaptation(identification=False), duration=10.0, control_delay=3, late=5.0)
    assert run.rms < TOLERANCE, run.rms
    assert np.all(np.abs(run.log.tau_applied) <= run.log.torque_limit * (1 + 1e-12))
    faster = run_real_arm(case, robot, Adaptation(identification=False, gamma=4.0), duration=10.0, control_delay=3,
                          late=5.0)
    assert faster.rms > 10 * TOLERANCE, faster.rms


@pytest.mark.slow
@pytest.mark.parametrize("name", ["tiago_no_hand", "baxter"])
def test_a_trusted_energy_balance_brings_the_hardest_arms_below_a_millimetre(name):
    """The composite law's least-squares weight is 1 / energy_noise^2. With energy_noise at 0.03 of
    its default (`default_energy_noise`: a weight about 1100 times the default's, right for this
    simulator, whose energy balance is exact) the two arms the default leaves farthest from the
    circle (measured 12.0 and 10.5 mm) track it below 1 mm (measured 0.31 and 0.54 mm; all eleven
    arms 0.04-0.54 mm, and 0.02-0.72 mm on two more draws of each plant). Not the default: on the
    simulated FR3 over libfranka, whose balance is not exact, the same weight diverged (README)."""
    case = ARMS[name]
    robot = case.load(load_geometry=False)
    run = run_real_arm(case, robot, trusted_balance(robot))
    assert run.rms < TOLERANCE, (name, run.rms)
    assert run.log.adaptation is not None and run.log.adaptation.inside.all()
    assert np.all(np.abs(run.log.tau_applied) <= run.log.torque_limit * (1 + 1e-12))
