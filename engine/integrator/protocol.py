"""The step protocol: what the case loop (``engine.core``) calls of an integrator.

Each integrator is a module of this package named as in ``settings.INTEGRATORS``, the one line that
registers it.  Its ``bind(model)`` compiles it for one model (``engine.core.Model``: the right-hand
side, the Jacobian, the state's length and its split into coordinates and rates) and returns these
kernels, with these signatures, so the loop has one path for every method:

``workspace(s)``
    The method's arrays for one case, from the run settings ``s``: a tuple that only the method reads.
``start(w, t, y, f, h)``
    Begin (or begin again, where the right-hand side changed) from ``y`` with derivative ``f``, the
    next step ``h``: a multistep method's history.
``attempt(w, t, y, f, h, p, y_new, f_new, rtol, atol)`` -> ``(norm, n_rhs, n_jacobians, known)``
    Try a step of ``h`` from (t, y), ``f`` = f(t, y): ``y_new`` and its error norm (< 1 accepts;
    NaN or inf where the attempt was not finite), the right-hand side calls and Jacobians it took,
    and whether ``f_new`` already holds f(t + h, y_new) (else the loop evaluates it).
``reject(w, norm)`` -> ``(factor, nonfinite)``
    The factor for the retry after a norm that is not < 1, and whether the attempt was not finite
    (the loop's status, should the step then fall below its floor).
``accept(w, y, y_new, norm, rejected, rtol, atol)`` -> ``factor``
    Take the accepted step (``rejected``: an attempt at it failed first); the next step's factor.
``implicit(w)``, ``lands(w)``
    Whether the method now stepping is implicit (the ``implicit_*`` columns), and whether it lands
    on touch-downs and lift-offs instead of stepping across them (``engine.core.LANDED_FRACTION``);
    asked at the start and after each step on which ``after_step`` switched, not every step.
``after_step(w, t_new, h_step, h, y_new, f_new, p, in_contact, attempts)`` -> ``(n_rhs, switched)``
    A policy's look at the accepted step (``auto`` switches method here), after ``accept``.

The kernels below are the protocol's defaults for a method with no history and no policy.
"""
from __future__ import annotations

from .._jit import hot


@hot
def no_start(w, t, y, f, h):
    pass


@hot
def never(w):
    return False


@hot
def always(w):
    return True


@hot
def no_policy(w, t_new, h_step, h, y_new, f_new, p, in_contact, attempts):
    return 0, False
