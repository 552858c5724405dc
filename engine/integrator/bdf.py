"""A variable-order, variable-step BDF method (orders 1-5, Shampine's NDF form), written by hand for Numba.

In sustained rolling contact the friction regularisation and the contact stiffness put eigenvalues
of -1e4..-3e5 1/s into the Jacobian, while the rolling orbit itself is smooth.  An explicit
method's step is then held by stability, and a one-step implicit method (``rodas4``) pays five
RHS calls, a Jacobian and an LU for every step.  A backward differentiation formula needs about
two RHS calls a step (Newton's iterations on one implicit equation), keeps its Jacobian and LU
over several steps, and raises its order to 5 on a smooth orbit: LSODA's recipe, and what made
LSODA the fastest peer on rolling contact.

The method is the one of ``scipy.integrate.BDF`` (BSD licence; Shampine & Reichelt, "The MATLAB
ODE suite", SIAM J. Sci. Comput. 18, 1997; Byrne & Hindmarsh, ACM TOMS 1, 1975): the numerical
differential formulas with Klopfenstein's kappa, the history held as backward differences
``D`` (rescaled when the step changes), the order chosen each ``order + 1`` equal steps among
order - 1, order and order + 1 by their error estimates, and a simplified Newton iteration whose
Jacobian is kept over steps.  What differs: Newton's iteration stops by LSODA's test, not scipy's
(``NEWTON_TOL``), the Jacobian is also re-evaluated every ``JAC_MAX_AGE`` steps, not only when
Newton's method fails with an old one, the linear solves use the ``[q, q']`` reduction of
``engine.integrator.rodas4`` (one half-size LU), and the error norm is the engine's
(``control.error_norm``), so a tolerance means the same in every integrator.

The method's state lives in the caller's arrays, so that the case loop can switch to it and away:
``D`` (``N_DIFFERENCES`` x n) and ``bs`` (``N_BDF_STATE``: the order, the step ``D`` is scaled to,
the count of equal steps, the ``g`` of the current LU, the Jacobian's flags and age, Newton's
convergence rate).  ``bdf_start`` begins at order 1 from (y, f(y)); ``bdf_attempt`` tries a step of
any h (rescaling ``D`` if h is not the step it was scaled to, which is how the case loop's
touch-down guard and the end of the run cut a step); ``bdf_accept`` updates the history and returns
the factor for the next step.

The templates are over globals ``rhs``, ``jac``, ``N_STATE``, ``POSITIONS``, ``VELOCITIES`` and
the rodas4 binding's ``factor_reduced`` and ``lu_solve_tail``, bound by ``bind_bdf``.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from .._jit import hot, unbound
from . import protocol
from .protocol import jac, rhs
from ..model.same_math import power
from .control import MAX_FACTOR, MIN_FACTOR, bind_initial_step, error_norm

# The templates below call ``rhs``, ``jac``, Rodas4's reduced solve and these constants;
# ``bind_bdf`` compiles a copy of each with them rebound (``protocol.bind_templates``).
factor_reduced = unbound("factor_reduced")
lu_solve_tail = unbound("lu_solve_tail")
N_STATE = 0
POSITIONS = (0,)
VELOCITIES = (0,)
JACOBIAN_WORK_SHAPE = (1,)

MAX_ORDER = 5
NEWTON_MAXITER = 4
#: The automatic first step's order (``control.initial_step``): RKF45's 4, as ``dop853`` explains
#: (scipy's BDF takes 1).
INITIAL_STEP_ORDER = 4
IMPLICIT = True
#: It steps across touch-downs and lift-offs (``engine.core.LANDED_FRACTION``: DOP853 alone lands).
LANDS = False
#: Klopfenstein-Shampine's kappa of the NDF of each order (order 0 unused; NDF5 = BDF5).
KAPPA = np.array([0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0])
GAMMA = np.concatenate(([0.0], np.cumsum(1.0 / np.arange(1, MAX_ORDER + 1))))
ALPHA = (1.0 - KAPPA) * GAMMA
#: The local error of order k is ERROR_CONST[k] times the (k+1)-th difference (Shampine & Reichelt).
ERROR_CONST = KAPPA * GAMMA + 1.0 / np.arange(1, MAX_ORDER + 2)
N_DIFFERENCES = MAX_ORDER + 3

#: ``bs``: the method's scalar state.
B_ORDER, B_H, B_EQUAL_STEPS, B_LU_G, B_JAC_CURRENT, B_HAVE_JAC, B_RATE, B_JAC_AGE = range(8)
N_BDF_STATE = 8
#: Newton's convergence rate assumed after a fresh Jacobian, before one is measured (LSODA's).
FIRST_RATE = 0.7
#: Newton's iteration stops once the estimated remaining correction is below NEWTON_TOL / (order + 2)
#: of the local error test (LSODA's test, whose constant is 0.5; scipy's sqrt(rtol) of the error
#: scale took 40 % more RHS calls in rolling contact, and 0.1-0.35 measured alike).
NEWTON_TOL = 0.2
#: The Jacobian is re-evaluated after this many accepted steps even when Newton's method still
#: converges: in rolling contact it turns with the whirl (the contact normal), and with an older one
#: the iteration converges slowly enough to spoil the error estimate and the order choice (never
#: re-evaluating took 5-25x the steps at rtol <= 1e-6; ages 2-5 measured alike, 8 worse).
JAC_MAX_AGE = 3


def bdf_start(y, f, h, D, bs):
    """Begin at order 1 from ``y`` with derivative ``f``, the history scaled to step ``h``; the
    Jacobian is evaluated at the first attempt."""
    for k in range(N_DIFFERENCES):
        for i in range(N_STATE):
            D[k, i] = 0.0
    for i in range(N_STATE):
        D[0, i] = y[i]
        D[1, i] = h * f[i]
    bs[B_ORDER] = 1.0
    bs[B_H] = h
    bs[B_EQUAL_STEPS] = 0.0
    bs[B_LU_G] = 0.0
    bs[B_JAC_CURRENT] = 0.0
    bs[B_HAVE_JAC] = 0.0
    bs[B_JAC_AGE] = 0.0
    bs[B_RATE] = FIRST_RATE


def _r_matrix(order, factor):
    """scipy's compute_R(order, factor), in NumPy: the map of the differences to a step ``factor`` times longer."""
    i = np.arange(1, order + 1)[:, None]
    j = np.arange(1, order + 1)
    m = np.zeros((order + 1, order + 1))
    m[1:, 1:] = (i - 1 - factor * j) / i
    m[0] = 1.0
    return np.cumprod(m, axis=0)


