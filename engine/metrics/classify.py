"""Regime labels from the metrics, with documented, configurable thresholds.

Vectorised over a block: every function takes arrays with one entry per case.

whirl_direction
    ``forward`` if whirl_ratio > +whirl_ratio_min, ``backward`` if < -whirl_ratio_min,
    ``none`` otherwise (or when there is no window); ``diverged`` or ``failed`` for a case
    that did not end ok.
contact_regime
    ``no_contact`` if the window has no contact at all, ``full_rub`` if the disk is in
    contact at least ``full_rub_fraction`` of the window, ``impacting`` in between;
    ``diverged`` or ``failed`` for a case that did not end ok.
regime
    ``diverged`` (status diverged), ``failed`` (any other non-ok status), ``no_contact``,
    ``impacting``, ``forward_rub`` (full rub, forward or no net whirl), and, for a full rub
    whirling backward, ``backward_rolling`` when slip_ratio <= rolling_slip_max, else
    ``backward_slipping``.
pen_exceeded
    penetration > pen_flag_fraction x gap in the analysis window (the state the labels
    describe; over the whole run for a case that did not end ok, which may have no window):
    the penalty contact is outside its validity there.
valid, invalid_reason
    ``valid`` is false when a label cannot be trusted, and ``invalid_reason`` says why:
    ``penetration`` (``pen_exceeded``: whirl speed, force and amplitude then follow the
    contact stiffness), ``not_settled`` (``settle_window_s`` is set and the motion had not
    settled by the time the analysis window opened: the labels describe a transient),
    ``short`` (a run-up that ran out of ``t_end_s`` before its speed target while still
    accelerating: it may not have passed its resonance; one that rub holds is ``held``, a
    result) or ``failed`` (the solver gave up: no label at all); a
    later reason in that list overrides an earlier one.  Otherwise the
    reason is ``none``.  A diverged case is a result (the rotor broke loose), valid unless
    its penetration exceeded the limit on the way.
a stator's own limits
    each an ``invalid_reason`` after ``penetration``, named by the stator's module (its ``LIMITS``,
    ``engine.model.stator``): a metric of the run went above one of the stator's own fields.
in_model_range
    a flag of its own, beside ``valid``: the window's frequencies (``range_freq_hz``: its whirl, its
    impact rate less one impact over the window, and the ring's whirl where the ring moves by more
    than ``RING_WHIRL_MIN_FRACTION`` of the gap) lie at or below the highest frequency the planar
    model represents (``model_max_hz``, the shaft and disk's coupled mode at the case's spin and
    whirl direction, or the ``model_max_hz`` threshold where it is set).  The model has no tilt, no
    gyroscopics and no higher shaft mode: a cell above it describes the equations, not the rig.
    False for a case that did not end ok, and for one stopped beyond the range (``stop_beyond_model_s``:
    ``beyond_model_stop_s`` is its stop), whose labels are those of the stretch it stopped on.
within_rig_limits, rig_limit
    a nullable flag of its own: whether the rig's material bears the case (``engine.metrics.limits``:
    the shaft's torsional shear and bending stresses and the contact's peak pressure, each at its
    largest over the run, at most the stress at which the steel first yields); ``rig_limit`` names the
    limit broken (the furthest beyond), ``none``, or ``not_judged`` (null flag: ``material = none``,
    or a case whose solver failed).  A cell beyond a limit keeps its physics: the rig would have
    yielded on the way there.
runup_outcome
    ``none`` at constant speed; for a motor run-up ``reached`` (it ended on its speed target),
    ``held`` (it ran out of ``t_end_s`` below the target with its speed neither rising nor
    falling: over the last part of the run its trend is within ``held_trend_fraction`` of what
    the motor alone would give it there, |``speed_trend_hz_s``| < fraction x
    ``free_accel_hz_s``; rub holds the motor back, a Sommerfeld-type capture), ``short``
    (below the target with its speed still changing: accelerating, or still being dragged
    down), ``beyond_model`` (stopped beyond the model's frequency range, ``stop_beyond_model_s``: what
    it measured until then stands, and it is never ``short``), or ``no_target`` (a run-up without a
    speed target).
"""
from __future__ import annotations

import math

import numpy as np

