"""Runge-Kutta-Fehlberg 4(5), written by hand for Numba.

The tableau is Fehlberg's (E. Fehlberg, "Low-order classical Runge-Kutta formulas with
stepsize control and their application to some heat transfer problems", NASA TR R-315,
1969), as tabulated in Hairer, Norsett & Wanner, *Solving Ordinary Differential
Equations I*, 2nd ed., section II.4, Table 4.1.  The solution is propagated with the
5th-order weights (local extrapolation; the paper's "5th order"), or optionally with the
4th-order ones, and the difference of the two is the error estimate.

The step-size controller, the error norm and the automatic first step are the ones every method
shares (``engine.integrator.control``), here with RKF45's 4th-order error estimate.

The functions that call the right-hand side (``rkf45_step``, ``initial_step``,
``integrate_fixed``, ``integrate_adaptive``, ``attempt``) are templates over the protocol's ``rhs``:
``bind_rhs(rhs, tag)`` compiles them for one jitted ``rhs(t, y, p, dydt)``
(``protocol.bind_templates``).
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .._jit import hot, jit, unbound
from . import protocol
from .control import bind_initial_step, controller_factor, error_norm, min_step, step_answer
from .protocol import rhs
from .settings import S_FIFTH_ORDER

# The templates below call ``rhs``, the first step and this length; the bind function compiles a copy
# of each with them rebound to one model's (``protocol.bind_templates``).
N_STATE = 0
initial_step = unbound("initial_step")


C = np.array([0.0, 1.0 / 4.0, 3.0 / 8.0, 12.0 / 13.0, 1.0, 1.0 / 2.0])
A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [1.0 / 4.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 32.0, 9.0 / 32.0, 0.0, 0.0, 0.0],
        [1932.0 / 2197.0, -7200.0 / 2197.0, 7296.0 / 2197.0, 0.0, 0.0],
        [439.0 / 216.0, -8.0, 3680.0 / 513.0, -845.0 / 4104.0, 0.0],
        [-8.0 / 27.0, 2.0, -3544.0 / 2565.0, 1859.0 / 4104.0, -11.0 / 40.0],
    ]
)
B5 = np.array([16.0 / 135.0, 0.0, 6656.0 / 12825.0, 28561.0 / 56430.0, -9.0 / 50.0, 2.0 / 55.0])
B4 = np.array([25.0 / 216.0, 0.0, 1408.0 / 2565.0, 2197.0 / 4104.0, -1.0 / 5.0, 0.0])
E = B5 - B4
N_STAGES = 6
ORDER = 5
ERROR_ESTIMATOR_ORDER = 4

#: The step controller's exponent -1/(q + 1) for RKF45's 4th-order error estimate.
ERROR_EXPONENT = -1.0 / (ERROR_ESTIMATOR_ORDER + 1)
#: The automatic first step's order (``control.initial_step``): the method's own.
INITIAL_STEP_ORDER = ERROR_ESTIMATOR_ORDER
IMPLICIT = False
#: It steps across touch-downs and lift-offs, as the paper's method did (``engine.core.LANDED_FRACTION``).
LANDS = False

# Scalars for the unrolled kernel, taken from the arrays above so the two cannot drift.
_C2, _C3, _C4, _C5, _C6 = (float(c) for c in C[1:])
_A21 = float(A[1, 0])
_A31, _A32 = (float(a) for a in A[2, :2])
_A41, _A42, _A43 = (float(a) for a in A[3, :3])
_A51, _A52, _A53, _A54 = (float(a) for a in A[4, :4])
_A61, _A62, _A63, _A64, _A65 = (float(a) for a in A[5, :5])
_B5_1, _B5_3, _B5_4, _B5_5, _B5_6 = (float(B5[i]) for i in (0, 2, 3, 4, 5))
_B4_1, _B4_3, _B4_4, _B4_5, _B4_6 = (float(B4[i]) for i in (0, 2, 3, 4, 5))
_E1, _E3, _E4, _E5, _E6 = (float(E[i]) for i in (0, 2, 3, 4, 5))


def rkf45_step(t, y, h, p, k1, k2, k3, k4, k5, k6, y_stage, y_new, y_err, fifth_order):
    """One RKF45 step from (t, y) with step h.

    Parameters
    ----------
    t : float
    y : ndarray, shape (n,)
    h : float
    p : ndarray
        Parameters passed through to ``rhs``.
    k1, ..., k6 : ndarray, shape (n,)
        Stage derivatives; ``k1`` must hold f(t, y) on entry, the others are filled.
        Separate arrays, not rows of one 2-D array: a row view costs reference counting
        on every stage, which measured as much as the RHS itself.
    y_stage : ndarray, shape (n,)
        Scratch.
    y_new, y_err : ndarray, shape (n,)
        Output: the propagated solution and the local error estimate (5th minus 4th order).
    fifth_order : bool
        Propagate the 5th-order solution (True) or the 4th-order one.
    """
    n = N_STATE  # bound at compile time: the loops unroll and need no alias checks
    for i in range(n):
        y_stage[i] = y[i] + h * _A21 * k1[i]
    rhs(t + _C2 * h, y_stage, p, k2)
    for i in range(n):
        y_stage[i] = y[i] + h * (_A31 * k1[i] + _A32 * k2[i])
    rhs(t + _C3 * h, y_stage, p, k3)
    for i in range(n):
        y_stage[i] = y[i] + h * (_A41 * k1[i] + _A42 * k2[i] + _A43 * k3[i])
    rhs(t + _C4 * h, y_stage, p, k4)
    for i in range(n):
        y_stage[i] = y[i] + h * (_A51 * k1[i] + _A52 * k2[i] + _A53 * k3[i] + _A54 * k4[i])
    rhs(t + _C5 * h, y_stage, p, k5)
    for i in range(n):
        y_stage[i] = y[i] + h * (_A61 * k1[i] + _A62 * k2[i] + _A63 * k3[i] + _A64 * k4[i] + _A65 * k5[i])
    rhs(t + _C6 * h, y_stage, p, k6)
    if fifth_order:
        for i in range(n):
            y_new[i] = y[i] + h * (_B5_1 * k1[i] + _B5_3 * k3[i] + _B5_4 * k4[i] + _B5_5 * k5[i] + _B5_6 * k6[i])
    else:
        for i in range(n):
            y_new[i] = y[i] + h * (_B4_1 * k1[i] + _B4_3 * k3[i] + _B4_4 * k4[i] + _B4_5 * k5[i])
    for i in range(n):
        y_err[i] = h * (_E1 * k1[i] + _E3 * k3[i] + _E4 * k4[i] + _E5 * k5[i] + _E6 * k6[i])


@jit
def stage_arrays(n):
    """Six stage-derivative arrays of length n (separate arrays; see ``rkf45_step``)."""
    return np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)


@hot
def step_factor(norm, rejected_before):
    """RKF45's step factor: ``control.controller_factor`` with its 4th-order error estimate."""
    return controller_factor(norm, rejected_before, ERROR_EXPONENT)


