"""An explicit embedded Runge-Kutta method from its tableau alone: what a new explicit method needs.

A module that gives ``NAME``, its Butcher tableau and the order of its error estimate, and whose
``bind`` is ``explicit.bind_tableau(model, <module>)``, is an integrator (``engine.integrator.protocol``):

``C`` (s,), ``A`` (s, s; lower triangular), ``B`` (s,)
    The nodes, the stages' weights and the propagated solution's weights.
``B_ERROR`` (s,)
    The embedded solution's weights: the error estimate is h sum_j (B - B_ERROR)_j k_j.
``ERROR_ESTIMATOR_ORDER``
    Its order q: the controller's exponent is -1/(q + 1) (``control.step_answer``), and the
    automatic first step is Hairer's for it (``control.initial_step``).
``LANDS`` (optional, default False)
    Whether it lands on the contact's events (``engine.core.LANDED_FRACTION``).

The step here loops over the stages; RKF45 and DOP853 are written out stage by stage instead
(``rkf45.rkf45_step``), which is faster, and give the same steps (``tests/test_protocol.py`` runs
RKF45's tableau through this module).
"""
from __future__ import annotations

import numpy as np

from . import protocol
from .control import bind_initial_step, error_norm, step_answer
from .protocol import rhs

# The templates below call ``rhs`` and these constants; ``bind_tableau`` compiles a copy of each
# with them rebound to one model's and one method's.
N_STATE = 0
N_STAGES = 1
C = np.zeros(1)
A = np.zeros((1, 1))
B = np.ones(1)
E = np.zeros(1)
ERROR_EXPONENT = -0.5


def workspace(s):
    return np.empty((N_STAGES, N_STATE)), np.empty(N_STATE), np.empty(N_STATE)


def attempt(w, t, y, f, h, p, y_new, f_new, rtol, atol, rejected):
    K, y_stage, y_err = w
    for i in range(N_STATE):
        K[0, i] = f[i]
    for stage in range(1, N_STAGES):
        for i in range(N_STATE):
            total = 0.0
            for j in range(stage):
                total += A[stage, j] * K[j, i]
            y_stage[i] = y[i] + h * total
        rhs(t + C[stage] * h, y_stage, p, K[stage])
    for i in range(N_STATE):
        total = 0.0
        error = 0.0
        for j in range(N_STAGES):
            total += B[j] * K[j, i]
            error += E[j] * K[j, i]
        y_new[i] = y[i] + h * total
        y_err[i] = h * error
    norm = error_norm(y, y_new, y_err, rtol, atol)
    factor, nonfinite = step_answer(norm, rejected, ERROR_EXPONENT)
    return norm, factor, nonfinite, N_STAGES - 1, 0, False


def bind_tableau(model, method):
    """The step protocol of the explicit method whose tableau the module ``method`` gives (module
    docstring), compiled for ``model``; the method's ``NAME`` keeps its cached code apart."""
    a, b, c = np.asarray(method.A, float), np.asarray(method.B, float), np.asarray(method.C, float)
    n_stages = len(b)
    if a.shape != (n_stages, n_stages) or c.shape != (n_stages,) or np.asarray(method.B_ERROR).shape != (n_stages,):
        raise ValueError(f"{method.NAME}: A must be {n_stages}x{n_stages} and C, B_ERROR of length {n_stages} "
                         f"as B is, got A {a.shape}, C {c.shape}, B_ERROR {np.shape(method.B_ERROR)}")
    if np.any(np.triu(a) != 0.0):
        raise ValueError(f"{method.NAME}: an explicit method's A is strictly lower triangular")
    order = int(method.ERROR_ESTIMATOR_ORDER)
    tag = f"{model.tag}_{method.NAME}"
    bound = {"rhs": model.rhs, "N_STATE": int(model.n_state), "N_STAGES": n_stages, "A": a, "B": b, "C": c,
             "E": b - np.asarray(method.B_ERROR, float), "ERROR_EXPONENT": -1.0 / (order + 1)}
    kernels = protocol.bind_templates((workspace, attempt), bound, tag, (attempt,))
    kernels["initial_step"] = bind_initial_step(model.rhs, tag, order)
    return protocol.method_kernels(kernels, implicit=False, lands=bool(getattr(method, "LANDS", False)))
