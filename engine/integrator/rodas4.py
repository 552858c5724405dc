"""Rodas4, an L-stable Rosenbrock method of order 4(3), written by hand for Numba.

The stiff phases of a map (sustained rolling contact, a stiff contact law) bind an explicit
method's step to its stability limit, not to accuracy.  A Rosenbrock method solves one linear
system per stage with W = I/(h gamma) - J instead of iterating Newton's method, so its step
follows the accuracy asked for.  Rodas4 is stiffly accurate and L-stable (R(inf) = 0): a fast
mode is damped in one step instead of ringing.

The tableau is Hairer & Wanner's (*Solving Ordinary Differential Equations II*, 2nd ed.,
section VI.7, Table 7.2, "RODAS"; ``rodas.f``, METH = 1), in their transformed variables
u_i = gamma-scaled stages, so that each stage needs one solve with the same W:

    W u_i = f(y + sum_j a_ij u_j) + (1/h) sum_j c_ij u_j,      i = 1..6,
    y_new = y + sum_j a_6j u_j + u_6   (stiffly accurate: c_5 = c_6 = 1),
    error = u_6                         (against the embedded 3rd-order solution).

The equations are autonomous (``rhs`` ignores t), so the d_i df/dt terms are dropped.

The state must hold coordinates and their rates: the derivative of y[POSITIONS[i]] is
y[VELOCITIES[i]] (``[q, q']`` by default; the flexible-ring model appends its ring's [q, q'] after
the rotor's).  In those index sets J = [[0, I], [J_q, J_v]] and W [a; b] = [r_1; r_2] reduces to
one system of half the size,

    (g^2 I - g J_v - J_q) a = r_2 + g r_1 - J_v r_1,   b = g a - r_1,   g = 1/(h gamma),

a 4x4 LU for the 8-state rotor instead of an 8x8 one.

``rodas4_step`` and ``integrate_fixed`` are templates over globals ``rhs``, ``jac`` and
``N_STATE``, bound by ``bind_rosenbrock`` as ``engine.integrator.rkf45.bind_rhs`` binds RKF45.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from .._jit import hot
from . import protocol
from .protocol import jac, rhs
from .control import bind_initial_step, error_norm, step_answer

# The templates below call ``rhs``, ``jac`` and these constants; the bind function compiles a copy
# of each with them rebound to one model's (``protocol.bind_templates``).
N_STATE = 0
POSITIONS = (0,)
VELOCITIES = (0,)
JACOBIAN_WORK_SHAPE = (1,)


GAMMA = 0.25
C2, C3, C4 = 0.386, 0.21, 0.63
A21 = 1.544
A31, A32 = 0.9466785280815826, 0.2557011698983284
A41, A42, A43 = 3.314825187068521, 2.896124015972201, 0.9986419139977817
A51, A52, A53, A54 = 1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950
C21 = -5.668800000000000
C31, C32 = -2.430093356833875, -0.2063599157091915
C41, C42, C43 = -0.1073529058151375, -9.594562251023355, -20.47028614809616
C51, C52, C53, C54 = 7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160
C61, C62, C63, C64, C65 = 8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136, -6.058818238834054
N_STAGES = 6
ORDER = 4
ERROR_ESTIMATOR_ORDER = 3

#: The transformed tableau as arrays, for tests and the stability function.
A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [A21, 0.0, 0.0, 0.0, 0.0],
    [A31, A32, 0.0, 0.0, 0.0],
    [A41, A42, A43, 0.0, 0.0],
    [A51, A52, A53, A54, 0.0],
    [A51, A52, A53, A54, 1.0],  # stage 6 sits at the embedded solution: stage 5's point plus u_5
])
CT = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [C21, 0.0, 0.0, 0.0, 0.0],
    [C31, C32, 0.0, 0.0, 0.0],
    [C41, C42, C43, 0.0, 0.0],
    [C51, C52, C53, C54, 0.0],
    [C61, C62, C63, C64, C65],
])


def stability_function(z: complex) -> complex:
    """R(z) of one Rodas4 step on y' = lambda y, z = h lambda, from the tableau above."""
    w = 1.0 / GAMMA - z  # h W for the scalar problem
    u = []
    for i in range(N_STAGES):
        arg = 1.0 + sum(A[i, j] * u[j] for j in range(i))
        u.append((z * arg + sum(CT[i, j] * u[j] for j in range(i))) / w)
    return 1.0 + sum(A[5, j] * u[j] for j in range(5)) + u[5]


