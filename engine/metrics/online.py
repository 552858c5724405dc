"""Metrics accumulated after every accepted step; no trajectory is stored.

``out`` is a float64 vector of ``N_METRICS`` named results (``M_<NAME>``, names with unit
suffixes, which become Parquet columns).  ``acc`` is a scratch vector of running sums
(``A_<NAME>``).  The quadrature does not lean on short steps, so that an 8th-order step several
times longer than RKF45's gives the same columns: time integrals are trapezoidal over each step
(the values at its start are kept from the step before); a step that touches down or lifts off
counts in contact for the part of it that the penetration, linear across the step, puts inside
(F_n taken as 0 at the crossing), and the share of backward whirl likewise; and the largest
radius (so the largest penetration) is found inside the step, on the cubic Hermite curve of the
positions and velocities at its two ends, where the radial speed changes sign.  While the disk
approaches the ring the integrator limits the step (see ``impact_step_fraction``), so no impact
is stepped over.

The analysis window is [window_start_fraction * t_end, t_end]; a step that straddles its
start counts with the part inside.  Means "while in contact" are over the time with
penetration R - gap > 0.
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import hot, jit
from ..layout import check_indices
from ..integrator.interpolate import crossing_time, hermite, hermite_weights
from ..integrator.settings import (
    S_ONSET_REVOLUTIONS,
    S_PEAK_DROP_FRACTION,
    S_SETTLE_STOP,
    S_SETTLE_TOLERANCE,
    S_SETTLE_WINDOW_S,
    S_STOP_BEYOND_MODEL_S,
    S_STOP_SPEED_HZ,
    S_STOP_SPEED_RATIO,
    S_HOLD_S,
    S_T_END_S,
    S_WINDOW_START_FRACTION,
)
from ..model.contact.forces import TYPICAL_APPROACH_SPEED_M_S, contact, contact_mass, contact_time
from ..model.motor import NO_LOAD_SPEED
from ..model.rotor import (
    DRIVE_CONSTANT_SPEED,
    DRIVE_MOTOR,
    P_DRIVE,
    P_GAP_M,
    P_K_B,
    P_M_D,
    P_M_E,
    P_RING,
    P_R_D_M,
    P_SPEED_HZ,
)
from ..model.rhs import drive_torque_from_contact
from ..model.same_math import atan2, hypot
from ..model.state import I_OMEGA, I_PHI, I_PHIDOT, I_THETA, I_VX, I_VY, I_X, I_Y, N_STATE
from .modes import case_mode_hz

#: A moving stator's centre: its first two states, after the rotor's (its ``CENTRE``, ``engine.model.stator``).
I_STATOR_X, I_STATOR_Y = N_STATE, N_STATE + 1

TWO_PI = 2.0 * math.pi
#: A forward turn larger than this ends a stretch of backward whirl (a bounce can reverse
#: the centre's direction briefly without the whirl turning forward).
ONSET_FORWARD_TOLERANCE_RAD = 0.5 * math.pi
#: Settled: this many consecutive pairs of settle windows agree (three windows in a row).
SETTLE_PAIRS = 2
#: A step in or next to contact longer than this fraction of the contact time pi sqrt(m1/K_c) is
#: integrated by Simpson's rule with its Hermite midpoint; a shorter one by the trapezoid, whose error
#: on an impact's half wave, (pi h / T)^2 / 12, is then below 3e-4 (RKF45's steps in rolling contact
#: are about 0.005 T, DOP853's in an impact about 0.2 T).  For a law whose contact time depends on
#: the approach speed, the contact time at ``TYPICAL_APPROACH_SPEED_M_S``.
SIMPSON_STEP_FRACTION = 0.02

#: A motor run-up's spin speed counts as dragged back while it is more than this share below its
#: running maximum (the unbalance's own ripple near resonance stays well inside it).
CAPTURE_DROP_FRACTION = 0.01
#: The spin speed's trend (``speed_trend_hz_s``) is its least-squares slope over this last share
#: of ``t_end_s``: whether a run-up that ends on its cap is still accelerating.
TREND_FRACTION = 0.2

METRICS = (
    ("t_final_s", "s", "time reached"),
    ("n_accepted", "-", "accepted steps"),
    ("n_rejected", "-", "rejected steps"),
    ("n_rhs", "-", "right-hand-side evaluations"),
    ("n_jacobians", "-", "Jacobian evaluations (Rodas4: one per step attempted from a new state; BDF: every few steps)"),
    ("implicit_steps", "-", "accepted steps taken by the implicit method, Rodas4 or BDF (all of them under rodas4 and bdf, none under rkf45 and dop853)"),
    ("implicit_time_s", "s", "simulated time covered by the implicit method's steps"),
    ("n_switches", "-", "switches between DOP853 and BDF (integrator = auto)"),
    ("amp_max_m", "m", "largest R = |(x, y)| over the run"),
    ("amp_max_time_s", "s", "time of amp_max_m"),
    ("amp_max_speed_hz", "Hz", "spin speed theta'/2pi at amp_max_m"),
    ("peak_amp_m", "m", "first-passage resonance peak: the running max of R until, with the spin past "
     "the critical speed, R first falls peak_drop_fraction below it"),
    ("peak_time_s", "s", "time of the first-passage peak"),
    ("peak_speed_hz", "Hz", "spin speed at the first-passage peak"),
    ("win_amp_max_m", "m", "largest R in the analysis window"),
    ("win_amp_mean_m", "m", "mean R in the window"),
    ("win_amp_rms_m", "m", "RMS of R in the window"),
    ("contact_fraction", "-", "share of the run with penetration > 0"),
    ("n_impacts", "-", "contact onsets over the run"),
    ("impact_rate_hz", "Hz", "contact onsets per second over the run"),
    ("fn_max_n", "N", "largest normal force"),
    ("fn_mean_n", "N", "mean normal force while in contact"),
    ("pen_max_m", "m", "largest penetration R - gap"),
    ("friction_energy_j", "J", "energy friction took out of the rotor (negative: put in)"),
    ("win_contact_fraction", "-", "share of the window in contact"),
    ("win_n_impacts", "-", "contact onsets in the window"),
    ("win_impact_rate_hz", "Hz", "contact onsets per second in the window"),
    ("win_fn_max_n", "N", "largest normal force in the window"),
    ("win_fn_mean_n", "N", "mean normal force while in contact in the window"),
    ("win_pen_max_m", "m", "largest penetration R - gap in the window: the contact validity of the state the labels describe"),
    ("whirl_speed_rad_s", "rad/s", "mean whirl speed: unwrapped change of psi over the window / its length"),
    ("whirl_ratio", "-", "mean psi' / mean theta' over the window (+1 synchronous forward, < 0 backward)"),
    ("whirl_freq_hz", "Hz", "whirl_speed_rad_s / 2pi (negative: backward)"),
    ("backward_fraction", "-", "share of the window with psi' < 0"),
    ("slip_ratio", "-", "mean |v_s| / (R_d theta') while in contact in the window (0 = rolling)"),
    ("speed_final_hz", "Hz", "spin speed theta'/2pi at the end"),
    ("speed_mean_hz", "Hz", "mean spin speed over the window"),
    ("torque_mean_nm", "N m", "mean drive torque over the window (motor curve, or torque to hold the speed)"),
    ("torque_max_nm", "N m", "largest drive torque over the window"),
    ("backward_onset_s", "s", "time from which the whirl stays backward: the start of the last stretch in which the "
     "disk centre never turned forward by more than a quarter turn, if it whirled onset_revolutions backward in it; "
     "NaN if not (right-censored at t_final_s)"),
    ("backward_revs", "rev", "backward revolutions whirled in that last stretch"),
    ("target_reached", "-", "true if a run-up with a speed target (stop_speed_ratio or stop_speed_hz) ended on it, "
     "false if it ran out of t_end_s first; null (None from engine.simulate) without a target"),
    ("win_start_s", "s", "time at which the analysis window opened (NaN if it never did)"),
    ("settled", "-", "true if the last three settle windows agree (the motion has settled), false if not; null "
     "(None from engine.simulate) when settle_window_s is 0"),
    ("t_settled_s", "s", "start of the run of agreeing settle windows the case ended in (NaN if not settled)"),
    ("settle_saved_s", "s", "simulated time a settled case saved by stopping early (settle_stop = 1)"),
    ("ring_amp_max_m", "m", "flexible ring: the largest displacement |(x_s, y_s)| of the ring over the run (NaN with a "
     "fixed ring; every other column is of the disk's orbit relative to the ring)"),
    ("win_ring_amp_mean_m", "m", "flexible ring: its mean displacement in the window"),
    ("win_ring_whirl_freq_hz", "Hz", "flexible ring: the ring centre's mean whirl frequency in the window (negative: "
     "backward)"),
    ("speed_max_hz", "Hz", "motor run-up or controlled drive: the largest spin speed of the disk (theta' + phi')/2pi "
     "reached (NaN at constant speed)"),
    ("speed_drop_max_hz", "Hz", "motor run-up or controlled drive: the largest drop of the disk's spin speed below its "
     "running maximum, how far rub dragged the rotor back (NaN at constant speed)"),
    ("speed_drop_time_s", "s", "motor run-up or controlled drive: time the disk's spin speed spent more than 1 % below "
     "its running maximum (NaN at constant speed)"),
    ("speed_trend_hz_s", "Hz/s", "motor run-up or controlled drive: least-squares slope of the disk's spin speed over "
     "the last 20 % of t_end_s, whether a run-up on its cap still accelerates (NaN at constant speed, or if it ended "
     "before that part)"),
    ("torsion_max_rad", "rad", "the largest shaft torsion |phi| over the run (its torque is k_t |phi|)"),
    ("shaft_amp_max_m", "m", "the largest deflection of the shaft's end, the disk centre's absolute |(x, y)| (with a "
     "flexible ring, relative orbit plus ring), over the run: what bends the shaft"),
    ("hold_start_s", "s", "motor run-up held at its speed target (hold_s): when the hold began (NaN if none)"),
    ("beyond_model_stop_s", "s", "stop_beyond_model_s: when the case stopped because its whirl, impact rate or ring's "
     "whirl had stayed above the model's frequency range in contact for that long; its window columns and labels "
     "are of that last stretch (win_start_s to t_final_s), the regime at its exit from the range (NaN: it did not "
     "stop so)"),
)
METRIC_NAMES = tuple(m[0] for m in METRICS)
N_METRICS = len(METRICS)
#: Flags kept as 1.0 / 0.0 / NaN (not judged): true / false / null in a map, which pandas reads as
#: its nullable boolean, and True / False / None in ``engine.simulate``'s row.
FLAG_METRICS = frozenset({"settled", "target_reached"})
(
    M_T_FINAL_S, M_N_ACCEPTED, M_N_REJECTED, M_N_RHS, M_N_JACOBIANS, M_IMPLICIT_STEPS,
    M_IMPLICIT_TIME_S, M_N_SWITCHES, M_AMP_MAX_M, M_AMP_MAX_TIME_S, M_AMP_MAX_SPEED_HZ,
    M_PEAK_AMP_M, M_PEAK_TIME_S, M_PEAK_SPEED_HZ, M_WIN_AMP_MAX_M, M_WIN_AMP_MEAN_M,
    M_WIN_AMP_RMS_M, M_CONTACT_FRACTION, M_N_IMPACTS, M_IMPACT_RATE_HZ, M_FN_MAX_N, M_FN_MEAN_N,
    M_PEN_MAX_M, M_FRICTION_ENERGY_J, M_WIN_CONTACT_FRACTION, M_WIN_N_IMPACTS, M_WIN_IMPACT_RATE_HZ,
    M_WIN_FN_MAX_N, M_WIN_FN_MEAN_N, M_WIN_PEN_MAX_M, M_WHIRL_SPEED_RAD_S, M_WHIRL_RATIO,
    M_WHIRL_FREQ_HZ, M_BACKWARD_FRACTION, M_SLIP_RATIO, M_SPEED_FINAL_HZ, M_SPEED_MEAN_HZ,
    M_TORQUE_MEAN_NM, M_TORQUE_MAX_NM, M_BACKWARD_ONSET_S, M_BACKWARD_REVS, M_TARGET_REACHED,
    M_WIN_START_S, M_SETTLED, M_T_SETTLED_S, M_SETTLE_SAVED_S, M_RING_AMP_MAX_M, M_WIN_RING_AMP_MEAN_M,
    M_WIN_RING_WHIRL_FREQ_HZ, M_SPEED_MAX_HZ, M_SPEED_DROP_MAX_HZ, M_SPEED_DROP_TIME_S, M_SPEED_TREND_HZ_S,
    M_TORSION_MAX_RAD, M_SHAFT_AMP_MAX_M, M_HOLD_START_S, M_BEYOND_MODEL_STOP_S,
) = range(N_METRICS)
check_indices(globals(), "M_", METRIC_NAMES)

# The running sums and state of the metrics, slots of ``acc``, then its two analysis windows.
N_RUN_ACC = 59
(
    A_TIME, A_CONTACT_TIME, A_FN_DT, A_IN_CONTACT, A_PEAK_FROZEN, A_FRICTION_POWER, A_OMEGA_C, A_PSI,
    A_ONSET_T, A_ONSET_PSI, A_PSI_LOW, A_WIN_SPEED, A_STOP_SPEED, A_STOP_T, A_ST_T0, A_ST_R_DT,
    A_ST_C_DT, A_ST_PSI0, A_ST_THETA0, A_PREV_R, A_PREV_C, A_PREV_W, A_PREV_T0, A_PREV_OK,
    A_AGREE_N, A_AGREE_T, A_SETTLED_T, A_PREV_PEN, A_PREV_FN, A_PREV_TORQUE, A_PREV_SLIP,
    A_SIMPSON_DT, A_SPEED_MAX, A_TREND_T0, A_TR_S0, A_TR_S1, A_TR_S2, A_TR_W0, A_TR_W1, A_HOLD_T0,
    # stop_beyond_model_s: the check under way (its start, and the run's sums there), the ring's
    # unwrapped angle, the stretch beyond the range (from where its window opened; -1: none), the
    # stop's time (-1: none), the limit last solved for each whirl direction, with its spin, and the
    # least and largest contact share and whirl of the stretch's spans; the lowest limit the case can
    # have (-1: not solved yet).
    A_CHK_T0, A_CHK_PSI0, A_CHK_IMPACTS0, A_CHK_CONTACT0, A_CHK_THETA0, A_CHK_RING_PSI0, A_CHK_RING_R_DT,
    A_RING_PSI, A_BEYOND_T, A_BEYOND_STOP, A_LIMIT_SPIN_BACKWARD, A_LIMIT_BACKWARD, A_LIMIT_SPIN_FORWARD,
    A_LIMIT_FORWARD, A_BEYOND_SHARE_LO, A_BEYOND_SHARE_HI, A_BEYOND_WHIRL_LO, A_BEYOND_WHIRL_HI, A_LIMIT_FLOOR,
) = range(N_RUN_ACC)

# An analysis window's sums and extremes: ``N_WINDOW`` slots of ``acc`` from its first (``W_<NAME>``
# from there).  The configured window is ``MAIN_WINDOW``; ``STOP_WINDOW`` is the one a case that has
# left the model's range keeps over the stretch it may stop on (``stop_beyond_model_s``), so the
# configured one stays whole for a case that returns into the range.
N_WINDOW = 20
(
    W_T0, W_STARTED, W_TIME, W_R_DT, W_R2_DT, W_CONTACT_TIME, W_FN_DT, W_PSI, W_BACKWARD_TIME,
    W_SLIP_DT, W_SLIP_TIME, W_THETA0, W_TORQUE_DT, W_RING_R_DT, W_RING_PSI, W_AMP_MAX, W_N_IMPACTS,
    W_FN_MAX, W_PEN_MAX, W_TORQUE_MAX,
) = range(N_WINDOW)
MAIN_WINDOW = N_RUN_ACC
STOP_WINDOW = MAIN_WINDOW + N_WINDOW
N_ACC = STOP_WINDOW + N_WINDOW

# The windows' offsets reach their kernels as typed values (``np.int64``), not literals: Numba would
# compile a kernel once for each literal offset.

#: stop_beyond_model_s: whether a case is beyond the model's range is checked on consecutive spans of
#: this share of the hold; the stretch it stops on starts at the end of the first span found beyond,
#: so a case stops after at least the hold and one span beyond the range.
STOP_CHECK_FRACTION = 0.2
#: A stretch beyond the range stops the case only where its motion is steady: its spans' contact shares
#: within this of each other and their whirls of one direction.  A case that leaves the range while
#: its bouncing closes into rolling contact (a contact share rising through 0.8 and 0.9 as it whirls
#: backward at a few hundred Hz) goes on until its contact has settled, so it is labelled by the
#: regime it stays in, not by the passage (on the rigid ring's map 302 of 1632 cells were, stopped on
#: the first stretch beyond the range).
STEADY_SHARE_SPREAD = 0.05
#: The limit a check holds a span against is solved again once the span's spin has moved by more than
#: this share from the one it was solved at (a run-up's); the stop itself is judged on the exact limit.
LIMIT_SPIN_TOLERANCE = 1e-3
#: The ring's whirl counts against the frequency range only where the ring moves by more than this
#: share of the gap (its mean displacement): a ring that barely moves rings at its own damped
#: frequency, which says nothing of the rig's motion.
RING_WHIRL_MIN_FRACTION = 0.02


@jit
def stop_speed(p, s):
    """The spin speed (rad/s) at which a run-up ends (``stop_speed_ratio`` x omega_c, or
    ``stop_speed_hz``); 0 for none."""
    if p[P_DRIVE] != DRIVE_MOTOR:
        return 0.0
    if s[S_STOP_SPEED_HZ] > 0.0:
        return TWO_PI * s[S_STOP_SPEED_HZ]
    if s[S_STOP_SPEED_RATIO] > 0.0:
        return s[S_STOP_SPEED_RATIO] * math.sqrt(p[P_K_B] / (p[P_M_D] + p[P_M_E]))
    return 0.0


@jit
def metrics_init(acc, out, y, p, s):
    """Reset ``acc`` and ``out`` for a run that starts at state ``y`` at t = 0."""
    acc[:] = 0.0
    out[:] = 0.0
    load = contact(y, p)
    acc[A_IN_CONTACT] = 1.0 if load.pen > 0.0 and p[P_RING] != 0.0 else 0.0
    acc[A_FRICTION_POWER] = load.power
    acc[A_PREV_PEN] = load.pen
    acc[A_PREV_FN] = load.f_n if acc[A_IN_CONTACT] != 0.0 else 0.0
    acc[A_PREV_TORQUE] = drive_torque_from_contact(y, p, load.q_theta, load.q_phi)
    acc[A_PREV_SLIP] = _slip(load.v_slip, y[I_OMEGA], p)
    acc[A_SIMPSON_DT] = SIMPSON_STEP_FRACTION * contact_time(contact_mass(p), TYPICAL_APPROACH_SPEED_M_S, p)
    acc[A_OMEGA_C] = math.sqrt(p[P_K_B] / (p[P_M_D] + p[P_M_E]))
    r = hypot(y[I_X], y[I_Y])
    out[M_AMP_MAX_M] = r
    out[M_TORSION_MAX_RAD] = abs(y[I_PHI])
    out[M_SHAFT_AMP_MAX_M] = _shaft_deflection(y, r)
    out[M_AMP_MAX_SPEED_HZ] = y[I_OMEGA] / TWO_PI
    out[M_PEAK_AMP_M] = r
    out[M_PEAK_SPEED_HZ] = y[I_OMEGA] / TWO_PI
    acc[A_STOP_SPEED] = stop_speed(p, s)
    acc[A_STOP_T] = math.inf
    acc[A_HOLD_T0] = -1.0  # no hold yet
    acc[A_SETTLED_T] = -1.0
    acc[A_ST_THETA0] = y[I_THETA]
    # The window opens at window_start_fraction of t_end_s; a run-up with a speed target opens it
    # earlier where its spin speed passes that fraction of the target (at a time not known in
    # advance), so a run-up that rub holds below the mark is judged on the last part of its run.
    acc[A_WIN_SPEED] = s[S_WINDOW_START_FRACTION] * acc[A_STOP_SPEED] if acc[A_STOP_SPEED] > 0.0 else -1.0
    _restart_window(acc, np.int64(MAIN_WINDOW), s[S_WINDOW_START_FRACTION] * s[S_T_END_S])
    if acc[MAIN_WINDOW + W_T0] <= 0.0:
        acc[MAIN_WINDOW + W_STARTED] = 1.0
        acc[MAIN_WINDOW + W_THETA0] = y[I_THETA]
    _restart_window(acc, np.int64(STOP_WINDOW), 0.0)
    acc[A_SPEED_MAX] = y[I_OMEGA] + y[I_PHIDOT]
    acc[A_TREND_T0] = (1.0 - TREND_FRACTION) * s[S_T_END_S]
    acc[A_CHK_THETA0] = y[I_THETA]  # every other sum of the first check starts at the run's 0
    acc[A_BEYOND_T] = -1.0
    acc[A_BEYOND_STOP] = -1.0
    acc[A_LIMIT_SPIN_BACKWARD] = -1.0  # no limit solved yet
    acc[A_LIMIT_SPIN_FORWARD] = -1.0
    acc[A_LIMIT_FLOOR] = -1.0


@hot
def _shaft_deflection(y, r):
    """The deflection of the shaft's end: the disk centre's absolute displacement, ``r`` (its radius,
    relative to a stator that does not move) where the stator does not move, else relative orbit plus
    stator at ``y``."""
    if y.shape[0] == N_STATE:
        return r
    return hypot(y[I_X] + y[I_STATOR_X], y[I_Y] + y[I_STATOR_Y])


@hot
def _slip(v_s, omega, p):
    """|v_s| over the disk's surface speed R_d theta' (0 where the disk does not spin forward)."""
    surface_speed = p[P_R_D_M] * omega
    return abs(v_s) / surface_speed if surface_speed > 0.0 else 0.0


@hot
def _crossing_share(a0, a1):
    """The part of a step on which a quantity, linear from a0 to a1, is > 0."""
    if a0 > 0.0 and a1 > 0.0:
        return 1.0
    if a0 <= 0.0 and a1 <= 0.0:
        return 0.0
    return a1 / (a1 - a0) if a1 > 0.0 else a0 / (a0 - a1)


@hot
def _radius_peak(y0, y1, r1, dt):
    """The largest R = |(x, y)| on the step, and where (0..1): a local maximum inside the step, on the
    cubic Hermite curves of x and y through their values and velocities at its ends, if the radial
    speed falls from > 0 to < 0 across it; else the step's end, where R is ``r1``.  Bisection on
    d(R^2)/ds."""
    x0, yy0, vx0, vy0 = y0[I_X], y0[I_Y], y0[I_VX] * dt, y0[I_VY] * dt
    x1, yy1, vx1, vy1 = y1[I_X], y1[I_Y], y1[I_VX] * dt, y1[I_VY] * dt
    if not (x0 * vx0 + yy0 * vy0 > 0.0 and x1 * vx1 + yy1 * vy1 < 0.0):
        return r1, 1.0
    lo, hi = 0.0, 1.0
    px = py = 0.0
    for _ in range(40):
        u = 0.5 * (lo + hi)
        h00, h10, h01, h11 = hermite_weights(u)
        d00 = 6.0 * u * u - 6.0 * u  # the basis' derivatives (that of h01 is -d00)
        d10 = 3.0 * u * u - 4.0 * u + 1.0
        d11 = 3.0 * u * u - 2.0 * u
        px = h00 * x0 + h10 * vx0 + h01 * x1 + h11 * vx1
        py = h00 * yy0 + h10 * vy0 + h01 * yy1 + h11 * vy1
        dx = d00 * x0 + d10 * vx0 - d00 * x1 + d11 * vx1
        dy = d00 * yy0 + d10 * vy0 - d00 * yy1 + d11 * vy1
        if px * dx + py * dy > 0.0:
            lo = u
        else:
            hi = u
    r = math.sqrt(px * px + py * py)
    return (r, 0.5 * (lo + hi)) if r > r1 else (r1, 1.0)


@hot
def metrics_update(acc, out, t0, y0, f0, t1, y1, f1, y_mid, p, s):
    """Fold the accepted step from (t0, y0) to (t1, y1) into the metrics; return True once the
    run is done before ``t_end_s`` (a run-up at its speed target and not held there, a settled
    case's window full, or a case that has stayed beyond the model's range for ``stop_beyond_model_s``).
    A run-up held at its target (``hold_s``) opens its window afresh there.

    ``f0``, ``f1``: the derivatives at the step's ends; ``y_mid``: scratch for the state at its
    middle, on their Hermite curve, where contact makes the quantities too curved for a trapezoid.
    """
    dt = t1 - t0
    _open_window_on_speed(acc, t0, y0, f0, t1, y1, f1)
    if p[P_DRIVE] != DRIVE_CONSTANT_SPEED:  # the disk's spin: the motor's own speed rings torsionally against it
        _runup_update(acc, out, t0, y0[I_OMEGA] + y0[I_PHIDOT], t1, y1[I_OMEGA] + y1[I_PHIDOT])
    r0 = math.sqrt(y0[I_X] * y0[I_X] + y0[I_Y] * y0[I_Y])
    r = math.sqrt(y1[I_X] * y1[I_X] + y1[I_Y] * y1[I_Y])
    load = contact(y1, p)
    pen = load.pen
    ring = p[P_RING] != 0.0
    stop_beyond = ring and s[S_STOP_BEYOND_MODEL_S] > 0.0  # a case without contact cannot leave the range
    moving = y1.shape[0] > N_STATE  # a stator with states of its own: a flexible ring
    r_ring, d_ring = _stator_update(acc, out, y0, y1, t1, moving, stop_beyond)
    in_contact = pen > 0.0 and ring
    was_in_contact = acc[A_IN_CONTACT] != 0.0
    onset = in_contact and not was_in_contact
    contact_share = _crossing_share(acc[A_PREV_PEN], pen) if ring else 0.0
    fn_end, torque, slip, fn_step, torque_step, slip_step = _step_means(acc, t0, y0, f0, t1, y1, f1, y_mid, p, load,
                                                                        in_contact, contact_share, dt)
    r_peak, at = _radius_peak(y0, y1, r, dt)
    t_peak = t0 + at * dt
    pen_peak = r_peak - p[P_GAP_M]
    _extremes_update(acc, out, y1, r, r_peak, t_peak, s)
    _contact_update(acc, out, load, in_contact, onset, contact_share, fn_step, pen_peak, ring, dt)
    d_psi = _whirl_update(acc, out, y0, y1, t1, load.power, dt)
    rolls = p[P_R_D_M] * y1[I_OMEGA] > 0.0
    _window_update(acc, np.int64(MAIN_WINDOW), t0, y0, t1, y1, d_psi, r0, r, r_peak, t_peak, pen_peak, pen, load.f_n,
                   in_contact, onset, contact_share, fn_step, slip_step, torque_step, torque, rolls, ring, moving,
                   r_ring, d_ring)
    if acc[A_BEYOND_T] >= 0.0:  # a stretch beyond the model's range: the window it may stop on
        _window_update(acc, np.int64(STOP_WINDOW), t0, y0, t1, y1, d_psi, r0, r, r_peak, t_peak, pen_peak, pen, load.f_n,
                       in_contact, onset, contact_share, fn_step, slip_step, torque_step, torque, rolls, ring, moving,
                       r_ring, d_ring)
    acc[A_PREV_PEN] = pen
    acc[A_PREV_FN] = fn_end
    acc[A_PREV_TORQUE] = torque
    acc[A_PREV_SLIP] = slip
    if s[S_SETTLE_WINDOW_S] > 0.0:
        _settle_update(acc, out, t1, y1, r, in_contact, dt, s)
    if stop_beyond and _beyond_update(acc, out, t1, y1, dt, moving, r_ring, d_ring, p, s):
        return True
    return _target_update(acc, out, t1, y1, s)


@hot(inline="always")
def _open_window_on_speed(acc, t0, y0, f0, t1, y1, f1):
    """A run-up's window opens where the spin speed passes its mark inside this step (on the step's
    Hermite curve), not at the step's end: the window would depend on the step size."""
    t_win = acc[MAIN_WINDOW + W_T0]
    if acc[A_WIN_SPEED] >= 0.0 and t_win > t0 and y1[I_OMEGA] >= acc[A_WIN_SPEED]:
        if y0[I_OMEGA] < acc[A_WIN_SPEED]:
            crossed = crossing_time(t0, y0[I_OMEGA], f0[I_OMEGA], t1, y1[I_OMEGA], f1[I_OMEGA], acc[A_WIN_SPEED])
        else:
            crossed = t0
        acc[MAIN_WINDOW + W_T0] = min(t_win, crossed)
        acc[A_WIN_SPEED] = -1.0