from ..integrator.status import DIVERGED, OK
from .limits import RIG_LIMITS, drive_torque_ratio, model_frequency_limit_hz, rig_limits, strength_ratios
from ..model.motor import motor_torque_array
from ..model.params import NAMES
from ..model.stator.registry import STATORS
from ..model.rotor import (
    DRIVE_MOTOR,
    P_DRIVE,
    P_EX_M,
    P_EY_M,
    P_GAP_M,
    P_J,
    P_J_M,
    P_K_B,
    P_M_D,
    P_M_E,
    P_RING,
    P_TORQUE_SCALE,
)
from .online import (
    METRIC_NAMES,
    RING_WHIRL_MIN_FRACTION,
    M_BACKWARD_ONSET_S,
    M_BEYOND_MODEL_STOP_S,
    M_PEAK_SPEED_HZ,
    M_AMP_MAX_SPEED_HZ,
    M_PEN_MAX_M,
    M_SETTLED,
    M_SLIP_RATIO,
    M_T_SETTLED_S,
    M_TARGET_REACHED,
    M_WIN_START_S,
    M_WHIRL_RATIO,
    M_WIN_CONTACT_FRACTION,
    M_WIN_PEN_MAX_M,
    M_SPEED_FINAL_HZ,
    M_SPEED_TREND_HZ_S,
    M_WHIRL_FREQ_HZ,
    M_WIN_IMPACT_RATE_HZ,
    M_WIN_RING_WHIRL_FREQ_HZ,
    M_T_FINAL_S,
    M_WIN_RING_AMP_MEAN_M,
)

THRESHOLDS = {
    "whirl_ratio_min": (0.05, "|mean psi'/theta'| below this is no net whirl"),
    "full_rub_fraction": (0.95, "window contact share from which the contact is a full rub"),
    "rolling_slip_max": (0.10, "slip_ratio up to which a backward full rub counts as rolling"),
    "pen_flag_fraction": (0.5, "penetration / gap above which the contact model is flagged"),
    "held_trend_fraction": (0.05, "a run-up below its target whose speed changes by less than this share of the "
                            "motor's own acceleration (free_accel_hz_s) over the last part of its run is held"),
    "model_max_hz": (0.0, "the highest whirl or impact frequency the planar model represents, Hz; 0: the "
                     "model_max_hz column, computed from the shaft and the disk at each case's spin and whirl"),
}
DEFAULT_THRESHOLDS = {k: v[0] for k, v in THRESHOLDS.items()}
#: The values each threshold may take: a whirl ratio of 1 is synchronous whirl, a share or
#: a slip ratio beyond 1 could never be reached (or always would be), and a negative one
#: turns the label inside out.
THRESHOLD_RULES = {
    "whirl_ratio_min": (lambda v: 0.0 <= v < 1.0, "in [0, 1)"),
    "full_rub_fraction": (lambda v: 0.0 < v <= 1.0, "in (0, 1]"),
    "rolling_slip_max": (lambda v: 0.0 <= v <= 1.0, "in [0, 1]"),
    "pen_flag_fraction": (lambda v: 0.0 < v <= 1.0, "in (0, 1]"),
    "held_trend_fraction": (lambda v: 0.0 < v < 1.0, "in (0, 1)"),
    "model_max_hz": (lambda v: v >= 0.0, ">= 0"),
}

#: A case that did not end ``ok`` has no whirl or contact label of its own: all three labels
#: then say ``diverged`` (it broke loose) or ``failed`` (the solver gave up).
UNFINISHED = ("diverged", "failed")
WHIRL_DIRECTIONS = ("forward", "backward", "none", *UNFINISHED)
#: Every stator's own limits (``engine.model.stator``: reason, the metric, the field it must not exceed).
STATOR_LIMITS = tuple(dict.fromkeys(limit[0] for stator in STATORS for limit in stator.LIMITS))
INVALID_REASONS = ("none", "penetration", *STATOR_LIMITS, "not_settled", "short", "failed")
_unknown = [(stator.__name__, limit[1]) for stator in STATORS for limit in stator.LIMITS if limit[1] not in METRIC_NAMES]
if _unknown:
    raise ImportError(f"stator module {_unknown[0][0]}: a limit reads {_unknown[0][1]!r}, which is not a metric "
                      f"(engine.metrics.online)")
CONTACT_REGIMES = ("no_contact", "impacting", "full_rub", *UNFINISHED)
RUNUP_OUTCOMES = ("none", "reached", "held", "short", "beyond_model", "no_target")
#: Which of the rig's strength limits a case breaks (``engine.metrics.limits``).
RIG_LIMIT_REASONS = RIG_LIMITS
#: Labels that are flags with a third value, not judged: 1.0 / 0.0 / NaN in ``classify``'s answer, a
#: nullable boolean in a map and True / False / None from ``engine.simulate``.
NULLABLE_LABELS = frozenset({"within_rig_limits"})
REGIMES = (
    "no_contact", "impacting", "forward_rub", "backward_rolling", "backward_slipping",
    "diverged", "failed",
)

