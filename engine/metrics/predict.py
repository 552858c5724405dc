"""Closed-form predictions of the model's steady states, beside every case (``pred_*``).

Derived in ``docs/closed_forms.md`` from the equations of motion, for the linear contact law
F_n = K_c p + C_c p' (``kelvin_voigt``; a law that is not linear there gives NaN).  Vectorised over a
parameter block like ``classify``: each function takes arrays with one row per case.

Here are the rotor's own: the free unbalance orbit (no ring, linear), of amplitude ``A(Omega) =
m_e e Omega^2 / |k_b - m1 Omega^2 + i c_b Omega|`` with ``m1 = m_d + m_e``, ``e = |(ex, ey)|``, and
the band of spin speeds in which ``A >= gap`` (the orbit can reach the ring at all), the pair of
roots of a quadratic in ``Omega^2``.  The contact states are each stator's own (its module's
``PREDICTED``, ``DEVIATIONS`` and ``predictions``, ``engine.model.stator``): ``predictions`` asks
every registered stator for its rows, and gives them the rows' contact (``ContactTerms``).

``deviations`` compares a case's simulated window metrics with the prediction of its own
regime (cases without contact with the free orbit, the others as each stator's ``DEVIATIONS``
say): a mismatch is a bug in one of the two, or a label that does not describe a steady state.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..integrator.status import OK
from ..model.contact.forces import stribeck_mu
from ..model.contact.registry import LAWS
from ..model.params import LAW_BASES, STATOR_BASES
from ..model.rotor import (
    DRIVE_CONSTANT_SPEED,
    FRICTION_STRIBECK,
    P_C_B,
    P_CONTACT_LAW,
    P_DRIVE,
    P_FRICTION,
    P_GAP_M,
    P_K_B,
    P_M_D,
    P_M_E,
    P_MU,
    P_RING,
    P_SPEED_HZ,
    unbalance_moment,
)
from ..model.stator.registry import STATORS
from .online import METRIC_NAMES

#: The rotor's own predictions: (name, unit, meaning).
ROTOR_PREDICTED = (
    ("pred_reach_lo_hz", "Hz", "lowest spin speed at which the free unbalance orbit (linear, no ring) reaches the gap; "
     "NaN if it never does"),
    ("pred_reach_hi_hz", "Hz", "highest such speed (inf if the orbit's high-speed radius m_e e / m1 exceeds the gap)"),
    ("pred_free_amp_m", "m", "radius of the free unbalance orbit at this speed (constant speed only)"),
)
#: The rotor's own deviations: (name, unit, meaning, the simulated metric, the predicted column, the regime).
ROTOR_DEVIATIONS = (
    ("dev_free_amp", "-", "win_amp_mean_m / pred_free_amp_m - 1 for a case ok without contact; NaN otherwise",
     "win_amp_mean_m", "pred_free_amp_m", "no_contact"),
)
#: Every deviation, the rotor's and then each stator's, in column order.
DEVIATIONS = ROTOR_DEVIATIONS + tuple(dev for stator in STATORS for dev in stator.DEVIATIONS)
#: Every ``pred_*`` and ``dev_*`` column: (name, unit, meaning), the predictions first.
PREDICTED = (ROTOR_PREDICTED + tuple(column for stator in STATORS for column in stator.PREDICTED)
             + tuple(dev[:3] for dev in DEVIATIONS))
PREDICTED_NAMES = tuple(p[0] for p in PREDICTED)
_unknown = [dev for dev in DEVIATIONS if dev[3] not in METRIC_NAMES]
if _unknown:
    raise ImportError(f"the deviation {_unknown[0][0]!r} compares {_unknown[0][3]!r}, which is not a metric "
                      f"(engine.metrics.online)")


def free_amplitude(P: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Radius (m) of the linear unbalance orbit without the ring at spin ``omega`` (rad/s)."""
    m1 = P[:, P_M_D] + P[:, P_M_E]
    stiffness, damping = P[:, P_K_B] - m1 * omega**2, P[:, P_C_B] * omega
    # sqrt(a^2 + b^2), which IEEE rounds the same on every machine (C's hypot is the library's own).
    return unbalance_moment(P) * omega**2 / np.sqrt(stiffness * stiffness + damping * damping)