@hot(inline="always")
def _stator_update(acc, out, y0, y1, t1, moving, stop_beyond):
    """(its radius at the step's end, the angle its centre turned) of a moving stator, whose largest
    radius it keeps; (0, 0) for one that does not move.  The angle is short of half a turn, and only
    where a window or the stop will read it."""
    r_ring = d_ring = 0.0
    if moving:
        r_ring = hypot(y1[I_STATOR_X], y1[I_STATOR_Y])
        if r_ring > out[M_RING_AMP_MAX_M]:
            out[M_RING_AMP_MAX_M] = r_ring
        if stop_beyond or t1 > acc[MAIN_WINDOW + W_T0]:
            sx0, sy0, sx1, sy1 = y0[I_STATOR_X], y0[I_STATOR_Y], y1[I_STATOR_X], y1[I_STATOR_Y]
            d_ring = atan2(sx0 * sy1 - sy0 * sx1, sx0 * sx1 + sy0 * sy1)
    return r_ring, d_ring


@hot(inline="always")
def _step_means(acc, t0, y0, f0, t1, y1, f1, y_mid, p, load, in_contact, contact_share, dt):
    """(F_n, torque and slip at the step's end; their means over the step).  Trapezoids, but
    Simpson's rule with the midpoint on a long step in or next to contact, where F_n, the torque and
    the slip follow an impact's half wave (a few DOP853 steps)."""
    omega = y1[I_OMEGA]
    fn_end = load.f_n if in_contact else 0.0
    torque = drive_torque_from_contact(y1, p, load.q_theta, load.q_phi)
    slip = _slip(load.v_slip, omega, p)
    slip_start = acc[A_PREV_SLIP] if acc[A_IN_CONTACT] != 0.0 else slip  # the slip is not defined out of contact
    if contact_share > 0.0 and dt > acc[A_SIMPSON_DT]:
        hermite(t0, y0, f0, t1, y1, f1, 0.5 * (t0 + t1), y_mid)
        mid = contact(y_mid, p)
        fn_mid = mid.f_n if mid.pen > 0.0 else 0.0
        fn_step = (acc[A_PREV_FN] + 4.0 * fn_mid + fn_end) / 6.0
        torque_step = (acc[A_PREV_TORQUE] + 4.0 * drive_torque_from_contact(y_mid, p, mid.q_theta, mid.q_phi)
                       + torque) / 6.0
        slip_step = (slip_start + 4.0 * _slip(mid.v_slip, y_mid[I_OMEGA], p) + slip) / 6.0
    else:
        fn_step = 0.5 * (acc[A_PREV_FN] + fn_end) * contact_share  # F_n = 0 at a crossing
        torque_step = 0.5 * (acc[A_PREV_TORQUE] + torque)
        slip_step = 0.5 * (slip_start + slip)
    return fn_end, torque, slip, fn_step, torque_step, slip_step


