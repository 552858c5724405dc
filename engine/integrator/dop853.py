"""Dormand & Prince's explicit Runge-Kutta method of order 8 (DOP853), written by hand for Numba.

Where a map's error control, not stability, holds the step (sustained rolling at the default
v_eps and tolerances: RKF45's h |lambda| stays at 1-2.5, well inside its stability region), an
8th-order method takes steps several times longer for twice the RHS calls per step.  It is the
explicit half of ``integrator = "auto"`` (``engine.core``); ``rkf45`` stays the paper's method.

The tableau is Hairer's ``dop853.f`` (Hairer, Norsett & Wanner, *Solving Ordinary Differential
Equations I*, 2nd ed., section II.10), with the coefficients as scipy's
``scipy/integrate/_ivp/dop853_coefficients.py`` gives them (BSD licence), without the dense-output
stages.  Twelve stages; the 8th-order solution is propagated; the error estimate combines the
5th- and 3rd-order differences as Hairer does:

    err = h |e5|^2 / sqrt(N (|e5|^2 + 0.01 |e3|^2)),   e_q = sum_j E_q[j] k_j / scale,

which behaves like the 5th-order estimate where the two agree and is not fooled where e5
vanishes by chance; the step controller's exponent is -1/8 (scipy's error_estimator_order 7).
The new point's derivative is the next step's first stage (FSAL): 12 RHS calls per accepted step.

``dop853_step``, ``stiffness_product``, ``integrate_fixed`` and the protocol's kernels are templates
over globals ``rhs`` and ``N_STATE``, bound by ``bind_dop853`` as ``engine.integrator.rkf45.bind_rhs``
binds RKF45; the step-size control is the shared one (``engine.integrator.control``).
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from .._jit import hot
from . import protocol
from .protocol import rhs
from .control import bind_initial_step, step_answer
from .rkf45 import real_stability_boundary

# The templates below call ``rhs`` and this length; the bind function compiles a copy of each with
# them rebound to one model's (``protocol.bind_templates``).
N_STATE = 0


N_STAGES = 12
ORDER = 8
#: The order scipy gives the combined estimate for the step controller: exponent -1/(7 + 1).
ERROR_ESTIMATOR_ORDER = 7
ERROR_EXPONENT = -1.0 / (ERROR_ESTIMATOR_ORDER + 1)
#: The automatic first step's order (``control.initial_step``): RKF45's 4, the first step every
#: built-in method has taken since the engine began.  scipy's DOP853 would take its 7; that would
#: move the last bits of every map run on ``dop853`` or ``auto`` (docs/flagship.md counts such maps).
INITIAL_STEP_ORDER = 4
IMPLICIT = False
#: It lands on touch-downs and lift-offs (``engine.core.LANDED_FRACTION``).
LANDS = True

C = np.array([0.0,
              0.526001519587677318785587544488e-01,
              0.789002279381515978178381316732e-01,
              0.118350341907227396726757197510,
              0.281649658092772603273242802490,
              0.333333333333333333333333333333,
              0.25,
              0.307692307692307692307692307692,
              0.651282051282051282051282051282,
              0.6,
              0.857142857142857142857142857142,
              1.0,
              1.0])

A = np.zeros((N_STAGES + 1, N_STAGES))
A[1, 0] = 5.26001519587677318785587544488e-2

A[2, 0] = 1.97250569845378994544595329183e-2
A[2, 1] = 5.91751709536136983633785987549e-2

A[3, 0] = 2.95875854768068491816892993775e-2
A[3, 2] = 8.87627564304205475450678981324e-2

A[4, 0] = 2.41365134159266685502369798665e-1
A[4, 2] = -8.84549479328286085344864962717e-1
A[4, 3] = 9.24834003261792003115737966543e-1

A[5, 0] = 3.7037037037037037037037037037e-2
A[5, 3] = 1.70828608729473871279604482173e-1
A[5, 4] = 1.25467687566822425016691814123e-1

A[6, 0] = 3.7109375e-2
A[6, 3] = 1.70252211019544039314978060272e-1
A[6, 4] = 6.02165389804559606850219397283e-2
A[6, 5] = -1.7578125e-2

A[7, 0] = 3.70920001185047927108779319836e-2
A[7, 3] = 1.70383925712239993810214054705e-1
A[7, 4] = 1.07262030446373284651809199168e-1
A[7, 5] = -1.53194377486244017527936158236e-2
A[7, 6] = 8.27378916381402288758473766002e-3

A[8, 0] = 6.24110958716075717114429577812e-1
A[8, 3] = -3.36089262944694129406857109825
A[8, 4] = -8.68219346841726006818189891453e-1
A[8, 5] = 2.75920996994467083049415600797e1
A[8, 6] = 2.01540675504778934086186788979e1
A[8, 7] = -4.34898841810699588477366255144e1

A[9, 0] = 4.77662536438264365890433908527e-1
A[9, 3] = -2.48811461997166764192642586468
A[9, 4] = -5.90290826836842996371446475743e-1
A[9, 5] = 2.12300514481811942347288949897e1
A[9, 6] = 1.52792336328824235832596922938e1
A[9, 7] = -3.32882109689848629194453265587e1
A[9, 8] = -2.03312017085086261358222928593e-2

A[10, 0] = -9.3714243008598732571704021658e-1
A[10, 3] = 5.18637242884406370830023853209
A[10, 4] = 1.09143734899672957818500254654
A[10, 5] = -8.14978701074692612513997267357
A[10, 6] = -1.85200656599969598641566180701e1
A[10, 7] = 2.27394870993505042818970056734e1
A[10, 8] = 2.49360555267965238987089396762
A[10, 9] = -3.0467644718982195003823669022

A[11, 0] = 2.27331014751653820792359768449
A[11, 3] = -1.05344954667372501984066689879e1
A[11, 4] = -2.00087205822486249909675718444
A[11, 5] = -1.79589318631187989172765950534e1
A[11, 6] = 2.79488845294199600508499808837e1
A[11, 7] = -2.85899827713502369474065508674
A[11, 8] = -8.87285693353062954433549289258
A[11, 9] = 1.23605671757943030647266201528e1
A[11, 10] = 6.43392746015763530355970484046e-1

A[12, 0] = 5.42937341165687622380535766363e-2
A[12, 5] = 4.45031289275240888144113950566
A[12, 6] = 1.89151789931450038304281599044
A[12, 7] = -5.8012039600105847814672114227
A[12, 8] = 3.1116436695781989440891606237e-1
A[12, 9] = -1.52160949662516078556178806805e-1
A[12, 10] = 2.01365400804030348374776537501e-1
A[12, 11] = 4.47106157277725905176885569043e-2

B = A[N_STAGES, :N_STAGES]

E3 = np.zeros(N_STAGES + 1)
E3[:-1] = B.copy()
E3[0] -= 0.244094488188976377952755905512
E3[8] -= 0.733846688281611857341361741547
E3[11] -= 0.220588235294117647058823529412e-1

E5 = np.zeros(N_STAGES + 1)
E5[0] = 0.1312004499419488073250102996e-1
E5[5] = -0.1225156446376204440720569753e+1
E5[6] = -0.4957589496572501915214079952
E5[7] = 0.1664377182454986536961530415e+1
E5[8] = -0.3503288487499736816886487290
E5[9] = 0.3341791187130174790297318841
E5[10] = 0.8192320648511571246570742613e-1
E5[11] = -0.2235530786388629525884427845e-1

#: h |lambda| at the edge of DOP853's stability region on the negative real axis (about 6.0).
STABILITY_BOUNDARY = real_stability_boundary(A[:N_STAGES], B)


def dop853_step(t, y, h, p, K, y_stage, y_new, err5, err3):
    """One DOP853 step from (t, y) with step h.

    ``K`` (shape (12, n)) holds f(t, y) in its row 0 on entry; rows 1..11 are filled.  ``y_new``
    gets the 8th-order solution, ``err5`` and ``err3`` the two error combinations sum_j E_q[j] k_j
    (without the factor h; see ``error_norm``).  ``y_stage`` is left at the 12th stage's point
    (c = 1), which ``stiffness_product`` compares with the new point.
    """
    n = N_STATE  # bound at compile time, and every coefficient a constant: the loops unroll
    for i in range(n):
        y_stage[i] = y[i] + h * (A[1, 0] * K[0, i])
    rhs(t + C[1] * h, y_stage, p, K[1])
    for i in range(n):
        y_stage[i] = y[i] + h * (A[2, 0] * K[0, i] + A[2, 1] * K[1, i])
    rhs(t + C[2] * h, y_stage, p, K[2])
    for i in range(n):
        y_stage[i] = y[i] + h * (A[3, 0] * K[0, i] + A[3, 2] * K[2, i])
    rhs(t + C[3] * h, y_stage, p, K[3])
    for i in range(n):
        y_stage[i] = y[i] + h * (A[4, 0] * K[0, i] + A[4, 2] * K[2, i] + A[4, 3] * K[3, i])
    rhs(t + C[4] * h, y_stage, p, K[4])
    for i in range(n):
        y_stage[i] = y[i] + h * (A[5, 0] * K[0, i] + A[5, 3] * K[3, i] + A[5, 4] * K[4, i])
    rhs(t + C[5] * h, y_stage, p, K[5])
    for i in range(n):
        y_stage[i] = y[i] + h * (A[6, 0] * K[0, i] + A[6, 3] * K[3, i] + A[6, 4] * K[4, i] + A[6, 5] * K[5, i])
    rhs(t + C[6] * h, y_stage, p, K[6])
    for i in range(n):
        y_stage[i] = y[i] + h * (A[7, 0] * K[0, i] + A[7, 3] * K[3, i] + A[7, 4] * K[4, i] + A[7, 5] * K[5, i] +
                                 A[7, 6] * K[6, i])
    rhs(t + C[7] * h, y_stage, p, K[7])
    for i in range(n):
        y_stage[i] = y[i] + h * (A[8, 0] * K[0, i] + A[8, 3] * K[3, i] + A[8, 4] * K[4, i] + A[8, 5] * K[5, i] +
                                 A[8, 6] * K[6, i] + A[8, 7] * K[7, i])
    rhs(t + C[8] * h, y_stage, p, K[8])
    for i in range(n):
        y_stage[i] = y[i] + h * (A[9, 0] * K[0, i] + A[9, 3] * K[3, i] + A[9, 4] * K[4, i] + A[9, 5] * K[5, i] +
                                 A[9, 6] * K[6, i] + A[9, 7] * K[7, i] + A[9, 8] * K[8, i])
    rhs(t + C[9] * h, y_stage, p, K[9])
    for i in range(n):
        y_stage[i] = y[i] + h * (A[10, 0] * K[0, i] + A[10, 3] * K[3, i] + A[10, 4] * K[4, i] +
                                 A[10, 5] * K[5, i] + A[10, 6] * K[6, i] + A[10, 7] * K[7, i] +
                                 A[10, 8] * K[8, i] + A[10, 9] * K[9, i])
    rhs(t + C[10] * h, y_stage, p, K[10])
    for i in range(n):
        y_stage[i] = y[i] + h * (A[11, 0] * K[0, i] + A[11, 3] * K[3, i] + A[11, 4] * K[4, i] +
                                 A[11, 5] * K[5, i] + A[11, 6] * K[6, i] + A[11, 7] * K[7, i] +
                                 A[11, 8] * K[8, i] + A[11, 9] * K[9, i] + A[11, 10] * K[10, i])
    rhs(t + C[11] * h, y_stage, p, K[11])
    for i in range(n):
        y_new[i] = y[i] + h * (B[0] * K[0, i] + B[5] * K[5, i] + B[6] * K[6, i] + B[7] * K[7, i] +
                               B[8] * K[8, i] + B[9] * K[9, i] + B[10] * K[10, i] + B[11] * K[11, i])
        err5[i] = (E5[0] * K[0, i] + E5[5] * K[5, i] + E5[6] * K[6, i] + E5[7] * K[7, i] + E5[8] * K[8, i] +
                   E5[9] * K[9, i] + E5[10] * K[10, i] + E5[11] * K[11, i])
        err3[i] = (E3[0] * K[0, i] + E3[5] * K[5, i] + E3[6] * K[6, i] + E3[7] * K[7, i] + E3[8] * K[8, i] +
                   E3[9] * K[9, i] + E3[10] * K[10, i] + E3[11] * K[11, i])


@hot
def error_norm(y, y_new, err5, err3, h, rtol, atol):
    """Hairer's combined error norm (module docstring) over the components with finite atol."""
    e5_2 = 0.0
    e3_2 = 0.0
    count = 0
    for i in range(y.shape[0]):
        if math.isinf(atol[i]):
            continue
        scale = atol[i] + rtol * max(abs(y[i]), abs(y_new[i]))
        a = err5[i] / scale
        b = err3[i] / scale
        e5_2 += a * a
        e3_2 += b * b
        count += 1
    if e5_2 == 0.0 and e3_2 == 0.0:
        return 0.0
    return abs(h) * e5_2 / math.sqrt((e5_2 + 0.01 * e3_2) * max(count, 1))


