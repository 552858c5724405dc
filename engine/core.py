"""The case loop: the model's RHS, the integrator's step and the online metrics, in one jitted kernel.

``run_case`` integrates one parameter vector and fills a metrics vector; ``run_block`` does the
same for a ``(n_cases, N_PARAMS)`` block, which is what a sweep task calls.  Neither raises for a
case: each returns an integer status per case.  The loop is a template (``case_loop``, over
``Model`` and an integrator's step protocol, ``engine.integrator.protocol``), compiled for each
combination of stator (``engine.model.stator``: a fixed ring, which a free rotor uses too; a
flexible ring), contact law and integrator the first
time a case needs it: a run compiles only what it uses, and each combination's loop holds one law,
one right-hand side and one method, with no branch over the others.  ``run_case`` and ``run_block``
pick a case's loop (a block whose rows use different models runs each model's rows in its own).
"""
from __future__ import annotations

import functools
import importlib
import math
import threading
from types import SimpleNamespace

import numpy as np

from ._jit import entry, hot, jit, monotonic_s, rebind, specialise, unbound
from .integrator.interpolate import crossing_time, hermite
from .integrator.control import min_step
from .integrator.settings import (
    INTEGRATOR_MODULES,
    INTEGRATORS,
    S_ATOL_POS,
    S_ATOL_VEL,
    S_H0_S,
    S_H_MAX_S,
    S_HOLD_S,
    S_IMPACT_STEP_FRACTION,
    S_INTEGRATOR,
    S_MAX_STEPS,
    S_RTOL,
    S_T_END_S,
)
from .integrator.status import DIVERGED, MAX_STEPS, NONFINITE, OK, STEP_TOO_SMALL
from .metrics.online import (
    M_IMPLICIT_STEPS,
    M_IMPLICIT_TIME_S,
    M_N_JACOBIANS,
    M_N_SWITCHES,
    N_ACC,
    N_METRICS,
    metrics_finalize,
    metrics_init,
    metrics_update,
    stop_speed,
)
from .model.contact.forces import (
    TYPICAL_APPROACH_SPEED_M_S,
    contact,
    contact_mass,
    contact_time,
    law_kernels,
    lift_off,
    normal_force,
    normal_force_partials,
    prepare,
    touch_down,
)
from .model.contact.registry import LAWS
from .model.params import N_FIELDS, MEMORY_START, N_MEMORY, N_PARAMS, RINGS, STATOR_BASES
from .model.rotor import (
    CONTACT_PAPER,
    DRIVE_CONSTANT_SPEED,
    DRIVE_MOTOR,
    P_CONTACT_LAW,
    P_CONTACT_MODEL,
    P_DIVERGE_RADIUS_M,
    P_DRIVE,
    P_GAP_M,
    P_PHI0_RAD,
    P_PHIDOT0_RAD_S,
    P_RING,
    P_SPEED_HZ,
    P_THETA0_RAD,
    P_VX0_M_S,
    P_VY0_M_S,
    P_X0_M,
    P_Y0_M,
)
from .model.rhs import (
    JACOBIAN_WORK_SHAPE,
    ROTOR_KERNELS,
    drive_torque_from_contact,
    jacobian,
    rhs,
)
from .model.state import (
    I_OMEGA,
    I_PHI,
    I_PHIDOT,
    I_THETA,
    I_VX,
    I_VY,
    I_X,
    I_Y,
    N_STATE,
    POSITIONS,
    VELOCITIES,
)
from .model.stator.registry import RING_FIXED, stator_of

#: DOP853 lands on a touch-down and on a lift-off instead of stepping across them.  The contact force
#: jumps at a touch-down (by the damping force c v at the approach speed v) and, under the consistent
#: model, has a kink where it falls to zero and is clipped there (the ring cannot pull).  While the
#: disk approaches the ring, a step ends no later than the touch-down predicted from the radius, its
#: rate and its acceleration; once that is less than ``LANDED_FRACTION`` of the contact time away,
#: the next step starts from the derivative on the ring's side.  In contact, a step ends no later than
#: where the force's tangent reaches zero.  Stepping across them (the impacting case of the bench, 8
#: impacts in 1 s at rtol 1e-6) rejected 142 of 365 attempts, 107 of them on steps across a touch-down
#: or a lift-off (8 in a row on a step that started at the touch-down from the derivative outside,
#: whose error falls only linearly with the step), and left an error of 7.2e-8 m at 1 s; landing, 52
#: of 292 and 1.1e-9 m.  ``rkf45`` keeps stepping across them: it is the paper's method, as it was.
#: The contact time is the one at ``TYPICAL_APPROACH_SPEED_M_S`` for a law whose contact time depends
#: on the speed.
LANDED_FRACTION = 1e-9


