"""Closed-form predictions of the model's steady states, beside every case (``pred_*``).

Derived in ``docs/closed_forms.md`` from the equations of motion, for the linear contact law
F_n = K_c p + C_c p' (``kelvin_voigt``; a law that is not linear there gives NaN).  Vectorised over a
parameter block like ``classify``: each function takes arrays with one row per case.

* The free unbalance orbit (no ring, linear): amplitude ``A(Omega) = m_e e Omega^2 /
  |k_b - m1 Omega^2 + i c_b Omega|`` with ``m1 = m_d + m_e``, ``e = |(ex, ey)|``; the band of
  spin speeds in which ``A >= gap`` (the orbit can reach the ring at all) is the pair of roots
  of a quadratic in ``Omega^2``.
* Steady backward rolling without slip against the compliant ring, at constant spin
  ``Omega``: radius ``R`` from ``(K_c + k_b) R^2 - K_c gap R - m1 R_d^2 Omega^2 = 0``, whirl
  speed ``psi' = -R_d Omega / R``, normal force ``F_n = K_c (R - gap)``; rolling needs a
  friction coefficient of at least ``c_b R |psi'| / F_n`` to hold it against the shaft's
  damping.

``deviations`` compares a case's simulated window metrics with the prediction of its own
regime (rolling cases with the rolling state, cases without contact with the free orbit):
a mismatch is a bug in one of the two, or a label that does not describe a steady state.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import entry, jit
from ..integrator.status import OK
from ..model.params import (
    DRIVE_CONSTANT_SPEED,
    P_C_B,
    P_DRIVE,
    P_EX_M,
    P_EY_M,
    P_GAP_M,
    P_K_B,
    P_M_D,
    P_M_E,
    P_MU,
    P_R_D_M,
    P_RING,
    P_SPEED_HZ,
)
from ..model.params import (
    CONTACT_PAPER,
    FRICTION_STRIBECK,
    LAW_BASES,
    P_C_S,
    P_CONTACT_LAW,
    P_CONTACT_MODEL,
    P_FRICTION,
    P_K_S,
    P_M_S,
    P_V_EPS_M_S,
    RING_FIXED,
    RING_FLEXIBLE,
)
from ..model.contact.registry import LAWS
from ..model.contact.forces import stribeck_mu
from .online import M_WHIRL_FREQ_HZ, M_WHIRL_RATIO, M_WIN_AMP_MEAN_M, M_WIN_FN_MEAN_N, M_WIN_RING_AMP_MEAN_M

PREDICTED = (
    ("pred_reach_lo_hz", "Hz", "lowest spin speed at which the free unbalance orbit (linear, no ring) reaches the gap; "
     "NaN if it never does"),
    ("pred_reach_hi_hz", "Hz", "highest such speed (inf if the orbit's high-speed radius m_e e / m1 exceeds the gap)"),
    ("pred_free_amp_m", "m", "radius of the free unbalance orbit at this speed (constant speed only)"),
    ("pred_roll_radius_m", "m", "radius of steady backward rolling without slip on the compliant ring at this speed"),
    ("pred_roll_whirl_ratio", "-", "its whirl ratio -R_d / R"),
    ("pred_roll_fn_n", "N", "its normal force K_c (R - gap)"),
    ("pred_roll_mu_min", "-", "the least friction coefficient that holds it against the shaft's damping, "
     "c_b R |psi'| / F_n"),
    ("pred_fwd_rub_radius_m", "m", "radius of synchronous forward full annular rub at this speed and friction "
     "(NaN where that fixed point does not exist)"),
    ("pred_fwd_rub_fn_n", "N", "its normal force K_c (R - gap)"),
    ("pred_fwd_rub_mu_max", "-", "the friction coefficient above which that fixed point is unstable (linearised "
     "translational motion in the frame turning with the unbalance); inf if stable up to mu = 2"),
    ("pred_fwd_rub_growth_per_s", "1/s", "the largest real part of that linearised motion's eigenvalues at the "
     "cell's own mu: negative where the forward rub is stable, else how fast a disturbance of it grows "
     "(e-folding time 1 / growth); NaN where the fixed point does not exist"),
    ("pred_whip_hz", "Hz", "flexible ring: whirl frequency of the steady slipping backward whirl of rotor and ring "
     "together (dry whip), negative (backward): the root of Im G + mu Re G = 0 between the lower natural "
     "frequency and Black's sqrt((k_b + k_s)/(m1 + m_s)), G the sum of rotor and ring compliances; NaN where "
     "the ring is fixed or there is no friction"),
    ("pred_whip_fn_n", "N", "its normal force; NaN where the contact is too compliant to hold that whirl"),
    ("pred_whip_orbit_m", "m", "the disk centre's orbit radius in it (absolute, about the ring's rest position)"),
    ("pred_whip_ring_orbit_m", "m", "the ring's orbit radius in it"),
    ("pred_whip_pen_ratio", "-", "its penetration F_n / K_c over the gap"),
    ("pred_whip_slip", "-", "its slip ratio 1 - (gap + penetration) |psi'| / (R_d Omega) at this speed (constant "
     "speed only; NaN where that is <= 0: the disk would roll, not slip)"),
    ("pred_whip_growth_per_s", "1/s", "the largest real part of the linearised motion's eigenvalues about it "
     "(rotor and ring, in the frame turning with the whirl, the turning itself left out): negative where the "
     "dry whip is stable, an attractor"),
    ("dev_free_amp", "-", "win_amp_mean_m / pred_free_amp_m - 1 for a case ok without contact; NaN otherwise"),
    ("dev_roll_radius", "-", "win_amp_mean_m / pred_roll_radius_m - 1 for a case rolling backward; NaN otherwise"),
    ("dev_roll_whirl_ratio", "-", "whirl_ratio / pred_roll_whirl_ratio - 1 for a case rolling backward"),
    ("dev_roll_fn", "-", "win_fn_mean_n / pred_roll_fn_n - 1 for a case rolling backward"),
    ("dev_fwd_rub_fn", "-", "win_fn_mean_n / pred_fwd_rub_fn_n - 1 for a case in forward full rub; NaN otherwise"),
    ("dev_whip_hz", "-", "whirl_freq_hz / pred_whip_hz - 1 for a case slipping backward on a flexible ring; NaN "
     "otherwise"),
    ("dev_whip_ring_orbit", "-", "win_ring_amp_mean_m / pred_whip_ring_orbit_m - 1 for the same cases"),
)
PREDICTED_NAMES = tuple(p[0] for p in PREDICTED)


def unbalance_moment(P: np.ndarray) -> np.ndarray:
    """m_e e (kg m) of each row."""
    return P[:, P_M_E] * np.hypot(P[:, P_EX_M], P[:, P_EY_M])


def free_amplitude(P: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Radius (m) of the linear unbalance orbit without the ring at spin ``omega`` (rad/s)."""
    m1 = P[:, P_M_D] + P[:, P_M_E]
    return unbalance_moment(P) * omega**2 / np.hypot(P[:, P_K_B] - m1 * omega**2, P[:, P_C_B] * omega)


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


