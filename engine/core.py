"""The case loop: the model's RHS, the integrator's step and the online metrics, in one jitted kernel.

``run_case`` integrates one parameter vector and fills a metrics vector; ``run_block``
does the same for a ``(n_cases, N_PARAMS)`` block in one compiled loop, which is what a
sweep task calls.  Neither raises: each returns an integer status per case.  Both are compiled
for the rotor with a fixed ring (or none), and again for a flexible ring (``run_case_ring``,
``run_block_ring``: 12 states); ``simulate_case`` and ``simulate_block`` pick a case's.
"""
from __future__ import annotations

import math
import warnings

import numba
import numpy as np

from ._jit import hot, jit, python_of, specialise
from .integrator import bdf, dop853, rodas4
from .integrator.bdf import B_ORDER, bdf_reject_factor, bind_bdf
from .integrator.dop853 import bind_dop853
from .integrator.interpolate import crossing_time, hermite
from .integrator.rkf45 import (
    ERROR_EXPONENT,
    MIN_FACTOR,
    bind_rhs,
    controller_factor,
    error_norm,
    min_step,
    stage_arrays,
)
from .integrator.rodas4 import bind_rosenbrock
from .integrator.status import DIVERGED, MAX_STEPS, NONFINITE, OK, STEP_TOO_SMALL
from .integrator.settings import (
    S_ATOL_POS,
    S_ATOL_VEL,
    S_FIFTH_ORDER,
    S_H0_S,
    S_H_MAX_S,
    S_IMPACT_STEP_FRACTION,
    S_INTEGRATOR,
    S_MAX_STEPS,
    S_RTOL,
    S_T_END_S,
    S_HOLD_S,
)
from .integrator.settings import INTEGRATOR_AUTO, INTEGRATOR_BDF, INTEGRATOR_DOP853, INTEGRATOR_RODAS4
from .metrics.online import (
    M_IMPLICIT_STEPS,
    M_IMPLICIT_TIME_S,
    M_N_JACOBIANS,
    M_N_SWITCHES,
    N_ACC,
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
    lift_off,
    normal_force,
    normal_force_partials,
    prepare,
    touch_down,
)
from .model.params import (
    CONTACT_PAPER,
    DRIVE_CONSTANT_SPEED,
    N_FIELDS,
    N_MEMORY,
    N_PARAMS,
    P_DIVERGE_RADIUS_M,
    P_DRIVE,
    P_GAP_M,
    P_RING,
    RING_FLEXIBLE,
    P_SPEED_HZ,
    P_PHI0_RAD,
    P_PHIDOT0_RAD_S,
    P_CONTACT_MODEL,
    P_THETA0_RAD,
    P_VX0_M_S,
    P_VY0_M_S,
    P_X0_M,
    P_Y0_M,
)
from .model.rhs import (
    JACOBIAN_WORK_SHAPE,
    RING_JACOBIAN_WORK_SHAPE,
    drive_torque_from_contact,
    jacobian,
    rhs,
    ring_jacobian,
    ring_rhs,
)
from .model.state import (
    I_OMEGA,
    I_PHI,
    I_PHIDOT,
    I_THETA,
    I_VX,
    I_VY,
    I_X,
    I_XS,
    I_Y,
    I_YS,
    N_STATE,
    N_STATE_RING,
    RING_POSITIONS,
    RING_VELOCITIES,
)

