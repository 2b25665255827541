"""The adaptive law's pieces against oracles: the regressor against Pinocchio's dynamics, the
parameter set's projection against its defining property, and the law at theta_hat = theta
against the paper's law."""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_containment import Controller, Robot
from robot_containment.control.adaptation import Adaptation
from robot_containment.control.adaptation.parameters import PULL_ANCHOR
from robot_containment.errors import ConfigurationError
from robot_containment.model.regressor import Regressor, dynamic_parameters, pseudo_inertia
from robot_containment.model.robot import paper_robot

ARMS = {
    "paper": lambda: paper_robot("sim_leader_1"),
    "ur5": lambda: Robot.load("ur5", "tool0", "xyz", load_geometry=False),
    "panda": lambda: Robot.load("panda", "panda_hand_tcp", "xyz", load_geometry=False,
                                locked_joints=["panda_finger_joint1", "panda_finger_joint2"]),
    "baxter (7 of 19 joints)": lambda: Robot.load("baxter", "left_gripper", "xyz", load_geometry=False, joints=[
        "left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2"]),
}


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request):
    return ARMS[request.param]()


def _full_mass_matrix(model, data, q):
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def test_the_regressor_is_the_dynamics_with_the_christoffel_coriolis_matrix(arm):
    model = arm.model
    data = model.createData()
    regressor, theta = Regressor(model), dynamic_parameters(model)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        qd, zeta, zetadot = rng.normal(size=(3, model.nv))
        expected = (_full_mass_matrix(model, data, q) @ zetadot + pin.computeCoriolisMatrix(model, data, q, qd) @ zeta
                    + pin.computeGeneralizedGravity(model, data, q))
        got = regressor.torque(q, qd, zeta, zetadot) @ theta
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-10 * np.abs(expected).max())
        np.testing.assert_allclose(regressor.gravity(q) @ theta, pin.computeGeneralizedGravity(model, data, q),
                                   atol=1e-10 * np.abs(expected).max())
        energy = pin.computeKineticEnergy(model, data, q, qd) + pin.computePotentialEnergy(model, data, q)
        assert regressor.energy(q, qd) @ theta == pytest.approx(energy, rel=1e-12, abs=1e-12)


def test_a_consistent_urdf_body_has_a_positive_semidefinite_pseudo_inertia(arm):
    theta = dynamic_parameters(arm.model)
    for k in range(arm.model.njoints - 1):
        J = pseudo_inertia(theta[10 * k:10 * k + 10], 0.3)
        assert np.linalg.eigvalsh(J)[0] >= -1e-12 * max(1.0, J[3, 3])


def _adaptive(robot, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        q = np.clip(np.full(robot.dof, 0.3), robot.lower_limits, robot.upper_limits)
        return Controller(robot, q_reference=q, adaptation=Adaptation(**options))


@pytest.fixture(scope="module")
def space_and_nominal():
    law = _adaptive(paper_robot("exp_follower"), friction="viscous+coulomb", rotor_inertia=True).adaptive
    return law.space, law.nominal


def _metric(rng, size, condition):
    """A random positive definite gain of the given condition number (the least-squares gain is full)."""
    Q, _ = np.linalg.qr(rng.normal(size=(size, size)))
    return (Q * np.logspace(0, -np.log10(condition), size)) @ Q.T


@pytest.mark.slow
@settings(max_examples=80, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), spread=st.floats(0.0, 8.0), condition=st.floats(1.0, 1e6))
def test_any_point_is_projected_into_the_set(space_and_nominal, seed, spread, condition):
    space, nominal = space_and_nominal
    rng = np.random.default_rng(seed)
    x = nominal + spread * rng.normal(size=space.size) * (np.abs(nominal) + 0.1)
    projected, _ = space.project(x, _metric(rng, space.size, condition))
    assert space.contains(projected)


@pytest.mark.slow
@settings(max_examples=80, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), step=st.floats(1e-7, 1e-2), mix=st.floats(0.0, 1.0),
       condition=st.floats(1.0, 1e4))
def test_an_updates_projection_moves_towards_every_point_of_the_set(space_and_nominal, seed, step, mix, condition):
    """From a point of the set, one step out: the projection in the gain's metric by cutting planes
    ends no farther from any point of the set (V_a's parameter term does not grow); when the rounds
    do not end inside, the pull towards the start (moved a little inside) ends no farther than the
    farther of that anchor and the step."""
    space, nominal = space_and_nominal
    rng = np.random.default_rng(seed)
    start = (1 - mix) * nominal + mix * space.interior(nominal)
    gain = _metric(rng, space.size, condition)
    x = start + step * gain @ rng.normal(size=space.size) / np.linalg.norm(gain, 2) * (1 + np.abs(start).max())
    projected, pulled = space.project(x, gain, inside=start)
    assert space.contains(projected)
    inverse = np.linalg.inv(gain)
    for point in (nominal, space.interior(nominal), start):
        before, after = x - point, projected - point
        bound = before @ inverse @ before
        if pulled:
            anchor = (1 - PULL_ANCHOR) * start + PULL_ANCHOR * space.interior(x)
            bound = max(bound, (anchor - point) @ inverse @ (anchor - point))
        assert after @ inverse @ after <= bound * (1 + 1e-9) + 1e-24