DERIVED = (
    ("omega_c_hz", "Hz", "the model's own critical speed sqrt(k_b / (m_d + m_e)) / 2pi"),
    ("peak_speed_ratio", "-", "peak_speed_hz / omega_c_hz"),
    ("amp_max_speed_ratio", "-", "amp_max_speed_hz / omega_c_hz"),
    ("pen_ratio", "-", "pen_max_m / gap_m"),
    ("backward_censored", "-", "true if backward whirl had not set in to stay by the end of the run "
     "(backward_onset_s is NaN): the onset time is right-censored at t_final_s"),
    ("model_max_hz", "Hz", "the highest frequency the planar model represents: the mode of the shaft and the disk "
     "together above the one the model keeps (a beam clamped at the motor, EI = k_b L^3 / 3, with the disk's mass and "
     "tilt inertia at its end), at the case's spin, for its whirl's direction (gyroscopics lower it for backward "
     "whirl, or no whirl, and raise it forward; docs/closed_forms.md, section 5); a frequency above it describes the "
     "equations, not the rig"),
    ("range_freq_hz", "Hz", "the frequency in_model_range holds against model_max_hz: the fastest of the window's "
     "|whirl|, its impact rate less one impact over the window (win_impact_rate_err_hz), and the ring's |whirl| where "
     "the ring moves (win_ring_amp_mean_m over 2 % of the gap)"),
    ("win_impact_rate_err_hz", "Hz", "one impact over the analysis window's length: how far the window's impact rate "
     "can be off because the window cut an impact cycle"),
    ("shaft_shear_ratio", "-", "the shaft's largest torsional shear stress, 16 k_t |phi| / (pi d^3) at "
     "torsion_max_rad, over the material's shear yield sigma_y / sqrt(3) (NaN with material = none)"),
    ("shaft_bending_ratio", "-", "the shaft's largest bending stress at the motor, 32 k_b R L / (pi d^3) at "
     "shaft_amp_max_m, over the yield strength"),
    ("contact_pressure_ratio", "-", "the line contact's largest peak (Hertz) pressure, sqrt(F E* / (pi R' b)) at "
     "fn_max_n, over 1.79 sigma_y, where the contact first yields beneath its surface"),
    ("drive_torque_ratio", "-", "the window's largest drive torque (torque_max_nm) over the paper's motor curve at the "
     "set speed (times torque_scale for the controlled drive and a held run-up): above 1 the paper's motor could not "
     "have held that speed; NaN for a run-up the motor's curve drives throughout"),
    ("free_accel_hz_s", "Hz/s", "motor run-up: the spin acceleration the motor alone would give the rotor at its "
     "final speed, T_m(theta') / (J_m + J + m_e e^2) / 2pi: what speed_trend_hz_s is judged against (NaN at "
     "constant speed)"),
)


def impact_rate_error_hz(OUT: np.ndarray) -> np.ndarray:
    """One impact over the analysis window's length (Hz): the window's impact rate is a count over it,
    and where it opens and closes can cut an impact cycle."""
    OUT = np.atleast_2d(OUT)
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1.0 / (OUT[:, M_T_FINAL_S] - OUT[:, M_WIN_START_S])


def range_frequency_hz(P: np.ndarray, OUT: np.ndarray) -> np.ndarray:
    """The frequency (Hz) ``in_model_range`` holds against the limit: the fastest of the window's |whirl|,
    its impact rate less one impact over the window (a rate within one impact of the limit is not decided
    by that impact), and the ring's |whirl| where the ring moves by more than ``RING_WHIRL_MIN_FRACTION``
    of the gap; a frequency that was not measured (NaN) does not count."""
    P, OUT = np.atleast_2d(P), np.atleast_2d(OUT)
    impacts = OUT[:, M_WIN_IMPACT_RATE_HZ] - impact_rate_error_hz(OUT)
    moves = OUT[:, M_WIN_RING_AMP_MEAN_M] > RING_WHIRL_MIN_FRACTION * P[:, P_GAP_M]
    ring = np.where(moves, np.abs(OUT[:, M_WIN_RING_WHIRL_FREQ_HZ]), np.nan)
    return np.fmax(np.fmax(np.abs(OUT[:, M_WHIRL_FREQ_HZ]), impacts), ring)