def rolling_state(P: np.ndarray, omega: np.ndarray) -> dict[str, np.ndarray]:
    """Steady backward rolling without slip at spin ``omega`` (rad/s): radius, whirl ratio,
    normal force and the least friction coefficient that holds it."""
    m1 = P[:, P_M_D] + P[:, P_M_E]
    k_c, k_b, gap, r_d = linear_contact(P)[0], P[:, P_K_B], P[:, P_GAP_M], P[:, P_R_D_M]
    inertia = m1 * r_d**2 * omega**2
    # R = [K_c gap + sqrt((K_c gap)^2 + 4 (K_c + k_b) I)] / (2 (K_c + k_b)), scaled by K_c gap so
    # that no term overflows for a stiff ring.
    stiffer = (k_c + k_b) / k_c
    radius = gap / (2.0 * stiffer) * (1.0 + np.sqrt(1.0 + 4.0 * stiffer * inertia / (k_c * gap**2)))
    whirl = -r_d * omega / radius
    f_n = k_c * (radius - gap)
    with np.errstate(divide="ignore", invalid="ignore"):
        mu_min = P[:, P_C_B] * radius * np.abs(whirl) / f_n
    return {"radius": radius, "whirl_ratio": -r_d / radius, "fn": f_n, "mu_min": mu_min}


class ForwardRub(NamedTuple):
    """Synchronous forward full annular rub, per row (``forward_rub``)."""

    radius: np.ndarray  #: the fixed point's radius (m), the larger root beyond the gap; NaN if none
    radius_lower: np.ndarray  #: the smaller root, where it too lies beyond the gap (a saddle); else NaN
    fn: np.ndarray  #: the normal force K_c (R - gap) at ``radius`` (N)
    jac: np.ndarray  #: (n, 4, 4) linearised motion at the chosen root, state (Re w, Im w, Re w', Im w')
    exists: np.ndarray  #: whether the chosen root exists (where not, ``jac`` is of a made-up point at 1 m)
    stable: np.ndarray  #: 1.0 stable, 0.0 unstable, NaN missing: the Routh-Hurwitz verdict on ``jac``
    mu_max: np.ndarray  #: the friction limit of stability (``forward_rub_mu_max``); NaN unless asked


