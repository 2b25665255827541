"""Filtered-difference estimators against their design: H(e^{jwT}) on sinusoids (closed form and
scipy's lfilter), exact on ramps, resets, irregular sampling, errors."""

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from robot_containment.control.estimation import DerivativeEstimator, VelocityEstimator
from robot_containment.errors import ConfigurationError, StateError


def design(omega, T, cutoff):
    """H(e^{jwT}) = (1 - a) / T (1 - e^{-jwT}) / (1 - a e^{-jwT}), a = exp(-2 pi f_c T), written out."""
    a = math.exp(-2 * math.pi * cutoff * T)
    z = np.exp(-1j * omega * T)
    return (1 - a) / T * (1 - z) / (1 - a * z)


@pytest.mark.parametrize("T, cutoff", [(1e-3, 30.0), (1e-3, 200.0), (5e-3, 10.0)])
def test_sinusoid_amplitude_and_phase_match_the_design(T, cutoff):
    omegas = np.array([1.0, 2 * math.pi * 5.0, 2 * math.pi * cutoff, 2 * math.pi * 0.4 / T])  # up to 0.8 Nyquist
    amplitude, phase0 = np.array([0.3, 1.2, 0.05, 0.01]), np.array([0.2, -1.0, 0.5, 2.0])
    N = 6000
    t = np.arange(N) * T
    x = amplitude * np.sin(np.outer(t, omegas) + phase0)
    est = VelocityEstimator(4, T, cutoff)
    est.reset(x[0])
    y = np.array([est.update(xk) for xk in x[1:]])
    tk = t[1:]
    settle = int(40 / (2 * math.pi * cutoff * T)) + 1  # a^settle = e^-40
    for j, w in enumerate(omegas):
        rows = slice(settle, None)
        basis = np.column_stack([np.sin(w * tk[rows] + phase0[j]), np.cos(w * tk[rows] + phase0[j])])
        (s, c), *_ = np.linalg.lstsq(basis, y[rows, j], rcond=None)
        measured = complex(s, c)  # y = Im(measured e^{j(w t + p)}) = s sin + c cos
        expected = design(w, T, cutoff) * amplitude[j]
        assert abs(abs(measured) - abs(expected)) <= 1e-6 * abs(expected)
        assert abs(np.angle(measured) - np.angle(expected)) <= 1e-6
        # the estimation error against the true derivative has the designed size |H - jw| A
        error = y[rows, j] - amplitude[j] * w * np.cos(w * tk[rows] + phase0[j])
        (s, c), *_ = np.linalg.lstsq(basis, error, rcond=None)
        designed = (design(w, T, cutoff) - 1j * w) * amplitude[j]
        assert abs(complex(s, c) - designed) <= 1e-6 * abs(expected)
    np.testing.assert_allclose(est.frequency_response(omegas), design(omegas, T, cutoff), rtol=1e-14)


def test_matches_scipy_lfilter_of_its_transfer_function():
    rng = np.random.default_rng(3)
    T, cutoff = 2e-3, 40.0
    x = np.cumsum(rng.normal(size=(500, 3)), axis=0) * 1e-3
    est = DerivativeEstimator(3, T, cutoff)
    est.reset(x[0])
    y = np.array([est.update(xk) for xk in x[1:]])
    b, a = est.transfer_function()
    expected = lfilter(b, a, x[1:] - x[0], axis=0)  # zero initial state for the increments from x_0
    np.testing.assert_allclose(y, expected, rtol=1e-10, atol=1e-12)


def test_ramp_is_exact_in_steady_state_and_with_irregular_samples():
    v = np.array([0.7, -2.0])
    est = VelocityEstimator(2, 1e-3, 50.0)
    est.reset(np.zeros(2), v)  # already settled on the ramp
    rng = np.random.default_rng(5)
    t = 0.0
    for _ in range(200):
        dt = float(rng.uniform(0.5e-3, 1.5e-3))  # jittery sampling: pass the real interval
        t += dt
        np.testing.assert_allclose(est.update(v * t, dt=dt), v, rtol=1e-9)
    # from rest, the estimate approaches the ramp's slope with the filter's pole
    est.reset(np.zeros(2))
    a = est.pole()
    for k in range(1, 50):
        np.testing.assert_allclose(est.update(v * k * 1e-3), v * (1 - a**k), rtol=1e-9)


def test_without_cutoff_it_is_the_backward_difference_and_first_sample_initialises():
    est = VelocityEstimator(3, 0.01, None)
    assert est.pole() == 0.0 and est.time_constant == 0.0
    q0, q1 = np.array([0.1, 0.2, 0.3]), np.array([0.2, 0.1, 0.3])
    np.testing.assert_array_equal(est.update(q0), np.zeros(3))  # nothing to difference yet
    np.testing.assert_allclose(est.update(q1), (q1 - q0) / 0.01, rtol=1e-14)
    out = np.zeros(3)
    assert est.update(q1, out=out) is out
    np.testing.assert_array_equal(out, np.zeros(3))
    est.reset(qd=np.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(est.update(q0), [1.0, 2.0, 3.0])


def test_errors():
    with pytest.raises(ConfigurationError, match="cutoff_hz"):
        VelocityEstimator(2, 1e-3, -5.0)
    with pytest.raises(ConfigurationError, match="period"):
        VelocityEstimator(2, 0.0, 5.0)
    with pytest.raises(ConfigurationError, match="size"):
        DerivativeEstimator(0, 1e-3, 5.0)
    est = VelocityEstimator(2, 1e-3, 5.0)
    est.update(np.zeros(2))
    before = est.update(np.array([1e-3, 0.0]))
    with pytest.raises(StateError, match="non-finite"):
        est.update(np.array([np.inf, 0.0]))
    with pytest.raises(StateError, match="shape"):
        est.update(np.zeros(3))
    with pytest.raises(ConfigurationError, match="dt"):
        est.update(np.zeros(2), dt=-1.0)
    # the failed calls did not touch the state: the next sample continues the same filter
    a = est.pole()
    np.testing.assert_allclose(est.update(np.array([2e-3, 0.0])), a * before + (1 - a) * np.array([1.0, 0.0]))