def real_stability_boundary(a, b) -> float:
    """Where the real axis leaves the stability region of the explicit method (a, b): |R(-x)| <= 1
    for 0 <= x <= this, with R(z) = 1 + z b^T (I - z A)^-1 1 (``a``: the stages' rows, shape (s, s-1)
    or (s, s)).  Bisection between 1 and 10, where |R| < 1 at 1 and > 1 at 10 (tested per method)."""
    s = a.shape[0]
    full = np.zeros((s, s))
    full[:, : a.shape[1]] = a
    ones = np.ones(s)

    def amplification(x):
        return abs(1.0 - x * b @ np.linalg.solve(np.eye(s) + x * full, ones))

    lo, hi = 1.0, 10.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if amplification(mid) <= 1.0 else (lo, mid)
    return lo


#: h |lambda| at the edge of RKF45's stability region on the negative real axis (about 3.68).
STABILITY_BOUNDARY = real_stability_boundary(A, B5)


def integrate_fixed(t0, y0, t_end, n_steps, p, fifth_order):
    """Integrate with ``n_steps`` equal steps; for convergence-order checks.

    Returns
    -------
    ndarray, shape (n,)
        The state at ``t_end``.
    """
    n = y0.shape[0]
    k1, k2, k3, k4, k5, k6 = stage_arrays(n)
    y = y0.copy()
    y_stage, y_new, y_err = np.empty(n), np.empty(n), np.empty(n)
    h = (t_end - t0) / n_steps
    t = t0
    for _ in range(n_steps):
        rhs(t, y, p, k1)
        rkf45_step(t, y, h, p, k1, k2, k3, k4, k5, k6, y_stage, y_new, y_err, fifth_order)
        y[:] = y_new
        t += h
    return y