#: compute_R(order, 1) of each order, zero-padded: the factor-independent half of a rescaling.
R_UNIT = np.zeros((MAX_ORDER + 1, MAX_ORDER + 1, MAX_ORDER + 1))
for _order in range(1, MAX_ORDER + 1):
    R_UNIT[_order, :_order + 1, :_order + 1] = _r_matrix(_order, 1.0)
INVERSE = np.concatenate(([0.0], 1.0 / np.arange(1, MAX_ORDER + 1)))


def rescale(D, Dw, R, order, factor):
    """Rescale the differences ``D[:order + 1]`` to a step ``factor`` times the one they hold
    (scipy's change_D: D <- (R(factor) R(1))^T D).  ``Dw`` (MAX_ORDER + 1, n) and ``R``
    (2, MAX_ORDER + 1, MAX_ORDER + 1) are scratch.

    R(1) is upper triangular, so its product skips the zeros below the diagonal; the state index
    is the innermost loop of the update, so that it runs on whole vectors (each element is still
    summed over the differences in their order, so the bits are the plain loops').  With the
    predictor's loops turned the same way, a BDF step in sustained rolling took 12-14 % less time."""
    for j in range(order + 1):
        R[0, 0, j] = 1.0
    for i in range(1, order + 1):
        for j in range(order + 1):
            R[0, i, j] = R[0, i - 1, j] * ((i - 1) * INVERSE[i] - factor * j * INVERSE[i])
    for i in range(order + 1):
        for j in range(order + 1):
            acc = 0.0
            for k in range(j + 1):
                acc += R[0, i, k] * R_UNIT[order, k, j]
            R[1, j, i] = acc
    for k in range(order + 1):
        for i in range(N_STATE):
            Dw[k, i] = 0.0
        for q in range(order + 1):
            r = R[1, k, q]
            for i in range(N_STATE):
                Dw[k, i] += r * D[q, i]
    for k in range(order + 1):
        for i in range(N_STATE):
            D[k, i] = Dw[k, i]