def reach_band(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lowest, highest) spin speed (Hz) at which the free orbit's radius reaches the gap.

    ``A(Omega) = gap`` squared is ``a u^2 + b u + c = 0`` in ``u = Omega^2`` with
    ``a = gap^2 m1^2 - (m_e e)^2``, ``b = gap^2 (c_b^2 - 2 k_b m1)``, ``c = gap^2 k_b^2 > 0``.
    With ``a > 0`` the orbit reaches the gap between the two positive roots, or never; with
    ``a <= 0`` it reaches it above the one positive root, for ever.
    """
    gap = P[:, P_GAP_M]
    m1 = P[:, P_M_D] + P[:, P_M_E]
    k, c_b = P[:, P_K_B], P[:, P_C_B]
    a = gap**2 * m1**2 - unbalance_moment(P) ** 2
    b = gap**2 * (c_b**2 - 2.0 * k * m1)
    c = gap**2 * k**2
    disc = b * b - 4.0 * a * c
    reaches = (disc >= 0) & ((a <= 0) | (b < 0))  # a > 0 needs b < 0 for positive roots
    root = np.sqrt(np.where(reaches, disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        # The smaller root as 2c / (-b + sqrt(disc)): no cancellation when a is small, and
        # for a <= 0 it is the one positive root.
        lo = np.where(reaches, 2.0 * c / (-b + root), np.nan)
        hi = np.where(reaches & (a > 0), (-b + root) / (2.0 * a), np.where(reaches, np.inf, np.nan))
    to_hz = 1.0 / (2.0 * math.pi)
    return np.sqrt(lo) * to_hz, np.sqrt(hi) * to_hz


def linear_contact(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the contact's (K_c, C_c) where its law is the linear F_n = K_c p + C_c p' (each law's
    ``linear_coefficients``; NaN where it is not, which makes the predictions that need it NaN)."""
    k_c, c_c = np.full(len(P), np.nan), np.full(len(P), np.nan)
    for code, law in enumerate(LAWS):
        rows = P[:, P_CONTACT_LAW] == code
        if rows.any():
            k_c[rows], c_c[rows] = law.linear_coefficients(P[rows], LAW_BASES[code])
    return k_c, c_c


class ContactTerms(NamedTuple):
    """What a stator's closed forms take of the contact, per row of the block they are given: the
    linear law's coefficients (``linear_contact``; NaN where the law is not linear) and the
    friction law (``friction``)."""

    k_c: np.ndarray
    c_c: np.ndarray

    @staticmethod
    def friction(P: np.ndarray, v_slip: np.ndarray) -> np.ndarray:
        """The friction coefficient at slip speed ``v_slip``: mu, or the Stribeck curve's value there
        (the contact's own ``stribeck_mu``, row by row: the Stribeck rows of a block are few)."""
        mu = P[:, P_MU].astype(float)
        for i in np.flatnonzero((P[:, P_FRICTION] == FRICTION_STRIBECK) & np.isfinite(v_slip)):
            mu[i] = stribeck_mu(v_slip[i], P[i])[0]
        return mu


def contact_terms(P: np.ndarray) -> ContactTerms:
    """The rows' ``ContactTerms``."""
    return ContactTerms(*linear_contact(P))


def closed_form_inputs(P: np.ndarray, stator) -> tuple[int, ContactTerms]:
    """``(base, contact)`` for a stator module's closed forms on rows of that stator: where its fields
    start in the parameter vector, and the rows' contact."""
    return STATOR_BASES[STATORS.index(stator) + 1], contact_terms(P)


def predictions(P: np.ndarray) -> dict[str, np.ndarray]:
    """The ``pred_*`` columns of a parameter block; NaN where a prediction does not apply (a run-up
    has no one speed; without the ring there is no contact state; a stator's own are of its rows)."""
    P = np.atleast_2d(P)
    constant = P[:, P_DRIVE] == DRIVE_CONSTANT_SPEED
    omega = np.where(constant, 2.0 * math.pi * P[:, P_SPEED_HZ], np.nan)
    lo, hi = reach_band(P)
    columns = {"pred_reach_lo_hz": lo, "pred_reach_hi_hz": hi, "pred_free_amp_m": free_amplitude(P, omega)}
    for code, stator in enumerate(STATORS, start=1):
        own = {name: np.full(len(P), np.nan) for name, _, _ in stator.PREDICTED}
        rows = np.flatnonzero(P[:, P_RING] == code)
        if len(rows):
            Q = P[rows]
            for name, values in stator.predictions(Q, STATOR_BASES[code], omega[rows], contact_terms(Q)).items():
                own[name][rows] = values
        columns.update(own)
    return columns


def deviations(pred: dict, OUT: np.ndarray, status: np.ndarray, regime) -> dict[str, np.ndarray]:
    """The ``dev_*`` columns: simulated over predicted, minus 1, for the cases whose regime
    the prediction describes (``DEVIATIONS``); NaN for the others."""
    OUT = np.atleast_2d(OUT)
    regime = np.asarray(regime, dtype=object)
    ok = np.atleast_1d(status) == OK
    columns = {}
    with np.errstate(divide="ignore", invalid="ignore"):
        for name, _, _, metric, predicted, label in DEVIATIONS:
            where = ok & (regime == label)
            columns[name] = np.where(where, OUT[:, METRIC_NAMES.index(metric)] / pred[predicted] - 1.0, np.nan)
    return columns


def predicted_columns(P: np.ndarray, OUT: np.ndarray, status, regime) -> dict[str, np.ndarray]:
    """Every ``pred_*`` and ``dev_*`` column of a block, in ``PREDICTED`` order.

    Where extreme (but valid) parameters overflow a closed form's arithmetic, its value comes
    out NaN or inf as IEEE arithmetic gives it, without a warning on the user's terminal."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        pred = predictions(P)
        columns = {**pred, **deviations(pred, OUT, status, regime)}
    return {name: columns[name] for name in PREDICTED_NAMES}