# The case loop below is compiled for the rotor with a fixed ring (or none) with these globals,
# and ``_bind_model`` compiles a copy for the flexible ring's 12 states with them rebound.
MODEL_N_STATE = N_STATE
MODEL_JACOBIAN_WORK_SHAPE = JACOBIAN_WORK_SHAPE
_rotor = bind_rhs(rhs, "rotor", N_STATE)
rkf45_step = _rotor.rkf45_step
initial_step = _rotor.initial_step
_rotor_implicit = bind_rosenbrock(rhs, jacobian, "rotor", N_STATE)
rodas4_step = _rotor_implicit.rodas4_step
_rotor_dop853 = bind_dop853(rhs, "rotor", N_STATE)
dop853_step = _rotor_dop853.dop853_step
dop853_stiffness_product = _rotor_dop853.stiffness_product
_rotor_bdf = bind_bdf(rhs, jacobian, _rotor_implicit, "rotor")
bdf_start = _rotor_bdf.bdf_start
bdf_attempt = _rotor_bdf.bdf_attempt
bdf_accept = _rotor_bdf.bdf_accept

_RODAS4_EXPONENT = -1.0 / (rodas4.ERROR_ESTIMATOR_ORDER + 1)
#: ``auto`` runs DOP853 and tries BDF after ``STIFF_STEPS`` stiff-looking DOP853 steps without
#: ``CALM_STEPS`` calm ones in between, or after ``CONTACT_STEPS`` DOP853 steps in a row in contact
#: (sustained contact is where BDF pays even before DOP853 is held by stability: at v_eps 1e-3 and
#: rtol 1e-7 DOP853's step sits at h |lambda| of about 5 and BDF's steps are 7x longer).  A step looks
#: stiff when h |lambda| of the fastest mode it excites (``dop853.stiffness_product``) passes
#: ``STIFF_HLAMBDA``, the mark of Hairer's ``dop853.f`` (95 % of DOP853's real stability boundary,
#: 6.39); the counts 15 and 6 are Hairer's too.
STIFF_STEPS = 15
CALM_STEPS = 6
STIFF_HLAMBDA = 6.1
CONTACT_STEPS = 100
#: A BDF step attempt costs about this many DOP853 attempts (two or three RHS calls, a Jacobian every
#: few steps and the history's upkeep against twelve RHS calls; 0.6-0.8 against 0.6 us per attempt
#: measured in rolling contact; 0.42-0.46 us once its rescaling ran on whole vectors, and 0.8 then made
#: the flagship map no faster).  Every ``PROBE_STEPS`` BDF steps ``auto`` compares the simulated time
#: BDF advanced per attempt over them with DOP853's before the switch, and goes back to DOP853 unless
#: BDF advanced this much more; it then waits twice as many steps before it tries again (reset by a
#: probe that pays).  The first comparison comes after ``2 PROBE_STEPS`` steps: BDF starts at order 1
#: and needs about as many to reach its order and step.
COST_RATIO = 1.2
PROBE_STEPS = 40
MAX_WAIT_FACTOR = 64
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

    In ``constant_speed`` mode theta' starts (and stays) at 2 pi speed_hz; a run-up starts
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
    if p[P_DRIVE] == DRIVE_CONSTANT_SPEED:
        y[I_OMEGA] = 2.0 * math.pi * p[P_SPEED_HZ]


@jit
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