def _newton(t_new, p, g, y_pred, psi, w, n_weighted, d, f, dy, bs, jm, lu, piv, x, y_new, tol):
    """Solve the NDF's implicit equation from the predictor by the simplified Newton iteration
    (scipy's solve_bdf_system, with LSODA's convergence test: the rate measured over the previous
    iterations and steps lets a good predictor converge in one iteration).  ``w``: the inverse
    error scales (0 for a component out of the norm); ``lu``, ``piv``: the LU of the reduced matrix
    (``rodas4``'s reduction, below); ``x``: scratch.  Returns (1 converged, 0 not, -1 not finite;
    the iterations); ``d`` is y_new - y_pred."""
    m = N_STATE // 2
    for i in range(N_STATE):
        d[i] = 0.0
        y_new[i] = y_pred[i]
    rate = bs[B_RATE]
    dy_norm_old = -1.0
    for k in range(NEWTON_MAXITER):
        rhs(t_new, y_new, p, f)
        for i in range(N_STATE):
            f[i] -= g * (psi[i] + d[i])
        # (g I - J) dy = f - g (psi + d) by the reduction of engine.integrator.rodas4:
        # (g^2 I - g J_v - J_q) a = r_2 + (g I - J_v) r_1, b = g a - r_1; the scaled norm of dy on the way.
        for i in range(m):
            acc = f[VELOCITIES[i]] + g * f[POSITIONS[i]]
            for j in range(m):
                acc -= jm[VELOCITIES[i], VELOCITIES[j]] * f[POSITIONS[j]]
            x[m + i] = acc
        lu_solve_tail(lu, piv, x)
        total = 0.0
        for i in range(m):
            a = x[m + i]
            b = g * a - f[POSITIONS[i]]
            dy[POSITIONS[i]] = a
            dy[VELOCITIES[i]] = b
            e_a = a * w[POSITIONS[i]]
            e_b = b * w[VELOCITIES[i]]
            total += e_a * e_a + e_b * e_b
        dy_norm = math.sqrt(total / n_weighted)
        if not math.isfinite(dy_norm):
            return -1, k + 1
        if dy_norm_old > 0.0:
            measured = dy_norm / dy_norm_old
            if measured >= 1.0 or measured ** (NEWTON_MAXITER - k) / (1.0 - measured) * dy_norm > tol:
                bs[B_RATE] = max(rate, measured)
                return 0, k + 1
            rate = max(0.2 * rate, measured)
        for i in range(N_STATE):
            y_new[i] += dy[i]
            d[i] += dy[i]
        if dy_norm * min(1.0, 1.5 * rate) <= tol:
            bs[B_RATE] = rate
            return 1, k + 1
        dy_norm_old = dy_norm
    bs[B_RATE] = rate
    return 0, NEWTON_MAXITER


def bdf_attempt(t, y, h, p, D, Dw, R, bs, jm, jwork, lu, piv, y_pred, psi, w, d, f, dy, x, y_new, y_err,
                rtol, atol):
    """Try one step of length ``h`` from (t, y) = the history's newest point.

    Returns (error norm, RHS calls, Jacobians, Newton iterations); ``f`` then holds the derivative
    at ``y_new`` the formula gives, (alpha/h)(psi + d), which is f(y_new) to Newton's tolerance.
    The norm is ``inf`` where Newton's method did not converge even with a fresh Jacobian (or W was
    singular): the caller halves the step; NaN where the derivative was not finite.  On a norm < 1
    the caller accepts with ``bdf_accept``; otherwise it retries with ``bdf_reject_factor``.
    """
    order = int(bs[B_ORDER])
    if h != bs[B_H]:
        rescale(D, Dw, R, order, h / bs[B_H])
        bs[B_H] = h
        bs[B_EQUAL_STEPS] = 0.0
    a = ALPHA[order]
    g = a / h  # I - (h/alpha) J = (h/alpha) (g I - J)
    n_weighted = _predict(D, order, 1.0 / a, y_pred, psi, w, rtol, atol)
    n_rhs = 0
    n_jac = 0
    while True:
        n_jac += _refresh_jacobian(t + h, y_pred, p, bs, jm, jwork)
        if bs[B_LU_G] != g:
            if not factor_reduced(jm, g, lu, piv):
                bs[B_LU_G] = 0.0
                return math.inf, n_rhs, n_jac, NEWTON_MAXITER
            bs[B_LU_G] = g
        converged, n_iter = _newton(t + h, p, g, y_pred, psi, w, max(n_weighted, 1), d, f, dy, bs, jm, lu, piv, x,
                                    y_new, NEWTON_TOL / (ERROR_CONST[order] * (order + 2)))
        n_rhs += n_iter
        if converged > 0:
            break
        if converged < 0:
            return math.nan, n_rhs, n_jac, n_iter
        if bs[B_JAC_CURRENT] != 0.0:
            return math.inf, n_rhs, n_jac, n_iter
        bs[B_HAVE_JAC] = 0.0  # an old Jacobian: evaluate it afresh at the predictor and retry
    c = ERROR_CONST[order]
    for i in range(N_STATE):
        y_err[i] = c * d[i]
        f[i] = g * (psi[i] + d[i])  # f(y_new), from the formula Newton's method has just solved
    return error_norm(y, y_new, y_err, rtol, atol), n_rhs, n_jac, n_iter