def free_acceleration_hz_s(P: np.ndarray, speed_hz: np.ndarray) -> np.ndarray:
    """The spin acceleration (Hz/s) of the rotor driven by its motor alone at ``speed_hz``: Newton's
    law for the rotor's spin, its unbalance as a point mass at e; NaN at constant speed."""
    P = np.atleast_2d(P)
    inertia = P[:, P_J_M] + P[:, P_J] + P[:, P_M_E] * (P[:, P_EX_M] ** 2 + P[:, P_EY_M] ** 2)
    motor = (P[:, P_DRIVE] == DRIVE_MOTOR) & (inertia > 0.0) & np.isfinite(speed_hz)
    torque = motor_torque_array(2.0 * math.pi * np.where(motor, speed_hz, 0.0), P[:, P_TORQUE_SCALE])
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(motor, torque / (inertia * 2.0 * math.pi), math.nan)


def critical_speed_hz(P: np.ndarray) -> np.ndarray:
    """The model's own critical speed (Hz) for each row of a parameter block."""
    P = np.atleast_2d(P)
    return np.sqrt(P[:, P_K_B] / (P[:, P_M_D] + P[:, P_M_E])) / (2.0 * math.pi)


def derived_columns(P: np.ndarray, OUT: np.ndarray) -> dict[str, np.ndarray]:
    """Ratios that need both the parameters and the metrics, named as in ``DERIVED``."""
    P = np.atleast_2d(P)
    OUT = np.atleast_2d(OUT)
    f_c = critical_speed_hz(P)
    return {
        "omega_c_hz": f_c,
        "peak_speed_ratio": OUT[:, M_PEAK_SPEED_HZ] / f_c,
        "amp_max_speed_ratio": OUT[:, M_AMP_MAX_SPEED_HZ] / f_c,
        "pen_ratio": OUT[:, M_PEN_MAX_M] / P[:, P_GAP_M],
        "backward_censored": np.isnan(OUT[:, M_BACKWARD_ONSET_S]),
        "model_max_hz": model_frequency_limit_hz(P, OUT),
        "range_freq_hz": range_frequency_hz(P, OUT),
        "win_impact_rate_err_hz": impact_rate_error_hz(OUT),
        **strength_ratios(P, OUT),
        "drive_torque_ratio": drive_torque_ratio(P, OUT),
        "free_accel_hz_s": free_acceleration_hz_s(P, OUT[:, M_SPEED_FINAL_HZ]),
    }


def check_thresholds(given) -> dict:
    """Validated threshold overrides (float values).

    Raises
    ------
    ValueError
        For an unknown name, a value that is not a finite number, or one out of its range;
        the message names the threshold and the value.
    """
    if not isinstance(given, dict):
        raise ValueError(f"thresholds must be a dict of {sorted(THRESHOLDS)}, got {given!r}")
    checked = {}
    for key, value in given.items():
        if key not in THRESHOLDS:
            raise ValueError(f"unknown classification threshold {key!r} (known: {', '.join(sorted(THRESHOLDS))})")
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"threshold {key!r} must be a number, got {value!r}")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        ok, rule = THRESHOLD_RULES[key]
        if not math.isfinite(number) or not ok(number):
            raise ValueError(f"threshold {key!r} must be {rule}, got {value!r}")
        checked[key] = number
    return checked