def forward_rub(P: np.ndarray, omega: np.ndarray, mu=None, root: str = "radius", mu_max: bool = False,
                contact=None, mu_top: float = 2.0, rounds: int = 30) -> ForwardRub:
    """Synchronous forward full annular rub at spin ``omega`` (rad/s), per row, in one compiled pass.

    The disk centre whirls forward with the unbalance at a radius R > gap, pressed on the ring,
    friction mu F_n against the (forward) slip.  In the frame turning with the unbalance the balance is

        [(k_b - m1 Omega^2) R + F_n]^2 + [c_b Omega R + mu F_n]^2 = (m_e e Omega^2)^2,   F_n = K_c (R - gap),

    a quadratic in R; its larger root above the gap is the fixed point.  ``mu``: the friction
    coefficient per row (default: the rows' own); ``root`` = ``"radius_lower"`` linearises about
    the smaller root; ``mu_max`` also bisects for the friction limit; ``contact``: the rows'
    ``linear_contact``, if already worked out."""
    if root not in ("radius", "radius_lower"):
        raise ValueError(f"root must be 'radius' or 'radius_lower', got {root!r}")
    k_c, c_c = contact or linear_contact(P)
    rows = np.column_stack(np.broadcast_arrays(omega, P[:, P_M_D] + P[:, P_M_E], P[:, P_C_B], P[:, P_K_B],
                                               unbalance_moment(P), k_c, c_c, P[:, P_GAP_M],
                                               P[:, P_MU] if mu is None else mu)).astype(np.float64)
    out, jac = np.empty((len(P), 6)), np.empty((len(P), 4, 4))
    entry(_forward_rub_rows)(rows, root == "radius_lower", float(mu_top), int(rounds) if mu_max else -1, out, jac)
    return ForwardRub(out[:, 0], out[:, 1], out[:, 2], jac, out[:, 3] == 1.0, out[:, 4], out[:, 5])


def forward_rub_state(P: np.ndarray, omega: np.ndarray, contact=None) -> dict[str, np.ndarray]:
    """The forward-rub fixed point at the rows' own mu (``forward_rub``): radius, normal force and
    the smaller root."""
    rub = forward_rub(P, omega, contact=contact)
    return {"radius": rub.radius, "fn": rub.fn, "radius_lower": rub.radius_lower}


@jit
def _rub_roots(omega, m1, c_b, k_b, unbalance, k_c, gap, mu):
    """(larger, smaller) root R > gap of the forward-rub balance (``forward_rub``), NaN where a root
    is complex or inside the gap.  The smaller, where it too lies beyond the gap (at 4 Hz and
    0.9 mm, say), is a saddle: docs/closed_forms.md, section 3."""
    # (a1 R - k_c gap)^2 + (c1 R - mu k_c gap)^2 = force^2, scaled by k_c^2 so nothing overflows.
    a1 = (k_b - m1 * omega**2 + k_c) / k_c
    c1 = (c_b * omega + mu * k_c) / k_c
    f = unbalance * omega**2 / k_c
    qa = a1**2 + c1**2
    qb = -2.0 * gap * (a1 + c1 * mu)
    qc = gap**2 * (1.0 + mu**2) - f**2
    disc = qb**2 - 4.0 * qa * qc
    if not disc >= 0.0:
        return math.nan, math.nan
    root = math.sqrt(disc)
    upper, lower = (-qb + root) / (2.0 * qa), (-qb - root) / (2.0 * qa)
    return (upper if upper > gap else math.nan), (lower if lower > gap else math.nan)


@jit
def _rub_acceleration(wx, wy, vx, vy, omega, m1, c_b, k_b, k_c, c_c, gap, mu, fx, fy):
    """Disk-centre acceleration (x, y) in the frame turning at ``omega`` with the unbalance, at
    position ``(wx, wy)`` and velocity ``(vx, vy)`` in that frame, in contact with friction along -t
    (a forward slip), under the unbalance force ``(fx, fy)``.  Written in real arithmetic: Numba
    compiles complex division and abs into several times the code."""
    r = math.hypot(wx, wy)
    nx, ny = wx / r, wy / r
    r_dot = (wx * vx + wy * vy) / r
    f_n = k_c * (r - gap) + c_c * r_dot
    # contact -F_n (1 + i mu) n, the shaft's damping c_b (v + i Omega w), the frame's -2 i Omega v + Omega^2 w
    ax = (fx - f_n * (nx - mu * ny) - c_b * (vx - omega * wy) - k_b * wx) / m1 + 2.0 * omega * vy + omega**2 * wx
    ay = (fy - f_n * (ny + mu * nx) - c_b * (vy + omega * wx) - k_b * wy) / m1 - 2.0 * omega * vx + omega**2 * wy
    return ax, ay


