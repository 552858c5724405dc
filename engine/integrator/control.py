"""The step-size control every method shares: the error norm, the controller, the smallest step and
the automatic first step.

The controller follows ``scipy.integrate._ivp.rk``: an RMS norm of the error scaled by
``atol + rtol * max(|y|, |y_new|)``, the factors SAFETY, MIN_FACTOR and MAX_FACTOR, no growth right
after a rejection, a floor of 10 ulp of t from ``nextafter``, and scipy's automatic initial step
(Hairer, Norsett & Wanner, *Solving Ordinary Differential Equations I*, 2nd ed., II.4).

A component whose ``atol`` is ``inf`` is left out of the norm.  The engine does this for the motor
angle theta, which grows without bound: its accuracy is held through theta' and phi, which are in
the norm, instead of letting a huge |theta| dilute the RMS.

``initial_step`` calls the right-hand side: it is a template over the protocol's ``rhs`` and a
method's ``INITIAL_STEP_ORDER``, compiled for one model and method by ``bind_initial_step``.
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import hot
from ..model.same_math import power
from . import protocol
from .protocol import rhs

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0

# The order the first step's formula assumes; ``bind_initial_step`` binds the method's own.
INITIAL_STEP_ORDER = 4


@hot
def error_norm(y, y_new, y_err, rtol, atol):
    """RMS of ``y_err / (atol + rtol max(|y|, |y_new|))`` over the components with finite atol."""
    total = 0.0
    count = 0
    for i in range(y.shape[0]):
        if math.isinf(atol[i]):
            continue
        scale = atol[i] + rtol * max(abs(y[i]), abs(y_new[i]))
        e = y_err[i] / scale
        total += e * e
        count += 1
    return math.sqrt(total / max(count, 1))


@hot
def controller_factor(norm, rejected_before, exponent):
    """Factor for the next step after an error norm ``norm`` (< 1 means accepted), for a method
    whose error estimate has order q: ``exponent`` = -1/(q + 1)."""
    if norm < 1.0:
        if norm == 0.0:
            factor = MAX_FACTOR
        else:
            factor = min(MAX_FACTOR, SAFETY * power(norm, exponent))
        if rejected_before:
            factor = min(1.0, factor)
        return factor
    return max(MIN_FACTOR, SAFETY * power(norm, exponent))


@hot(inline="always")
def step_answer(norm, rejected_before, exponent):
    """What an attempt of a one-step method answers the case loop besides its norm
    (``engine.integrator.protocol``): the factor for the next step (norm < 1) or for the retry, and
    whether the attempt was not finite (retried at MIN_FACTOR)."""
    if not norm < 1.0 and not math.isfinite(norm):
        return MIN_FACTOR, True
    return controller_factor(norm, rejected_before, exponent), False


@hot
def min_step(t):
    """The smallest step allowed at time t: 10 ulp, as scipy does."""
    return 10.0 * abs(np.nextafter(t, np.inf) - t)


def initial_step(t0, y0, f0, p, rtol, atol, h_max, span, y1, f1):
    """scipy's ``select_initial_step`` (Hairer, Norsett & Wanner, II.4) for a method whose error
    estimate has order ``INITIAL_STEP_ORDER``, using scratch y1, f1.  Its norms are ``error_norm``
    scaled by y0 alone."""
    if span <= 0.0:
        return 0.0
    d0 = error_norm(y0, y0, y0, rtol, atol)
    d1 = error_norm(y0, y0, f0, rtol, atol)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, span)
    for i in range(y0.shape[0]):
        y1[i] = y0[i] + h0 * f0[i]
    rhs(t0 + h0, y1, p, f1)
    for i in range(y0.shape[0]):
        y1[i] = f1[i] - f0[i]
    d2 = error_norm(y0, y0, y1, rtol, atol) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = power(0.01 / max(d1, d2), 1.0 / (INITIAL_STEP_ORDER + 1))
    return min(100.0 * h0, h1, span, h_max)


def bind_initial_step(rhs, tag: str, order: int):
    """``initial_step`` compiled for one right-hand side and a method whose error estimate has
    ``order``: what a method's ``bind`` gives the protocol as its ``initial_step``.  The order is in
    the cache's tag, so two methods' first steps of one model never share cached code."""
    bound = {"rhs": rhs, "INITIAL_STEP_ORDER": int(order)}
    return protocol.bind_templates((initial_step,), bound, f"{tag}_q{int(order)}")["initial_step"]
