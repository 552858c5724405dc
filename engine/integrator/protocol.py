"""The step protocol: what the case loop (``engine.core``) calls of an integrator.

Each integrator is a module of this package named in ``settings._BUILT_IN``, the one line that
registers it, or a module of another distribution registered under the entry-point group
``rubmap.integrators`` (``settings.INTEGRATOR_MODULES``).  Its ``bind(model)`` compiles it for one
model (``engine.core.Model``: the right-hand side ``model.rhs``, the Jacobian ``model.jacobian``, the
state's length and its split into coordinates and rates) and returns ``method_kernels(...)``: these
kernels, with these signatures, so the loop has one path for every method.

``workspace(s)``
    The method's arrays for one case, from the run settings ``s``: a tuple that only the method reads.
``initial_step(t0, y0, f0, p, rtol, atol, h_max, span, y1, f1)`` -> ``h``
    The method's automatic first step from (t0, y0), f0 = f(t0, y0) (``y1``, ``f1``: scratch);
    ``control.bind_initial_step`` gives Hairer's for the method's order.
``dense(w, t, y, f, t_new, y_new, f_new, t_out, out)``
    ``out`` = the state at ``t_out`` in the accepted step from (t, y, f) to (t_new, y_new, f_new):
    the method's own dense output where it has one (BDF's interpolating polynomial), else the
    cubic Hermite curve of the step's ends (``interpolate.hermite``), the default.  A recorded
    trajectory's samples are read from it.
``start(w, t, y, f, h)``
    Begin (or begin again, where the right-hand side changed) from ``y`` with derivative ``f``, the
    next step ``h``: a multistep method's history.  Default: nothing to begin.
``attempt(w, t, y, f, h, p, y_new, f_new, rtol, atol, rejected)`` -> ``(norm, factor, nonfinite, n_rhs, n_jacobians, known)``
    Try a step of ``h`` from (t, y), ``f`` = f(t, y) (``rejected``: an attempt at this step failed
    before): ``y_new`` and its error norm.  The step is accepted if ``norm`` < 1, and the method has
    then taken it (its history moved on), ``factor`` the next step's; otherwise it is rejected and
    ``factor`` is the retry's, ``nonfinite`` whether the attempt was not finite (the loop's status,
    should the step fall below its floor).  Then the right-hand side calls and Jacobians it took,
    and whether ``f_new`` already holds f(t + h, y_new) (else the loop evaluates it).
    ``control.step_answer`` is a one-step method's answer.  Each built-in method compiles its
    ``attempt`` to be inlined into the loop (``bind_templates``' ``inline``): called, its six
    answers came back through memory, and a BDF step took 5 % longer, an RKF45 step 4 %.

And two constants, given to ``method_kernels``: whether the method is implicit (the ``implicit_*``
columns), and whether it lands on touch-downs and lift-offs instead of stepping across them
(``engine.core.LANDED_FRACTION``).  An explicit method may also give ``stiffness(w, h, y_new,
f_new)``, h |lambda| of the step just accepted: what a stiffness switch (``auto``) reads.

A policy over other methods (``auto``, and only it) gives its own ``implicit(w)`` and ``lands(w)``
(asked at the start and after each step on which it switched) and
``after_step(w, t_new, h_step, h, y_new, f_new, p, in_contact, attempts)`` -> ``(n_rhs, switched)``,
its look at each accepted step; a method's are the constants' and no policy.

A method's kernels are templates over the placeholders below (``rhs``, ``jac``) and its own
constants (its state's length ``N_STATE``...), compiled for one model by ``bind_templates``, the one
bind loop every method uses.  Passing ``rhs`` as an argument would read more simply, but Numba
cannot cache a function that takes a dispatcher argument, and a cold compile costs seconds per
process.
"""
from __future__ import annotations

from types import SimpleNamespace

from .._jit import HOT_OPTIONS, hot, specialise, unbound
from .interpolate import hermite

#: The model's right-hand side ``rhs(t, y, p, dydt)`` and Jacobian ``jac(t, y, p, jm, jwork)``, as a
#: method's templates call them; ``bind_templates`` binds them to one model's.
rhs = unbound("rhs")
jac = unbound("jac")

#: The kernels a method's ``bind`` must give; ``method_kernels`` supplies the rest.
REQUIRED_KERNELS = ("workspace", "initial_step", "attempt")


def bind_templates(templates, bound: dict, tag: str, hot_templates=(), inline=()) -> dict:
    """Compile each of ``templates`` for one model (``engine._jit.specialise``, in order, each seeing
    the copies made before it): its globals named in ``bound`` (``rhs``, ``jac``, ``N_STATE``...)
    rebound.  Those in ``hot_templates`` or ``inline`` are compiled without reference counting
    (they allocate nothing), those in ``inline`` also inlined at Numba's level into their callers.
    ``tag`` keeps the cached code of different bindings apart.  Returns name -> compiled copy."""
    bound = dict(bound)
    for template in templates:
        options = dict(HOT_OPTIONS) if template in hot_templates or template in inline else {}
        if template in inline:
            options["inline"] = "always"
        bound[template.__name__] = specialise(template, tag, bound, **options)
    return {template.__name__: bound[template.__name__] for template in templates}


def method_kernels(kernels: dict, *, implicit: bool, lands: bool) -> SimpleNamespace:
    """A method's step protocol, for its ``bind``: its compiled ``kernels`` (name -> kernel: at least
    ``workspace``, ``initial_step`` and ``attempt``, and any others it gives), the protocol's defaults
    where it gives none (no history to ``start``; the Hermite curve as its ``dense`` output;
    ``implicit`` and ``lands`` the constants; no policy)."""
    missing = [name for name in REQUIRED_KERNELS if name not in kernels]
    if missing:
        raise TypeError(f"an integrator's bind gives no {', '.join(missing)} (engine.integrator.protocol)")
    defaults = {"start": no_start, "dense": hermite_dense, "implicit": always if implicit else never,
                "lands": always if lands else never, "after_step": no_policy}
    return SimpleNamespace(**{**defaults, **kernels})


@hot
def no_start(w, t, y, f, h):
    pass


@hot
def hermite_dense(w, t, y, f, t_new, y_new, f_new, t_out, out):
    hermite(t, y, f, t_new, y_new, f_new, t_out, out)


@hot
def never(w):
    return False


@hot
def always(w):
    return True


@hot
def no_policy(w, t_new, h_step, h, y_new, f_new, p, in_contact, attempts):
    return 0, False