def lu_factor(a, perm):
    """LU with partial pivoting of the leading n/2 x n/2 block of ``a``, in place; False if singular.

    ``perm`` gets the rows' permutation as a whole (row i of the factors is row perm[i] of ``a``), not
    the sequence of swaps, and the diagonal holds U's reciprocals, so that ``lu_solve_tail`` gathers
    its right-hand side instead of swapping it in place at run-time indices (1 % of a BDF attempt in
    sustained rolling) and multiplies instead of dividing (four divisions in a row, each waiting on
    the one before: 5 %).

    This and ``lu_solve_tail`` are templates over ``N_STATE``, so that their loops have constant
    bounds and unroll: with the size an argument, the 4x4 solve of a BDF step's Newton iteration
    took 14 % of a step in sustained rolling contact and the factorisation 5 % (perf profile)."""
    m = N_STATE // 2
    for k in range(m):
        perm[k] = k
    for k in range(m):
        big = abs(a[k, k])
        row = k
        for i in range(k + 1, m):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                row = i
        if not big > 0.0:  # zero or NaN: no pivot
            return False
        if row != k:
            for j in range(m):
                tmp = a[k, j]
                a[k, j] = a[row, j]
                a[row, j] = tmp
            swapped = perm[k]
            perm[k] = perm[row]
            perm[row] = swapped
        inv = 1.0 / a[k, k]
        for i in range(k + 1, m):
            a[i, k] *= inv
            f = a[i, k]
            for j in range(k + 1, m):
                a[i, j] -= f * a[k, j]
        a[k, k] = inv
    return True


def lu_solve_tail(lu, perm, r):
    """Solve (LU from ``lu_factor``) x = b in place for b the second half of ``r``; its first half
    is scratch (the forward substitution's result)."""
    m = N_STATE // 2
    for i in range(m):
        acc = r[m + perm[i]]
        for j in range(i):
            acc -= lu[i, j] * r[j]
        r[i] = acc
    for i in range(m - 1, -1, -1):
        acc = r[i]
        for j in range(i + 1, m):
            acc -= lu[i, j] * r[m + j]
        r[m + i] = acc * lu[i, i]


def factor_reduced(jm, g, lu, piv):
    """LU-factor the reduced matrix g^2 I - g J_v - J_q of W = g I - J (module docstring) into
    ``lu``, ``piv``; False if it is singular or not finite.  Shared with ``engine.integrator.bdf``."""
    m = N_STATE // 2
    for i in range(m):
        for j in range(m):
            lu[i, j] = -g * jm[VELOCITIES[i], VELOCITIES[j]] - jm[VELOCITIES[i], POSITIONS[j]]
        lu[i, i] += g * g
    return lu_factor(lu, piv)


def _inverse_rows(lu, piv, jm, g, winv, col):
    """``winv`` (shape (n/2, n)) = the map r -> a of the reduced solve: a = S^-1 (r_2 + (g I - J_v) r_1).

    Its second half is S^-1, column by column from the LU; its first half S^-1 (g I - J_v).
    Each stage is then one (n/2) x n product with no triangular solve in it: the products of the
    six stages run in parallel, where chained substitutions would wait on one another.  ``col``
    is scratch of length n.
    """
    m = N_STATE // 2
    for c in range(m):
        for i in range(m):
            col[m + i] = 1.0 if i == c else 0.0
        lu_solve_tail(lu, piv, col)
        for i in range(m):
            winv[i, VELOCITIES[c]] = col[m + i]
    for i in range(m):
        for c in range(m):
            acc = g * winv[i, VELOCITIES[c]]
            for q in range(m):
                acc -= winv[i, VELOCITIES[q]] * jm[VELOCITIES[q], VELOCITIES[c]]
            winv[i, POSITIONS[c]] = acc


def _solve_stage(winv, g, r, U, k):
    """U[k] = W^-1 r by the reduction of the module docstring: a = winv r, b = g a - r_1."""
    m = N_STATE // 2
    for i in range(m):
        acc = 0.0
        for j in range(N_STATE):
            acc += winv[i, j] * r[j]
        U[k, POSITIONS[i]] = acc
        U[k, VELOCITIES[i]] = g * acc - r[POSITIONS[i]]