@jit
def initial_state(p, y):
    """The state at t = 0 from the initial-state parameters (all zero: the paper's rest).

    At ``constant_speed`` theta' starts (and stays) at 2 pi speed_hz, and so does it under the
    ``controlled`` drive (which holds it there while the motor's torque allows); a run-up starts
    with the motor at rest.
    """
    y[:] = 0.0
    y[I_X] = p[P_X0_M]
    y[I_Y] = p[P_Y0_M]
    y[I_THETA] = p[P_THETA0_RAD]
    y[I_PHI] = p[P_PHI0_RAD]
    y[I_VX] = p[P_VX0_M_S]
    y[I_VY] = p[P_VY0_M_S]
    y[I_PHIDOT] = p[P_PHIDOT0_RAD_S]
    if p[P_DRIVE] != DRIVE_MOTOR:
        y[I_OMEGA] = 2.0 * math.pi * p[P_SPEED_HZ]


@hot
def _record(rec_y, k, y, p):
    """Sample ``k``: its state is in place (a Hermite value, or ``y`` itself at t = 0); add the
    law's memory if ``rec_y`` has room for it (``record_width``)."""
    n = y.shape[0]
    if k == 0:
        for i in range(n):
            rec_y[0, i] = y[i]
    if rec_y.shape[1] == n + N_MEMORY:
        for i in range(N_MEMORY):
            rec_y[k, n + i] = p[N_FIELDS + i]


@hot
def _radial_acceleration(y, f, r, rate):
    """R'' of the disk's radius ``r`` (rate ``rate``) at state ``y`` with derivative ``f``."""
    return (y[I_VX] * y[I_VX] + y[I_VY] * y[I_VY] + y[I_X] * f[I_VX] + y[I_Y] * f[I_VY]) / r - rate * rate / r


@hot
def _touch_down_in(y, f, r, rate, gap):
    """The time until the radius, now ``r`` < ``gap`` and growing at ``rate``, reaches ``gap`` on its
    Taylor parabola (the radial acceleration from the state ``y`` and its derivative ``f``); inf if
    the parabola does not reach it."""
    radial_acceleration = _radial_acceleration(y, f, r, rate)
    distance = gap - r
    disc = rate * rate + 2.0 * radial_acceleration * distance
    if disc < 0.0:
        return math.inf
    denominator = rate + math.sqrt(disc)
    return 2.0 * distance / denominator if denominator > 0.0 else math.inf


@hot
def _force_zero_in(y, f, r, rate, gap, p):
    """The time until the normal force of a contact (``r`` > ``gap``), now > 0, falls to zero on its
    tangent (the force's rate from the penetration's rate and acceleration); inf if it is not falling.
    Under the consistent model the force is clipped at zero there (the ring cannot pull): the
    contact's end, a kink in the derivative."""
    pen = r - gap
    force = normal_force(pen, rate, p)
    if not force > 0.0:
        return math.inf
    d_pen, d_rate = normal_force_partials(pen, rate, p)
    force_rate = d_pen * rate + d_rate * _radial_acceleration(y, f, r, rate)
    return force / -force_rate if force_rate < 0.0 else math.inf


@hot
def _event_reached(t_event, t, landed_time):
    """Whether an event ``t_event`` after t is nearer than a landing needs to come
    (``landed_time``) or than a step can reach (100 times the 10-ulp floor)."""
    return t_event < landed_time or t_event < 100.0 * min_step(t)


@hot
def _derivative_in_contact(t, y, r, gap, p, f, y_scratch):
    """``f`` = the derivative at ``y`` (radius ``r`` just short of ``gap``) on the ring's side of the
    touch-down: at ``y`` moved out radially to a few ulp past the gap, well below any tolerance."""
    for i in range(y.shape[0]):
        y_scratch[i] = y[i]
    scale = gap / r * (1.0 + 8.0 * np.finfo(np.float64).eps)
    y_scratch[I_X] = y[I_X] * scale
    y_scratch[I_Y] = y[I_Y] * scale
    rhs(t, y_scratch, p, f)


@hot
def _tell_the_law(y0, y1, gap, p):
    """After an accepted step from ``y0`` to ``y1``: a touch-down inside it gives the contact law the
    approach speed at the crossing (the penetration rate, linear across the step), a lift-off tells
    it the contact ended."""
    r0_sq = y0[I_X] * y0[I_X] + y0[I_Y] * y0[I_Y]
    r1_sq = y1[I_X] * y1[I_X] + y1[I_Y] * y1[I_Y]
    gap_sq = gap * gap
    if r0_sq <= gap_sq < r1_sq:  # the radii only where a contact begins: this runs every step
        r0 = math.sqrt(r0_sq)
        r1 = math.sqrt(r1_sq)
        rate0 = (y0[I_X] * y0[I_VX] + y0[I_Y] * y0[I_VY]) / r0 if r0 > 0.0 else 0.0
        rate1 = (y1[I_X] * y1[I_VX] + y1[I_Y] * y1[I_VY]) / r1
        u = (gap - r0) / (r1 - r0)
        touch_down(rate0 + u * (rate1 - rate0), p)
    elif r1_sq <= gap_sq < r0_sq:
        lift_off(p)