@hot(inline="always")
def _extremes_update(acc, out, y1, r, r_peak, t_peak, s):
    """The run's largest radius (and when, and at what speed), the run-up's peak until it freezes,
    and what loads the shaft: its end's deflection (inside the step where the stator does not
    move) and its torsion, each at its largest."""
    omega = y1[I_OMEGA]
    speed_hz = omega / TWO_PI
    deflection = _shaft_deflection(y1, r_peak)
    if deflection > out[M_SHAFT_AMP_MAX_M]:
        out[M_SHAFT_AMP_MAX_M] = deflection
    if abs(y1[I_PHI]) > out[M_TORSION_MAX_RAD]:
        out[M_TORSION_MAX_RAD] = abs(y1[I_PHI])
    if r_peak > out[M_AMP_MAX_M]:
        out[M_AMP_MAX_M] = r_peak
        out[M_AMP_MAX_TIME_S] = t_peak
        out[M_AMP_MAX_SPEED_HZ] = speed_hz
    if acc[A_PEAK_FROZEN] == 0.0:
        if r_peak > out[M_PEAK_AMP_M]:
            out[M_PEAK_AMP_M] = r_peak
            out[M_PEAK_TIME_S] = t_peak
            out[M_PEAK_SPEED_HZ] = speed_hz
        elif omega > acc[A_OMEGA_C] and r < (1.0 - s[S_PEAK_DROP_FRACTION]) * out[M_PEAK_AMP_M]:
            acc[A_PEAK_FROZEN] = 1.0


