"""The adaptive law where the arm does not get its torque (`AdaptiveLaw.sent`): a rate limit or a
shaper changes the torque sent, and the next update leaves out its tracking term, since phi then
carries the torque the arm did not get rather than the model's error."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from robot_containment import Adaptation, Controller, Follower, Leader, Team
from robot_containment.analysis.metrics import hull_distance
from robot_containment.control import Harmonic
from robot_containment.control.adaptation import law as adaptive_law
from robot_containment.control.shaping import LowPassFilter, ShapingChain, TorqueRateLimiter
from robot_containment.model.robot import paper_robot
from robot_containment.realtime.franka.model import FRANKY_SIM_ARMATURE, EndEffectorLoad, franka_robot
from robot_containment.sim.loop import simulate
from robot_containment.sim.plant import PinocchioPlant

FR3_START = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785])  # franky-sim's start posture [rad]
FR3_DRY_FRICTION = np.array([1.137] * 4 + [0.763, 0.44, 0.248])  # franky-sim's frictionloss [N m]


def _moving_law():
    """An adaptive law (gradient only) part way along a motion, and the state of its next update."""
    robot = paper_robot("sim_leader_1")
    q = np.array([np.pi / 7, np.pi / 7, -np.pi / 7])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        controller = Controller(robot, torque_limit=20.0, adaptation=Adaptation(identification=False))
        reference = Harmonic.ellipse([-0.5, 0.6], [0.15, 0.1])
        step = controller.compute(q, np.full(3, 0.2), *reference.sample(0.0))
    return controller, step.tau_applied.copy(), (q + 1e-3, np.full(3, 0.21), *reference.sample(1e-3))


def _moves(controller, state):
    """The relative change of theta over the update at `state`."""
    law = controller.adaptive
    before = law.theta.copy()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper arm's velocity guard at this state, not checked here
        controller.compute(*state)
    return float(np.abs(law.theta - before).max()) / float(np.abs(before).max())


@pytest.mark.parametrize("deficit", [0.0, 0.5e-3, 2e-3, np.nan])
@pytest.mark.parametrize("delay", [0, 2])
def test_a_torque_sent_unlike_the_laws_leaves_out_the_tracking_step_after_it_acts(deficit, delay):
    """Sent as computed, or within DEFICIT of B: every update moves theta by its tracking term;
    beyond it (or not finite), the update `delay + 1` periods on leaves theta where it was (to
    the rounding of the projection, which the URDF's parameters on the set's boundary meet), and
    only that one."""
    controller, computed, state = _moving_law()
    law = controller.adaptive
    sent = computed.copy()
    sent[1] += deficit * law._limit[1]
    law.sent(sent, delay=delay)
    q, qd, *reference = state
    moves = [_moves(controller, (q + 1e-3 * k, qd, *reference)) for k in range(delay + 2)]
    paused = not deficit <= adaptive_law.DEFICIT
    for k, moved in enumerate(moves):
        if paused and k == delay:
            assert moved < 1e-12
        else:
            assert moved > 1e-7, (k, moves)


def test_a_low_pass_filters_lag_is_not_a_limit_and_a_rate_limiters_clamp_is():
    """`CommandShaper.limited`: a filter always lags a moving command, which must not pause the
    adaptation (it would most of the time); the rate limiter's clamp and a chain holding one do."""
    command = np.array([5.0, -5.0, 0.0])
    low_pass = LowPassFilter(np.full(3, 20.0), 30.0)
    limiter = TorqueRateLimiter(np.full(3, 20.0), 1000.0)
    chain = ShapingChain([TorqueRateLimiter(np.full(3, 20.0), 1000.0), LowPassFilter(np.full(3, 20.0), 30.0)])
    for shaper in (low_pass, limiter, chain):
        shaper.apply(command, 1e-3)
    assert not low_pass.limited and limiter.limited and chain.limited
    limiter.reset(limiter.output)
    limiter.apply(limiter.output + 0.5, 1e-3)  # a step within r dt
    assert not limiter.limited


