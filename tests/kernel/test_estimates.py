"""The kernel's arithmetic on the adaptive law's estimates (`kernel/estimates.c`) against numpy:
the parameter set's membership test against the pseudo-inertias' eigenvalues, its cuts against
cuts formed from numpy's eigenvectors, the multipliers' active set against scipy's NNLS and its
optimality conditions, the recursive least-squares step against its formula."""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import nnls

from robot_containment import Controller
from robot_containment.control.adaptation import Adaptation
from robot_containment.control.adaptation.parameters import FEASIBILITY, NEAR_NULL
from robot_containment.kernel.estimates import cut_projection, least_squares_step
from robot_containment.model.regressor import pseudo_inertia, pseudo_inertia_map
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


def _numpy_cuts(theta):
    """The cuts of `ParameterBounds.cuts` formed here with numpy's eigenvectors, per body: the PSD
    cuts' coefficient rows (sorted), then the linear ones as (start, d, coefficients)."""
    psd, linear = {}, []
    for k, body in enumerate(SPACE.bodies):
        pi = theta[10 * k : 10 * k + 10]
        J = pseudo_inertia(pi, body.length)
        tolerance = FEASIBILITY * max(abs(J[3, 3]), body.mass[1])
        values, vectors = np.linalg.eigh(J)
        if values[0] < -tolerance:
            near = vectors[:, values < NEAR_NULL * max(values[-1], tolerance)]
            directions = list(near.T) + [(near[:, i] + sign * near[:, j]) / np.sqrt(2) for i in range(near.shape[1])
                                         for j in range(i + 1, near.shape[1]) for sign in (1.0, -1.0)]
            L = pseudo_inertia_map(body.length)
            psd[k] = [L.T @ np.outer(v, v).ravel() for v in directions]
        if float(np.sum(body.sphere * J)) < -tolerance:
            linear.append((10 * k, 0.0))
        if pi[0] < body.mass[0] * (1 - FEASIBILITY):
            linear.append((10 * k, body.mass[0]))
        if pi[0] > body.mass[1] * (1 + FEASIBILITY):
            linear.append((10 * k, -body.mass[1]))
    return psd, linear