@jit
def _rub_jacobian(omega, m1, c_b, k_b, unbalance, k_c, c_c, gap, mu, lower, jac):
    """Write the linearised forward-rub motion at its fixed point (the smaller root if ``lower``)
    into ``jac`` (4 x 4, central differences); return whether the fixed point exists."""
    upper, small = _rub_roots(omega, m1, c_b, k_b, unbalance, k_c, gap, mu)
    radius = small if lower else upper
    exists = math.isfinite(radius) and math.isfinite(c_c)
    w0 = radius if exists else 1.0  # on the x axis of the turning frame
    # At the fixed point the unbalance supplies exactly what the rest needs: its force, rotated so.
    fx, fy = _rub_acceleration(w0, 0.0, 0.0, 0.0, omega, m1, c_b, k_b, k_c, c_c, gap, mu, 0.0, 0.0)
    fx, fy = -fx * m1, -fy * m1
    h_w = 1e-7 * abs(w0)
    h_v = h_w * max(omega, 1.0)
    jac[:] = 0.0
    jac[0, 2] = jac[1, 3] = 1.0
    for k in range(4):
        h = h_w if k < 2 else h_v
        # the step along state k: (Re w, Im w, Re w', Im w')
        dwx, dwy, dvx, dvy = (h if k == 0 else 0.0), (h if k == 1 else 0.0), (h if k == 2 else 0.0), (h if k == 3 else 0.0)
        ahead = _rub_acceleration(w0 + dwx, dwy, dvx, dvy, omega, m1, c_b, k_b, k_c, c_c, gap, mu, fx, fy)
        back = _rub_acceleration(w0 - dwx, -dwy, -dvx, -dvy, omega, m1, c_b, k_b, k_c, c_c, gap, mu, fx, fy)
        jac[2, k] = (ahead[0] - back[0]) / (2.0 * h)
        jac[3, k] = (ahead[1] - back[1]) / (2.0 * h)
    return exists


@jit
def _routh_hurwitz_stable(jac):
    """Whether every eigenvalue of the Jacobian [[0, I], [A, B]] has a negative real part: the
    Routh-Hurwitz conditions on det(l^2 I - l B - A), a quartic whose coefficients follow from the
    2 x 2 blocks, so no eigenvalues are computed.  A ring stiffer than any material (K_c ~ 1e300)
    overflows these products; the verdict there is only as good as float64 allows, and says
    nothing a physical case depends on."""
    a11, a12, a21, a22 = jac[2, 0], jac[2, 1], jac[3, 0], jac[3, 1]
    b11, b12, b21, b22 = jac[2, 2], jac[2, 3], jac[3, 2], jac[3, 3]
    c3 = -(b11 + b22)
    c2 = b11 * b22 - a11 - a22 - b12 * b21
    c1 = b11 * a22 + b22 * a11 - b12 * a21 - a12 * b21
    c0 = a11 * a22 - a12 * a21
    return c3 > 0 and c1 > 0 and c0 > 0 and c3 * c2 > c1 and c3 * c2 * c1 > c1 * c1 + c3 * c3 * c0


@jit
def _rub_stable_at(omega, m1, c_b, k_b, unbalance, k_c, c_c, gap, mu, jac):
    """1.0 if the forward-rub fixed point at friction ``mu`` is stable, 0.0 if not, NaN if it does
    not exist (``jac``: 4 x 4 scratch)."""
    if not _rub_jacobian(omega, m1, c_b, k_b, unbalance, k_c, c_c, gap, mu, bool(False), jac):  # not a literal
        return math.nan
    return 1.0 if _routh_hurwitz_stable(jac) else 0.0


@jit
def _rub_mu_max(omega, m1, c_b, k_b, unbalance, k_c, c_c, gap, mu_top, rounds, jac):
    """The friction limit of one row (``forward_rub_mu_max``), ``jac`` a 4 x 4 scratch."""
    at_zero = _rub_stable_at(omega, m1, c_b, k_b, unbalance, k_c, c_c, gap, 0.0, jac)
    if at_zero != 1.0:
        return 0.0 if at_zero == 0.0 else math.nan
    if _rub_stable_at(omega, m1, c_b, k_b, unbalance, k_c, c_c, gap, mu_top, jac) == 1.0:
        return math.inf
    lo, hi = 0.0, mu_top
    for _ in range(rounds):
        mid = 0.5 * (lo + hi)
        if _rub_stable_at(omega, m1, c_b, k_b, unbalance, k_c, c_c, gap, mid, jac) == 1.0:
            lo = mid
        else:  # unstable, or the fixed point gone
            hi = mid
    return 0.5 * (lo + hi)


