"""The step protocol: what the case loop (``engine.core``) calls of an integrator.

Each integrator is a module of this package named in ``settings._BUILT_IN``, the one line that
registers it, or a module of another distribution registered under the entry-point group
``rubmap.integrators`` (``settings.INTEGRATOR_MODULES``).  Its ``bind(model)`` compiles it for one model (``engine.core.Model``: the right-hand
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

A method's kernels are templates over the placeholders below (``rhs``, ``jac``) and its own
constants (its state's length ``N_STATE``...), compiled for one model by ``bind_templates``, the one
bind loop every method uses.  Passing ``rhs`` as an argument would read more simply, but Numba
cannot cache a function that takes a dispatcher argument, and a cold compile costs seconds per
process.

The kernels at the end are the protocol's defaults for a method with no history and no policy.
"""
from __future__ import annotations

from .._jit import HOT_OPTIONS, hot, specialise, unbound

#: The model's right-hand side ``rhs(t, y, p, dydt)`` and Jacobian ``jac(t, y, p, jm, jwork)``, as a
#: method's templates call them; ``bind_templates`` binds them to one model's.
rhs = unbound("rhs")
jac = unbound("jac")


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
