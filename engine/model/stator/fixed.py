"""The paper's stator: a rigid ring that does not move.

It adds no state and no parameter, and the rotor's own right-hand side and Jacobian
(``engine.model.rhs``) are its model.  Its closed forms (docs/closed_forms.md, sections 2 and 3) are
the contact states of a ring that stays put: steady backward rolling without slip, and synchronous
forward full annular rub with its stability, for the linear contact F_n = K_c p + C_c p'.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..._jit import entry, jit
from ..same_math import hypot
from ..rotor import P_C_B, P_GAP_M, P_K_B, P_M_D, P_M_E, P_MU, P_R_D_M, unbalance_moment

NAME = "fixed"
DESCRIPTION = "the paper's: a rigid ring that does not move"
FIELDS = ()
STATE = ()
CENTRE = ()  # it does not move: no term of the frequency range
LANDS = True
JACOBIAN_WORK_SHAPE = None
#: No limit of its own: a ring that stays put has no travel.
LIMITS = ()

PREDICTED = (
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
)
DEVIATIONS = (
    ("dev_roll_radius", "-", "win_amp_mean_m / pred_roll_radius_m - 1 for a case rolling backward; NaN otherwise",
     "win_amp_mean_m", "pred_roll_radius_m", "backward_rolling"),
    ("dev_roll_whirl_ratio", "-", "whirl_ratio / pred_roll_whirl_ratio - 1 for a case rolling backward",
     "whirl_ratio", "pred_roll_whirl_ratio", "backward_rolling"),
    ("dev_roll_fn", "-", "win_fn_mean_n / pred_roll_fn_n - 1 for a case rolling backward",
     "win_fn_mean_n", "pred_roll_fn_n", "backward_rolling"),
    ("dev_fwd_rub_fn", "-", "win_fn_mean_n / pred_fwd_rub_fn_n - 1 for a case in forward full rub; NaN otherwise",
     "win_fn_mean_n", "pred_fwd_rub_fn_n", "forward_rub"),
)


def kernels(base: int, rotor) -> dict:
    """Nothing replaced: the rotor's kernels are the fixed ring's."""
    return {}


def predictions(P: np.ndarray, base: int, omega: np.ndarray, contact) -> dict[str, np.ndarray]:
    """Its ``PREDICTED`` columns for rows of this stator: rolling at any set speed, forward rub at a
    constant one (``omega`` NaN for a run-up, which has no one speed)."""
    constant = np.isfinite(omega)
    roll = rolling_state(P, omega, contact)
    rub = forward_rub(P, np.where(constant, omega, 1.0), contact, mu_max=True)
    nan = np.nan
    return {
        "pred_roll_radius_m": roll["radius"],
        "pred_roll_whirl_ratio": roll["whirl_ratio"],
        "pred_roll_fn_n": roll["fn"],
        "pred_roll_mu_min": roll["mu_min"],
        "pred_fwd_rub_radius_m": np.where(constant, rub.radius, nan),
        "pred_fwd_rub_fn_n": np.where(constant, rub.fn, nan),
        "pred_fwd_rub_mu_max": np.where(constant, rub.mu_max, nan),
        "pred_fwd_rub_growth_per_s": np.where(constant, rub_growth(rub), nan),
    }


def rolling_state(P: np.ndarray, omega: np.ndarray, contact) -> dict[str, np.ndarray]:
    """Steady backward rolling without slip at spin ``omega`` (rad/s): radius, whirl ratio,
    normal force and the least friction coefficient that holds it (``contact``: the rows' linear
    contact, ``engine.metrics.predict.ContactTerms``)."""
    m1 = P[:, P_M_D] + P[:, P_M_E]
    k_c, k_b, gap, r_d = contact.k_c, P[:, P_K_B], P[:, P_GAP_M], P[:, P_R_D_M]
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


def forward_rub(P: np.ndarray, omega: np.ndarray, contact, mu=None, root: str = "radius", mu_max: bool = False,
                mu_top: float = 2.0, rounds: int = 30) -> ForwardRub:
    """Synchronous forward full annular rub at spin ``omega`` (rad/s), per row, in one compiled pass.

    The disk centre whirls forward with the unbalance at a radius R > gap, pressed on the ring,
    friction mu F_n against the (forward) slip.  In the frame turning with the unbalance the balance is

        [(k_b - m1 Omega^2) R + F_n]^2 + [c_b Omega R + mu F_n]^2 = (m_e e Omega^2)^2,   F_n = K_c (R - gap),

    a quadratic in R; its larger root above the gap is the fixed point.  ``mu``: the friction
    coefficient per row (default: the rows' own); ``root`` = ``"radius_lower"`` linearises about
    the smaller root; ``mu_max`` also bisects for the friction limit; ``contact``: the rows' linear
    contact (``engine.metrics.predict.ContactTerms``)."""
    if root not in ("radius", "radius_lower"):
        raise ValueError(f"root must be 'radius' or 'radius_lower', got {root!r}")
    k_c, c_c = contact.k_c, contact.c_c
    rows = np.column_stack(np.broadcast_arrays(omega, P[:, P_M_D] + P[:, P_M_E], P[:, P_C_B], P[:, P_K_B],
                                               unbalance_moment(P), k_c, c_c, P[:, P_GAP_M],
                                               P[:, P_MU] if mu is None else mu)).astype(np.float64)
    out, jac = np.empty((len(P), 6)), np.empty((len(P), 4, 4))
    entry(_forward_rub_rows)(rows, root == "radius_lower", float(mu_top), int(rounds) if mu_max else -1, out, jac)
    return ForwardRub(out[:, 0], out[:, 1], out[:, 2], jac, out[:, 3] == 1.0, out[:, 4], out[:, 5])


def forward_rub_state(P: np.ndarray, omega: np.ndarray, contact) -> dict[str, np.ndarray]:
    """The forward-rub fixed point at the rows' own mu (``forward_rub``): radius, normal force and
    the smaller root."""
    rub = forward_rub(P, omega, contact)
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
    r = hypot(wx, wy)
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


def rub_jacobian(P: np.ndarray, omega: np.ndarray, mu: np.ndarray, contact,
                 root: str = "radius") -> tuple[np.ndarray, np.ndarray]:
    """The linearised forward-rub motion at its fixed point, per row: ``(jac, exists)``, ``jac``
    of shape (n, 4, 4) for the state (Re w, Im w, Re w', Im w'), from central differences.
    ``root`` = ``"radius_lower"`` takes the smaller of the two fixed points where there are two."""
    rub = forward_rub(P, omega, contact, mu, root)
    return rub.jac, rub.exists


def rub_stable(P: np.ndarray, omega: np.ndarray, mu: np.ndarray, contact) -> np.ndarray:
    """Whether the forward-rub fixed point is stable (1.0), unstable (0.0) or missing (NaN), per row,
    at friction ``mu`` (``_routh_hurwitz_stable``)."""
    return forward_rub(P, omega, contact, mu).stable


def rub_growth(rub: ForwardRub) -> np.ndarray:
    """Per row, the largest real part (1/s) of the eigenvalues of ``rub``'s linearised motion: < 0
    stable, > 0 the rate at which a disturbance of the fixed point grows; NaN where it does not exist."""
    growth = np.full(len(rub.jac), np.nan)
    usable = rub.exists & np.isfinite(rub.jac).all(axis=(1, 2))
    if usable.any():
        growth[usable] = np.linalg.eigvals(rub.jac[usable]).real.max(axis=1)
    return growth


def forward_rub_growth(P: np.ndarray, omega: np.ndarray, contact) -> np.ndarray:
    """``rub_growth`` at the rows' own mu."""
    return rub_growth(forward_rub(P, omega, contact))


def forward_rub_mu_max(P: np.ndarray, omega: np.ndarray, contact, mu_top: float = 2.0,
                       rounds: int = 30) -> np.ndarray:
    """Per row, the friction coefficient above which synchronous forward rub is unstable (bisection on
    the Routh-Hurwitz verdict, to mu_top / 2^rounds): 0 if unstable even without friction, inf if
    stable up to ``mu_top``, NaN where the fixed point does not exist without friction."""
    return forward_rub(P, omega, contact, mu_max=True, mu_top=mu_top, rounds=rounds).mu_max