@jit
def _forward_rub_rows(rows, lower, mu_top, rounds, out, jac):
    """``forward_rub``'s one compiled pass.  ``rows``: per row (omega, m1, c_b, k_b, m_e e, K_c, C_c,
    gap, mu); ``out``: per row (radius, radius_lower, fn, exists, stable, mu_max), ``ForwardRub``'s
    order; ``jac``: (n, 4, 4).  ``rounds`` < 0 leaves mu_max NaN.  One entry point, with few
    arguments, for every forward-rub quantity: a cold start compiles these kernels once, and a call
    costs Numba's type check of six arguments."""
    scratch = np.empty((4, 4))
    for i in range(rows.shape[0]):
        omega, m1, c_b, k_b, unbalance, k_c, c_c, gap, mu = rows[i]
        radius, radius_lower = _rub_roots(omega, m1, c_b, k_b, unbalance, k_c, gap, mu)
        exists = _rub_jacobian(omega, m1, c_b, k_b, unbalance, k_c, c_c, gap, mu, lower, jac[i])
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = radius, radius_lower, k_c * (radius - gap), 1.0 if exists else 0.0
        out[i, 4] = (1.0 if _routh_hurwitz_stable(jac[i]) else 0.0) if exists else math.nan
        out[i, 5] = math.nan if rounds < 0 else _rub_mu_max(omega, m1, c_b, k_b, unbalance, k_c, c_c, gap, mu_top,
                                                            rounds, scratch)


def rub_jacobian(P: np.ndarray, omega: np.ndarray, mu: np.ndarray, root: str = "radius",
                 contact=None) -> tuple[np.ndarray, np.ndarray]:
    """The linearised forward-rub motion at its fixed point, per row: ``(jac, exists)``, ``jac``
    of shape (n, 4, 4) for the state (Re w, Im w, Re w', Im w'), from central differences.
    ``root`` = ``"radius_lower"`` takes the smaller of the two fixed points where there are two."""
    rub = forward_rub(P, omega, mu, root, contact=contact)
    return rub.jac, rub.exists


def _rub_stable(P: np.ndarray, omega: np.ndarray, mu: np.ndarray, contact=None) -> np.ndarray:
    """Whether the forward-rub fixed point is stable (1.0), unstable (0.0) or missing (NaN), per row,
    at friction ``mu`` (``_routh_hurwitz_stable``)."""
    return forward_rub(P, omega, mu, contact=contact).stable


def rub_growth(rub: ForwardRub) -> np.ndarray:
    """Per row, the largest real part (1/s) of the eigenvalues of ``rub``'s linearised motion: < 0
    stable, > 0 the rate at which a disturbance of the fixed point grows; NaN where it does not exist."""
    growth = np.full(len(rub.jac), np.nan)
    usable = rub.exists & np.isfinite(rub.jac).all(axis=(1, 2))
    if usable.any():
        growth[usable] = np.linalg.eigvals(rub.jac[usable]).real.max(axis=1)
    return growth