def _predict(D, order, inv_a, y_pred, psi, w, rtol, atol):
    """The predictor y_pred (the history's sum), psi (its weighted differences over alpha) and the
    error weights ``w`` at y_pred (0 where atol is inf); how many components are weighted.  The
    state index innermost, on whole vectors; each element summed over k in order."""
    for i in range(N_STATE):
        y_pred[i] = 0.0
        psi[i] = 0.0
    for k in range(order + 1):
        for i in range(N_STATE):
            y_pred[i] += D[k, i]
    for k in range(1, order + 1):
        gamma = GAMMA[k]
        for i in range(N_STATE):
            psi[i] += gamma * D[k, i]
    n_weighted = 0
    for i in range(N_STATE):
        psi[i] *= inv_a
        if math.isinf(atol[i]):
            w[i] = 0.0
        else:
            w[i] = 1.0 / (atol[i] + rtol * abs(y_pred[i]))
            n_weighted += 1
    return n_weighted


def _refresh_jacobian(t, y_pred, p, bs, jm, jwork):
    """A fresh Jacobian at the predictor where there is none or it has aged out (its LU then stale);
    the Jacobians evaluated (0 or 1)."""
    if bs[B_HAVE_JAC] == 0.0 or bs[B_JAC_AGE] >= JAC_MAX_AGE:
        jac(t, y_pred, p, jm, jwork)
        bs[B_HAVE_JAC] = 1.0
        bs[B_JAC_CURRENT] = 1.0
        bs[B_JAC_AGE] = 0.0
        bs[B_RATE] = FIRST_RATE
        bs[B_LU_G] = 0.0
        return 1
    return 0


@hot
def _safety(n_iter):
    """scipy's safety factor, lower after a Newton iteration that took many steps."""
    return 0.9 * (2 * NEWTON_MAXITER + 1) / (2 * NEWTON_MAXITER + n_iter)


@hot
def bdf_reject_factor(norm, n_iter, order):
    """The step factor after a rejected attempt (error norm >= 1)."""
    return max(MIN_FACTOR, _safety(n_iter) * power(norm, -1.0 / (order + 1)))


def bdf_accept(D, bs, d, y, y_new, work, norm, n_iter, rtol, atol):
    """Take the accepted step into the history; every ``order + 1`` equal steps choose the order
    (the one of order - 1, order, order + 1 whose error estimate allows the longest step) and
    return the factor for the next step (1 in between).  ``work`` is scratch of length n."""
    order = int(bs[B_ORDER])
    bs[B_EQUAL_STEPS] += 1.0
    bs[B_JAC_CURRENT] = 0.0
    bs[B_JAC_AGE] += 1.0
    for i in range(N_STATE):
        D[order + 2, i] = d[i] - D[order + 1, i]
        D[order + 1, i] = d[i]
    for k in range(order, -1, -1):
        for i in range(N_STATE):
            D[k, i] += D[k + 1, i]
    if bs[B_EQUAL_STEPS] < order + 1:
        return 1.0
    factor_same = MAX_FACTOR if norm == 0.0 else power(norm, -1.0 / (order + 1))
    factor_lower = 0.0
    if order > 1:
        for i in range(N_STATE):
            work[i] = ERROR_CONST[order - 1] * D[order, i]
        e = error_norm(y, y_new, work, rtol, atol)
        factor_lower = MAX_FACTOR if e == 0.0 else power(e, -1.0 / order)
    factor_higher = 0.0
    if order < MAX_ORDER:
        for i in range(N_STATE):
            work[i] = ERROR_CONST[order + 1] * D[order + 2, i]
        e = error_norm(y, y_new, work, rtol, atol)
        factor_higher = MAX_FACTOR if e == 0.0 else power(e, -1.0 / (order + 2))
    best = factor_same
    if factor_lower > best:
        best = factor_lower
        bs[B_ORDER] = order - 1
    if factor_higher > best:
        best = factor_higher
        bs[B_ORDER] = order + 1
    return min(MAX_FACTOR, _safety(n_iter) * best)


# The step protocol (``engine.integrator.protocol``): the workspace holds the history and the method's
# scalar state, the Jacobian and its scratch, the reduced LU, and the iteration's vectors.
NAME = "bdf"
W_HISTORY, W_STATE = 0, 3


