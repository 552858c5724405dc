"""The BDF integrator (engine/integrator/bdf.py): its formulas against scipy's, the order of each
formula at a fixed step, and what it does inside the case loop (alone, and as auto's stiff method)."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.integrate._ivp import bdf as scipy_bdf

from engine.bench import _started_at
from engine.cases import param_vector, resolve_params
from engine.core import initial_state, model
from engine.integrator import bdf
from engine.integrator.bdf import B_EQUAL_STEPS, B_H, B_ORDER, N_BDF_STATE, N_DIFFERENCES
from engine.model.rhs import JACOBIAN_WORK_SHAPE, rhs
from engine.model.state import N_STATE

from test_stiff import ROLLING, _run


def test_the_formulas_are_scipys():
    """kappa, gamma, alpha and the error constants of the NDFs as scipy.integrate.BDF builds them."""
    solver = scipy_bdf.BDF(lambda t, y: -y, 0.0, np.ones(1), 1.0)
    assert np.allclose(bdf.GAMMA, solver.gamma, rtol=1e-15, atol=0)
    assert np.allclose(bdf.ALPHA, solver.alpha, rtol=1e-15, atol=0)
    assert np.allclose(bdf.ERROR_CONST, solver.error_const, rtol=1e-15, atol=0)
    assert bdf.MAX_ORDER == scipy_bdf.MAX_ORDER and bdf.NEWTON_MAXITER == scipy_bdf.NEWTON_MAXITER


@pytest.mark.parametrize("order", range(1, bdf.MAX_ORDER + 1))
def test_rescaling_the_history_is_scipys_change_d(order):
    rng = np.random.default_rng(order)
    for factor in (0.2, 0.5, 0.93, 1.0, 1.7, 10.0):
        D = rng.normal(size=(N_DIFFERENCES, N_STATE))
        expected = D.copy()
        scipy_bdf.change_D(expected, order, factor)
        model().method("bdf").rescale(D, np.empty((bdf.MAX_ORDER + 1, N_STATE)), np.empty((2, bdf.MAX_ORDER + 1, bdf.MAX_ORDER + 1)),
                           order, factor)
        assert np.allclose(D, expected, rtol=1e-12, atol=1e-12)


# The free rotor at constant speed, started off centre: smooth, not stiff, and not linear (the mass
# matrix follows the torsion angle).
FREE = {"ring": "none", "x0_m": 2e-4, "vy0_m_s": 0.01, "speed_hz": 2.0}


def _reference(p, times):
    y0 = np.zeros(N_STATE)
    initial_state(p, y0)

    def f(t, y):
        out = np.empty(N_STATE)
        rhs(t, y, p, out)
        return out

    sol = solve_ivp(f, (0.0, times[-1]), y0, method="DOP853", rtol=1e-13, atol=1e-16, t_eval=times)
    return sol.y.T


def _fixed_order_error(order, n_steps, t_end=0.08):
    """Run the NDF of ``order`` with ``n_steps`` equal steps from an exact history (backward
    differences of the reference at t = order h, ..., 0) to t_end; the largest error of (x, y)."""
    p = param_vector(resolve_params(FREE))
    h = t_end / n_steps
    times = h * np.arange(n_steps + 1)
    exact = _reference(p, times)
    D = np.zeros((N_DIFFERENCES, N_STATE))
    window = exact[order::-1]  # y_n, y_{n-1}, ..., y_{n-order}
    diff = window.copy()
    for j in range(order + 1):
        D[j] = diff[0]
        diff = diff[:-1] - diff[1:]
    bs = np.zeros(N_BDF_STATE)
    bs[B_ORDER], bs[B_H] = order, h
    n = N_STATE
    scratch = [np.empty(n) for _ in range(9)]
    y_pred, psi, w, d, f, dy, x, y_new, y_err = scratch
    atol = np.full(n, 1e-14)
    atol[2] = np.inf
    y = exact[order].copy()
    for k in range(order, n_steps):
        norm, _, _, _ = model().method("bdf").bdf_attempt(
            k * h, y, h, p, D, np.empty((bdf.MAX_ORDER + 1, n)), np.empty((2, bdf.MAX_ORDER + 1, bdf.MAX_ORDER + 1)),
            bs, np.empty((n, n)), np.empty(JACOBIAN_WORK_SHAPE), np.empty((n // 2, n // 2)), np.empty(n // 2, np.int64),
            y_pred, psi, w, d, f, dy, x, y_new, y_err, 1e-13, atol)
        assert np.isfinite(norm)  # Newton's method converged
        model().method("bdf").bdf_accept(D, bs, d, y, y_new, np.empty(n), norm, 1, 1e-13, atol)
        bs[B_ORDER], bs[B_EQUAL_STEPS] = order, 0.0  # hold the order and the step
        y = y_new.copy()
    return np.abs(y[:2] - exact[-1, :2]).max()


@pytest.mark.parametrize("order", range(1, bdf.MAX_ORDER + 1))
def test_each_formula_has_its_order(order):
    """Halving the step divides the global error by 2^order (observed order within 0.4 of it)."""
    coarse, fine = _fixed_order_error(order, 40), _fixed_order_error(order, 80)
    observed = np.log2(coarse / fine)
    assert order - 0.4 < observed < order + 0.6, observed


def test_bdf_rolls_accurately_in_fewer_steps_and_fewer_jacobians():
    """Sustained rolling at v_eps 1e-3 (stiff), 0.5 s (27 whirl turns) from the state the case has
    rolled into at 2 s, against rkf45 at rtol 1e-11: BDF's error at the end shrinks with its
    tolerance (measured 6.8e-7 m at rtol 1e-6, 1.4e-7 m at 1e-7: the whirl's phase drifts by about
    1e3 rtol of the 1 mm orbit over the run; the steps' local errors are held to rtol), in a
    twentieth of rkf45's steps, reusing its Jacobian over steps."""
    start = _started_at(ROLLING, 2.0)
    _, _, ref = _run(start, 0.5, "rkf45", rtol=1e-11)
    _, rk, _ = _run(start, 0.5, "rkf45", rtol=1e-7)
    errors = []
    for rtol in (1e-6, 1e-7):
        status, m, y = _run(start, 0.5, "bdf", rtol=rtol)
        assert status == 0
        errors.append(np.abs(y[:2] - ref[:2]).max())
        assert m["implicit_steps"] == m["n_accepted"] and m["implicit_time_s"] == pytest.approx(0.5)
        assert 0 < m["n_jacobians"] < 0.8 * m["n_accepted"]
    # One sample of a drifting phase: a tenth of the tolerance has given a 4.8 to 8.5 times smaller error
    # at the end, as the last bits of the step controller's power moved the steps (engine.model.same_math).
    assert errors[1] < 3e-7 and errors[1] < errors[0] / 4
    assert m["n_accepted"] < rk["n_accepted"] / 20


def test_auto_moves_to_bdf_in_sustained_contact():
    """At v_eps 1e-2 DOP853 is not held by stability in rolling, but BDF's steps are longer for
    about the cost: auto takes BDF over once the contact has lasted, and keeps it."""
    _, m, _ = _run({"mu": 0.3}, 4.0, "auto", rtol=1e-6)
    assert m["n_switches"] >= 1
    assert m["implicit_time_s"] > 0.5 * m["win_contact_fraction"] * 2.0


def test_a_run_up_window_does_not_depend_on_the_steps():
    """A 100 % run-up to 4 omega_c (gap 2 mm: no contact): the window opens and the run ends at the
    spin speed's crossings, so five integrator/tolerance pairs with steps from microseconds to
    milliseconds give the same window (within 2e-6 s at its end, 1e-5 s at its start; measured
    8e-7 s and 3e-6 s) and its mean radius within 1e-4 (measured 6e-5)."""
    import engine

    runs = [engine.simulate(drive="motor", torque_scale=1.0, mu=0.1, gap_mm=2.0, stop_speed_ratio=4.0, t_end_s=8.0,
                            integrator=integrator, rtol=rtol)
            for integrator, rtol in (("rkf45", 1e-9), ("rkf45", 1e-6), ("auto", 1e-5), ("auto", 1e-7), ("dop853", 1e-6))]
    assert all(r["target_reached"] == 1.0 for r in runs)
    ends = [r["t_final_s"] for r in runs]
    starts = [r["win_start_s"] for r in runs]
    means = np.array([r["win_amp_mean_m"] for r in runs])
    assert max(ends) - min(ends) < 2e-6
    assert max(starts) - min(starts) < 1e-5
    assert np.abs(means / means[0] - 1.0).max() < 1e-4


def test_the_dense_output_is_the_historys_polynomial(vectors):
    """A recorded sample inside a BDF step comes from BDF's own interpolating polynomial (``bdf.dense``):
    from a history of exact points at order 5 it passes through the step's end and the points before
    it, and in the middle of the step it is far closer to the exact orbit than the cubic Hermite
    curve of the step's ends (error O(h^6) against O(h^4))."""
    from engine.integrator.interpolate import hermite

    p, s = vectors(FREE)
    order, h = bdf.MAX_ORDER, 2e-3
    halves = _reference(p, 0.5 * h * np.arange(2 * order + 1))
    times, exact, middle = h * np.arange(order + 1), halves[::2], halves[2 * order - 1]
    method = model().method("bdf")
    w = method.workspace(s)
    D, bs = w[bdf.W_HISTORY], w[bdf.W_STATE]
    diff = exact[order::-1][: order + 1].copy()  # y_n, y_{n-1}, ..., y_{n-order}
    for j in range(order + 1):
        D[j] = diff[0]
        diff = diff[:-1] - diff[1:]
    bs[B_ORDER], bs[B_H] = order, h
    t0, t1 = times[-2], times[-1]
    y0, y1 = exact[order - 1], exact[order]
    f0, f1 = np.empty(N_STATE), np.empty(N_STATE)
    rhs(t0, y0, p, f0)
    rhs(t1, y1, p, f1)
    at = np.empty(N_STATE)
    for k, t in enumerate(times):
        method.dense(w, t0, y0, f0, t1, y1, f1, t, at)
        assert np.allclose(at[:2], exact[k, :2], rtol=1e-12, atol=1e-18), k
    method.dense(w, t0, y0, f0, t1, y1, f1, t1 - 0.5 * h, at)
    curve = np.empty(N_STATE)
    hermite(t0, y0, f0, t1, y1, f1, t1 - 0.5 * h, curve)
    own, cubic = np.abs(at[:2] - middle[:2]).max(), np.abs(curve[:2] - middle[:2]).max()
    assert own < cubic / 10, (own, cubic)
