"""``auto``: DOP853, switching to BDF where the motion turns stiff or the contact lasts, and back.

A policy over two registered methods, with the step protocol's signatures
(``engine.integrator.protocol``): each kernel hands the step to the method now in charge, and
``after_step``, a policy's own kernel, decides whether to switch.  The methods know nothing of it:
it reads the explicit one's ``stiffness``, and starts the one it switches to.  It runs DOP853 and
tries BDF after ``STIFF_STEPS`` stiff-looking DOP853 steps without ``CALM_STEPS`` calm ones in
between, or after ``CONTACT_STEPS``
DOP853 steps in a row in contact (sustained contact is where BDF pays even before DOP853 is held
by stability: at v_eps 1e-3 and rtol 1e-7 DOP853's step sits at h |lambda| of about 5 and BDF's
steps are 7x longer).  A step looks stiff when h |lambda| of the fastest mode it excites
(``dop853.stiffness_product``) passes ``STIFF_HLAMBDA``, the mark of Hairer's ``dop853.f`` (95 % of
DOP853's real stability boundary, 6.39); the counts 15 and 6 are Hairer's too.

A BDF step attempt costs about ``COST_RATIO`` DOP853 attempts (two or three RHS calls, a Jacobian
every few steps and the history's upkeep against twelve RHS calls; 0.6-0.8 against 0.6 us per
attempt measured in rolling contact; 0.42-0.46 us once its rescaling ran on whole vectors, and 0.8
then made the flagship map no faster).  Every ``PROBE_STEPS`` BDF steps the policy compares the
simulated time BDF advanced per attempt over them with DOP853's before the switch, and goes back to
DOP853 unless BDF advanced this much more; it then waits twice as many steps before it tries again
(reset by a probe that pays).  The first comparison comes after ``2 PROBE_STEPS`` steps: BDF starts
at order 1 and needs about as many to reach its order and step.

The templates are over ``rhs`` and the two methods' kernels, bound by ``bind``.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .._jit import unbound
from . import protocol
from .protocol import rhs

NAME = "auto"
EXPLICIT, IMPLICIT = "dop853", "bdf"

STIFF_STEPS = 15
CALM_STEPS = 6
STIFF_HLAMBDA = 6.1
CONTACT_STEPS = 100
COST_RATIO = 1.2
PROBE_STEPS = 40
MAX_WAIT_FACTOR = 64

#: The policy's state (floats: every count stays far below 2^53).
(A_IMPLICIT, A_STIFF_COUNT, A_CALM_COUNT, A_WAIT_FACTOR, A_CONTACT_COUNT, A_EXPLICIT_RATE, A_ATTEMPTS_BEFORE,
 A_IMPLICIT_STEPS, A_PROBE_T, A_PROBE_ATTEMPTS) = range(10)
N_AUTO_STATE = 10
W_EXPLICIT, W_IMPLICIT, W_POLICY = range(3)

# The templates below call ``rhs`` and these globals; ``bind`` compiles a copy of each with them rebound.
explicit_workspace = unbound("explicit_workspace")
explicit_attempt = unbound("explicit_attempt")
explicit_stiffness = unbound("explicit_stiffness")
implicit_workspace = unbound("implicit_workspace")
implicit_start = unbound("implicit_start")
implicit_attempt = unbound("implicit_attempt")
explicit_dense = unbound("explicit_dense")
implicit_dense = unbound("implicit_dense")


def workspace(s):
    policy = np.zeros(N_AUTO_STATE)
    policy[A_WAIT_FACTOR] = 1.0  # how many times longer than STIFF_STEPS and CONTACT_STEPS it waits
    return explicit_workspace(s), implicit_workspace(s), policy


def start(w, t, y, f, h):
    if w[W_POLICY][A_IMPLICIT] != 0.0:
        implicit_start(w[W_IMPLICIT], t, y, f, h)


def attempt(w, t, y, f, h, p, y_new, f_new, rtol, atol, rejected):
    if w[W_POLICY][A_IMPLICIT] != 0.0:
        return implicit_attempt(w[W_IMPLICIT], t, y, f, h, p, y_new, f_new, rtol, atol, rejected)
    return explicit_attempt(w[W_EXPLICIT], t, y, f, h, p, y_new, f_new, rtol, atol, rejected)


def dense(w, t, y, f, t_new, y_new, f_new, t_out, out):
    if w[W_POLICY][A_IMPLICIT] != 0.0:
        implicit_dense(w[W_IMPLICIT], t, y, f, t_new, y_new, f_new, t_out, out)
    else:
        explicit_dense(w[W_EXPLICIT], t, y, f, t_new, y_new, f_new, t_out, out)


def implicit(w):
    return w[W_POLICY][A_IMPLICIT] != 0.0


def lands(w):
    return w[W_POLICY][A_IMPLICIT] == 0.0


def after_step(w, t_new, h_step, h, y_new, f_new, p, in_contact, attempts):
    """Whether to switch after the accepted step of ``h_step`` to ``t_new`` (the next step ``h``;
    ``attempts`` counts every attempt so far); on a switch the new method starts at ``y_new``."""
    a = w[W_POLICY]
    switch = False
    if a[A_IMPLICIT] != 0.0:
        a[A_IMPLICIT_STEPS] += 1.0
        steps = a[A_IMPLICIT_STEPS]
        if steps >= 2 * PROBE_STEPS and steps % PROBE_STEPS == 0.0:
            if (t_new - a[A_PROBE_T]) < COST_RATIO * a[A_EXPLICIT_RATE] * (attempts - a[A_PROBE_ATTEMPTS]):
                switch = True  # BDF does not pay here
                a[A_WAIT_FACTOR] = min(2.0 * a[A_WAIT_FACTOR], MAX_WAIT_FACTOR)
            else:
                a[A_WAIT_FACTOR] = 1.0
        if steps >= PROBE_STEPS and steps % PROBE_STEPS == 0.0:
            a[A_PROBE_T] = t_new
            a[A_PROBE_ATTEMPTS] = attempts
    else:
        rate = h_step / (attempts - a[A_ATTEMPTS_BEFORE])
        explicit_rate = a[A_EXPLICIT_RATE]
        a[A_EXPLICIT_RATE] = rate if explicit_rate == 0.0 else explicit_rate + 0.05 * (rate - explicit_rate)
        if explicit_stiffness(w[W_EXPLICIT], h_step, y_new, f_new) > STIFF_HLAMBDA:
            a[A_CALM_COUNT] = 0.0
            a[A_STIFF_COUNT] += 1.0
            switch = a[A_STIFF_COUNT] >= STIFF_STEPS * a[A_WAIT_FACTOR]
        else:
            a[A_CALM_COUNT] += 1.0
            if a[A_CALM_COUNT] >= CALM_STEPS:
                a[A_STIFF_COUNT] = 0.0
        if in_contact:
            a[A_CONTACT_COUNT] += 1.0
            switch = switch or a[A_CONTACT_COUNT] >= CONTACT_STEPS * a[A_WAIT_FACTOR]
        else:
            a[A_CONTACT_COUNT] = 0.0
    a[A_ATTEMPTS_BEFORE] = attempts
    if not switch:
        return 0, False
    a[A_IMPLICIT] = 1.0 - a[A_IMPLICIT]
    a[A_STIFF_COUNT] = 0.0
    a[A_CALM_COUNT] = 0.0
    a[A_CONTACT_COUNT] = 0.0
    a[A_IMPLICIT_STEPS] = 0.0
    if a[A_IMPLICIT] != 0.0:
        implicit_start(w[W_IMPLICIT], t_new, y_new, f_new, h)
        return 0, True
    rhs(t_new, y_new, p, f_new)  # DOP853's first stage is the exact derivative
    return 1, True


_TEMPLATES = (workspace, start, attempt, dense, implicit, lands, after_step)


def bind(model) -> SimpleNamespace:
    """The step protocol's kernels for one model, over the model's DOP853 and BDF bindings; its
    first step is the explicit method's, the one it starts with."""
    explicit, stiff = model.method(EXPLICIT), model.method(IMPLICIT)
    bound = {"rhs": model.rhs}
    for role, method in (("explicit", explicit), ("implicit", stiff)):
        for name in ("workspace", "start", "attempt", "dense"):
            bound[f"{role}_{name}"] = getattr(method, name)
    bound["explicit_stiffness"] = explicit.stiffness
    # The workspace allocates: with reference counting; the rest, like engine._jit.hot, without,
    # and inlined at Numba's level into the loop (``engine.core._integrate``, itself without
    # reference counting): called, each passed both methods' workspaces, some twenty arrays, as
    # arguments, and the rolling case of the bench took 20 % longer than with the loop's own
    # branches; inlined, 4 %.
    policy = tuple(template for template in _TEMPLATES if template is not workspace)
    kernels = protocol.bind_templates(_TEMPLATES, bound, model.tag, inline=policy)
    return SimpleNamespace(**kernels, initial_step=explicit.initial_step)