def stiffness_product(h, y_stage, y_new, K, f_new):
    """Hairer's stiffness test for an accepted step: h |f(y_new) - k_12| / |y_new - y_12|.

    The 12th stage and the new point both sit at t + h (as in ``dop853.f``), so the ratio
    estimates the local Lipschitz constant |lambda| of the mode the step excites; near
    ``STABILITY_BOUNDARY`` the step is held by stability, not accuracy.
    """
    dk = 0.0
    dy = 0.0
    for i in range(N_STATE):
        a = f_new[i] - K[N_STAGES - 1, i]
        b = y_new[i] - y_stage[i]
        dk += a * a
        dy += b * b
    if not dy > 0.0:
        return 0.0
    return h * math.sqrt(dk / dy)


def integrate_fixed(t0, y0, t_end, n_steps, p):
    """Integrate with ``n_steps`` equal DOP853 steps; for convergence-order checks.

    Returns
    -------
    ndarray, shape (n,)
        The state at ``t_end``.
    """
    n = y0.shape[0]
    K = np.empty((N_STAGES, n))
    y = y0.copy()
    y_stage, y_new, err5, err3 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    h = (t_end - t0) / n_steps
    t = t0
    for _ in range(n_steps):
        rhs(t, y, p, K[0])
        dop853_step(t, y, h, p, K, y_stage, y_new, err5, err3)
        y[:] = y_new
        t += h
    return y