@hot(inline="always")
def _contact_update(acc, out, load, in_contact, onset, contact_share, fn_step, pen_peak, ring, dt):
    """The run's contact time, F_n integral and extremes, and its impacts."""
    acc[A_TIME] += dt
    acc[A_CONTACT_TIME] += contact_share * dt
    acc[A_FN_DT] += fn_step * dt  # F_n = 0 out of contact: the step's mean over its whole length
    if in_contact and load.f_n > out[M_FN_MAX_N]:
        out[M_FN_MAX_N] = load.f_n
    if ring and pen_peak > out[M_PEN_MAX_M]:
        out[M_PEN_MAX_M] = pen_peak
    if onset:
        out[M_N_IMPACTS] += 1.0
    acc[A_IN_CONTACT] = 1.0 if in_contact else 0.0


@hot(inline="always")
def _whirl_update(acc, out, y0, y1, t1, power, dt):
    """The step's whirl angle (between successive positions, no atan2 branch cut), folded into the
    unwrapped angle and the backward stretch it may start; the friction's work.  Returns the angle."""
    x0, yy0, x1, yy1 = y0[I_X], y0[I_Y], y1[I_X], y1[I_Y]
    cross = x0 * yy1 - yy0 * x1
    dot = x0 * x1 + yy0 * yy1
    d_psi = atan2(cross, dot) if cross != 0.0 or dot != 0.0 else 0.0
    psi = acc[A_PSI] + d_psi
    acc[A_PSI] = psi
    if psi > acc[A_PSI_LOW] + ONSET_FORWARD_TOLERANCE_RAD:  # turned forward: any backward stretch starts anew
        acc[A_ONSET_T] = t1
        acc[A_ONSET_PSI] = psi
        acc[A_PSI_LOW] = psi
    elif psi < acc[A_PSI_LOW]:
        acc[A_PSI_LOW] = psi
    out[M_FRICTION_ENERGY_J] += 0.5 * (acc[A_FRICTION_POWER] + power) * dt
    acc[A_FRICTION_POWER] = power
    return d_psi


