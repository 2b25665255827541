"""The kernel's arithmetic on the adaptive law's estimates (`kernel/estimates.c`) against numpy:
the parameter set's membership test against the pseudo-inertias' eigenvalues, the recursive
least-squares step against its formula."""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_containment import Controller
from robot_containment.control.adaptation import Adaptation
from robot_containment.control.adaptation.parameters import FEASIBILITY
from robot_containment.kernel.binding import least_squares_step
from robot_containment.model.regressor import pseudo_inertia
from robot_containment.model.robot import paper_robot


def _space():
    robot = paper_robot("exp_follower")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        q = np.clip(np.full(robot.dof, 0.3), robot.lower_limits, robot.upper_limits)
        law = Controller(robot, q_reference=q, adaptation=Adaptation(friction="viscous+coulomb")).adaptive
    return law.space, law.nominal


SPACE, NOMINAL = _space()


def _inside(theta):
    """Theta's definition (`parameters.py`), written here with numpy's eigenvalues."""
    for k, body in enumerate(SPACE.bodies):
        pi = theta[10 * k : 10 * k + 10]
        J = pseudo_inertia(pi, body.length)
        scale = max(abs(J[3, 3]), body.mass[1])
        sphere = float(np.sum(body.sphere * J))
        if np.linalg.eigvalsh(J)[0] < -FEASIBILITY * scale or sphere < -FEASIBILITY * scale:
            return False
        if not body.mass[0] * (1 - FEASIBILITY) <= pi[0] <= body.mass[1] * (1 + FEASIBILITY):
            return False
    joints = theta[SPACE.body_size :]
    return bool(np.all(joints >= -FEASIBILITY * SPACE.joint_upper) and np.all(joints <= SPACE.joint_upper * (1 + FEASIBILITY)))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), spread=st.floats(0.0, 1.0))
def test_the_kernel_tests_membership_as_the_sets_definition(seed, spread):
    rng = np.random.default_rng(seed)
    theta = NOMINAL + spread * rng.normal(size=NOMINAL.size) * (np.abs(NOMINAL) + 1e-3)
    assert SPACE.contains(theta) == _inside(theta)


def test_the_interior_point_and_the_urdf_are_in_the_set_and_a_negative_mass_is_not():
    assert SPACE.contains(NOMINAL) and SPACE.contains(SPACE.interior(NOMINAL))
    light = NOMINAL.copy()
    light[0] = -1e-3
    assert not SPACE.contains(light) and not _inside(light)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), size=st.integers(1, 40))
def test_the_least_squares_step_is_its_formula_and_keeps_the_gain_symmetric(seed, size):
    rng = np.random.default_rng(seed)
    Q = rng.normal(size=(size, size))
    P = Q @ Q.T + np.eye(size)
    theta, row, target, noise = rng.normal(size=size), rng.normal(size=size), float(rng.normal()), 0.3
    k = P @ row / (noise + row @ P @ row)
    expected_theta, expected_P = theta - k * (row @ theta - target), P - np.outer(k, P @ row)
    least_squares_step(P, theta, row, target, noise)
    np.testing.assert_allclose(theta, expected_theta, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(P, expected_P, rtol=1e-12, atol=1e-12 * np.abs(expected_P).max())
    assert np.array_equal(P, P.T)