@settings(max_examples=200, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), spread=st.floats(0.01, 1.0))
def test_the_kernels_cuts_are_those_of_numpys_eigenvectors_and_hold_on_the_set(seed, spread):
    """Every violated constraint gives its cuts (the PSD ones at the eigenvectors of the negative and
    nearly null eigenvalues and their pairs, which need distinct eigenvalues to be unique: random
    points have them), and every cut holds at points of Theta (the URDF's and the interior one)."""
    rng = np.random.default_rng(seed)
    theta = NOMINAL + spread * rng.normal(size=NOMINAL.size) * (np.abs(NOMINAL) + 1e-3)
    cuts = SPACE._bounds.cuts(np.ascontiguousarray(theta), NEAR_NULL)
    assert (len(cuts) == 0) == SPACE.contains(theta)
    psd, linear = _numpy_cuts(theta)
    body_psd: dict[int, list] = {}
    found_linear = []
    for start, width, d, *c in cuts:
        start, width = int(start), int(width)
        if start >= SPACE.body_size:  # a joint term's bound
            assert width == 1 and c[0] in (1.0, -1.0)
            continue
        row = np.zeros(SPACE.size)
        row[start : start + width] = c[:width]
        for point in (NOMINAL, SPACE.interior(NOMINAL)):
            assert row @ point >= d - 1e-9 * max(1.0, abs(d)), (row @ point, d)
        is_psd = d == 0.0 and not np.allclose(c, SPACE._sphere_rows[start // 10])
        if is_psd:
            body_psd.setdefault(start // 10, []).append(np.array(c))
        else:
            found_linear.append((start, d))
    assert sorted(found_linear) == sorted(linear)
    assert sorted(body_psd) == sorted(psd)
    for k, rows in psd.items():  # the same rows, in any order (eigenvectors' signs and order are free)
        assert len(body_psd[k]) == len(rows)
        for row in rows:
            assert min(np.linalg.norm(row - other) for other in body_psd[k]) <= 1e-7 * np.linalg.norm(row)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), size=st.integers(1, 40), decades=st.floats(0.0, 8.0), blocks=st.booleans())
def test_the_cut_projection_is_the_projection_onto_the_polyhedron(seed, size, decades, blocks):
    """x = y + P C^T lam with lam the dual's multipliers. Oracles: scipy's NNLS on the same dual
    (1/2 lam^T G lam - h^T lam, G = C P C^T, h = d - C y), its optimality conditions (lam >= 0,
    w = h - G lam <= 0 where lam = 0 and w = 0 where lam > 0, to rounding), and x formed here
    from lam. The cuts are windows of one to ten entries (a joint term's, a body's) whose scales
    span `decades`, and they contain a common point; with `blocks` the gain is block-diagonal
    (about p / 4 blocks), so that cuts on different blocks make separate duals, which the kernel
    solves apart."""
    rng = np.random.default_rng(seed)
    p = size + 3
    if blocks:
        P = np.zeros((p, p))
        edges = np.unique(np.concatenate([[0, p], rng.integers(1, p, size=p // 4)]))
        for a, b in zip(edges[:-1], edges[1:]):
            Q, _ = np.linalg.qr(rng.normal(size=(b - a, b - a)))
            P[a:b, a:b] = (Q * np.logspace(0, -2, b - a)) @ Q.T
    else:
        Q, _ = np.linalg.qr(rng.normal(size=(p, p)))
        P = (Q * np.logspace(0, -2, p)) @ Q.T
    widths = rng.integers(1, min(10, p) + 1, size=size)
    starts = [int(rng.integers(0, p - w + 1)) for w in widths]
    C = np.zeros((size, p))
    for row, start, width in zip(C, starts, widths):
        row[start : start + width] = rng.normal(size=width)
    C *= 10.0 ** rng.uniform(-decades / 2, decades / 2, size=(size, 1))
    y = rng.normal(size=p)
    inside = y + 2.0 * rng.normal(size=p)  # the cuts contain a point, as each cut of Theta contains Theta
    d = C @ inside - np.abs(rng.normal(size=size)) * np.linalg.norm(C, axis=1)
    cuts = np.zeros((size, 13))
    for cut, row, start, width, bound in zip(cuts, C, starts, widths, d):
        cut[:3] = start, width, bound
        cut[3 : 3 + width] = row[start : start + width]
    x, lam = cut_projection(P, cuts, y)
    G, h = C @ P @ C.T, d - C @ y
    G_ridged = G + 1e-14 * size * np.diag(np.diag(G))  # the kernel's ridge: 1e-14 k on the unit-diagonal dual
    R = np.linalg.cholesky(G_ridged).T
    reference, _ = nnls(R, np.linalg.solve(R.T, h), maxiter=100 * size)

    def objective(z):
        return 0.5 * z @ G_ridged @ z - h @ z

    assert np.all(lam >= 0.0)
    assert objective(lam) <= objective(reference) + 1e-9 * abs(objective(reference))
    w = (h - G_ridged @ lam) / np.sqrt(np.diag(G))  # the gradient per multiplier, scaled
    scale = np.abs(h / np.sqrt(np.diag(G))).max()
    assert np.all(w[lam == 0.0] <= 1e-9 * scale)
    assert np.all(np.abs(w[lam > 0.0]) <= 1e-9 * scale)
    np.testing.assert_allclose(x, y + P @ C.T @ lam, rtol=1e-10, atol=1e-10 * np.abs(y).max())


@pytest.mark.parametrize("dense", [False, True])
def test_the_cut_projection_meets_every_cut_when_the_gain_spans_fourteen_decades(dense):
    """A least-squares gain on a light wrist spans ten decades and more (TIAGo's under a trusted
    energy balance: 5e-10 to 7e3). Cuts of one entry each, x_i >= d_i with y_i < d_i, under a
    diagonal gain from 1e3 to 1e-11: the projection is x = max(y, d) exactly, whatever the gain
    (the oracle). With a ridge relative to the whole dual's trace the light entries moved only part
    of the way (at 1e-11 half of it), the cut stayed violated and the adaptive law fell back on
    its pull at every update; the dual is now scaled to a unit diagonal. `dense`: the same gain
    rotated within each pair of entries, so that the duals couple, checked by the optimality
    conditions instead."""
    p = 15
    P = np.diag(np.logspace(3, -11, p))
    if dense:
        for i in range(0, p - 1, 2):
            c, s = np.cos(0.3), np.sin(0.3)
            R = np.eye(p)
            R[i : i + 2, i : i + 2] = [[c, -s], [s, c]]
            P = R @ P @ R.T
    y = np.zeros(p)
    d = np.linspace(0.5, 1.5, p)
    cuts = np.zeros((p, 13))
    cuts[:, 0], cuts[:, 1], cuts[:, 2], cuts[:, 3] = np.arange(p), 1, d, 1.0
    x, lam = cut_projection(P, cuts, y)
    assert np.all(x >= d - 1e-9), x - d  # every cut met
    if not dense:
        np.testing.assert_allclose(x, np.maximum(y, d), rtol=1e-9)
    else:
        assert np.all(lam >= 0.0)
        slack = x - d
        assert np.all(np.abs(slack[lam > 0]) <= 1e-9)  # complementary slackness
        np.testing.assert_allclose(x, y + P @ lam, rtol=1e-10, atol=1e-12)


def test_a_cut_outside_theta_is_refused():
    cuts = np.zeros((1, 13))
    cuts[0, :3] = 2, 3, 0.0
    with pytest.raises(ValueError, match="cut_projection: cut 0 spans"):
        cut_projection(np.eye(4), cuts, np.zeros(4))
    bounds = copy.deepcopy(SPACE._bounds)  # kept cuts are checked as well before they are read
    bounds._kept[0, :3] = SPACE.size - 2, 10, 0.0
    bounds._count = 1
    with pytest.raises(ValueError, match="parameter_projection: cut 0 spans"):
        bounds.project(NOMINAL, np.eye(SPACE.size), NEAR_NULL, 1e-9, 30)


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