@hot(inline="always")
def _target_update(acc, out, t1, y1, s):
    """Whether the run is done: a run-up at its speed target and not held there (a held one opens
    its hold window), or the end its settling set."""
    if acc[A_STOP_SPEED] > 0.0 and y1[I_OMEGA] >= acc[A_STOP_SPEED] and acc[A_HOLD_T0] < 0.0:
        if s[S_HOLD_S] == 0.0:
            return True
        _open_hold_window(acc, out, t1, s)
    return t1 >= acc[A_STOP_T]


@hot
def _window_update(acc, w, t0, y0, t1, y1, d_psi, r0, r, r_peak, t_peak, pen_peak, pen, f_n, in_contact, onset,
                   contact_share, fn_step, slip_step, torque_step, torque, rolls, ring, moving, r_ring, d_ring):
    """Fold the part of the step from (t0, y0) to (t1, y1) that lies in the window whose record starts at
    ``acc[w]`` into its sums and extremes: the step's whirl angle ``d_psi``, radii ``r0``, ``r`` and
    largest radius ``r_peak`` (at ``t_peak``, penetration ``pen_peak``), its contact (``pen`` and ``f_n``
    at its end, ``contact_share`` of it in contact, an ``onset`` in it), its means (``fn_step``,
    ``slip_step``, ``torque_step``) and end torque, whether the disk spins forward (``rolls``), and a
    moving stator's radius ``r_ring`` at its end and turn ``d_ring``."""
    dt = t1 - t0
    t_win = acc[w + W_T0]
    dt_win = t1 - max(t0, t_win)
    if not dt_win > 0.0:
        return
    x0 = y0[I_X]
    yy0 = y0[I_Y]
    x1 = y1[I_X]
    yy1 = y1[I_Y]
    vx = y1[I_VX]
    vy = y1[I_VY]
    share = dt_win / dt
    d_psi_win = d_psi
    if share < 1.0:
        # The step the window opens in: the whirl and spin angles at the opening from the step's
        # Hermite curve, not a linear share of the step's angles (a long DOP853 step on a slow,
        # elliptic orbit put 1e-5 of error into the whirl ratio that way).
        h00, h10, h01, h11 = hermite_weights(1.0 - share)
        x_w = h00 * x0 + h10 * dt * y0[I_VX] + h01 * x1 + h11 * dt * vx
        y_w = h00 * yy0 + h10 * dt * y0[I_VY] + h01 * yy1 + h11 * dt * vy
        cross_w = x_w * yy1 - y_w * x1
        dot_w = x_w * x1 + y_w * yy1
        d_psi_win = atan2(cross_w, dot_w) if cross_w != 0.0 or dot_w != 0.0 else 0.0
    if acc[w + W_STARTED] == 0.0:
        acc[w + W_STARTED] = 1.0
        if share < 1.0:
            acc[w + W_THETA0] = (h00 * y0[I_THETA] + h10 * dt * y0[I_OMEGA] + h01 * y1[I_THETA]
                                 + h11 * dt * y1[I_OMEGA])
        else:
            acc[w + W_THETA0] = y0[I_THETA]
    acc[w + W_TIME] += dt_win
    # Simpson's rule with the midpoint of the step's Hermite curve: a trapezoid's error grows
    # with the step, and DOP853's and BDF's steps span a good part of a whirl.
    x_mid = 0.5 * (x0 + x1) + 0.125 * dt * (y0[I_VX] - vx)
    y_mid_ = 0.5 * (yy0 + yy1) + 0.125 * dt * (y0[I_VY] - vy)
    r2_mid = x_mid * x_mid + y_mid_ * y_mid_
    acc[w + W_R_DT] += (r0 + 4.0 * math.sqrt(r2_mid) + r) / 6.0 * dt_win
    acc[w + W_R2_DT] += (r0 * r0 + 4.0 * r2_mid + r * r) / 6.0 * dt_win
    if t_peak >= t_win and r_peak > acc[w + W_AMP_MAX]:
        acc[w + W_AMP_MAX] = r_peak
    elif r > acc[w + W_AMP_MAX]:
        acc[w + W_AMP_MAX] = r
    acc[w + W_PSI] += d_psi_win
    # psi' < 0 where x y' - y x' < 0, taken linear across the step.
    acc[w + W_BACKWARD_TIME] += _crossing_share(yy0 * y0[I_VX] - x0 * y0[I_VY], yy1 * vx - x1 * vy) * dt_win
    acc[w + W_CONTACT_TIME] += contact_share * dt_win
    acc[w + W_FN_DT] += fn_step * dt_win
    if in_contact:
        if f_n > acc[w + W_FN_MAX]:
            acc[w + W_FN_MAX] = f_n
        if rolls:
            acc[w + W_SLIP_DT] += slip_step * contact_share * dt_win
            acc[w + W_SLIP_TIME] += contact_share * dt_win
    if moving:  # its centre's radius (trapezoid) and the angle it turns through (as the disk's whirl)
        acc[w + W_RING_R_DT] += 0.5 * (hypot(y0[I_STATOR_X], y0[I_STATOR_Y]) + r_ring) * dt_win
        acc[w + W_RING_PSI] += share * d_ring
    if ring and t_peak >= t_win and pen_peak > acc[w + W_PEN_MAX]:
        acc[w + W_PEN_MAX] = pen_peak
    elif in_contact and pen > acc[w + W_PEN_MAX]:
        acc[w + W_PEN_MAX] = pen
    if onset:
        acc[w + W_N_IMPACTS] += 1.0
    acc[w + W_TORQUE_DT] += torque_step * dt_win
    if torque > acc[w + W_TORQUE_MAX]:
        acc[w + W_TORQUE_MAX] = torque


