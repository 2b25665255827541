"""The adaptive law in simulation: updated at control instants, carried exactly from one instant to
the next, logged with the plant's true values, and its storage V_a monitored."""

import warnings

import numpy as np
import pytest

from robot_containment.analysis.adaptation import adaptive_storage, largest_rise
from robot_containment.cli.outputs import trajectory_arrays
from robot_containment.control import Adaptation, Constant, Controller, Harmonic
from robot_containment.control.subtasks import JointCombinationCost
from robot_containment.errors import ConfigurationError
from robot_containment.model.robot import paper_robot
from robot_containment.sim.evaluation import TeamEvaluator
from robot_containment.sim.loop import simulate
from robot_containment.sim.perturbation import perturbed_model
from robot_containment.sim.plant import PinocchioPlant
from robot_containment.team.graph import Leader, Team

Q0 = np.array([np.pi / 7, np.pi / 7, -np.pi / 7])
ELLIPSE = Harmonic.ellipse([-0.5, 0.6], [0.15, 0.1])
MASSES, INERTIAS, VISCOUS = [1.2, 0.85, 1.15], [0.8, 1.2, 1.1], 0.04


def controller(adaptation=None, period=1e-3):
    robot = paper_robot("sim_leader_1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the sampled-time advice of the gains at 2 ms
        return Controller(robot, torque_limit=20.0, subtask=JointCombinationCost(3), limit_guard=False,
                          control_period=period, adaptation=adaptation, q_reference=Q0)


def heavier_plant(ctrl):
    """The arm with other masses and inertias than its URDF, and viscous friction."""
    model = perturbed_model(paper_robot("sim_leader_1").model, mass_scale=MASSES, inertia_scale=INERTIAS)
    return PinocchioPlant(model, name="L", viscous_friction=VISCOUS)


def run(ctrl, duration, reference=ELLIPSE, period=1e-3):
    team = Team([Leader("L", ctrl, Q0, reference=reference)])
    return simulate(team, duration, period, control_period=period, plants={"L": heavier_plant(ctrl)}).robots[0]


def test_the_simulation_is_the_controllers_own_loop_with_the_torque_held_over_each_period():
    """Oracle: a loop written here, calling `Controller.compute` (which updates the estimates) once
    per period and stepping the plant by RK4 with that torque held, gives the same motion and the
    same estimates (to what the estimates' sensitivity leaves of rounding: the two loops differ by
    1e-12 in their inputs, which the least-squares gain and the projection's active cuts amplify
    up to about 1e6 times)."""
    target = np.array([-0.45, 0.65])
    log = run(controller(Adaptation()), 0.2, Constant(target))
    ctrl = controller(Adaptation())
    plant = heavier_plant(ctrl)
    q, qd, dt = Q0.copy(), np.zeros(3), 1e-3

    def f(x, tau):
        return np.concatenate([x[3:], plant.forward_dynamics(x[:3], x[3:], tau)])

    for row in range(len(log.q) - 1):
        np.testing.assert_allclose(q, log.q[row], rtol=0, atol=1e-6)
        tau = ctrl.compute(q, qd, target).tau_applied.copy()
        np.testing.assert_allclose(ctrl.parameters.theta, log.adaptation.theta[row], rtol=1e-3, atol=1e-5)
        x = np.concatenate([q, qd])
        k1 = f(x, tau)
        k2 = f(x + 0.5 * dt * k1, tau)
        k3 = f(x + 0.5 * dt * k2, tau)
        k4 = f(x + dt * k3, tau)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        q, qd = x[:3], x[3:]
    assert np.abs(log.adaptation.theta[-1] - log.adaptation.theta[0]).max() > 1e-3  # the estimates moved


@pytest.mark.slow
def test_the_estimates_restore_tracking_on_a_heavier_arm_with_friction():
    """The URDF's arm tracks the ellipse to 0.1 mm; the plant's masses and inertias differ by up to
    20 % and it has viscous friction. Without adaptation the error stays at centimetres (about
    40 mm); with `Adaptation()` its RMS over the last 2 s of 12 s is below 0.1 mm (measured 0.03
    mm), the estimates stay in the parameter set, and the friction estimates approach the plant's."""
    plain = run(controller(), 12.0)
    adaptive = run(controller(Adaptation()), 12.0)
    late = slice(-2001, None)
    rms = {name: float(np.sqrt(np.mean(np.sum(log.e[late] ** 2, axis=1)))) for name, log in
           (("plain", plain), ("adaptive", adaptive))}
    assert rms["plain"] > 0.01, rms
    assert rms["adaptive"] < 1e-4, rms
    adaptation = adaptive.adaptation
    assert adaptation.inside.all() and adaptation.updates == 12001
    viscous = [i for i, n in enumerate(adaptation.names) if n.endswith(".viscous")]
    np.testing.assert_allclose(adaptation.theta[-1, viscous], VISCOUS, atol=0.02)
    np.testing.assert_array_equal(adaptation.true[viscous], VISCOUS)
    assert np.abs(adaptive.tau_applied).max() <= 20.0


def test_v_a_never_increases_along_an_unsaturated_run_on_a_heavier_arm():
    """V_a = V (with the plant's M) + 1/2 theta_tilde^T P^-1 theta_tilde does not increase along
    the closed loop (docs/mathematics.rst, "The adaptive law"). On the heavier arm with friction,
    driven unsaturated to a set point 7 cm away by the gradient law alone, it decreases at every
    control period (measured: by at least 5e-5 of V_a(0) per period at the largest step) for two
    periods; a wrong sign of the update or of the friction feed-forward makes it rise."""
    robot = paper_robot("sim_leader_1")
    target = Constant(robot.task_position(Q0) + np.array([0.05, -0.05]))
    for period in (1e-3, 5e-4):
        log = run(controller(Adaptation(identification=False, bandwidth=2.0), period), 1.0, target, period=period)
        assert np.abs(log.tau_applied).max() < 20.0  # unsaturated
        storage = adaptive_storage(log)
        assert np.max(np.diff(storage)) < 0.0, (period, np.max(np.diff(storage)))
        assert storage[-1] < 0.85 * storage[0]
        assert largest_rise(storage)[0] == 0.0


def test_the_results_hold_the_estimates_and_v_a():
    log_result = simulate(Team([Leader("L", controller(Adaptation()), Q0, reference=ELLIPSE)]), 0.05, 1e-3,
                          control_period=1e-3, plants={"L": heavier_plant(None)})
    arrays = trajectory_arrays(log_result)
    log = log_result.robots[0]
    np.testing.assert_array_equal(arrays["L_theta"], log.adaptation.theta)
    assert list(arrays["L_theta_names"][:2]) == ["joint_1.m", "joint_1.mc_x"]
    np.testing.assert_array_equal(arrays["L_V_a"], adaptive_storage(log))
    masses = [i for i, n in enumerate(log.adaptation.names) if n.endswith(".m")]
    np.testing.assert_allclose(arrays["L_theta_plant"][masses], np.array(MASSES) * log.adaptation.nominal[masses])


def test_an_adaptive_controller_runs_at_its_own_period_or_continuously_in_simulate_only():
    team = Team([Leader("L", controller(Adaptation()), Q0, reference=ELLIPSE)])
    with pytest.raises(ConfigurationError, match=r"control_period 0.002 s is not its controller's 0.001 s"):
        simulate(team, 0.01, 1e-3, control_period=2e-3)
    with pytest.raises(ConfigurationError, match=r"robot 'L' adapts its model.*give control_period= \(the controller's, 0.001 s\)"):
        TeamEvaluator(team)  # a user's own loop has no integration steps to carry the estimates over


def test_under_continuous_control_the_estimates_are_integrated_and_v_a_decreases_at_every_step():
    """Without a control_period the estimates are integrated states of the RK4 step
    (`sim/adaptive.py`): on the heavier arm driven unsaturated to a set point 7 cm away by the
    gradient law, V_a = V (the plant's M) + 1/2 theta_tilde^T P^-1 theta_tilde decreases at every
    step (continuous time: dV_a/dt = -(e^T dP/de Phi P + edot^T Lambda edot) <= 0); a flipped
    sign of the rate makes it rise. The composite law tracks the ellipse to 0.1 mm over the last
    2 s of 12 s (measured 0.058 mm; 0.03 mm under 1 ms sample-and-hold)."""
    robot = paper_robot("sim_leader_1")
    target = Constant(robot.task_position(Q0) + np.array([0.05, -0.05]))
    ctrl = controller(Adaptation(identification=False, bandwidth=2.0))
    log = simulate(Team([Leader("L", ctrl, Q0, reference=target)]), 1.0, 1e-3,
                   plants={"L": heavier_plant(ctrl)}).robots[0]
    assert np.abs(log.tau_applied).max() < 20.0 and log.adaptation.updates == 1000
    storage = adaptive_storage(log)
    assert np.max(np.diff(storage)) < 0.0, np.max(np.diff(storage))
    assert storage[-1] < 0.85 * storage[0]
    assert np.abs(log.adaptation.theta[-1] - log.adaptation.theta[0]).max() > 1e-3  # the estimates moved
    ctrl = controller(Adaptation())
    tracked = simulate(Team([Leader("L", ctrl, Q0, reference=ELLIPSE)]), 12.0, 1e-3,
                       plants={"L": heavier_plant(ctrl)}).robots[0]
    assert float(np.sqrt(np.mean(np.sum(tracked.e[-2001:] ** 2, axis=1)))) < 1e-4
    assert tracked.adaptation.inside.all()


def test_a_second_run_of_the_same_controller_starts_its_energy_balance_afresh():
    """`simulate` starts a run at q0: the energy balance's first interval must not join the first
    run's end state to it (the arm did not move there under the held torque). A second run of the
    same controller keeps the estimates and the gain and equals, torque for torque, the run after
    a restart by hand (`AdaptiveLaw.restart`); before, it took that interval in (its first update
    differed, and with it every torque after)."""
    again, by_hand = controller(Adaptation()), controller(Adaptation())
    for ctrl in (again, by_hand):
        run(ctrl, 0.3)
    by_hand.adaptive.restart()
    np.testing.assert_array_equal(again.parameters.theta, by_hand.parameters.theta)  # the first runs were the same
    second, restarted = run(again, 0.1), run(by_hand, 0.1)
    np.testing.assert_array_equal(second.tau_applied, restarted.tau_applied)
    np.testing.assert_array_equal(again.parameters.theta, by_hand.parameters.theta)