@hot
def _tolerances(s, n, atol):
    """The absolute tolerance of each state: theta grows without bound and is held through theta'
    and phi instead (see rkf45), so it is left out of the norm."""
    atol[:] = s[S_ATOL_VEL]
    atol[I_X] = s[S_ATOL_POS]
    atol[I_Y] = s[S_ATOL_POS]
    atol[I_THETA] = math.inf
    atol[I_PHI] = s[S_ATOL_POS]
    for i in range(N_STATE, N_STATE + (n - N_STATE) // 2):  # a stator's coordinates, before their rates
        atol[i] = s[S_ATOL_POS]


@hot
def _guard_contact(t, y, f, h, p, landing, landed, overshoot_fraction, landed_time, y_scratch):
    """(the step ``h`` from (t, y) cut short of the contact's next event, whether ``f`` starts from the
    ring's side, the RHS calls that took).  On a touch-down that ``f`` does not yet start from
    (``LANDED_FRACTION``) the law is told the approach speed and ``f`` becomes the derivative on the
    ring's side (one RHS call).

    Every step short of the ring that approaches it ends no later than ``overshoot_fraction`` of
    the contact time past the predicted touch-down, so no impact is stepped over; where the method
    ``landing``, a step ends on the touch-down, and in contact on the force's zero.  ``landed``:
    ``f`` already starts from the ring's side.  The radius and its rate only where a guard can act:
    approaching the ring from inside, or where the method lands (the square root and the division
    waited on each other every step of a BDF run in rolling contact, 2 % of it).  The bound on r^2
    is a few ulp wide of gap^2, so no step whose r < gap is left out.
    """
    gap = p[P_GAP_M]
    r_sq = y[I_X] * y[I_X] + y[I_Y] * y[I_Y]
    r_times_rate = y[I_X] * y[I_VX] + y[I_Y] * y[I_VY]
    if not (r_sq > 0.0 and (landing or (r_sq < gap * gap * (1.0 + 8.0 * np.finfo(np.float64).eps)
                                         and r_times_rate > 0.0))):
        return h, landed, 0
    r = math.sqrt(r_sq)
    pen_rate = r_times_rate / r
    if r < gap and pen_rate > 0.0:
        h = min(h, (gap - r) / pen_rate + overshoot_fraction * contact_time(contact_mass(p), pen_rate, p))
    if not landing:
        return h, landed, 0
    if r < gap:
        t_touch = _touch_down_in(y, f, r, pen_rate, gap)
        if _event_reached(t_touch, t, landed_time):
            if not landed:  # on the touch-down: the step starts in contact,
                touch_down(pen_rate, p)  # with the law told its approach speed now
                _derivative_in_contact(t, y, r, gap, p, f, y_scratch)
                return h, True, 1
        elif t_touch < h:
            h = t_touch
    elif r > gap and p[P_CONTACT_MODEL] != CONTACT_PAPER:
        # Under the printed model the force is not clipped and jumps at the lift-off: no kink to land on.
        t_zero = _force_zero_in(y, f, r, pen_rate, gap, p)
        if t_zero < h and not _event_reached(t_zero, t, landed_time):
            h = t_zero
    return h, landed, 0


@hot
def _end_on_target(t, y, f, t_new, y_new, f_new, p, target, y_scratch):
    """A run-up ends where its spin speed reaches ``target`` inside the step to ``t_new``, not at the
    end of the step that passes it (the window's end, and so its columns, would depend on the step
    size): ``y_new`` becomes the state there from the step's Hermite curve, its speed the target's,
    and ``f_new`` its derivative.  Returns the crossing's time."""
    t_cross = crossing_time(t, y[I_OMEGA], f[I_OMEGA], t_new, y_new[I_OMEGA], f_new[I_OMEGA], target)
    hermite(t, y, f, t_new, y_new, f_new, t_cross, y_scratch)
    y_scratch[I_OMEGA] = target
    for i in range(y.shape[0]):
        y_new[i] = y_scratch[i]
    rhs(t_cross, y_new, p, f_new)
    return t_cross


@hot
def _first_step(y, f, p, s, atol, y_scratch, f_scratch):
    """f = f(0, y), and the first step (``h0_s``, else the method's automatic choice); the RHS calls."""
    rhs(0.0, y, p, f)
    h_max, t_end = s[S_H_MAX_S], s[S_T_END_S]
    if s[S_H0_S] > 0.0:
        return min(s[S_H0_S], h_max, t_end), 1
    return method_initial_step(0.0, y, f, p, s[S_RTOL], atol, h_max, t_end, y_scratch, f_scratch), 2


@hot
def _record_samples(rec_dt, rec_t, rec_y, n_rec, w, t, y, f, t_new, y_new, f_new, p):
    """Record the samples at multiples of ``rec_dt`` up to ``t_new`` on the method's dense output
    of the step (the first, at t = 0, from ``y`` itself); the count recorded so far."""
    if not rec_dt > 0.0:
        return n_rec
    if n_rec == 0 and rec_t.shape[0] > 0:
        rec_t[0] = 0.0
        _record(rec_y, n_rec, y, p)  # n_rec, not a literal 0: one compiled _record for both calls
        n_rec = 1
    while n_rec < rec_t.shape[0] and n_rec * rec_dt <= t_new:
        rec_t[n_rec] = n_rec * rec_dt
        method_dense(w, t, y, f, t_new, y_new, f_new, rec_t[n_rec], rec_y[n_rec])
        _record(rec_y, n_rec, y_new, p)
        n_rec += 1
    return n_rec


@hot
def _step_status(h, t, last_nonfinite):
    """Why no step of ``h`` can be taken at ``t`` (a status), or OK."""
    if not h > 0.0:  # NaN from a NaN state or parameter: no step can be taken, and none can shrink it
        return NONFINITE
    # 10 ulp of t is below 3e-15 |t|: only a step under 1e-12 |t| needs the exact floor.
    if h < 1e-12 * abs(t) + 1e-300 and h < min_step(t):
        return NONFINITE if last_nonfinite else STEP_TOO_SMALL
    return OK


@hot
def _hold_at_target(w, t, y, f, h, p, hold):
    """The speed controller takes over from the motor's curve at ``t``: the spin stays at the target
    for ``hold`` seconds, the run's new end.  The right-hand side changes here, so ``f`` is
    evaluated afresh (one RHS call) and the method starts again."""
    p[P_DRIVE] = DRIVE_CONSTANT_SPEED
    rhs(t, y, p, f)
    method_start(w, t, y, f, h)
    return t + hold


# The template's globals that ``case_loop`` binds: the model's state length and whether its contact
# lets a method land on its events, and, wherever the loop's kernels reach them, the integrator's
# step protocol for the model.
MODEL_N_STATE = 0
MODEL_LANDS = False
method_workspace = unbound("method_workspace")
method_initial_step = unbound("method_initial_step")
method_start = unbound("method_start")
method_dense = unbound("method_dense")
method_attempt = unbound("method_attempt")
method_implicit = unbound("method_implicit")
method_lands = unbound("method_lands")
method_after_step = unbound("method_after_step")
run_case_of_model = unbound("run_case_of_model")
PROTOCOL = {"workspace": method_workspace, "initial_step": method_initial_step, "start": method_start,
            "attempt": method_attempt, "dense": method_dense, "implicit": method_implicit, "lands": method_lands,
            "after_step": method_after_step}


def run_case_template(p_case, s, out, rec_dt, rec_t, rec_y):
    """Integrate one case from t = 0 to t_end and fill its metrics: the loop ``case_loop`` compiles
    for a model and an integrator.  The arguments and the result are ``run_case``'s.  The arrays are
    made here, and the loop runs in ``_integrate``, compiled without reference counting: there the
    integrator's kernels can be inlined without each array they take from the workspace counted."""
    n = MODEL_N_STATE
    p = np.empty(N_PARAMS)
    for i in range(N_FIELDS):  # element by element: a slice copy compiles numpy's shape-error messages too
        p[i] = p_case[i]
    for i in range(N_FIELDS, N_PARAMS):  # every law's memory, as a case starts (a recording shows it all)
        p[i] = MEMORY_START
    prepare(p)  # the contact law's memory: no contact yet
    y, y_new, f, f_new = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    y_scratch, f_scratch, y_mid = np.empty(n), np.empty(n), np.empty(n)  # y_mid: the metrics' midpoint
    w = method_workspace(s)
    acc = np.empty(N_ACC)
    atol = np.empty(n)
    _tolerances(s, n, atol)
    status, n_rec = _integrate(p, s, out, rec_dt, rec_t, rec_y, w, acc, atol, y, y_new, f, f_new, y_scratch, f_scratch,
                               y_mid, MODEL_LANDS)
    return status, n_rec


@hot
def _integrate(p, s, out, rec_dt, rec_t, rec_y, w, acc, atol, y, y_new, f, f_new, y_scratch, f_scratch, y_mid,
               model_lands):
    """The case loop proper, on the arrays ``run_case_template`` made; ``p`` is the case's copy."""
    n = y.shape[0]
    drive = p[P_DRIVE]
    rtol, h_max, t_end, max_steps = s[S_RTOL], s[S_H_MAX_S], s[S_T_END_S], s[S_MAX_STEPS]
    ring = p[P_RING] != 0.0
    r_diverge = p[P_DIVERGE_RADIUS_M]
    overshoot_fraction = s[S_IMPACT_STEP_FRACTION]
    landed_time = LANDED_FRACTION * contact_time(contact_mass(p), TYPICAL_APPROACH_SPEED_M_S, p)
    target = stop_speed(p, s)  # a run-up's target spin speed (rad/s), or 0
    hold = s[S_HOLD_S]  # how long a run-up is held at its target once there (0: it ends there)
    h, n_rhs, n_rec = _start(p, s, out, rec_dt, rec_t, rec_y, w, acc, atol, y, f, y_scratch, f_scratch)
    t = 0.0
    # The loop's counters and flags start as typed values, not literals: Numba types a loop in
    # rounds, and a callee it first sees with a literal 0 or False it compiles once for the literal
    # and again for the loop's int or bool, which cost a cold start a tenth of its time.  They are
    # local scalars, not an array the loop's parts share: in memory, beside the arrays the step
    # writes, they cost the explicit methods 3 % a step.
    n_acc = n_rej = n_jac = n_implicit = n_switches = np.int64(0)
    implicit_time = 0.0
    status = np.int64(OK)
    rejected = last_nonfinite = bool(False)
    landed = bool(False)  # f is already the derivative on the ring's side of a touch-down
    implicit, lands = method_implicit(w), model_lands and method_lands(w)
    while t < t_end:
        if n_acc + n_rej >= max_steps:
            status = MAX_STEPS
            break
        h = min(h, h_max, t_end - t)
        if ring:
            h, landed, n_guard = _guard_contact(t, y, f, h, p, lands, landed, overshoot_fraction, landed_time, y_scratch)
            n_rhs += n_guard
        status = _step_status(h, t, last_nonfinite)
        if status != OK:
            break
        norm, factor, nonfinite, n_stage_rhs, n_new_jac, known = method_attempt(w, t, y, f, h, p, y_new, f_new, rtol,
                                                                                atol, rejected)
        n_rhs += n_stage_rhs
        n_jac += n_new_jac
        if not norm < 1.0:  # too large, or not finite: retried with the method's factor
            n_rej += 1
            rejected, last_nonfinite = True, nonfinite
            h *= factor
            continue
        t_new, on_target, n_end_rhs = _step_end(t, h, t_end, known, y, f, y_new, f_new, p, target, y_scratch)
        n_rhs += n_end_rhs
        done = metrics_update(acc, out, t, y, f, t_new, y_new, f_new, y_mid, p, s)
        if rec_dt > 0.0:  # a call only where a trajectory is recorded: a sweep's loop never makes it
            n_rec = _record_samples(rec_dt, rec_t, rec_y, n_rec, w, t, y, f, t_new, y_new, f_new, p)
        h_step = t_new - t
        h *= factor  # the method's, for the step after this accepted one
        if ring:
            _tell_the_law(y, y_new, p[P_GAP_M], p)
        if implicit:
            n_implicit += 1
            implicit_time += h_step
        n_policy_rhs, switched = _policy(w, t_new, h_step, h, y_new, f_new, p, ring, n_acc + n_rej + 1)
        n_rhs += n_policy_rhs
        if switched:  # the method's answers change only here (a call passes its whole workspace)
            n_switches += 1
            implicit, lands = method_implicit(w), model_lands and method_lands(w)
        if on_target and hold > 0.0:
            t_end = _hold_at_target(w, t_new, y_new, f_new, h, p, hold)
            target = 0.0
            n_rhs += 1
        t = t_new
        for i in range(n):
            y[i] = y_new[i]
            f[i] = f_new[i]
        n_acc += 1
        landed = rejected = last_nonfinite = False
        if y[I_X] * y[I_X] + y[I_Y] * y[I_Y] > r_diverge * r_diverge:
            status = DIVERGED
            break
        if done:  # a run-up at its speed target, or a settled case whose window is full
            break
    p[P_DRIVE] = drive  # a held run-up is still a run-up to the metrics
    _finish(acc, out, t, y, p, s, n_acc, n_rej, n_rhs, n_jac, n_implicit, implicit_time, n_switches)
    return status, n_rec


@hot(inline="always")
def _finish(acc, out, t, y, p, s, n_acc, n_rej, n_rhs, n_jac, n_implicit, implicit_time, n_switches):
    """The metrics of the finished run, the loop's counters among them."""
    metrics_finalize(acc, out, t, y, n_acc, n_rej, n_rhs, p, s)
    out[M_N_JACOBIANS], out[M_IMPLICIT_STEPS], out[M_IMPLICIT_TIME_S] = n_jac, n_implicit, implicit_time
    out[M_N_SWITCHES] = n_switches


@hot(inline="always")
def _start(p, s, out, rec_dt, rec_t, rec_y, w, acc, atol, y, f, y_scratch, f_scratch):
    """The case's initial state, its metrics, the first step and the method's start, the first
    sample; (the first step, the RHS calls, the samples recorded)."""
    initial_state(p, y)
    metrics_init(acc, out, y, p, s)
    h, n_rhs = _first_step(y, f, p, s, atol, y_scratch, f_scratch)
    method_start(w, 0.0, y, f, h)
    n_rec = _record_samples(rec_dt, rec_t, rec_y, np.int64(0), w, 0.0, y, f, 0.0, y, f, p)
    return h, n_rhs, n_rec


@hot(inline="always")
def _step_end(t, h, t_end, known, y, f, y_new, f_new, p, target, y_scratch):
    """Where an accepted step ends: at t_end when it lands within rounding of it, else t + h, and
    at a run-up's speed target where it crosses it (``_end_on_target``); f_new evaluated there
    unless the method knows it.  (The step's end, whether it ends on the target, the RHS calls.)"""
    n_rhs = 0
    t_new = t_end if t_end - t <= h * (1.0 + 1e-12) else t + h
    if not known:
        rhs(t_new, y_new, p, f_new)
        n_rhs += 1
    on_target = target > y[I_OMEGA] and y_new[I_OMEGA] >= target
    if on_target:
        t_new = _end_on_target(t, y, f, t_new, y_new, f_new, p, target, y_scratch)
        n_rhs += 1
    return t_new, on_target, n_rhs


@hot(inline="always")
def _policy(w, t_new, h_step, h, y_new, f_new, p, ring, attempts):
    """The method's policy after an accepted step (``auto`` switches method here): (its RHS calls,
    whether it switched)."""
    in_contact = ring and y_new[I_X] * y_new[I_X] + y_new[I_Y] * y_new[I_Y] > p[P_GAP_M] * p[P_GAP_M]
    return method_after_step(w, t_new, h_step, h, y_new, f_new, p, in_contact, attempts)


def run_block_template(P, s, OUT, status, runtime):
    """Run every row of ``P`` (shape (n_cases, N_PARAMS)) in one compiled loop (the template
    ``case_loop`` compiles, over its model's ``run_case``).

    Fills ``OUT`` (n_cases, N_METRICS), ``status`` (n_cases,) int64 and ``runtime``
    (n_cases,) float64, the wall time of each case in seconds.
    """
    empty_t = np.empty(0)
    empty_y = np.empty((0, MODEL_N_STATE))
    for i in range(P.shape[0]):
        t0 = monotonic_s()
        st, _ = run_case_of_model(P[i], s, OUT[i], 0.0, empty_t, empty_y)
        status[i] = st
        runtime[i] = monotonic_s() - t0


@jit
def derived_channels_template(rec_y, n_state, p, out):
    """Per-sample channels of a recorded trajectory of ``n_state`` states, from the same kernels
    as the run (and the contact law's memory each sample recorded, where ``rec_y`` has
    ``n_state + N_MEMORY`` columns).  With a flexible ring they are those of the relative orbit.

    ``out`` has shape (n, 7): R (m), psi' (rad/s), F_n (N), v_s (m/s), drive torque (N m),
    penetration (m) and the power friction takes out of the rotor (W; < 0 puts energy in).
    """
    q = p.copy()
    for k in range(rec_y.shape[0]):
        y = rec_y[k]
        if rec_y.shape[1] == n_state + N_MEMORY:
            for i in range(N_MEMORY):
                q[N_FIELDS + i] = y[n_state + i]
        load = contact(y, q)
        r2 = y[I_X] * y[I_X] + y[I_Y] * y[I_Y]
        out[k, 0] = math.sqrt(r2)
        out[k, 1] = (y[I_X] * y[I_VY] - y[I_Y] * y[I_VX]) / r2 if r2 > 0.0 else 0.0
        out[k, 2] = load.f_n if load.pen > 0.0 else 0.0
        out[k, 3] = load.v_slip
        out[k, 4] = drive_torque_from_contact(y, q, load.q_theta, load.q_phi)
        out[k, 5] = load.pen
        out[k, 6] = load.power


DERIVED_CHANNELS = ("r_m", "psi_dot_rad_s", "fn_n", "v_slip_m_s", "torque_nm", "pen_m", "friction_power_w")


def stator_model(code: int) -> dict:
    """What a case loop takes from the stator of ring code ``code`` (``engine.model.stator``): the
    kernels that replace the rotor's (``engine._jit.rebind``), the Jacobian's scratch, the state's
    length and its split into coordinates and rates (for the implicit methods' reduced solve), and
    whether a method may land on the contact's events."""
    stator = stator_of(code)
    extra = len(stator.STATE) // 2  # its coordinates, then their rates
    return dict(name=stator.NAME, replaces=stator.kernels(STATOR_BASES[code], ROTOR_KERNELS),
                jacobian_work_shape=stator.JACOBIAN_WORK_SHAPE or JACOBIAN_WORK_SHAPE,
                n_state=N_STATE + len(stator.STATE),
                positions=POSITIONS + tuple(range(N_STATE, N_STATE + extra)),
                velocities=VELOCITIES + tuple(range(N_STATE + extra, N_STATE + 2 * extra)), lands=stator.LANDS)


class Model(SimpleNamespace):
    """One stator with one contact law: ``rhs`` and ``jacobian`` with the law carried into them
    (``engine._jit.rebind``), ``bind`` to carry both into any kernel, and each integrator bound to
    them on first use (``method``)."""

    def bind(self, kernel):
        """``kernel`` with this model's right-hand side, Jacobian and law wherever it reaches them."""
        return rebind(kernel, self.replacements, self.tag, self.memo)

    def method(self, name: str) -> SimpleNamespace:
        """The step protocol of the integrator ``name`` for this model (``engine.integrator.protocol``)."""
        if name not in self.methods:
            self.methods[name] = importlib.import_module(INTEGRATOR_MODULES[name]).bind(self)
        return self.methods[name]


@functools.cache
def model(stator: int = RING_FIXED, law: int = 0) -> Model:
    """The model of a stator and a contact law, by their codes (``ring``, ``contact_law``); ``none``
    is the fixed ring's (its contact is off)."""
    stator = stator_model(max(int(stator), RING_FIXED))
    kernels = law_kernels(int(law))
    tag = stator["name"] if not kernels else f"{stator['name']}_{LAWS[law].NAME}"
    fields = {k: v for k, v in stator.items() if k not in ("name", "replaces")}
    m = Model(**fields, law=int(law), replacements={**stator["replaces"], **kernels}, tag=tag, memo={}, methods={})
    m.rhs, m.jacobian = m.bind(rhs), m.bind(jacobian)
    return m


@functools.cache
def case_loop(stator: int, law: int, integrator: int) -> SimpleNamespace:
    """``run_case`` and ``run_block`` of one stator, law and integrator (codes as in the parameter
    and settings vectors), compiled the first time they run."""
    m = model(stator, law)
    name = next(key for key, code in INTEGRATORS.items() if code == integrator)
    method = m.method(name)
    tag = f"{m.tag}_{name}"
    # The integrator's kernels first (copies of the loop's kernels that reach them: this loop's
    # alone), then the model's (copies shared by every loop of the model).
    protocol = {placeholder: getattr(method, kernel) for kernel, placeholder in PROTOCOL.items()}
    template = specialise(run_case_template, tag, {"MODEL_N_STATE": m.n_state, "MODEL_LANDS": m.lands})
    case = m.bind(rebind(template, protocol, tag))
    block = specialise(run_block_template, tag, {"MODEL_N_STATE": m.n_state, "run_case_of_model": case})
    return SimpleNamespace(run_case=entry(case), run_block=entry(block), model=m, integrator=name)


def model_of(p) -> Model:
    """The model of a case's parameter vector: its stator and its contact law."""
    law = p[P_CONTACT_LAW]
    if not (law == int(law) and 0 <= law < len(LAWS)):
        raise ValueError(f"contact_law code {law} is not a registered law (0-{len(LAWS) - 1})")
    return model(_stator_code(p), int(law))


def _stator_code(p) -> int:
    """The stator code of a case whose loop it runs in: ``none`` runs in the fixed ring's."""
    ring = p[P_RING]
    if not (ring == int(ring) and 0 <= ring < len(RINGS)):
        raise ValueError(f"ring code {ring} is not a registered stator (0-{len(RINGS) - 1})")
    return max(int(ring), RING_FIXED)


#: Held while a loop is bound: dask threads may ask for the same new loop at once (Numba itself
#: compiles one kernel at a time).
_BINDING = threading.Lock()


def loop_of(p, s) -> SimpleNamespace:
    """The compiled loop (``case_loop``) of a case's parameter and settings vectors."""
    integrator = s[S_INTEGRATOR]
    if integrator not in INTEGRATORS.values():
        raise ValueError(f"integrator code {integrator} is not a registered integrator ({sorted(INTEGRATORS.values())})")
    with _BINDING:
        return case_loop(_stator_code(p), model_of(p).law, int(integrator))


def state_length(p) -> int:
    """The length of a case's state: the rotor's 8 and its stator's own (4 for a flexible ring)."""
    return N_STATE + len(stator_of(_stator_code(p)).STATE)


def record_width(p) -> int:
    """Columns of a recorded sample: the case's state, then its contact law's memory."""
    return state_length(p) + N_MEMORY


def run_case(p, s, out, rec_dt, rec_t, rec_y):
    """Integrate one case from t = 0 to t_end in its model's loop (``case_loop``) and fill its metrics.

    Parameters
    ----------
    p : ndarray, shape (N_PARAMS,)
        Case parameters; not written to (the contact law's memory lives in a copy).
    s : ndarray, shape (N_SETTINGS,)
        Run settings.
    out : ndarray, shape (N_METRICS,)
        Output metrics (``engine.metrics.online.METRICS``).
    rec_dt : float
        Sampling interval (s) of the recorded trajectory; <= 0 records nothing.
    rec_t : ndarray, shape (n_rec,)
    rec_y : ndarray, shape (n_rec, n_state) or (n_rec, n_state + N_MEMORY)
        Output trajectory samples, interpolated (cubic Hermite) at multiples of rec_dt; with
        the wider shape, the contact law's memory follows the state (what the step that holds
        the sample computed its forces with), so ``derived_channels`` gives the forces of the run.

    Returns
    -------
    (int, int)
        The status code and the number of samples recorded.
    """
    if rec_t.shape[0] and rec_y.shape[1] not in (state_length(p), record_width(p)):
        raise ValueError(f"rec_y has {rec_y.shape[1]} columns; this case records {state_length(p)} states "
                         f"(or {record_width(p)} with its contact law's memory)")
    return loop_of(p, s).run_case(p, s, out, rec_dt, rec_t, rec_y)


def _rows_by_model(P):
    """The rows of ``P`` grouped by model (the stator, with ``none`` as ``fixed``, and the contact law): an index
    array per model, in a stable order."""
    keys = np.stack([np.maximum(P[:, P_RING], RING_FIXED), P[:, P_CONTACT_LAW]], axis=1)
    return [np.flatnonzero((keys == combo).all(axis=1)) for combo in np.unique(keys, axis=0)]


def run_block(P, s, OUT, status, runtime):
    """Run a block's rows, each model's rows in that model's compiled loop (contiguous copies,
    written back), the common case of one model in place: see ``run_block_template``."""
    if not len(P):
        return
    groups = _rows_by_model(P)
    if len(groups) == 1:
        loop_of(P[0], s).run_block(P, s, OUT, status, runtime)
        return
    for rows in groups:
        out, st, rt = OUT[rows], status[rows], runtime[rows]
        loop_of(P[rows[0]], s).run_block(np.ascontiguousarray(P[rows]), s, out, st, rt)
        OUT[rows], status[rows], runtime[rows] = out, st, rt


def compile_loops(P, s) -> list[str]:
    """Compile (or load from the cache) every loop the rows of ``P`` need under settings ``s``,
    without running a case; the loops' tags."""
    tags = []
    for rows in _rows_by_model(P) if len(P) else ():
        loop = loop_of(P[rows[0]], s)
        loop.run_block(np.zeros((0, N_PARAMS)), s, np.zeros((0, N_METRICS)), np.zeros(0, dtype=np.int64),
                       np.zeros(0))
        tags.append(f"{loop.model.tag}_{loop.integrator}")
    return tags


def loops_cached(P, s) -> bool:
    """Whether every loop the rows of ``P`` need under settings ``s`` has compiled code in the
    cache already (loading it takes about a second; compiling it, tens of seconds).  Reads
    Numba's cache index file of each loop; where that cannot be found, says False."""
    import os

    for rows in _rows_by_model(P) if len(P) else ():
        loop = loop_of(P[rows[0]], s)
        index = getattr(getattr(getattr(loop.run_block, "_cache", None), "_cache_file", None), "_index_path", None)
        if not (index and os.path.exists(index)):
            return False
    return True


def derived_channels(rec_y, n_state, p, out):
    """Per-sample channels of a recorded trajectory (``derived_channels_template``), computed with
    the case's law."""
    entry(model_of(p).bind(derived_channels_template))(rec_y, n_state, p, out)