@jit
def run_case(p_case, s, out, rec_dt, rec_t, rec_y):
    """Integrate one case from t = 0 to t_end and fill its metrics.

    Parameters
    ----------
    p_case : ndarray, shape (N_PARAMS,)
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
    n = MODEL_N_STATE
    p = np.empty(N_PARAMS)
    p[:N_FIELDS] = p_case[:N_FIELDS]
    prepare(p)  # the contact law's memory: no contact yet
    y = np.empty(n)
    y_new = np.empty(n)
    y_stage = np.empty(n)
    y_err = np.empty(n)
    f_new = np.empty(n)
    y_mid = np.empty(n)  # the metrics' midpoint state
    k1, k2, k3, k4, k5, k6 = stage_arrays(n)
    K = np.empty((dop853.N_STAGES, n))  # DOP853's stages
    err3 = np.empty(n)
    # The implicit methods' scratch: the Jacobian, the reduced LU (and Rodas4's solve and six stages).
    jm = np.empty((n, n))
    jwork = np.empty(MODEL_JACOBIAN_WORK_SHAPE)
    lu = np.empty((n // 2, n // 2))
    piv = np.empty(n // 2, dtype=np.int64)
    winv = np.empty((n // 2, n))
    stages = np.empty((rodas4.N_STAGES, n))
    # BDF's history and scratch.
    bdf_d = np.empty((bdf.N_DIFFERENCES, n))
    bdf_dw = np.empty((bdf.MAX_ORDER + 1, n))
    bdf_r = np.empty((2, bdf.MAX_ORDER + 1, bdf.MAX_ORDER + 1))
    bdf_s = np.zeros(bdf.N_BDF_STATE)
    bdf_pred = np.empty(n)
    bdf_psi = np.empty(n)
    bdf_corr = np.empty(n)
    bdf_w = np.empty(n)
    acc = np.empty(N_ACC)
    # theta grows without bound and is held through theta' and phi instead (see rkf45).
    atol = np.empty(n)
    atol[:] = s[S_ATOL_VEL]
    atol[I_X] = s[S_ATOL_POS]
    atol[I_Y] = s[S_ATOL_POS]
    atol[I_THETA] = math.inf
    atol[I_PHI] = s[S_ATOL_POS]
    if n == N_STATE_RING:
        atol[I_XS] = s[S_ATOL_POS]
        atol[I_YS] = s[S_ATOL_POS]
    rtol = s[S_RTOL]
    h_max = s[S_H_MAX_S]
    t_end = s[S_T_END_S]
    max_steps = s[S_MAX_STEPS]
    fifth = s[S_FIFTH_ORDER] != 0.0
    auto = s[S_INTEGRATOR] == INTEGRATOR_AUTO
    use_bdf = s[S_INTEGRATOR] == INTEGRATOR_BDF or auto
    implicit = s[S_INTEGRATOR] == INTEGRATOR_RODAS4 or s[S_INTEGRATOR] == INTEGRATOR_BDF
    eighth = auto or s[S_INTEGRATOR] == INTEGRATOR_DOP853  # the explicit method is DOP853, not RKF45
    ring = p[P_RING] != 0.0
    gap = p[P_GAP_M]
    gap_guard_sq = gap * gap * (1.0 + 8.0 * np.finfo(np.float64).eps)
    r_diverge = p[P_DIVERGE_RADIUS_M]
    m_contact = contact_mass(p)
    overshoot_fraction = s[S_IMPACT_STEP_FRACTION]
    # DOP853's landing on touch-downs and lift-offs (LANDED_FRACTION), for the rotor against a fixed
    # ring: the flexible ring's contact is on the relative orbit.
    land = n == N_STATE
    landed_time = LANDED_FRACTION * contact_time(m_contact, TYPICAL_APPROACH_SPEED_M_S, p)
    # Under the printed model the force is not clipped and jumps at the lift-off instead: no kink to land on.
    lift_off_lands = p[P_CONTACT_MODEL] != CONTACT_PAPER
    k1_landed = False  # k1 is already the derivative on the ring's side of a touch-down
    target = stop_speed(p, s)  # a run-up's target spin speed (rad/s), or 0
    hold = s[S_HOLD_S]  # how long a run-up is held at its target once there (0: it ends there)

    initial_state(p, y)
    metrics_init(acc, out, y, p, s)
    rhs(0.0, y, p, k1)
    n_rhs = 1
    if s[S_H0_S] > 0.0:
        h = min(s[S_H0_S], h_max, t_end)
    else:
        h = initial_step(0.0, y, k1, p, rtol, atol, h_max, t_end, y_stage, y_err)
        n_rhs += 1
    if implicit and use_bdf:
        bdf_start(y, k1, h, bdf_d, bdf_s)
    n_rec = 0
    if rec_dt > 0.0 and rec_t.shape[0] > 0:
        rec_t[0] = 0.0
        _record(rec_y, 0, y, p)
        n_rec = 1
    t = 0.0
    n_acc = 0
    n_rej = 0
    n_jac = 0
    n_implicit = 0
    implicit_time = 0.0
    n_switches = 0
    stiff_count = 0  # auto: stiff-looking steps, in the method's own test (see STIFF_STEPS)
    calm_count = 0
    wait_factor = 1  # auto: how many times longer than STIFF_STEPS and CONTACT_STEPS it waits before trying BDF
    contact_count = 0  # DOP853 steps in a row that ended in contact
    explicit_rate = 0.0  # running mean of the simulated time DOP853 advanced per attempt
    attempts_before = 0  # n_acc + n_rej at the previous accepted step
    implicit_steps = 0  # BDF steps since the switch
    probe_t = 0.0  # the time and attempt count at the start of BDF's current cost window
    probe_attempts = 0
    new_state = True  # the Jacobian at y is not evaluated yet
    exponent = ERROR_EXPONENT
    n_iter = 0
    status = OK
    rejected = False
    last_nonfinite = False
    while t < t_end:
        if n_acc + n_rej >= max_steps:
            status = MAX_STEPS
            break
        h = min(h, h_max, t_end - t)
        # The radius and its rate only where a guard can act: approaching the ring from inside, or
        # where DOP853 lands (the square root and the division waited on each other every step of a
        # BDF run in rolling contact, 2 % of it).  The bound on r^2 is a few ulp wide of gap^2, so
        # no step whose r < gap is left out.
        r_sq = y[I_X] * y[I_X] + y[I_Y] * y[I_Y]
        r_times_rate = y[I_X] * y[I_VX] + y[I_Y] * y[I_VY]
        landing = land and eighth and not implicit  # DOP853 lands on the contact's events
        if ring and r_sq > 0.0 and (landing or (r_sq < gap_guard_sq and r_times_rate > 0.0)):
            r = math.sqrt(r_sq)
            pen_rate = r_times_rate / r
            if r < gap and pen_rate > 0.0:
                h = min(h, (gap - r) / pen_rate + overshoot_fraction * contact_time(m_contact, pen_rate, p))
            if landing:
                if r < gap:
                    t_touch = _touch_down_in(y, k1, r, pen_rate, gap)
                    if _event_reached(t_touch, t, landed_time):
                        if not k1_landed:  # on the touch-down: the step starts in contact,
                            touch_down(pen_rate, p)  # with the law told its approach speed now
                            _derivative_in_contact(t, y, r, gap, p, k1, y_stage)
                            n_rhs += 1
                            k1_landed = True
                    elif t_touch < h:
                        h = t_touch
                elif r > gap and lift_off_lands:
                    t_zero = _force_zero_in(y, k1, r, pen_rate, gap, p)
                    if t_zero < h and not _event_reached(t_zero, t, landed_time):
                        h = t_zero
        if not h > 0.0:  # NaN from a NaN state or parameter: no step can be taken, and none can shrink it
            status = NONFINITE
            break
        # 10 ulp of t is below 3e-15 |t|: only a step under 1e-12 |t| needs the exact floor.
        if h < 1e-12 * abs(t) + 1e-300 and h < min_step(t):
            status = NONFINITE if last_nonfinite else STEP_TOO_SMALL
            break
        if implicit and use_bdf:
            norm, n_stage_rhs, n_new_jac, n_iter = bdf_attempt(
                t, y, h, p, bdf_d, bdf_dw, bdf_r, bdf_s, jm, jwork, lu, piv, bdf_pred, bdf_psi, bdf_w,
                bdf_corr, y_stage, err3, y_mid, y_new, y_err, rtol, atol)
            n_rhs += n_stage_rhs
            n_jac += n_new_jac
            if norm >= 1.0:
                n_rej += 1
                rejected = True
                last_nonfinite = False
                # Newton's method failed even with a fresh Jacobian (inf): halve, as scipy's BDF does.
                h *= 0.5 if math.isinf(norm) else bdf_reject_factor(norm, n_iter, bdf_s[B_ORDER])
                continue
        elif implicit:
            n_jac += 1 if new_state else 0
            n_stage_rhs = rodas4_step(t, y, h, p, k1, jm, jwork, lu, piv, winv, stages, y_stage, f_new, y_new, y_err,
                                      new_state)
            new_state = False
            exponent = _RODAS4_EXPONENT
            if n_stage_rhs < 0:  # W singular or not finite: retry smaller, as for a non-finite step
                n_rej += 1
                rejected = True
                last_nonfinite = True
                h *= MIN_FACTOR
                continue
            n_rhs += n_stage_rhs
            norm = error_norm(y, y_new, y_err, rtol, atol)
        elif eighth:
            for i in range(n):
                K[0, i] = k1[i]
            dop853_step(t, y, h, p, K, y_stage, y_new, y_err, err3)
            n_rhs += dop853.N_STAGES - 1
            exponent = dop853.ERROR_EXPONENT
            norm = dop853.error_norm(y, y_new, y_err, err3, h, rtol, atol)
        else:
            rkf45_step(t, y, h, p, k1, k2, k3, k4, k5, k6, y_stage, y_new, y_err, fifth)
            n_rhs += 5
            exponent = ERROR_EXPONENT
            norm = error_norm(y, y_new, y_err, rtol, atol)
        if not math.isfinite(norm):
            n_rej += 1
            rejected = True
            last_nonfinite = True
            h *= MIN_FACTOR
            continue
        if norm >= 1.0:
            n_rej += 1
            rejected = True
            last_nonfinite = False
            h *= controller_factor(norm, True, exponent)
            continue
        t_new = t_end if t_end - t <= h * (1.0 + 1e-12) else t + h
        if implicit and use_bdf:
            for i in range(n):  # BDF's derivative at the new point: no RHS call needed
                f_new[i] = y_stage[i]
        else:
            rhs(t_new, y_new, p, f_new)
            n_rhs += 1
        on_target = target > y[I_OMEGA] and y_new[I_OMEGA] >= target
        if on_target:
            # A run-up ends where its spin speed reaches the target, inside this step, not at the end
            # of the step that passes it (the window's end, and so its columns, would depend on the
            # step size): the state there from the step's Hermite curve, its speed the target's.
            t_cross = crossing_time(t, y[I_OMEGA], k1[I_OMEGA], t_new, y_new[I_OMEGA], f_new[I_OMEGA], target)
            hermite(t, y, k1, t_new, y_new, f_new, t_cross, y_stage)
            y_stage[I_OMEGA] = target
            t_new = t_cross
            for i in range(n):
                y_new[i] = y_stage[i]
            rhs(t_new, y_new, p, f_new)
            n_rhs += 1
        done = metrics_update(acc, out, t, y, k1, t_new, y_new, f_new, y_mid, p, s)
        while n_rec < rec_t.shape[0] and n_rec * rec_dt <= t_new and rec_dt > 0.0:
            rec_t[n_rec] = n_rec * rec_dt
            hermite(t, y, k1, t_new, y_new, f_new, rec_t[n_rec], rec_y[n_rec])
            _record(rec_y, n_rec, y_new, p)
            n_rec += 1
        h_step = t_new - t
        if implicit and use_bdf:
            h *= bdf_accept(bdf_d, bdf_s, bdf_corr, y, y_new, y_stage, norm, n_iter, rtol, atol)
        else:
            h *= controller_factor(norm, rejected, exponent)
        if ring:
            _tell_the_law(y, y_new, gap, p)
        if implicit:
            n_implicit += 1
            implicit_time += h_step
        if auto:
            attempts = n_acc + n_rej + 1
            switch = False
            if implicit:
                implicit_steps += 1
                if implicit_steps >= 2 * PROBE_STEPS and implicit_steps % PROBE_STEPS == 0:
                    if (t_new - probe_t) < COST_RATIO * explicit_rate * (attempts - probe_attempts):
                        switch = True  # BDF does not pay here
                        wait_factor = min(2 * wait_factor, MAX_WAIT_FACTOR)
                    else:
                        wait_factor = 1
                if implicit_steps >= PROBE_STEPS and implicit_steps % PROBE_STEPS == 0:
                    probe_t = t_new
                    probe_attempts = attempts
            else:
                rate = h_step / (attempts - attempts_before)
                explicit_rate = rate if explicit_rate == 0.0 else explicit_rate + 0.05 * (rate - explicit_rate)
                if dop853_stiffness_product(h_step, y_stage, y_new, K, f_new) > STIFF_HLAMBDA:
                    calm_count = 0
                    stiff_count += 1
                    switch = stiff_count >= STIFF_STEPS * wait_factor
                else:
                    calm_count += 1
                    if calm_count >= CALM_STEPS:
                        stiff_count = 0
                if ring and y_new[I_X] * y_new[I_X] + y_new[I_Y] * y_new[I_Y] > gap * gap:
                    contact_count += 1
                    switch = switch or contact_count >= CONTACT_STEPS * wait_factor
                else:
                    contact_count = 0
            attempts_before = attempts
            if switch:
                implicit = not implicit
                n_switches += 1
                stiff_count = 0
                calm_count = 0
                contact_count = 0
                implicit_steps = 0
                if implicit:
                    bdf_start(y_new, f_new, h, bdf_d, bdf_s)
                else:  # DOP853's first stage is the exact derivative
                    rhs(t_new, y_new, p, f_new)
                    n_rhs += 1
        if on_target and hold > 0.0:
            # The speed controller takes over from the motor's curve: the spin stays at the target
            # for the hold.  The right-hand side changes here, so the next step starts afresh.
            p[P_DRIVE] = DRIVE_CONSTANT_SPEED
            target = 0.0
            t_end = t_new + hold
            rhs(t_new, y_new, p, f_new)
            n_rhs += 1
            if implicit and use_bdf:
                bdf_start(y_new, f_new, h, bdf_d, bdf_s)
        t = t_new
        for i in range(n):
            y[i] = y_new[i]
            k1[i] = f_new[i]
        n_acc += 1
        new_state = True
        k1_landed = False
        rejected = False
        last_nonfinite = False
        if y[I_X] * y[I_X] + y[I_Y] * y[I_Y] > r_diverge * r_diverge:
            status = DIVERGED
            break
        if done:  # a run-up at its speed target, or a settled case whose window is full
            break
    p[P_DRIVE] = p_case[P_DRIVE]  # a held run-up is still a run-up to the metrics
    metrics_finalize(acc, out, t, y, n_acc, n_rej, n_rhs, p, s)
    out[M_N_JACOBIANS] = n_jac
    out[M_IMPLICIT_STEPS] = n_implicit
    out[M_IMPLICIT_TIME_S] = implicit_time
    out[M_N_SWITCHES] = n_switches
    return status, n_rec


# The two clock reads per case in run_block take the GIL for well under a microsecond;
# numba warns about any object-mode block in a nogil function all the same.
warnings.filterwarnings("ignore", message="Code running in object mode won't allow parallel execution")


@jit
def run_block(P, s, OUT, status, runtime):
    """Run every row of ``P`` (shape (n_cases, N_PARAMS)) in one compiled loop.

    Fills ``OUT`` (n_cases, N_METRICS), ``status`` (n_cases,) int64 and ``runtime``
    (n_cases,) float64, the wall time of each case in seconds.
    """
    empty_t = np.empty(0)
    empty_y = np.empty((0, MODEL_N_STATE))
    for i in range(P.shape[0]):
        with numba.objmode(t0="float64"):
            t0 = _perf_counter()
        st, _ = run_case(P[i], s, OUT[i], 0.0, empty_t, empty_y)
        status[i] = st
        with numba.objmode(t1="float64"):
            t1 = _perf_counter()
        runtime[i] = t1 - t0


def _perf_counter() -> float:
    import time

    return time.perf_counter()


@jit
def derived_channels(rec_y, n_state, p, out):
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


def _bind_model(rhs_fn, jacobian_fn, work_shape, n_state, tag, positions, velocities):
    """``run_case`` and ``run_block`` compiled for another model: its right-hand side, Jacobian
    and state length, with every integrator bound to them."""
    explicit = bind_rhs(rhs_fn, tag, n_state)
    implicit = bind_rosenbrock(rhs_fn, jacobian_fn, tag, n_state, positions, velocities)
    eighth = bind_dop853(rhs_fn, tag, n_state)
    bindings = {
        "rhs": rhs_fn, "MODEL_N_STATE": n_state, "MODEL_JACOBIAN_WORK_SHAPE": work_shape,
        "rkf45_step": explicit.rkf45_step, "initial_step": explicit.initial_step,
        "rodas4_step": implicit.rodas4_step, "dop853_step": eighth.dop853_step,
        "dop853_stiffness_product": eighth.stiffness_product,
    }
    stiff = bind_bdf(rhs_fn, jacobian_fn, implicit, tag)
    bindings.update(bdf_start=stiff.bdf_start, bdf_attempt=stiff.bdf_attempt, bdf_accept=stiff.bdf_accept)
    case = specialise(python_of(run_case), tag, bindings)
    block = specialise(python_of(run_block), tag, {**bindings, "run_case": case})
    return case, block


#: The case loop and block loop with a flexible ring (12 states).  Numba compiles them the first
#: time a flexible-ring case runs, so a map without one never waits for them.
run_case_ring, run_block_ring = _bind_model(ring_rhs, ring_jacobian, RING_JACOBIAN_WORK_SHAPE, N_STATE_RING,
                                            "ring", RING_POSITIONS, RING_VELOCITIES)


def state_length(p) -> int:
    """The length of a case's state: 12 with a flexible ring, 8 otherwise."""
    return N_STATE_RING if p[P_RING] == RING_FLEXIBLE else N_STATE


