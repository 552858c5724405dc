"""DOP853, the explicit half of ``integrator = "auto"``: its tableau, order, stability and stiffness test."""
import math

import numpy as np
import pytest

from engine._jit import jit
from engine.integrator import dop853

from test_stiff import _run


@jit
def _duffing(t, y, p, d):
    d[0] = y[1]
    d[1] = -y[0] - p[0] * y[0] ** 3 - p[1] * y[1]


@jit
def _linear(t, y, p, d):
    d[0] = p[0] * y[0]


_duffing_dop = dop853.bind_dop853(_duffing, "test_duffing", 2)
_linear_dop = dop853.bind_dop853(_linear, "test_linear", 1)


def test_tableau_is_consistent():
    # Each stage's weights sum to its node, the solution's to 1, each error combination's to 0.
    assert np.abs(dop853.A[: dop853.N_STAGES].sum(axis=1) - dop853.C[: dop853.N_STAGES]).max() < 1e-14
    assert dop853.B.sum() == pytest.approx(1.0, abs=1e-14)
    assert abs(dop853.E5.sum()) < 1e-14 and abs(dop853.E3.sum()) < 1e-14
    # The new point's derivative carries no weight in either estimate: it can wait for acceptance.
    assert dop853.E5[dop853.N_STAGES] == dop853.E3[dop853.N_STAGES] == 0.0


def test_observed_order_of_convergence_is_eight():
    p = np.array([0.5, 0.1])
    y0 = np.array([1.0, 0.0])
    ref = _duffing_dop.integrate_fixed(0.0, y0, 5.0, 4000, p)
    errors = [np.abs(_duffing_dop.integrate_fixed(0.0, y0, 5.0, n, p) - ref).max() for n in (10, 20, 40)]  # 6e-8 .. 1e-12: past 40 steps, roundoff
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert all(7.5 < q < 8.7 for q in orders), orders


def test_stability_boundary_and_stiffness_test():
    # The propagated 8th-order solution leaves its stability region at h lambda = -6.39 on the real axis
    # (Hairer's dop853.f marks stiffness at 6.1, 95 % of it).
    assert 6.3 < dop853.STABILITY_BOUNDARY < 6.5
    lam, h = -3.0, 0.5
    y = np.array([1.0])
    K = np.empty((dop853.N_STAGES, 1))
    K[0, 0] = lam
    y_stage, y_new, e5, e3, f_new = (np.empty(1) for _ in range(5))
    _linear_dop.dop853_step(0.0, y, h, np.array([lam]), K, y_stage, y_new, e5, e3)
    # The step is the tableau's stability function R(z) = 1 + z b^T (I - z A)^-1 1 at z = h lambda,
    # and on a linear problem the stiffness test gives h |lambda| exactly.
    z = h * lam
    a = np.zeros((dop853.N_STAGES, dop853.N_STAGES))
    a[:, :] = dop853.A[: dop853.N_STAGES]
    r = 1.0 + z * dop853.B @ np.linalg.solve(np.eye(dop853.N_STAGES) - z * a, np.ones(dop853.N_STAGES))
    assert y_new[0] == pytest.approx(r, rel=1e-13)
    assert abs(r - math.exp(z)) < 1e-5 * math.exp(z)  # 8th order: (1.5)^9 / 9! scale
    f_new[0] = lam * y_new[0]
    assert _linear_dop.stiffness_product(h, y_stage, y_new, K, f_new) == pytest.approx(h * abs(lam), rel=1e-12)


def test_error_norm_is_hairers_combination():
    y = np.array([1.0, 2.0, 3.0])
    y_new = np.array([1.5, 1.0, 3.0])
    atol = np.array([1e-3, 1e-3, math.inf])  # the third component is left out, as theta is
    e5 = np.array([2e-4, -1e-4, 5.0])
    e3 = np.array([1e-3, 3e-4, 5.0])
    scale = atol[:2] + 1e-3 * np.maximum(np.abs(y[:2]), np.abs(y_new[:2]))
    a2, b2 = ((e5[:2] / scale) ** 2).sum(), ((e3[:2] / scale) ** 2).sum()
    expected = 0.1 * a2 / math.sqrt(2 * (a2 + 0.01 * b2))
    assert dop853.error_norm(y, y_new, e5, e3, 0.1, 1e-3, atol) == pytest.approx(expected, rel=1e-14)


def test_dop853_takes_fewer_steps_than_rkf45_at_no_less_accuracy():
    """Free whirl (no contact, accuracy-bound): 8th order against 5th at the same rtol."""
    free = {"ring": 0, "speed_hz": 2.29}
    _, _, ref = _run(free, 2.0, "rkf45", rtol=1e-11)
    _, rk, y_rk = _run(free, 2.0, "rkf45", rtol=1e-6)
    _, dp, y_dp = _run(free, 2.0, "dop853", rtol=1e-6)
    assert dp["n_accepted"] < 0.5 * rk["n_accepted"]
    assert np.abs(y_dp[:2] - ref[:2]).max() <= np.abs(y_rk[:2] - ref[:2]).max()
    assert dp["n_rhs"] <= 12 * (dp["n_accepted"] + dp["n_rejected"]) + 2  # 11 per attempt, 1 per acceptance