def test_at_the_urdfs_parameters_the_adaptive_law_is_the_papers_law():
    robot = Robot.load("ur5", "tool0", "xyz", load_geometry=False)
    q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = Controller(robot, q_reference=q0)
        adaptive = Controller(robot, q_reference=q0, adaptation=Adaptation(friction="viscous+coulomb", rotor_inertia=True))
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, qd = q0 + 0.1 * rng.normal(size=6), rng.normal(size=6)
        x, xd, xdd = robot.task_position(q) + 0.01 * rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        with warnings.catch_warnings(record=True) as plain_warnings:  # random states reach the guards
            warnings.simplefilter("always")
            expected = plain.compute(q, qd, x, xd, xdd).tau_cmd.copy()
        adaptive.reset_adaptation()
        with warnings.catch_warnings(record=True) as adaptive_warnings:
            warnings.simplefilter("always")
            got = adaptive.compute(q, qd, x, xd, xdd).tau_cmd
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
        # and it warns as the paper's law does
        assert [(w.category, str(w.message)) for w in adaptive_warnings] == [(w.category, str(w.message)) for w in plain_warnings]


def test_the_estimates_live_in_the_controllers_copy_of_the_robot():
    robot = paper_robot("sim_leader_1")
    before = dynamic_parameters(robot.model)
    controller = _adaptive(robot)
    assert controller.robot is not robot
    q = np.array([0.4, 0.4, -0.4])
    for _ in range(50):
        controller.compute(q, np.zeros(3), robot.task_position(q) + np.array([0.05, 0.0]))
    assert not np.array_equal(controller.parameters.theta, controller.adaptive.nominal)
    np.testing.assert_array_equal(dynamic_parameters(robot.model), before)
    np.testing.assert_allclose(dynamic_parameters(controller.robot.model), controller.parameters.theta[:30], rtol=1e-12, atol=1e-15)
    controller.reset_adaptation()
    np.testing.assert_array_equal(controller.parameters.theta, controller.adaptive.nominal)


def test_a_reset_restarts_the_energy_balance_with_a_fixed_q_reference_too():
    """`Controller.reset` starts a new run: the energy balance's next interval must not join the
    state before the reset to the one after it (a jump of the arm the held torque did no work
    over), and a pending tracking pause does not carry over; the estimates are kept. Oracle: the
    same controller whose law is restarted by hand (`AdaptiveLaw.restart`). Without q_reference
    `reset(q)` always restarted it; with one it returned first."""
    robot = paper_robot("sim_leader_1")
    reset, restarted, neither = (_adaptive(robot) for _ in range(3))
    before = [(np.array([0.4, 0.4, -0.4]), np.array([0.2, -0.1, 0.3])),
              (np.array([0.41, 0.39, -0.38]), np.array([0.25, -0.15, 0.2]))]
    after = (np.array([-0.2, 0.8, 0.1]), np.array([0.0, 0.1, -0.2]))
    target = robot.task_position(before[0][0]) + np.array([0.05, 0.0])
    for controller in (reset, restarted, neither):
        for q, qd in before:
            controller.compute(q, qd, target)
        controller.adaptive.sent(np.full(3, 1e3))  # a pending pause of the next tracking step
    reset.reset()
    restarted.adaptive.restart()
    for controller in (reset, restarted, neither):
        controller.compute(*after, target)
    np.testing.assert_array_equal(reset.parameters.theta, restarted.parameters.theta)
    assert not np.allclose(neither.parameters.theta, restarted.parameters.theta, rtol=1e-9, atol=0)


@pytest.mark.parametrize(("options", "problem"), [
    ({"gamma": True}, "gamma: expected a number"),
    ({"gamma": 0.0}, "gamma: must be > 0"),
    ({"friction": "stiction"}, "friction: 'stiction' is unknown"),
    ({"mass_range": (1.2, 2.0)}, "must bracket 1"),
    ({"rotor_inertia": 1}, "rotor_inertia: expected true or false"),
    ({"radius_factor": 0.5}, "must be >= 1"),
    ({"terms": "gravity"}, "'gravity' estimates masses and first moments only"),
])
def test_bad_options_are_refused_naming_the_key(options, problem):
    with pytest.raises(ConfigurationError, match=problem):
        Adaptation(**options)