def record_width(p) -> int:
    """Columns of a recorded sample: the case's state, then its contact law's memory."""
    return state_length(p) + N_MEMORY


def simulate_case(p, s, out, rec_dt, rec_t, rec_y):
    """``run_case`` for the case's model (a flexible ring has its own compiled loop)."""
    kernel = run_case_ring if p[P_RING] == RING_FLEXIBLE else run_case
    if rec_t.shape[0] and rec_y.shape[1] not in (state_length(p), record_width(p)):
        raise ValueError(f"rec_y has {rec_y.shape[1]} columns; this case records {state_length(p)} states "
                         f"(or {record_width(p)} with its contact law's memory)")
    return kernel(p, s, out, rec_dt, rec_t, rec_y)


def simulate_block(P, s, OUT, status, runtime):
    """``run_block`` for a block whose rows may use different models: each model's rows run in
    that model's compiled loop (contiguous copies, written back), the common case of one model in
    place."""
    flexible = P[:, P_RING] == RING_FLEXIBLE if len(P) else np.zeros(0, dtype=bool)
    if not flexible.any():
        run_block(P, s, OUT, status, runtime)
        return
    if flexible.all():
        run_block_ring(P, s, OUT, status, runtime)
        return
    for rows, kernel in ((np.flatnonzero(~flexible), run_block), (np.flatnonzero(flexible), run_block_ring)):
        out, st, rt = OUT[rows], status[rows], runtime[rows]
        kernel(np.ascontiguousarray(P[rows]), s, out, st, rt)
        OUT[rows], status[rows], runtime[rows] = out, st, rt