def stator_limits(P: np.ndarray, OUT: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """(reason, rows beyond it) of every registered stator's ``LIMITS``, each on its own rows: the
    metric ``OUT`` holds of the run above the stator's field in ``P``."""
    found = []
    for code, stator in enumerate(STATORS, start=1):
        rows = P[:, P_RING] == code
        for reason, metric, field in stator.LIMITS:
            found.append((reason, rows & (OUT[:, METRIC_NAMES.index(metric)] > P[:, NAMES.index(field)])))
    return found


def classify(P: np.ndarray, OUT: np.ndarray, status: np.ndarray, thresholds=None, derived=None) -> dict[str, np.ndarray]:
    """Label every case of a block.

    Parameters
    ----------
    P : ndarray, shape (n, N_PARAMS)
    OUT : ndarray, shape (n, N_METRICS)
    status : ndarray, shape (n,), int
    thresholds : dict, optional
        Overrides of ``DEFAULT_THRESHOLDS`` (``ValueError`` for a bad one, see ``check_thresholds``).
    derived : dict, optional
        The block's ``derived_columns``, where the caller has them already: the frequency range and the
        rig's strength are then not worked out again.

    Returns
    -------
    dict
        ``whirl_direction``, ``contact_regime``, ``regime``, ``invalid_reason``, ``runup_outcome``,
        ``rig_limit`` (object arrays of labels), ``pen_exceeded``, ``valid`` and ``in_model_range``
        (bool), and ``within_rig_limits`` (1.0 / 0.0 / NaN: not judged).
    """
    th = {**DEFAULT_THRESHOLDS, **check_thresholds(thresholds or {})}
    P = np.atleast_2d(P)
    OUT = np.atleast_2d(OUT)
    status = np.atleast_1d(status)
    ratio = OUT[:, M_WHIRL_RATIO]
    direction = np.full(len(ratio), "none", dtype=object)
    direction[ratio > th["whirl_ratio_min"]] = "forward"
    direction[ratio < -th["whirl_ratio_min"]] = "backward"

    share = OUT[:, M_WIN_CONTACT_FRACTION]
    contact = np.full(len(share), "impacting", dtype=object)
    contact[~(share > 0.0)] = "no_contact"
    contact[share >= th["full_rub_fraction"]] = "full_rub"

    regime = contact.copy()
    full = contact == "full_rub"
    backward = full & (direction == "backward")
    rolling = OUT[:, M_SLIP_RATIO] <= th["rolling_slip_max"]
    regime[full] = "forward_rub"
    regime[backward & rolling] = "backward_rolling"
    regime[backward & ~rolling] = "backward_slipping"
    for label in (direction, contact, regime):
        label[status != OK] = "failed"
        label[status == DIVERGED] = "diverged"

    penetration = np.where(status == OK, OUT[:, M_WIN_PEN_MAX_M], OUT[:, M_PEN_MAX_M])
    pen_exceeded = penetration > th["pen_flag_fraction"] * P[:, P_GAP_M]
    reason = np.full(len(status), "none", dtype=object)
    reason[pen_exceeded] = "penetration"
    for stator_reason, beyond in stator_limits(P, OUT):
        reason[beyond] = stator_reason
    judged = ~np.isnan(OUT[:, M_SETTLED])
    unsettled = judged & ((OUT[:, M_SETTLED] == 0.0) | ~(OUT[:, M_T_SETTLED_S] <= OUT[:, M_WIN_START_S]))
    reason[(status == OK) & unsettled] = "not_settled"
    outcome = runup_outcome(P, OUT, th["held_trend_fraction"])
    reason[(status == OK) & (outcome == "short")] = "short"
    reason[(status != OK) & (status != DIVERGED)] = "failed"
    derived = derived if derived is not None else derived_columns(P, OUT)
    limit = np.full(len(P), th["model_max_hz"]) if th["model_max_hz"] > 0.0 else derived["model_max_hz"]
    # No window, no frequency: nothing beyond it.  A case stopped beyond the range left it by the same limit.
    in_range = (status == OK) & ~(derived["range_freq_hz"] > limit) & ~stopped_beyond_model(OUT)
    within, rig_limit = rig_limits(derived, (status == OK) | (status == DIVERGED))
    return {
        "in_model_range": in_range,
        "within_rig_limits": within,
        "rig_limit": rig_limit,
        "runup_outcome": outcome,
        "valid": reason == "none",
        "invalid_reason": reason,
        "whirl_direction": direction,
        "contact_regime": contact,
        "regime": regime,
        "pen_exceeded": pen_exceeded,
    }


def runup_outcome(P: np.ndarray, OUT: np.ndarray, held_trend_fraction: float) -> np.ndarray:
    """``none``, ``reached``, ``held``, ``short`` or ``no_target`` for each case (see the module's
    docstring): a run-up below its target is held where its speed's trend over the last part of the
    run is below ``held_trend_fraction`` of the motor's own acceleration there."""
    P = np.atleast_2d(P)
    OUT = np.atleast_2d(OUT)
    motor = P[:, P_DRIVE] == DRIVE_MOTOR
    reached = OUT[:, M_TARGET_REACHED]
    free = free_acceleration_hz_s(P, OUT[:, M_SPEED_FINAL_HZ])
    trend = OUT[:, M_SPEED_TREND_HZ_S]
    outcome = np.full(len(P), "none", dtype=object)
    outcome[motor & np.isnan(reached)] = "no_target"
    outcome[motor & (reached == 1.0)] = "reached"
    below = motor & (reached == 0.0)
    # Held: neither rising nor still being dragged down.  No trend (a run that ended before its
    # last part) cannot show a capture: "short".
    held = below & (np.abs(trend) < held_trend_fraction * free)
    outcome[below] = "short"
    outcome[held] = "held"
    outcome[motor & stopped_beyond_model(OUT)] = "beyond_model"
    return outcome


def stopped_beyond_model(OUT: np.ndarray) -> np.ndarray:
    """Per row, whether the case stopped beyond the model's frequency range (``stop_beyond_model_s``): its
    stop's time, NaN where it did not stop (a stop comes after the hold, never at 0)."""
    return np.atleast_2d(OUT)[:, M_BEYOND_MODEL_STOP_S] > 0.0