def test_the_tracking_rate_is_minus_the_gain_times_the_regressors_transpose_times_phi():
    """`rate` forms Y_u^T phi without forming Y_u: against the full Y_u of `torque_regressor` (the
    bodies' columns of Pinocchio's regressors, then the joint terms' diagonals, friction at qd) at
    random states."""
    law = _adaptive(paper_robot("exp_follower"), friction="viscous+coulomb", rotor_inertia=True).adaptive
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, phi, zeta, zetadot = (rng.normal(size=law.n) for _ in range(5))
        Y = law.torque_regressor(q, qd, zeta, zetadot, friction_at=qd)
        assert Y.shape == (law.n, law.space.size)
        np.testing.assert_allclose(law.rate(q, qd, phi, zeta, zetadot), -(law.gain @ (Y.T @ phi)), rtol=1e-12,
                                   atol=1e-12 * np.abs(law.gain).max())


def test_the_compiled_law_feeds_forward_the_regressor_times_the_estimates():
    """Delta of (8) is Y(q, qd, zeta, zetadot) theta_hat - J^T(...): between two estimates (bodies,
    rotor inertia and friction all different) at one state, Delta differs by Y (theta_1 - theta_2),
    Y with the friction columns at zeta (b zeta + c tanh(zeta / v_c), fed forward by the kernel)."""
    robot = Robot.load("ur5", "tool0", "xyz", load_geometry=False)
    q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        controller = Controller(robot, q_reference=q0, adaptation=Adaptation(friction="viscous+coulomb",
                                                                                  rotor_inertia=True))
    law = controller.adaptive
    rng = np.random.default_rng(11)
    inside = [law.space.interior(law.nominal), law.nominal + np.concatenate(
        [np.zeros(law.space.body_size), 0.8 * law.space.joint_upper])]
    assert all(law.space.contains(theta) for theta in inside)
    for _ in range(5):
        q, qd = q0 + 0.1 * rng.normal(size=6), 0.5 * rng.normal(size=6)
        x, xd = robot.task_position(q) + 0.01 * rng.normal(size=3), 0.1 * rng.normal(size=3)
        deltas, signals = [], []
        for theta in inside:
            law.theta = theta.copy()
            law.write()
            step = controller.compute(q, qd, x, xd)
            deltas.append(step.delta.copy())
            signals.append((step.zeta.copy(), step.zetadot.copy()))
        np.testing.assert_array_equal(signals[0][0], signals[1][0])  # zeta is kinematic: the estimates do not move it
        zeta, zetadot = signals[0]
        assert np.abs(zeta).min() > 0  # every friction column is excited
        Y = law.torque_regressor(q, qd, zeta, zetadot)
        expected = Y @ (inside[0] - inside[1])
        np.testing.assert_allclose(deltas[0] - deltas[1], expected, rtol=0, atol=1e-10 * np.abs(expected).max())


@pytest.mark.slow
@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), step=st.floats(1e-6, 1e-2), condition=st.floats(1.0, 1e4))
def test_the_cuts_kept_between_projections_do_not_change_them(space_and_nominal, seed, step, condition):
    """Each projection starts from the cuts the previous one kept (`ParameterSet.project`); every cut
    contains all of Theta, so the result is still the projection onto Theta, to the accuracy at
    which the rounds stop (in Theta to its tolerance, where a curved face is met by planes): along
    a path of updates that leave the set, within 1e-3 of the projection's step (in the gain's
    metric) of the points found with the cuts forgotten before every projection, and in Theta."""
    space, nominal = space_and_nominal
    rng = np.random.default_rng(seed)
    gain = _metric(rng, space.size, condition)
    scale = step * (1 + np.abs(nominal).max()) / np.linalg.norm(gain, 2)
    space.restart()
    theta = nominal.copy()
    for _ in range(8):
        x = theta + scale * gain @ rng.normal(size=space.size)
        forgetful = copy.deepcopy(space)  # the same set, with the cuts it kept
        forgetful.restart()
        kept, pulled = space.project(x, gain, inside=theta)
        fresh, fresh_pulled = forgetful.project(x, gain, inside=theta)
        assert space.contains(kept)
        if not (pulled or fresh_pulled):  # the pull is the fallback's point, not the projection
            inverse = np.linalg.inv(gain)
            apart, moved = kept - fresh, x - fresh
            assert apart @ inverse @ apart <= 1e-6 * (moved @ inverse @ moved) + 1e-30
        theta = kept
