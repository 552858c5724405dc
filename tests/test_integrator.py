"""The RKF45 tableau, its order of convergence and its controller, on smooth problems."""
import math

import numpy as np
import pytest

from engine._jit import jit
from engine.integrator import rkf45
from engine.integrator.control import MAX_FACTOR, MIN_FACTOR, error_norm
from engine.integrator.rkf45 import B4, B5, C, E, bind_rhs, step_factor


def test_tableau_is_consistent():
    np.testing.assert_allclose(rkf45.A.sum(axis=1), C, rtol=0, atol=1e-15)
    a = np.hstack([rkf45.A, np.zeros((6, 1))])  # square, for the matrix products below
    assert math.isclose(B5.sum(), 1.0, abs_tol=1e-15)
    assert math.isclose(B4.sum(), 1.0, abs_tol=1e-15)
    assert abs(E.sum()) < 1e-15
    # The order conditions up to order 4 for both weight sets (Hairer-Norsett-Wanner II.2).
    for b in (B4, B5):
        assert math.isclose(b @ C, 1 / 2, abs_tol=1e-14)
        assert math.isclose(b @ C**2, 1 / 3, abs_tol=1e-14)
        assert math.isclose(b @ (a @ C), 1 / 6, abs_tol=1e-14)
        assert math.isclose(b @ C**3, 1 / 4, abs_tol=1e-14)
        assert math.isclose(b @ (a @ C**2), 1 / 12, abs_tol=1e-14)
        assert math.isclose(b @ (a @ (a @ C)), 1 / 24, abs_tol=1e-14)
    # Fifth-order conditions hold for B5 only.
    assert math.isclose(B5 @ C**4, 1 / 5, abs_tol=1e-14)
    assert math.isclose(B5 @ (a @ (a @ (a @ C))), 1 / 120, abs_tol=1e-14)
    assert not math.isclose(B4 @ C**4, 1 / 5, abs_tol=1e-6)


@jit
def _kepler_like(t, y, p, dydt):
    # A smooth nonlinear oscillator with a known solution: y = (sin(t^2/2+t), ...) is not
    # needed; we compare against a very fine run of the same method instead.
    dydt[0] = y[1]
    dydt[1] = -y[0] - p[0] * y[0] ** 3 + math.cos(t)


@jit
def _exponential(t, y, p, dydt):
    dydt[0] = p[0] * y[0]


_kepler = bind_rhs(_kepler_like, "test_duffing", 2)
_exp = bind_rhs(_exponential, "test_exponential", 1)


@pytest.mark.parametrize("fifth, expected", [(True, 5.0), (False, 4.0)])
def test_observed_order_of_convergence(fifth, expected):
    p = np.array([0.5])
    y0 = np.array([0.3, 0.0])
    reference = _kepler.integrate_fixed(0.0, y0, 2.0, 4096, p, True)
    errors = []
    steps = [20, 40, 80, 160]
    for n in steps:
        y = _kepler.integrate_fixed(0.0, y0, 2.0, n, p, fifth)
        errors.append(np.linalg.norm(y - reference))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    # The asymptotic order is approached from the pre-asymptotic side; 0.3 covers that.
    assert np.all(np.abs(orders - expected) < 0.3), orders


def test_exponential_growth_matches_closed_form():
    p = np.array([-1.5])
    for n, tol in ((10, 1e-5), (100, 1e-10)):
        y = _exp.integrate_fixed(0.0, np.array([1.0]), 2.0, n, p, True)
        assert abs(y[0] - math.exp(-3.0)) < tol


@pytest.mark.parametrize("rtol", [1e-4, 1e-6, 1e-8])
def test_adaptive_error_scales_with_tolerance(rtol):
    p = np.array([-1.0])
    atol = np.array([1e-14])
    y, n_acc, n_rej, n_fev = _exp.integrate_adaptive(0.0, np.array([1.0]), 5.0, p, rtol, atol, 1.0, 100000, True)
    err = abs(y[0] - math.exp(-5.0)) / math.exp(-5.0)
    # Local error control bounds the global error by a small multiple of rtol.
    assert err < 20 * rtol
    assert n_fev == 2 + 5 * (n_acc + n_rej) + n_acc


def test_inf_atol_leaves_a_component_out_of_the_norm():
    y = np.array([1.0, 1e9])
    y_new = y.copy()
    err = np.array([1e-7, 1e3])
    with_both = error_norm(y, y_new, err, 1e-6, np.array([1e-9, 1e-9]))
    without = error_norm(y, y_new, err, 1e-6, np.array([1e-9, np.inf]))
    assert math.isclose(without, 1e-7 / (1e-9 + 1e-6), rel_tol=1e-12)
    assert with_both != without


def test_controller_follows_scipy():
    assert step_factor(0.0, False) == MAX_FACTOR
    assert step_factor(1e-12, True) == 1.0  # no growth right after a rejection
    assert math.isclose(step_factor(0.5, False), 0.9 * 0.5 ** (-1 / 5))
    assert step_factor(1e9, False) == MIN_FACTOR
    assert math.isclose(step_factor(2.0, False), 0.9 * 2.0 ** (-1 / 5))