def rodas4_step(t, y, h, p, f0, jm, jwork, lu, piv, winv, U, y_stage, r, y_new, y_err, new_jacobian):
    """One Rodas4 step from (t, y) with step h.

    Parameters
    ----------
    f0 : ndarray, shape (n,)
        f(t, y) on entry.
    jm : ndarray, shape (n, n)
        The Jacobian at (t, y): evaluated here into ``jm`` when ``new_jacobian``, else reused
        (a step retried from the same y after a rejection).
    jwork : ndarray
        Scratch for ``jac``.
    lu : ndarray, shape (n/2, n/2); piv : int64 ndarray, shape (n/2,); winv : ndarray, shape (n/2, n)
        Scratch for the LU of the reduced matrix and the solve it gives (``_inverse_rows``).
    U : ndarray, shape (6, n)
        The transformed stages u_1..u_6 (rows indexed directly: no views).
    y_stage, r : ndarray, shape (n,)
        Scratch.
    y_new, y_err : ndarray, shape (n,)
        Output: the 4th-order solution and the local error estimate u_6.

    Returns
    -------
    int
        The number of RHS evaluations, or -1 if the reduced matrix was singular (or not
        finite): the caller treats that as a rejected step.
    """
    n = N_STATE
    if new_jacobian:
        jac(t, y, p, jm, jwork)
    g = 1.0 / (h * GAMMA)
    if not factor_reduced(jm, g, lu, piv):
        return -1
    _inverse_rows(lu, piv, jm, g, winv, r)
    inv_h = 1.0 / h
    for i in range(n):
        r[i] = f0[i]
    _solve_stage(winv, g, r, U, 0)
    for i in range(n):
        y_stage[i] = y[i] + A21 * U[0, i]
    rhs(t + C2 * h, y_stage, p, r)
    for i in range(n):
        r[i] += inv_h * (C21 * U[0, i])
    _solve_stage(winv, g, r, U, 1)
    for i in range(n):
        y_stage[i] = y[i] + A31 * U[0, i] + A32 * U[1, i]
    rhs(t + C3 * h, y_stage, p, r)
    for i in range(n):
        r[i] += inv_h * (C31 * U[0, i] + C32 * U[1, i])
    _solve_stage(winv, g, r, U, 2)
    for i in range(n):
        y_stage[i] = y[i] + A41 * U[0, i] + A42 * U[1, i] + A43 * U[2, i]
    rhs(t + C4 * h, y_stage, p, r)
    for i in range(n):
        r[i] += inv_h * (C41 * U[0, i] + C42 * U[1, i] + C43 * U[2, i])
    _solve_stage(winv, g, r, U, 3)
    for i in range(n):
        y_stage[i] = y[i] + A51 * U[0, i] + A52 * U[1, i] + A53 * U[2, i] + A54 * U[3, i]
    rhs(t + h, y_stage, p, r)
    for i in range(n):
        r[i] += inv_h * (C51 * U[0, i] + C52 * U[1, i] + C53 * U[2, i] + C54 * U[3, i])
    _solve_stage(winv, g, r, U, 4)
    for i in range(n):
        y_stage[i] += U[4, i]  # the embedded 3rd-order solution
    rhs(t + h, y_stage, p, r)
    for i in range(n):
        r[i] += inv_h * (C61 * U[0, i] + C62 * U[1, i] + C63 * U[2, i] + C64 * U[3, i] + C65 * U[4, i])
    _solve_stage(winv, g, r, U, 5)
    for i in range(n):
        y_new[i] = y_stage[i] + U[5, i]
        y_err[i] = U[5, i]
    return 5


def integrate_fixed(t0, y0, t_end, n_steps, p, jwork):
    """Integrate with ``n_steps`` equal Rodas4 steps; for convergence-order checks.

    Returns
    -------
    (ndarray, ndarray)
        The 4th-order state at ``t_end`` and the embedded 3rd-order one.
    """
    n = y0.shape[0]
    m = n // 2
    y = y0.copy()
    f0 = np.empty(n)
    jm = np.empty((n, n))
    lu = np.empty((m, m))
    piv = np.empty(m, dtype=np.int64)
    winv = np.empty((m, n))
    U = np.empty((N_STAGES, n))
    y_stage, r, y_new, y_err = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    y_low = y0.copy()
    h = (t_end - t0) / n_steps
    t = t0
    for _ in range(n_steps):
        rhs(t, y, p, f0)
        rodas4_step(t, y, h, p, f0, jm, jwork, lu, piv, winv, U, y_stage, r, y_new, y_err, True)
        for i in range(n):
            y_low[i] = y_new[i] - y_err[i]
            y[i] = y_new[i]
        t += h
    return y, y_low


# The step protocol (``engine.integrator.protocol``): the workspace holds the Jacobian and its
# scratch, the reduced LU, the solve's rows, the six stages, the stage state, the error estimate and
# whether the next attempt needs a fresh Jacobian (one per accepted step: a rejected attempt from the
# same state keeps it).
NAME = "rodas4"
W_FLAGS = 8  # the workspace's flags
W_NEW_JACOBIAN = 0
#: The controller's exponent for Rodas4's 3rd-order error estimate.
ERROR_EXPONENT = -1.0 / (ERROR_ESTIMATOR_ORDER + 1)
#: The automatic first step's order (``control.initial_step``): RKF45's 4, as ``dop853`` explains.
INITIAL_STEP_ORDER = 4
IMPLICIT = True
#: It steps across touch-downs and lift-offs (``engine.core.LANDED_FRACTION``: DOP853 alone lands).
LANDS = False