def forward_rub_growth(P: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """``rub_growth`` at the rows' own mu."""
    return rub_growth(forward_rub(P, omega))


def forward_rub_mu_max(P: np.ndarray, omega: np.ndarray, mu_top: float = 2.0, rounds: int = 30) -> np.ndarray:
    """Per row, the friction coefficient above which synchronous forward rub is unstable (bisection on
    the Routh-Hurwitz verdict, to mu_top / 2^rounds): 0 if unstable even without friction, inf if
    stable up to ``mu_top``, NaN where the fixed point does not exist without friction."""
    return forward_rub(P, omega, mu_max=True, mu_top=mu_top, rounds=rounds).mu_max


#: Points per row on the log grid that brackets the dry-whip root before bisection refines it.
WHIP_SCAN_POINTS = 400


def _whip_stiffnesses(nu, m1, k_b, c_b, m_s, k_s, c_s):
    """(A, B), the rotor's and the ring's dynamic stiffnesses at a backward whirl psi' = -nu:
    A = k_b - m1 nu^2 - i nu c_b, B = k_s - m_s nu^2 - i nu c_s."""
    return k_b - m1 * nu**2 - 1j * nu * c_b, k_s - m_s * nu**2 - 1j * nu * c_s


def _whip_bodies(P: np.ndarray) -> tuple:
    """The rows' (m1, k_b, c_b, m_s, k_s, c_s), in ``_whip_stiffnesses``' order."""
    return (P[:, P_M_D] + P[:, P_M_E], P[:, P_K_B], P[:, P_C_B], P[:, P_M_S], P[:, P_K_S], P[:, P_C_S])


def _whip_mu(P: np.ndarray, v_slip: np.ndarray) -> np.ndarray:
    """The friction coefficient at slip speed ``v_slip``: mu, or the Stribeck curve's value there
    (the contact's own ``stribeck_mu``, row by row: the Stribeck rows of a block are few)."""
    mu = P[:, P_MU].astype(float)
    for i in np.flatnonzero((P[:, P_FRICTION] == FRICTION_STRIBECK) & np.isfinite(v_slip)):
        mu[i] = stribeck_mu(v_slip[i], P[i])[0]
    return mu


def _whip_root(P: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Per row, the dry-whip whirl speed nu = |psi'| (rad/s): the root of f = Im G + mu Re G closest
    below Black's frequency, bracketed on a log grid that starts at the lower of the rotor's and the
    ring's natural frequencies and refined by bisection; NaN where f has no such sign change."""
    args = _whip_bodies(P)
    m1 = args[0]
    lower = np.sqrt(np.minimum(P[:, P_K_B] / m1, P[:, P_K_S] / P[:, P_M_S]))
    black = np.sqrt((P[:, P_K_B] + P[:, P_K_S]) / (m1 + P[:, P_M_S]))

    def f(nu):
        a, b = _whip_stiffnesses(nu, *(x[:, None] if nu.ndim == 2 else x for x in args))
        g = 1.0 / a + 1.0 / b  # the two compliances in series
        m = mu[:, None] if nu.ndim == 2 else mu
        return g.imag + m * g.real

    grid = np.geomspace(lower, black, WHIP_SCAN_POINTS, axis=1)
    values = f(grid)
    # f > 0 at Black's frequency (Im G > 0 for any damping); the root is the last rise through zero.
    rises = (values[:, :-1] < 0.0) & (values[:, 1:] >= 0.0)
    found = rises.any(axis=1) & (mu > 0.0)
    last = WHIP_SCAN_POINTS - 2 - np.argmax(rises[:, ::-1], axis=1)
    rows = np.arange(len(P))
    lo, hi = grid[rows, last], grid[rows, last + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = f(mid) < 0.0
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return np.where(found, 0.5 * (lo + hi), np.nan)


def dry_whip_state(P: np.ndarray, omega: np.ndarray) -> dict[str, np.ndarray]:
    """The steady slipping backward whirl of rotor and flexible ring (dry whip), per row, at spin
    ``omega`` (rad/s; NaN for a run-up, which makes the slip NaN and leaves the rest).

    Rotor and ring whirl together at psi' = -nu on circles, the contact closed at relative radius
    gap + p, friction mu F_n driving the whirl (the disk's surface outruns the whirl: it slips).  In
    the turning frame, with n the contact's normal, A z_r = -F_n (1 + i mu) n and B z_s = F_n (1 + i
    mu) n, so z_r - z_s = -F_n (1 + i mu) G n must be (gap + p) n: (1 + i mu) G is real and negative
    (the frequency, ``_whip_root``), and F_n (|G| sqrt(1 + mu^2) - 1/K_c) = gap gives the force.
    The unbalance (a forcing at the spin, not the whirl) is left out: docs/closed_forms.md, section 6.
    """
    k_c = linear_contact(P)[0]
    gap = P[:, P_GAP_M]
    r_d = P[:, P_R_D_M]
    mu = _whip_mu(P, r_d * omega)  # the slip speed is nearly the disk's surface speed R_d Omega
    nu = _whip_root(P, mu)
    if (P[:, P_FRICTION] == FRICTION_STRIBECK).any():
        for _ in range(2):  # a Stribeck mu depends on the slip, which depends on the whirl: settle both
            mu = _whip_mu(P, r_d * omega - gap * nu)
            nu = _whip_root(P, mu)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        a, b = _whip_stiffnesses(nu, *_whip_bodies(P))
        lever = np.abs(1.0 / a + 1.0 / b) * np.sqrt(1.0 + mu**2)  # relative radius per newton
        f_n = gap / (lever - 1.0 / k_c)
        f_n = np.where(np.isfinite(f_n) & (f_n > 0.0), f_n, np.nan)
        pen = f_n / k_c
        slip = 1.0 - (gap + pen) * nu / (r_d * omega)
        # The fixed point in the turning frame, its contact normal along +x (z_rotor - z_ring > 0).
        z_rotor, z_ring = -f_n * (1.0 + 1j * mu) / a, f_n * (1.0 + 1j * mu) / b
    return {
        "whirl_hz": -nu / (2.0 * math.pi),
        "fn": f_n,
        "orbit": np.abs(z_rotor),
        "ring_orbit": np.abs(z_ring),
        "pen_ratio": pen / gap,
        "slip": np.where(slip > 0.0, slip, np.nan),
        "nu": nu,
        "mu": mu,
        "z_rotor": z_rotor,
        "z_ring": z_ring,
    }


def _whip_acceleration(z, v, nu, omega, P, k_c, c_c, mu):
    """Accelerations (rotor, ring) in the frame turning at psi' = -nu, at positions ``z`` = (z_r, z_s)
    and velocities ``v`` in that frame (complex, one per row), in contact with the consistent
    (or printed) friction law at spin ``omega``."""
    m1 = P[:, P_M_D] + P[:, P_M_E]
    turn = -1j * nu
    (z_r, z_s), (v_r, v_s) = z, v
    u_r, u_s = v_r + turn * z_r, v_s + turn * z_s  # absolute velocities, in turning components
    d = z_r - z_s
    rho = np.abs(d)
    n = d / rho
    du = u_r - u_s
    pen_rate = (np.conj(n) * du).real
    tangential = (np.conj(1j * n) * du).real
    f_n = np.maximum(k_c * (rho - P[:, P_GAP_M]) + c_c * pen_rate, 0.0)
    v_slip = tangential + P[:, P_R_D_M] * omega
    sign = np.where(P[:, P_CONTACT_MODEL] == CONTACT_PAPER, 1.0,
                    v_slip / np.sqrt(v_slip**2 + P[:, P_V_EPS_M_S] ** 2))
    force = -f_n * (1.0 + 1j * mu * sign) * n  # on the disk; the ring takes its reaction
    a_r = (force - P[:, P_K_B] * z_r - P[:, P_C_B] * u_r) / m1
    a_s = (-force - P[:, P_K_S] * z_s - P[:, P_C_S] * u_s) / P[:, P_M_S]
    # d/dt in the turning frame: a = Z'' + 2 turn Z' + turn^2 Z.
    return a_r - 2.0 * turn * v_r - turn**2 * z_r, a_s - 2.0 * turn * v_s - turn**2 * z_s


def dry_whip_growth(P: np.ndarray, omega: np.ndarray, state: dict) -> np.ndarray:
    """Per row, the largest real part (1/s) of the eigenvalues of rotor and ring linearised about the
    dry whip (``dry_whip_state``), from central differences in the frame turning with it.  Turning
    the whole state is a motion too (the eigenvalue 0 of the rotational symmetry): it is left out.
    The slope of a Stribeck mu(v) is left out too, zero at slip speeds well above v_stribeck.
    NaN where the state does not exist or the contact's law has no linear coefficients."""
    k_c, c_c = linear_contact(P)
    usable = np.isfinite(state["fn"]) & np.isfinite(c_c) & np.isfinite(omega)
    growth = np.full(len(P), np.nan)
    if not usable.any():
        return growth
    Q, k_c, c_c, w = P[usable], k_c[usable], c_c[usable], omega[usable]
    nu, mu = state["nu"][usable], state["mu"][usable]
    x0 = [state["z_rotor"][usable], state["z_ring"][usable]]
    scale = np.abs(x0[0]) + np.abs(x0[1])
    steps = (1e-7 * scale, 1e-7 * scale * np.maximum(nu, 1.0))
    jac = np.zeros((len(Q), 8, 8))
    jac[:, [0, 1, 2, 3], [4, 5, 6, 7]] = 1.0
    zero = np.zeros(len(Q), dtype=complex)
    for j in range(8):
        body, part = divmod(j, 2)  # 0, 1: positions; 2, 3: velocities; part: real or imaginary
        h = steps[body // 2]
        shift = [zero, zero, zero, zero]
        shift[body] = h * (1j if part else 1.0)
        ahead = _whip_acceleration((x0[0] + shift[0], x0[1] + shift[1]), (shift[2], shift[3]), nu, w, Q, k_c, c_c, mu)
        back = _whip_acceleration((x0[0] - shift[0], x0[1] - shift[1]), (-shift[2], -shift[3]), nu, w, Q, k_c, c_c,
                                  mu)
        for i, (fwd, bwd) in enumerate(zip(ahead, back)):
            jac[:, 4 + 2 * i, j] = ((fwd - bwd) / (2.0 * h)).real
            jac[:, 5 + 2 * i, j] = ((fwd - bwd) / (2.0 * h)).imag
    finite = np.isfinite(jac).all(axis=(1, 2))
    values = np.full(len(Q), np.nan)
    if finite.any():
        eig = np.linalg.eigvals(jac[finite])
        symmetric = np.argmin(np.abs(eig), axis=1)
        eig[np.arange(len(eig)), symmetric] = -np.inf
        values[finite] = eig.real.max(axis=1)
    growth[usable] = values
    return growth


#: The dry whip's columns, from ``dry_whip_state``'s keys (and its growth rate).
WHIP_COLUMNS = {"pred_whip_hz": "whirl_hz", "pred_whip_fn_n": "fn", "pred_whip_orbit_m": "orbit",
                "pred_whip_ring_orbit_m": "ring_orbit", "pred_whip_pen_ratio": "pen_ratio", "pred_whip_slip": "slip"}


def _dry_whip_columns(P: np.ndarray, omega: np.ndarray, flexible: np.ndarray) -> dict[str, np.ndarray]:
    """The ``pred_whip_*`` columns: worked out for the flexible-ring rows only (a fixed ring has no
    whip, and a block of them pays nothing for it), NaN elsewhere."""
    columns = {name: np.full(len(P), np.nan) for name in (*WHIP_COLUMNS, "pred_whip_growth_per_s")}
    rows = np.flatnonzero(flexible)
    if len(rows):
        state = dry_whip_state(P[rows], omega[rows])
        for name, key in WHIP_COLUMNS.items():
            columns[name][rows] = state[key]
        columns["pred_whip_growth_per_s"][rows] = dry_whip_growth(P[rows], omega[rows], state)
    return columns


def predictions(P: np.ndarray) -> dict[str, np.ndarray]:
    """The ``pred_*`` columns of a parameter block; NaN where a prediction does not apply
    (a run-up has no one speed; without the ring there is no rolling; a flexible ring moves, and
    the contact states here are those of a fixed one)."""
    P = np.atleast_2d(P)
    constant = P[:, P_DRIVE] == DRIVE_CONSTANT_SPEED
    omega = np.where(constant, 2.0 * math.pi * P[:, P_SPEED_HZ], np.nan)
    lo, hi = reach_band(P)
    roll = rolling_state(P, omega)
    rub = forward_rub(P, np.where(constant, omega, 1.0), mu_max=True)
    # The contact states are those of a fixed ring; a flexible one moves, and has its own: dry whip.
    ring = P[:, P_RING] == RING_FIXED
    flexible = P[:, P_RING] == RING_FLEXIBLE
    whip = _dry_whip_columns(P, omega, flexible)
    nan = np.nan
    return {
        "pred_reach_lo_hz": lo,
        "pred_reach_hi_hz": hi,
        "pred_free_amp_m": free_amplitude(P, omega),
        "pred_roll_radius_m": np.where(ring, roll["radius"], nan),
        "pred_roll_whirl_ratio": np.where(ring, roll["whirl_ratio"], nan),
        "pred_roll_fn_n": np.where(ring, roll["fn"], nan),
        "pred_roll_mu_min": np.where(ring, roll["mu_min"], nan),
        "pred_fwd_rub_radius_m": np.where(ring & constant, rub.radius, nan),
        "pred_fwd_rub_fn_n": np.where(ring & constant, rub.fn, nan),
        "pred_fwd_rub_mu_max": np.where(ring & constant, rub.mu_max, nan),
        "pred_fwd_rub_growth_per_s": np.where(ring & constant, rub_growth(rub), nan),
        **whip,
    }


def deviations(pred: dict, OUT: np.ndarray, status: np.ndarray, regime) -> dict[str, np.ndarray]:
    """The ``dev_*`` columns: simulated over predicted, minus 1, for the cases whose regime
    the prediction describes; NaN for the others."""
    OUT = np.atleast_2d(OUT)
    regime = np.asarray(regime, dtype=object)
    ok = np.atleast_1d(status) == OK
    rolling = ok & (regime == "backward_rolling")
    free = ok & (regime == "no_contact")
    rubbing = ok & (regime == "forward_rub")
    whipping = ok & (regime == "backward_slipping")
    with np.errstate(divide="ignore", invalid="ignore"):
        def dev(simulated, predicted, where):
            return np.where(where, simulated / predicted - 1.0, np.nan)

        return {
            "dev_free_amp": dev(OUT[:, M_WIN_AMP_MEAN_M], pred["pred_free_amp_m"], free),
            "dev_roll_radius": dev(OUT[:, M_WIN_AMP_MEAN_M], pred["pred_roll_radius_m"], rolling),
            "dev_roll_whirl_ratio": dev(OUT[:, M_WHIRL_RATIO], pred["pred_roll_whirl_ratio"], rolling),
            "dev_roll_fn": dev(OUT[:, M_WIN_FN_MEAN_N], pred["pred_roll_fn_n"], rolling),
            "dev_fwd_rub_fn": dev(OUT[:, M_WIN_FN_MEAN_N], pred["pred_fwd_rub_fn_n"], rubbing),
            "dev_whip_hz": dev(OUT[:, M_WHIRL_FREQ_HZ], pred["pred_whip_hz"], whipping),
            "dev_whip_ring_orbit": dev(OUT[:, M_WIN_RING_AMP_MEAN_M], pred["pred_whip_ring_orbit_m"], whipping),
        }


def predicted_columns(P: np.ndarray, OUT: np.ndarray, status, regime) -> dict[str, np.ndarray]:
    """Every ``pred_*`` and ``dev_*`` column of a block, in ``PREDICTED`` order.

    Where extreme (but valid) parameters overflow a closed form's arithmetic, its value comes
    out NaN or inf as IEEE arithmetic gives it, without a warning on the user's terminal."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        pred = predictions(P)
        columns = {**pred, **deviations(pred, OUT, status, regime)}
    return {name: columns[name] for name in PREDICTED_NAMES}