def test_an_adaptive_law_behind_a_low_pass_filter_keeps_adapting():
    """A shaped simulation (the paper arm, LowPassFilter at 30 Hz, the gradient law): no update
    leaves its tracking term out, although the filtered torque lags the law's by far more than
    DEFICIT of B through the run."""
    robot = paper_robot("sim_leader_1")
    q0 = np.array([np.pi / 7, np.pi / 7, -np.pi / 7])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        controller = Controller(robot, torque_limit=20.0, adaptation=Adaptation(identification=False),
                                shaping=LowPassFilter(np.full(3, 20.0), 30.0))
        team = Team([Leader("L", controller, q0, reference=Harmonic.ellipse([-0.5, 0.6], [0.15, 0.1]))])
        result = simulate(team, 0.5, 1e-3, control_period=1e-3)
    log = result.robots[0]
    assert np.abs(log.tau_applied - np.clip(log.tau_cmd, -20.0, 20.0)).max() > 10 * adaptive_law.DEFICIT * 20.0
    steps = np.abs(np.diff(log.adaptation.theta, axis=0)).max(axis=1)
    assert np.all(steps[:-1] > 0.0)


def _fr3_team():
    hand = EndEffectorLoad(0.73, np.array([0.0, 0.0, 0.05]), np.eye(3) * 1e-3)
    bases = {"L1": [0.0, 0.06, 0.0], "L2": [0.0, -0.06, 0.0], "F": [0.0, 0.0, -0.04]}
    robots = {name: franka_robot(np.eye(4), name=name, base_placement={"xyz": base}, load=hand,
                                 armature=FRANKY_SIM_ARMATURE) for name, base in bases.items()}
    adaptation = Adaptation(friction="viscous+coulomb", identification=False)

    def controller(robot):
        bound = Controller(robot, q_reference=FR3_START, adaptation=adaptation).torque_limit
        return Controller(robot, q_reference=FR3_START, adaptation=adaptation,
                          shaping=TorqueRateLimiter(bound, 1000.0))

    leaders = [Leader(name, controller(robots[name]), FR3_START,
                      reference=Harmonic(robots[name].task_position(FR3_START), [0.0, 0.02, 0.02], 1.0,
                                         [0.0, np.pi / 2, 0.0])) for name in ("L1", "L2")]
    team = Team(leaders, follower=Follower("F", controller(robots["F"]), FR3_START, weights=[0.5, 0.5]))
    plants = {name: PinocchioPlant(robot.model, name=name, viscous_friction=0.1, coulomb_friction=FR3_DRY_FRICTION)
              for name, robot in robots.items()}
    return team, plants


def _run_team():
    team, plants = _fr3_team()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = simulate(team, 3.0, 1e-3, control_period=1e-3, control_delay=1, plants=plants)
    X = np.array([log.X[-1] for log in result.robots])
    follower = result.robots[2].adaptation
    masses = [follower.theta[-1][10 * k] / follower.theta[0][10 * k] for k in range(7)]
    return hull_distance(X[2][None], X[:2][None])[0], np.array(masses), follower.pulls


@pytest.mark.slow
def test_a_rate_limited_start_with_a_period_of_delay_does_not_wind_the_followers_estimates_up(monkeypatch):
    """Three FR3 models (franky-sim's rotor inertia, a 0.73 kg hand, its joints' dry friction in the
    plant), every controller adapting at the default gain behind libfranka's 1000 N m/s rate limit
    with one period of delay: the follower starts 4 cm outside the leaders' hull and its first
    torques ramp up for tens of milliseconds. With the pause it is within 3 mm of the hull at 3 s,
    its masses within 0.9-1.6 of the URDF's and no pull needed; with the tracking term kept through
    the ramp (DEFICIT infinite) its estimates run to the set's bounds and it ends centimetres away."""
    distance, masses, pulls = _run_team()
    assert distance < 3e-3
    assert masses.min() > 0.9 and masses.max() < 1.6 and pulls == 0
    monkeypatch.setattr(adaptive_law, "DEFICIT", np.inf)
    distance, masses, pulls = _run_team()
    assert distance > 2e-2 and masses.max() >= 1.99 and pulls > 0