@hot
def _range_frequency(psi, n_impacts, d_theta, length, span, ring_psi, ring_r_dt, moving, gap):
    """(frequency, whirl, spin), Hz: what ``in_model_range`` holds against the model's limit, from a
    stretch's sums as a window keeps them (``engine.metrics.classify.range_frequency_hz``, term for term):
    the fastest of its |whirl| (``psi`` over its ``length``), its impact rate less one impact over its
    ``span`` (end less start), and its moving ring's |whirl| where the ring's mean displacement is more
    than ``RING_WHIRL_MIN_FRACTION`` of the ``gap``; the whirl (negative backward) and the mean spin
    (``d_theta`` over the length) that choose the limit."""
    whirl_hz = psi / length / TWO_PI
    spin_hz = d_theta / length / TWO_PI
    frequency = abs(whirl_hz)
    impacts = n_impacts / length - 1.0 / span
    if impacts > frequency:
        frequency = impacts
    if moving and ring_r_dt / length > RING_WHIRL_MIN_FRACTION * gap:
        frequency = max(frequency, abs(ring_psi / length / TWO_PI))
    return frequency, whirl_hz, spin_hz


@hot
def _span_limit(acc, p, spin_hz, whirl_hz):
    """The model's limit (Hz) for a check's span: the coupled mode at its spin for its whirl's direction
    (backward where it does not whirl forward), solved again only where the spin has moved by more
    than ``LIMIT_SPIN_TOLERANCE`` since it was last solved for that direction."""
    backward = not whirl_hz > 0.0
    at, limit = (A_LIMIT_SPIN_BACKWARD, A_LIMIT_BACKWARD) if backward else (A_LIMIT_SPIN_FORWARD, A_LIMIT_FORWARD)
    spin = abs(spin_hz)
    if not abs(spin - acc[at]) <= LIMIT_SPIN_TOLERANCE * max(spin, acc[at]):
        acc[limit] = case_mode_hz(p, spin, backward)
        acc[at] = spin
    return acc[limit]


@hot
def _limit_floor(acc, p):
    """The lowest limit (Hz) the case can have, solved once: at a constant speed the lower of its two
    modes there; a run-up or a controlled drive, whose spin moves between rest and its target (or the
    motor's no-load speed), the lowest of both modes at both ends, the modes splitting monotonically with
    spin (gyroscopics raise the forward one and lower the backward one).  A span whose frequency is below
    it is within the range without a mode solved for its own spin, which a run-up's would need at every
    span: 1.5-3 % of an in-range run-up's time."""
    if acc[A_LIMIT_FLOOR] < 0.0:
        if p[P_DRIVE] == DRIVE_CONSTANT_SPEED:
            fastest = slowest = p[P_SPEED_HZ]
        else:
            fastest = (acc[A_STOP_SPEED] if acc[A_STOP_SPEED] > 0.0 else max(NO_LOAD_SPEED, TWO_PI * p[P_SPEED_HZ])) / TWO_PI
            slowest = 0.0
        floor = math.inf
        spins = (fastest, slowest)
        for k in range(2 if slowest != fastest else 1):
            for direction in range(2):  # a computed flag: a literal True or False would compile the mode twice
                floor = min(floor, case_mode_hz(p, spins[k], direction == 0))
        acc[A_LIMIT_FLOOR] = floor if floor == floor else math.inf  # no mode found: no limit to be beyond
    return acc[A_LIMIT_FLOOR]


@hot
def _stop_window_beyond(acc, t1, y1, moving, p):
    """Whether the stretch ``STOP_WINDOW`` holds, up to (t1, y1), lies beyond the model's range as its row
    will judge it: its window's frequency above the exact limit at its mean spin."""
    w = STOP_WINDOW
    length = acc[w + W_TIME]
    if not length > 0.0:
        return False
    frequency, whirl_hz, spin_hz = _range_frequency(acc[w + W_PSI], acc[w + W_N_IMPACTS], y1[I_THETA] - acc[w + W_THETA0],
                                                    length, t1 - acc[w + W_T0], acc[w + W_RING_PSI],
                                                    acc[w + W_RING_R_DT], moving, p[P_GAP_M])
    return frequency > case_mode_hz(p, abs(spin_hz), not whirl_hz > 0.0)


@hot
def _beyond_update(acc, out, t1, y1, dt, moving, r_ring, d_ring, p, s):
    """``stop_beyond_model_s``: after the step ending at (t1, y1) (``dt`` long), whether the case stops.

    The run is checked on consecutive spans of ``STOP_CHECK_FRACTION`` of the hold.  A span in contact
    whose frequency (``_range_frequency`` of the span) is above the limit (``_span_limit``) is beyond;
    the end of the first span beyond opens ``STOP_WINDOW``.  A span that leaves the stretch unsteady
    (``_steady``: its motion changed) opens a new one at its end.  Once every span since has been beyond
    for the hold, the case stops where its window is beyond as its row will judge it and, at a set speed
    whose configured window has opened, that window so far agrees with it (``_windows_agree``); else the
    stretch goes on.  A span within the range ends the stretch.
    """
    acc[A_RING_PSI] += d_ring
    acc[A_CHK_RING_R_DT] += r_ring * dt
    span = t1 - acc[A_CHK_T0]
    hold = s[S_STOP_BEYOND_MODEL_S]
    if span < STOP_CHECK_FRACTION * hold:
        return False
    beyond = False
    share = (acc[A_CONTACT_TIME] - acc[A_CHK_CONTACT0]) / span
    whirl_hz = 0.0
    if share > 0.0:
        frequency, whirl_hz, spin_hz = _range_frequency(acc[A_PSI] - acc[A_CHK_PSI0], out[M_N_IMPACTS] - acc[A_CHK_IMPACTS0],
                                                        y1[I_THETA] - acc[A_CHK_THETA0], span, span,
                                                        acc[A_RING_PSI] - acc[A_CHK_RING_PSI0], acc[A_CHK_RING_R_DT],
                                                        moving, p[P_GAP_M])
        beyond = frequency > _limit_floor(acc, p) and frequency > _span_limit(acc, p, spin_hz, whirl_hz)
    stop = False
    if not beyond:
        acc[A_BEYOND_T] = -1.0
    elif acc[A_BEYOND_T] >= 0.0 and _steady(acc, share, whirl_hz):
        # The stretch goes on until its hold is full, its window is beyond as a whole and, once the
        # configured window has opened at a set speed, that window so far says what the stretch says.
        if (t1 - acc[A_BEYOND_T] >= hold and _stop_window_beyond(acc, t1, y1, moving, p)
                and (p[P_DRIVE] == DRIVE_MOTOR or _windows_agree(acc))):
            acc[A_BEYOND_STOP] = t1
            stop = True
    else:  # a stretch opens (again) here: the first beyond, or the motion changed within the stretch
        acc[A_BEYOND_T] = t1
        _restart_window(acc, np.int64(STOP_WINDOW), t1)
        acc[A_BEYOND_SHARE_LO] = acc[A_BEYOND_WHIRL_LO] = math.inf
        acc[A_BEYOND_SHARE_HI] = acc[A_BEYOND_WHIRL_HI] = -math.inf
    acc[A_CHK_T0] = t1
    acc[A_CHK_PSI0] = acc[A_PSI]
    acc[A_CHK_IMPACTS0] = out[M_N_IMPACTS]
    acc[A_CHK_CONTACT0] = acc[A_CONTACT_TIME]
    acc[A_CHK_THETA0] = y1[I_THETA]
    acc[A_CHK_RING_PSI0] = acc[A_RING_PSI]
    acc[A_CHK_RING_R_DT] = 0.0
    return stop