def integrate_adaptive(t0, y0, t_end, p, rtol, atol, h_max, max_steps, fifth_order):
    """Integrate with step-size control to ``t_end``; for generic problems and tests.

    Returns
    -------
    (ndarray, int, int, int)
        The state at ``t_end``, accepted steps, rejected steps and RHS evaluations.
        The rotor's own loop, with its metrics and status codes, is ``engine.core.run_case``.
    """
    n = y0.shape[0]
    k1, k2, k3, k4, k5, k6 = stage_arrays(n)
    y = y0.copy()
    y_stage, y_new, y_err = np.empty(n), np.empty(n), np.empty(n)
    rhs(t0, y, p, k1)
    h = initial_step(t0, y, k1, p, rtol, atol, h_max, t_end - t0, y_stage, y_err)
    n_fev = 2
    n_acc = 0
    n_rej = 0
    t = t0
    while t < t_end and n_acc + n_rej < max_steps:
        h = min(h, h_max, t_end - t)
        rkf45_step(t, y, h, p, k1, k2, k3, k4, k5, k6, y_stage, y_new, y_err, fifth_order)
        n_fev += 5
        norm = error_norm(y, y_new, y_err, rtol, atol)
        rejected = False
        while norm >= 1.0 and h > min_step(t):
            n_rej += 1
            rejected = True
            h *= step_factor(norm, True)
            rkf45_step(t, y, h, p, k1, k2, k3, k4, k5, k6, y_stage, y_new, y_err, fifth_order)
            n_fev += 5
            norm = error_norm(y, y_new, y_err, rtol, atol)
        t = t_end if t_end - t <= h else t + h
        y[:] = y_new
        n_acc += 1
        rhs(t, y, p, k1)
        n_fev += 1
        h *= step_factor(norm, rejected)
    return y, n_acc, n_rej, n_fev


# The step protocol (``engine.integrator.protocol``): the workspace holds the five later stages,
# the stage state, the error estimate and the fifth_order setting.
NAME = "rkf45"


def workspace(s):
    n = N_STATE
    return (np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
            np.array([s[S_FIFTH_ORDER]]))


def attempt(w, t, y, f, h, p, y_new, f_new, rtol, atol, rejected):
    k2, k3, k4, k5, k6, y_stage, y_err, fifth_order = w
    rkf45_step(t, y, h, p, f, k2, k3, k4, k5, k6, y_stage, y_new, y_err, fifth_order[0] != 0.0)
    norm = error_norm(y, y_new, y_err, rtol, atol)
    factor, nonfinite = step_answer(norm, rejected, ERROR_EXPONENT)
    return norm, factor, nonfinite, N_STAGES - 1, 0, False


_TEMPLATES = (rkf45_step, integrate_fixed, integrate_adaptive, workspace, attempt)
_HOT_TEMPLATES = (rkf45_step, attempt)


def bind_rhs(rhs, tag: str, n_state: int) -> SimpleNamespace:
    """Compile the integrator for one right-hand side.

    Parameters
    ----------
    rhs : numba dispatcher
        ``rhs(t, y, p, dydt)``, jitted with ``engine._jit.jit``.
    tag : str
        A name unique to this ``rhs``; it keeps the cached code of different bindings apart.
    n_state : int
        The length of the state vector, a compile-time constant in the step.

    Returns
    -------
    SimpleNamespace
        ``rkf45_step``, ``initial_step``, ``integrate_fixed`` and ``integrate_adaptive``,
        with the signatures of the templates, ``rhs`` bound, and the step protocol's kernels.
    """
    # The step allocates nothing: compiled like engine._jit.hot, without reference counting.
    first = bind_initial_step(rhs, tag, INITIAL_STEP_ORDER)
    bound = protocol.bind_templates(_TEMPLATES, {"rhs": rhs, "N_STATE": int(n_state), "initial_step": first}, tag,
                                    _HOT_TEMPLATES, (attempt,))
    return protocol.method_kernels({**bound, "initial_step": first}, implicit=IMPLICIT, lands=LANDS)


def bind(model) -> SimpleNamespace:
    """The step protocol's kernels for one model (``engine.integrator.protocol``)."""
    return bind_rhs(model.rhs, model.tag, model.n_state)