def workspace(s):
    n = N_STATE
    m = n // 2
    return (np.empty((n, n)), np.empty(JACOBIAN_WORK_SHAPE), np.empty((m, m)), np.empty(m, dtype=np.int64),
            np.empty((m, n)), np.empty((N_STAGES, n)), np.empty(n), np.empty(n), np.ones(1))


def attempt(w, t, y, f, h, p, y_new, f_new, rtol, atol, rejected):
    jm, jwork, lu, piv, winv, stages, y_stage, y_err, flags = w
    fresh = flags[W_NEW_JACOBIAN] != 0.0
    flags[W_NEW_JACOBIAN] = 0.0
    # f_new is the stages' scratch: the loop evaluates f(y_new) after an accepted step.
    n_rhs = rodas4_step(t, y, h, p, f, jm, jwork, lu, piv, winv, stages, y_stage, f_new, y_new, y_err, fresh)
    n_jac = 1 if fresh else 0
    norm = math.nan if n_rhs < 0 else error_norm(y, y_new, y_err, rtol, atol)  # W singular or not finite: NaN
    factor, nonfinite = step_answer(norm, rejected, ERROR_EXPONENT)
    if norm < 1.0:
        flags[W_NEW_JACOBIAN] = 1.0  # the next step, from the new point, needs its own
    return norm, factor, nonfinite, max(n_rhs, 0), n_jac, False


@hot
def start(w, t, y, f, h):
    w[W_FLAGS][W_NEW_JACOBIAN] = 1.0


_HOT_TEMPLATES = (lu_factor, lu_solve_tail, factor_reduced, _inverse_rows, _solve_stage, rodas4_step, attempt)
#: Inlined into the kernels that call them (a call passes each of their arrays as a struct).
_INLINE = (lu_factor, lu_solve_tail, factor_reduced, attempt)
_TEMPLATES = (*_HOT_TEMPLATES, integrate_fixed, workspace)


def bind_rosenbrock(rhs, jac, tag: str, n_state: int, positions=None, velocities=None,
                    jacobian_work_shape=(1,)) -> SimpleNamespace:
    """Compile Rodas4 for one right-hand side and its Jacobian.

    ``jac(t, y, p, jm, jwork)`` writes d rhs / d y into ``jm`` (``jwork``: scratch of shape
    ``jacobian_work_shape``); ``n_state`` must be even, the derivative of ``y[positions[i]]`` being
    ``y[velocities[i]]`` (default: the state is ``[q, q']``; module docstring).  Returns
    ``rodas4_step`` and ``integrate_fixed`` with ``rhs``, ``jac``, ``N_STATE`` and the two index
    sets bound, and the step protocol's kernels.
    """
    if n_state % 2:
        raise ValueError(f"Rodas4's reduced solve needs a state [q, q'] of even length, got {n_state}")
    m = n_state // 2
    positions = tuple(range(m)) if positions is None else tuple(int(i) for i in positions)
    velocities = tuple(range(m, n_state)) if velocities is None else tuple(int(i) for i in velocities)
    if len(positions) != m or len(velocities) != m or sorted(positions + velocities) != list(range(n_state)):
        raise ValueError(f"positions {positions} and velocities {velocities} must split the {n_state} states in two")
    bound = {"rhs": rhs, "jac": jac, "N_STATE": int(n_state), "POSITIONS": positions, "VELOCITIES": velocities,
             "JACOBIAN_WORK_SHAPE": tuple(int(k) for k in jacobian_work_shape)}
    # The stage kernels allocate nothing: compiled like engine._jit.hot, without reference counting.
    bound = {**bound, **protocol.bind_templates(_TEMPLATES, bound, tag, _HOT_TEMPLATES, _INLINE)}
    first = bind_initial_step(rhs, tag, INITIAL_STEP_ORDER)
    return SimpleNamespace(rodas4_step=bound["rodas4_step"], integrate_fixed=bound["integrate_fixed"],
                           factor_reduced=bound["factor_reduced"], lu_solve_tail=bound["lu_solve_tail"],
                           n_state=int(n_state), positions=positions, velocities=velocities,
                           jacobian_work_shape=bound["JACOBIAN_WORK_SHAPE"],
                           **vars(protocol.method_kernels({"workspace": bound["workspace"], "attempt": bound["attempt"],
                                                           "start": start, "initial_step": first},
                                                          implicit=IMPLICIT, lands=LANDS)))


def bind(model) -> SimpleNamespace:
    """The step protocol's kernels for one model (``engine.integrator.protocol``)."""
    return bind_rosenbrock(model.rhs, model.jacobian, model.tag, model.n_state, model.positions, model.velocities,
                           model.jacobian_work_shape)