@hot
def _note_span(acc, share, whirl_hz):
    """A span of the stretch beyond the range: its contact share and whirl widen the stretch's bounds."""
    acc[A_BEYOND_SHARE_LO] = min(acc[A_BEYOND_SHARE_LO], share)
    acc[A_BEYOND_SHARE_HI] = max(acc[A_BEYOND_SHARE_HI], share)
    acc[A_BEYOND_WHIRL_LO] = min(acc[A_BEYOND_WHIRL_LO], whirl_hz)
    acc[A_BEYOND_WHIRL_HI] = max(acc[A_BEYOND_WHIRL_HI], whirl_hz)


@hot
def _steady(acc, share, whirl_hz):
    """Whether the stretch, with its last span (``share``, ``whirl_hz``), has been steady: its spans'
    contact shares within ``STEADY_SHARE_SPREAD`` and their whirls of one direction."""
    _note_span(acc, share, whirl_hz)
    one_way = acc[A_BEYOND_WHIRL_LO] > 0.0 or acc[A_BEYOND_WHIRL_HI] < 0.0
    return one_way and acc[A_BEYOND_SHARE_HI] - acc[A_BEYOND_SHARE_LO] <= STEADY_SHARE_SPREAD


@hot
def _windows_agree(acc):
    """Whether the configured window so far, where it has opened, describes the motion the stretch beyond
    the range does: contact shares within ``STEADY_SHARE_SPREAD``, whirls of one direction.  A case at a
    set speed that closes into rolling inside its window would otherwise be labelled by the rolling,
    where its window, run to its end, holds the passage and says so."""
    main, stop = MAIN_WINDOW, STOP_WINDOW
    if not acc[main + W_TIME] > 0.0:
        return True
    main_share = acc[main + W_CONTACT_TIME] / acc[main + W_TIME]
    stop_share = acc[stop + W_CONTACT_TIME] / acc[stop + W_TIME]
    one_way = (acc[main + W_PSI] > 0.0) == (acc[stop + W_PSI] > 0.0)
    return one_way and abs(main_share - stop_share) <= STEADY_SHARE_SPREAD


@hot
def _restart_window(acc, w, t_win):
    """Forget the sums and extremes of the window whose record starts at ``acc[w]``: it opens afresh at
    ``t_win``."""
    for i in range(w, w + N_WINDOW):
        acc[i] = 0.0
    acc[w + W_TORQUE_MAX] = -math.inf
    acc[w + W_T0] = t_win


@hot
def _open_hold_window(acc, out, t_hold, s):
    """A run-up reached its target at ``t_hold`` and is held there for ``hold_s``: it is judged on the
    hold, so the analysis window starts again, at ``window_start_fraction`` of the hold."""
    _restart_window(acc, np.int64(MAIN_WINDOW), t_hold + s[S_WINDOW_START_FRACTION] * s[S_HOLD_S])
    acc[A_WIN_SPEED] = -1.0
    acc[A_HOLD_T0] = t_hold


@hot
def _runup_update(acc, out, t0, omega0, t1, omega1):
    """A motor run-up's capture and trend: the spin speed's drops below its running maximum, and
    the least-squares sums of omega(t), linear across the step, over the trend's last part of the run
    (times from its start, so the sums do not cancel)."""
    mark0 = (1.0 - CAPTURE_DROP_FRACTION) * acc[A_SPEED_MAX]  # each end against the maximum up to it
    if omega1 > acc[A_SPEED_MAX]:
        acc[A_SPEED_MAX] = omega1
    drop = acc[A_SPEED_MAX] - omega1
    if drop > out[M_SPEED_DROP_MAX_HZ] * TWO_PI:
        out[M_SPEED_DROP_MAX_HZ] = drop / TWO_PI
    mark1 = (1.0 - CAPTURE_DROP_FRACTION) * acc[A_SPEED_MAX]
    out[M_SPEED_DROP_TIME_S] += _crossing_share(mark0 - omega0, mark1 - omega1) * (t1 - t0)
    a = max(t0, acc[A_TREND_T0])
    if t1 <= a:
        return
    w_a = omega0 + (omega1 - omega0) * (a - t0) / (t1 - t0)
    u_a, u_b = a - acc[A_TREND_T0], t1 - acc[A_TREND_T0]
    h = u_b - u_a
    u_m, w_m = 0.5 * (u_a + u_b), 0.5 * (w_a + omega1)
    acc[A_TR_S0] += h
    acc[A_TR_S1] += h * u_m
    acc[A_TR_S2] += h * (u_a * u_a + u_a * u_b + u_b * u_b) / 3.0
    acc[A_TR_W0] += h * w_m
    acc[A_TR_W1] += h * (u_a * w_a + 4.0 * u_m * w_m + u_b * omega1) / 6.0  # Simpson: exact for u omega(u)


@hot
def _settle_update(acc, out, t1, y1, r, in_contact, dt, s):
    """Close a settle window when it is full, compare it with the one before, and track the run
    of agreeing windows; with ``settle_stop``, open the analysis window where the motion settled, and
    put it back (and the stop off) if a later window disagrees."""
    window = s[S_SETTLE_WINDOW_S]
    acc[A_ST_R_DT] += r * dt
    if in_contact:
        acc[A_ST_C_DT] += dt
    length = t1 - acc[A_ST_T0]
    if length < window:
        return
    tol = s[S_SETTLE_TOLERANCE]
    mean_r = acc[A_ST_R_DT] / length
    share = acc[A_ST_C_DT] / length
    spin = y1[I_THETA] - acc[A_ST_THETA0]
    ratio = (acc[A_PSI] - acc[A_ST_PSI0]) / spin if spin != 0.0 else 0.0
    if acc[A_PREV_OK] != 0.0:
        agree = (abs(mean_r - acc[A_PREV_R]) <= tol * max(mean_r, acc[A_PREV_R])
                 and abs(share - acc[A_PREV_C]) <= tol
                 and abs(ratio - acc[A_PREV_W]) <= tol * max(abs(ratio), abs(acc[A_PREV_W]), 1.0))
        if agree:
            if acc[A_AGREE_N] == 0.0:
                acc[A_AGREE_T] = acc[A_PREV_T0]
            acc[A_AGREE_N] += 1.0
            if acc[A_AGREE_N] >= SETTLE_PAIRS and acc[A_SETTLED_T] < 0.0:
                acc[A_SETTLED_T] = acc[A_AGREE_T]
                if s[S_SETTLE_STOP] != 0.0 and t1 < acc[MAIN_WINDOW + W_T0]:  # the window opens on the settled motion
                    acc[MAIN_WINDOW + W_T0] = t1
                    acc[A_STOP_T] = t1 + 2.0 * window
        else:
            acc[A_AGREE_N] = 0.0
            acc[A_SETTLED_T] = -1.0  # settled only if it stays so
            if acc[A_STOP_T] < math.inf:
                # It had settled, and the early stop opened the window there; the motion moved on
                # within that window, so the stop is off and the window is the configured one again
                # (from now, if that has passed), judged as if it had never settled.
                acc[A_STOP_T] = math.inf
                _restart_window(acc, np.int64(MAIN_WINDOW), max(t1, s[S_WINDOW_START_FRACTION] * s[S_T_END_S]))
    acc[A_PREV_R] = mean_r
    acc[A_PREV_C] = share
    acc[A_PREV_W] = ratio
    acc[A_PREV_T0] = acc[A_ST_T0]
    acc[A_PREV_OK] = 1.0
    acc[A_ST_T0] = t1
    acc[A_ST_R_DT] = 0.0
    acc[A_ST_C_DT] = 0.0
    acc[A_ST_PSI0] = acc[A_PSI]
    acc[A_ST_THETA0] = y1[I_THETA]


