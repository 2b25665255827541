"""Sub-tasks against finite differences: gradient = d cost, Hessian = d gradient, gradient_rate =
d/dt gradient along motions (with a time-varying target for the orientation cost)."""

import numpy as np
import pinocchio as pin
import pytest

from robot_containment.control.subtasks import (
    JointLimitBarrierCost,
    JointLimitCost,
    JointPostureCost,
    ManipulabilityCost,
    OrientationCost,
)
from robot_containment.model.robot import Robot

H = 1e-6


@pytest.fixture(scope="module")
def panda():
    return Robot.load("panda", "panda_hand_tcp", "xyz", locked_joints=["panda_finger_joint1", "panda_finger_joint2"],
                      load_geometry=False)


def rotating_target(R0, omega):
    """R_d(t) = exp3(omega t) R0 (world angular velocity omega [rad/s])."""
    return lambda t: (pin.exp3(np.asarray(omega) * t) @ R0, np.asarray(omega, dtype=float))


def costs(panda):
    q0 = np.array([0.1, -0.3, 0.2, -2.0, 0.1, 1.8, 0.6])
    R0 = pin.rpy.rpyToMatrix(np.array([np.pi, 0.2, -0.3]))
    return {
        "orientation-fixed": OrientationCost(panda, target=R0, gain=2.0),
        "orientation-moving": OrientationCost(panda, target=rotating_target(R0, [0.3, -0.2, 0.5]), gain=2.0),
        "posture": JointPostureCost(q0, gain=1.5, weights=np.linspace(0.5, 2.0, 7)),
        "limits": JointLimitCost.from_robot(panda, 3.0),
        "barrier": JointLimitBarrierCost.from_robot(panda, 0.5),
        "manipulability": ManipulabilityCost(panda, 1.0),
    }


@pytest.mark.parametrize("which", ["orientation-fixed", "orientation-moving", "posture", "limits", "barrier",
                                   "manipulability"])
def test_gradient_hessian_and_rate_match_finite_differences(panda, which):
    task = costs(panda)[which]
    rng = np.random.default_rng(3)
    q = np.array([0.2, -0.4, 0.1, -1.9, 0.2, 1.7, 0.5]) + 0.05 * rng.normal(size=7)
    qd = rng.normal(size=7)
    t = 0.7
    eye = np.eye(7)
    grad = task.gradient(q, t)
    fd_grad = np.array([(task.cost(q + H * eye[i], t) - task.cost(q - H * eye[i], t)) / (2 * H) for i in range(7)])
    np.testing.assert_allclose(grad, fd_grad, atol=1e-7 * max(1.0, np.abs(grad).max()))
    hess = task.hessian(q, t)
    fd_hess = np.column_stack([(task.gradient(q + H * eye[i], t) - task.gradient(q - H * eye[i], t)) / (2 * H)
                               for i in range(7)])
    np.testing.assert_allclose(hess, fd_hess, atol=1e-6 * max(1.0, np.abs(hess).max()))
    rate = task.gradient_rate(q, qd, t)
    fd_rate = (task.gradient(q + H * qd, t + H) - task.gradient(q - H * qd, t - H)) / (2 * H)
    np.testing.assert_allclose(rate, fd_rate, atol=1e-6 * max(1.0, np.abs(rate).max()))
    np.testing.assert_allclose(task.psi_rate(q, qd, t), -task.gain * rate)


@pytest.mark.parametrize("which", ["orientation-fixed", "orientation-moving", "posture", "limits", "barrier",
                                   "manipulability"])
def test_psi_and_rate_is_psi_and_psi_rate_with_one_kinematics_pass(panda, which, monkeypatch):
    """What the controller calls each step equals the two separate calls bit for bit, and evaluates the
    Jacobians' time variation at most once (the orientation cost's single Pinocchio pass)."""
    task = costs(panda)[which]
    rng = np.random.default_rng(5)
    q = np.array([0.2, -0.4, 0.1, -1.9, 0.2, 1.7, 0.5]) + 0.05 * rng.normal(size=7)
    qd, t = rng.normal(size=7), 0.3
    psi, psi_rate = task.psi(q, t), task.psi_rate(q, qd, t)
    calls = []
    original = pin.computeJointJacobiansTimeVariation
    monkeypatch.setattr(pin, "computeJointJacobiansTimeVariation", lambda *a: calls.append(1) or original(*a))
    both = task.psi_and_rate(q, qd, t)
    np.testing.assert_array_equal(both[0], psi)
    np.testing.assert_array_equal(both[1], psi_rate)
    if which.startswith("orientation"):
        assert len(calls) == 1


def test_the_orientation_cost_is_zero_at_its_target_and_its_gradient_moves_towards_it(panda):
    q = np.array([0.2, -0.4, 0.1, -1.9, 0.2, 1.7, 0.5])
    d = panda.model.createData()
    pin.framesForwardKinematics(panda.model, d, q)
    held = OrientationCost(panda, target=d.oMf[panda.frame_ids[0]].rotation.copy())
    assert held.cost(q) < 1e-20 and np.abs(held.gradient(q)).max() < 1e-10
    tilted = OrientationCost(panda, target=pin.exp3(np.array([0.0, 0.3, 0.0])) @ d.oMf[panda.frame_ids[0]].rotation)
    step = q + 1e-3 * tilted.psi(q)  # a small step along Psi = -k grad f lowers f
    assert tilted.cost(step) < tilted.cost(q)


def test_limit_costs_skip_unbounded_joints():
    lower, upper = np.array([-1.0, -np.inf, 0.0]), np.array([1.0, np.inf, 2.0])
    for task in (JointLimitCost(lower, upper, 1.0), JointLimitBarrierCost(lower, upper, 1.0)):
        q = np.array([0.3, 123.0, 1.5])
        g = task.gradient(q)
        assert g[1] == 0.0 and g[0] != 0.0 and g[2] != 0.0
        assert np.isfinite(task.cost(q))


def test_posture_cost_pulls_back_to_the_posture():
    task = JointPostureCost([0.1, 0.2], gain=2.0)
    np.testing.assert_allclose(task.psi(np.array([0.3, 0.0])), -2.0 * np.array([0.2, -0.2]))
    H_, c = task.quadratic_form()
    np.testing.assert_allclose(H_ @ np.array([0.3, 0.0]) - c, 2.0 * np.array([0.2, -0.2]))