def workspace(s):
    n = N_STATE
    m = n // 2
    return (np.empty((N_DIFFERENCES, n)), np.empty((MAX_ORDER + 1, n)), np.empty((2, MAX_ORDER + 1, MAX_ORDER + 1)),
            np.zeros(N_BDF_STATE), np.empty((n, n)), np.empty(JACOBIAN_WORK_SHAPE), np.empty((m, m)),
            np.empty(m, dtype=np.int64), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
            np.empty(n), np.empty(n))


def start(w, t, y, f, h):
    bdf_start(y, f, h, w[W_HISTORY], w[W_STATE])


def attempt(w, t, y, f, h, p, y_new, f_new, rtol, atol, rejected):
    D, Dw, R, bs, jm, jwork, lu, piv, y_pred, psi, d, weights, dy, x, y_err = w
    norm, n_rhs, n_jac, n_iter = bdf_attempt(t, y, h, p, D, Dw, R, bs, jm, jwork, lu, piv, y_pred, psi, weights, d,
                                             f_new, dy, x, y_new, y_err, rtol, atol)
    if norm < 1.0:  # dy: scratch here
        return norm, bdf_accept(D, bs, d, y, y_new, dy, norm, n_iter, rtol, atol), False, n_rhs, n_jac, True
    factor, nonfinite = _retry(norm, n_iter, bs[B_ORDER])
    return norm, factor, nonfinite, n_rhs, n_jac, True


def dense(w, t, y, f, t_new, y_new, f_new, t_out, out):
    """BDF's own dense output (scipy's ``BdfDenseOutput``): the polynomial the history ``D``
    interpolates, at the order now chosen, through the newest point (D[0], at the step's end t + h)
    and those h, 2h... before it."""
    D, bs = w[W_HISTORY], w[W_STATE]
    h = bs[B_H]
    t_step = t + h  # the step's own end: a run-up's target crossing moves t_new inside it
    for i in range(N_STATE):
        out[i] = D[0, i]
    weight = 1.0
    for k in range(1, int(bs[B_ORDER]) + 1):
        weight *= (t_out - (t_step - (k - 1) * h)) / (k * h)
        for i in range(N_STATE):
            out[i] += weight * D[k, i]


@hot
def _retry(norm, n_iter, order):
    """The factor for the retry after an attempt whose ``norm`` is not < 1, and whether it was not finite."""
    if math.isnan(norm):
        return MIN_FACTOR, True
    if math.isinf(norm):  # Newton's method failed even with a fresh Jacobian: halve, as scipy's BDF does
        return 0.5, False
    return bdf_reject_factor(norm, n_iter, order), False


_TEMPLATES = (bdf_start, rescale, _newton, _predict, _refresh_jacobian, bdf_attempt, bdf_accept, start, attempt,
              dense)
_INLINE = (rescale, _newton, _predict, _refresh_jacobian, attempt)


def bind_bdf(rhs, jac, rosenbrock, tag: str) -> SimpleNamespace:
    """Compile the BDF kernels for one right-hand side and Jacobian; ``rosenbrock`` is the model's
    ``rodas4.bind_rosenbrock`` binding, whose split of the state into coordinates and rates and
    whose factorisation of the reduced Newton matrix serve here too."""
    bound = {"rhs": rhs, "jac": jac, "N_STATE": rosenbrock.n_state, "POSITIONS": rosenbrock.positions,
             "VELOCITIES": rosenbrock.velocities, "factor_reduced": rosenbrock.factor_reduced,
             "lu_solve_tail": rosenbrock.lu_solve_tail, "JACOBIAN_WORK_SHAPE": rosenbrock.jacobian_work_shape}
    # Nothing here allocates but the workspace: compiled like engine._jit.hot, without reference
    # counting.  The helpers are inlined at Numba's level: a call passes each of their many arrays as
    # a struct.
    bound = {**bound, **protocol.bind_templates((*_TEMPLATES, workspace), bound, tag, _TEMPLATES, _INLINE)}
    kernels = {name: bound[name] for name in ("workspace", "start", "attempt", "dense")}
    kernels["initial_step"] = bind_initial_step(rhs, tag, INITIAL_STEP_ORDER)
    return SimpleNamespace(bdf_start=bound["bdf_start"], bdf_attempt=bound["bdf_attempt"],
                           bdf_accept=bound["bdf_accept"], rescale=bound["rescale"],
                           **vars(protocol.method_kernels(kernels, implicit=IMPLICIT, lands=LANDS)))


def bind(model) -> SimpleNamespace:
    """The step protocol's kernels for one model (``engine.integrator.protocol``), with the model's
    Rodas4 binding's reduced solve."""
    return bind_bdf(model.rhs, model.jacobian, model.method("rodas4"), model.tag)