@jit
def metrics_finalize(acc, out, t, y, n_accepted, n_rejected, n_rhs, p, s):
    """Turn the running sums into means and rates once the run has ended at (t, y): the window's columns
    those of the configured window, or, for a case stopped beyond the model's range, of the stretch it
    stopped on."""
    stopped = acc[A_BEYOND_STOP] >= 0.0
    w = STOP_WINDOW if stopped else MAIN_WINDOW
    out[M_BEYOND_MODEL_STOP_S] = acc[A_BEYOND_STOP] if stopped else math.nan
    out[M_T_FINAL_S] = t
    out[M_N_ACCEPTED] = n_accepted
    out[M_N_REJECTED] = n_rejected
    out[M_N_RHS] = n_rhs
    out[M_SPEED_FINAL_HZ] = y[I_OMEGA] / TWO_PI
    total = acc[A_TIME]
    if total > 0.0:
        out[M_CONTACT_FRACTION] = acc[A_CONTACT_TIME] / total
        out[M_IMPACT_RATE_HZ] = out[M_N_IMPACTS] / total
    if acc[A_CONTACT_TIME] > 0.0:
        out[M_FN_MEAN_N] = acc[A_FN_DT] / acc[A_CONTACT_TIME]
    _window_columns(acc, out, w, y)
    if acc[A_STOP_SPEED] > 0.0:
        out[M_TARGET_REACHED] = 1.0 if y[I_OMEGA] >= acc[A_STOP_SPEED] else 0.0
    else:
        out[M_TARGET_REACHED] = math.nan
    _settle_columns(acc, out, t, s)
    _stator_columns(acc, out, w, y)
    _drive_columns(acc, out, p, s)
    out[M_HOLD_START_S] = acc[A_HOLD_T0] if acc[A_HOLD_T0] >= 0.0 else math.nan
    revs = (acc[A_ONSET_PSI] - acc[A_PSI_LOW]) / TWO_PI
    out[M_BACKWARD_REVS] = revs
    out[M_BACKWARD_ONSET_S] = acc[A_ONSET_T] if revs >= s[S_ONSET_REVOLUTIONS] else math.nan


@hot
def _window_columns(acc, out, w, y):
    """The window's columns from the record at ``acc[w]``: its extremes, means and rates (NaN for
    a window that never opened), its start."""
    out[M_WIN_AMP_MAX_M] = acc[w + W_AMP_MAX]
    out[M_WIN_N_IMPACTS] = acc[w + W_N_IMPACTS]
    out[M_WIN_FN_MAX_N] = acc[w + W_FN_MAX]
    out[M_WIN_PEN_MAX_M] = acc[w + W_PEN_MAX]
    out[M_TORQUE_MAX_NM] = acc[w + W_TORQUE_MAX]
    win = acc[w + W_TIME]
    nan = math.nan
    if win > 0.0:
        out[M_WIN_AMP_MEAN_M] = acc[w + W_R_DT] / win
        out[M_WIN_AMP_RMS_M] = math.sqrt(acc[w + W_R2_DT] / win)
        out[M_WIN_CONTACT_FRACTION] = acc[w + W_CONTACT_TIME] / win
        out[M_WIN_IMPACT_RATE_HZ] = out[M_WIN_N_IMPACTS] / win
        out[M_WHIRL_SPEED_RAD_S] = acc[w + W_PSI] / win
        out[M_WHIRL_FREQ_HZ] = out[M_WHIRL_SPEED_RAD_S] / TWO_PI
        out[M_BACKWARD_FRACTION] = acc[w + W_BACKWARD_TIME] / win
        spin = (y[I_THETA] - acc[w + W_THETA0]) / win
        out[M_SPEED_MEAN_HZ] = spin / TWO_PI
        out[M_WHIRL_RATIO] = out[M_WHIRL_SPEED_RAD_S] / spin if spin != 0.0 else nan
        out[M_TORQUE_MEAN_NM] = acc[w + W_TORQUE_DT] / win
    else:
        for i in (M_WIN_AMP_MEAN_M, M_WIN_AMP_RMS_M, M_WHIRL_SPEED_RAD_S, M_WHIRL_FREQ_HZ,
                  M_WHIRL_RATIO, M_BACKWARD_FRACTION, M_SPEED_MEAN_HZ, M_TORQUE_MEAN_NM,
                  M_TORQUE_MAX_NM):
            out[i] = nan
    if acc[w + W_CONTACT_TIME] > 0.0:
        out[M_WIN_FN_MEAN_N] = acc[w + W_FN_DT] / acc[w + W_CONTACT_TIME]
    out[M_SLIP_RATIO] = acc[w + W_SLIP_DT] / acc[w + W_SLIP_TIME] if acc[w + W_SLIP_TIME] > 0.0 else nan
    if out[M_TORQUE_MAX_NM] == -math.inf:
        out[M_TORQUE_MAX_NM] = nan
    out[M_WIN_START_S] = acc[w + W_T0] if acc[w + W_STARTED] != 0.0 else nan


@hot
def _settle_columns(acc, out, t, s):
    """Whether and when the motion settled (``settle_window_s``), and the run time that saved."""
    if s[S_SETTLE_WINDOW_S] > 0.0:
        out[M_SETTLED] = 1.0 if acc[A_SETTLED_T] >= 0.0 else 0.0
        out[M_T_SETTLED_S] = acc[A_SETTLED_T] if acc[A_SETTLED_T] >= 0.0 else math.nan
        out[M_SETTLE_SAVED_S] = s[S_T_END_S] - t if acc[A_STOP_T] < math.inf and t < s[S_T_END_S] else 0.0
    else:
        out[M_SETTLED] = math.nan
        out[M_T_SETTLED_S] = math.nan
        out[M_SETTLE_SAVED_S] = 0.0


@hot
def _stator_columns(acc, out, w, y):
    """A moving stator's window means (NaN for one that does not move, or without a window)."""
    moving = y.shape[0] > N_STATE
    win = acc[w + W_TIME]
    if moving and win > 0.0:
        out[M_WIN_RING_AMP_MEAN_M] = acc[w + W_RING_R_DT] / win
        out[M_WIN_RING_WHIRL_FREQ_HZ] = acc[w + W_RING_PSI] / win / TWO_PI
    else:
        out[M_WIN_RING_AMP_MEAN_M] = math.nan
        out[M_WIN_RING_WHIRL_FREQ_HZ] = math.nan
    if not moving:
        out[M_RING_AMP_MAX_M] = math.nan


@hot
def _drive_columns(acc, out, p, s):
    """A run-up's fastest spin and its speed's trend over the last part of the run (NaN at a set speed)."""
    if p[P_DRIVE] != DRIVE_CONSTANT_SPEED:
        out[M_SPEED_MAX_HZ] = acc[A_SPEED_MAX] / TWO_PI
        s0 = acc[A_TR_S0]
        det = s0 * acc[A_TR_S2] - acc[A_TR_S1] * acc[A_TR_S1]
        # A trend needs most of the trend's part of the run: a run-up that stopped on its target
        # before then has none.
        if s0 >= 0.5 * TREND_FRACTION * s[S_T_END_S] and det > 0.0:
            out[M_SPEED_TREND_HZ_S] = (s0 * acc[A_TR_W1] - acc[A_TR_S1] * acc[A_TR_W0]) / det / TWO_PI
        else:
            out[M_SPEED_TREND_HZ_S] = math.nan
    else:
        for i in (M_SPEED_MAX_HZ, M_SPEED_DROP_MAX_HZ, M_SPEED_DROP_TIME_S, M_SPEED_TREND_HZ_S):
            out[i] = math.nan