# The step protocol (``engine.integrator.protocol``): the workspace holds the twelve stages, the
# stage state and the two error estimates.
NAME = "dop853"


def workspace(s):
    n = N_STATE
    return np.empty((N_STAGES, n)), np.empty(n), np.empty(n), np.empty(n)


def attempt(w, t, y, f, h, p, y_new, f_new, rtol, atol, rejected):
    K, y_stage, err5, err3 = w
    for i in range(N_STATE):
        K[0, i] = f[i]
    dop853_step(t, y, h, p, K, y_stage, y_new, err5, err3)
    norm = error_norm(y, y_new, err5, err3, h, rtol, atol)
    factor, nonfinite = step_answer(norm, rejected, ERROR_EXPONENT)
    return norm, factor, nonfinite, N_STAGES - 1, 0, False


def stiffness(w, h, y_new, f_new):
    """``stiffness_product`` of the step just accepted (``auto``'s test)."""
    K, y_stage, _, _ = w
    return stiffness_product(h, y_stage, y_new, K, f_new)


_HOT_TEMPLATES = (dop853_step, stiffness_product, attempt, stiffness)
_TEMPLATES = (*_HOT_TEMPLATES, integrate_fixed, workspace)


def bind_dop853(rhs, tag: str, n_state: int) -> SimpleNamespace:
    """Compile DOP853 for one right-hand side ``rhs(t, y, p, dydt)`` (jitted with ``engine._jit.jit``).

    Returns ``dop853_step``, ``stiffness_product`` and ``integrate_fixed`` with ``rhs`` and
    ``N_STATE`` bound, and the step protocol's kernels; ``tag`` keeps the cached code of different bindings apart.
    """
    # The step allocates nothing: compiled like engine._jit.hot, without reference counting.
    bound = protocol.bind_templates(_TEMPLATES, {"rhs": rhs, "N_STATE": int(n_state)}, tag, _HOT_TEMPLATES, (attempt,))
    bound["initial_step"] = bind_initial_step(rhs, tag, INITIAL_STEP_ORDER)
    return protocol.method_kernels(bound, implicit=IMPLICIT, lands=LANDS)


def bind(model) -> SimpleNamespace:
    """The step protocol's kernels for one model (``engine.integrator.protocol``)."""
    return bind_dop853(model.rhs, model.tag, model.n_state)
