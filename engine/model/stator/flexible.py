"""A flexible stator: a rigid ring of mass m_s on an isotropic support (k_s, c_s).

The ring takes the contact force's reaction, m_s x_s'' = -k_s x_s - c_s x_s' - F_x, and the
rotor moves as it does against a fixed ring at its absolute position (relative + ring), under a
contact force of the relative state.  The state is the rotor's 8, with x and y the disk's
displacement relative to the ring, then the ring's [x_s, y_s, x_s', y_s'].

Its support's travel bounds the model (``LIMITS``), and its closed form is the dry whip: the steady
slipping backward whirl of rotor and ring together (docs/closed_forms.md, section 6).
"""
from __future__ import annotations

import math

import numpy as np

from ..._jit import HOT_OPTIONS, entry, specialise, unbound
from ...layout import check_indices
from ..field import Field
from ..same_math import geomspace_rows, modulus
from ..rotor import CONTACT_PAPER, FRICTION_STRIBECK, P_C_B, P_CONTACT_MODEL, P_FRICTION, P_GAP_M, P_K_B, P_M_D
from ..rotor import P_M_E, P_R_D_M, P_V_EPS_M_S
from ..state import I_OMEGA, I_PHI, I_PHIDOT, I_THETA, I_VX, I_VY, I_X, I_Y, N_COORDS, N_STATE

NAME = "flexible"
DESCRIPTION = ("a rigid ring of mass m_s on an isotropic support k_s, c_s; the contact acts on the disk's "
               "displacement relative to it")
FIELDS = (
    Field("m_s", 0.38, "kg", "flexible ring: its mass (the paper's Table 1; unused by a fixed ring)", "> 0"),
    Field("k_s", 1.0e6, "N/m", "flexible ring: stiffness of its support", "> 0"),
    Field("c_s", 10.0, "N s/m", "flexible ring: damping of its support", ">= 0"),
    # Read by the validity flags only: how far the support can travel.
    Field("ring_travel_m", 5.0e-3, "m", "flexible ring: the travel of its support; a ring that moves further "
          "(ring_amp_max_m) is beyond the model, invalid_reason = ring_travel", "> 0"),
)
M_S, K_S, C_S, RING_TRAVEL_M = range(len(FIELDS))
check_indices(globals(), "", [f.name for f in FIELDS])

STATE = (
    ("xs_m", "ring centre x"),
    ("ys_m", "ring centre y"),
    ("vxs_m_s", "ring centre x'"),
    ("vys_m_s", "ring centre y'"),
)
I_XS, I_YS, I_VXS, I_VYS = range(N_STATE, N_STATE + len(STATE))
N_STATE_RING = N_STATE + len(STATE)
#: Its centre, whose whirl counts against the model's frequency range where the ring moves.
CENTRE = ("xs_m", "ys_m")
LANDS = False  # the contact is on the relative orbit, where DOP853's landing is not written
#: The Jacobian's scratch: the contact's partials in its first rows, the shaft's block after them.
JACOBIAN_WORK_SHAPE = (4 + N_STATE, N_STATE)

#: Where the ring moves further than its support's travel, the model does not hold: the row's
#: ``invalid_reason`` is ``ring_travel`` (reason, the metric, the field it must not exceed).
LIMITS = (("ring_travel", "ring_amp_max_m", "ring_travel_m"),)

PREDICTED = (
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
)
DEVIATIONS = (
    ("dev_whip_hz", "-", "whirl_freq_hz / pred_whip_hz - 1 for a case slipping backward on a flexible ring; NaN "
     "otherwise", "whirl_freq_hz", "pred_whip_hz", "backward_slipping"),
    ("dev_whip_ring_orbit", "-", "win_ring_amp_mean_m / pred_whip_ring_orbit_m - 1 for the same cases",
     "win_ring_amp_mean_m", "pred_whip_ring_orbit_m", "backward_slipping"),
)

# Bound by ``kernels``: where m_s sits in the parameter vector, and the rotor's kernels this
# stator's are written around (``engine.model.rhs.ROTOR_KERNELS``, passed in by the case loop's
# builder: the rotor's kernels read the parameter layout, which this module's FIELDS are part of).
BASE = unbound("BASE")
contact = unbound("contact")
contact_partials = unbound("contact_partials")
contact_force_partials = unbound("contact_force_partials")
rotor_accelerations = unbound("rotor_accelerations")
rotor_jacobian = unbound("rotor_jacobian")


def kernels(base: int, rotor) -> dict:
    """The rotor's right-hand side, Jacobian and impact mass, replaced by the ring's, compiled for
    its fields at ``base``; ``rotor``: the rotor's kernels (``engine.model.rhs.ROTOR_KERNELS``)."""
    bound = {"BASE": base, "contact": rotor.contact, "contact_partials": rotor.contact_partials,
             "contact_force_partials": rotor.contact_force_partials, "rotor_accelerations": rotor.rotor_accelerations,
             "rotor_jacobian": rotor.rotor_jacobian}
    return {rotor.rhs: specialise(ring_rhs, NAME, bound, **HOT_OPTIONS),
            rotor.jacobian: specialise(ring_jacobian, NAME, bound, **HOT_OPTIONS),
            rotor.impact_mass: specialise(impact_mass, NAME, bound, **HOT_OPTIONS)}


def predictions(P: np.ndarray, base: int, omega: np.ndarray, terms) -> dict[str, np.ndarray]:
    """Its ``PREDICTED`` columns for rows of this stator: the dry whip (``dry_whip_state``)."""
    state = dry_whip_state(P, omega, base, terms)
    columns = {name: state[key] for name, key in WHIP_COLUMNS.items()}
    columns["pred_whip_growth_per_s"] = dry_whip_growth(P, omega, state, base, terms)
    return columns


def impact_mass(m1, p):
    """The reduced mass m1 m_s / (m1 + m_s) of the disk and the ring."""
    m_s = p[BASE + M_S]
    return m1 * m_s / (m1 + m_s)


def ring_rhs(t, s, p, dsdt):
    """ds/dt of the disk relative to the ring (its first 8 entries) and of the ring."""
    xs = s[I_XS]
    ys = s[I_YS]
    vxs = s[I_VXS]
    vys = s[I_VYS]
    vx = s[I_VX]
    vy = s[I_VY]
    omega = s[I_OMEGA]
    phi_dot = s[I_PHIDOT]
    load = contact(s, p)
    inv_m_s = 1.0 / p[BASE + M_S]
    axs = (-p[BASE + K_S] * xs - p[BASE + C_S] * vxs - load.f_x) * inv_m_s
    ays = (-p[BASE + K_S] * ys - p[BASE + C_S] * vys - load.f_y) * inv_m_s
    ax, ay, theta_dd, phi_dd = rotor_accelerations(s[I_X] + xs, s[I_Y] + ys, s[I_THETA], s[I_PHI], vx + vxs,
                                                   vy + vys, omega, phi_dot, load, p)
    dsdt[I_X] = vx
    dsdt[I_Y] = vy
    dsdt[I_THETA] = omega
    dsdt[I_PHI] = phi_dot
    dsdt[I_VX] = ax - axs
    dsdt[I_VY] = ay - ays
    dsdt[I_OMEGA] = theta_dd
    dsdt[I_PHIDOT] = phi_dd
    dsdt[I_XS] = vxs
    dsdt[I_YS] = vys
    dsdt[I_VXS] = axs
    dsdt[I_VYS] = ays


def ring_jacobian(t, s, p, jac, work):
    """The Jacobian of ``ring_rhs`` (shape (N_STATE_RING, N_STATE_RING)); ``work`` has shape
    ``JACOBIAN_WORK_SHAPE``.

    The rotor's absolute accelerations A depend on the relative coordinates through the contact and
    the shaft (x = relative + ring): d A / d(relative) is the fixed-ring Jacobian, and
    d A / d(ring) its shaft share alone (``rotor_jacobian`` without the contact).  The ring's
    accelerations a_s = (-k_s x_s - c_s x_s' - F) / m_s depend on the relative state through F;
    the relative accelerations are A - a_s.
    """
    xs = s[I_XS]
    ys = s[I_YS]
    vxs = s[I_VXS]
    vys = s[I_VYS]
    load = contact(s, p)
    contact_partials(s, p, work)
    ax, ay, th, ph = s[I_X] + xs, s[I_Y] + ys, s[I_THETA], s[I_PHI]
    vx, vy, om, pd = s[I_VX] + vxs, s[I_VY] + vys, s[I_OMEGA], s[I_PHIDOT]
    rotor_jacobian(ax, ay, th, ph, vx, vy, om, pd, load, work, True, p, jac, 0)
    rotor_jacobian(ax, ay, th, ph, vx, vy, om, pd, load, work, False, p, work, 4)
    n = N_STATE
    for i in range(n):
        # The rotor's rows along the ring's coordinates: the shaft's share (rows 4.. of work).
        jac[i, I_XS] = work[4 + i, I_X]
        jac[i, I_YS] = work[4 + i, I_Y]
        jac[i, I_VXS] = work[4 + i, I_VX]
        jac[i, I_VYS] = work[4 + i, I_VY]
    inv_m_s = 1.0 / p[BASE + M_S]
    for r in range(4):
        # a_xs (r = 0, F_x) and a_ys (r = 1, F_y); rows 2, 3 are the positions' rates.
        for j in range(N_STATE_RING):
            jac[N_STATE + r, j] = 0.0
    for j in range(n):
        dfx, dfy = contact_force_partials(work, j)
        jac[I_VXS, j] = -dfx * inv_m_s
        jac[I_VYS, j] = -dfy * inv_m_s
    jac[I_XS, I_VXS] = 1.0
    jac[I_YS, I_VYS] = 1.0
    jac[I_VXS, I_XS] = -p[BASE + K_S] * inv_m_s
    jac[I_VXS, I_VXS] = -p[BASE + C_S] * inv_m_s
    jac[I_VYS, I_YS] = -p[BASE + K_S] * inv_m_s
    jac[I_VYS, I_VYS] = -p[BASE + C_S] * inv_m_s
    for i in range(n):
        # The first 8 rows' remaining columns: the position rows have none; the relative
        # accelerations subtract the ring's (rows I_VX, I_VY).
        if i < N_COORDS:
            jac[i, I_XS] = 0.0
            jac[i, I_YS] = 0.0
            jac[i, I_VXS] = 0.0
            jac[i, I_VYS] = 0.0
    for j in range(N_STATE_RING):
        jac[I_VX, j] -= jac[I_VXS, j]
        jac[I_VY, j] -= jac[I_VYS, j]


#: Points per row on the log grid that brackets the dry-whip root before bisection refines it.
WHIP_SCAN_POINTS = 400


def _whip_stiffnesses(nu, m1, k_b, c_b, m_s, k_s, c_s):
    """(A, B), the rotor's and the ring's dynamic stiffnesses at a backward whirl psi' = -nu:
    A = k_b - m1 nu^2 - i nu c_b, B = k_s - m_s nu^2 - i nu c_s."""
    return k_b - m1 * nu**2 - 1j * nu * c_b, k_s - m_s * nu**2 - 1j * nu * c_s


def _whip_bodies(P: np.ndarray, ring: np.ndarray) -> tuple:
    """The rows' (m1, k_b, c_b, m_s, k_s, c_s), in ``_whip_stiffnesses``' order (``ring``: the rows'
    own fields, ``FIELDS``' columns)."""
    return (P[:, P_M_D] + P[:, P_M_E], P[:, P_K_B], P[:, P_C_B], ring[:, M_S], ring[:, K_S], ring[:, C_S])


def _whip_root(P: np.ndarray, ring: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Per row, the dry-whip whirl speed nu = |psi'| (rad/s): the root of f = Im G + mu Re G closest
    below Black's frequency, bracketed on a log grid that starts at the lower of the rotor's and the
    ring's natural frequencies and refined by bisection; NaN where f has no such sign change."""
    args = _whip_bodies(P, ring)
    m1 = args[0]
    lower = np.sqrt(np.minimum(P[:, P_K_B] / m1, ring[:, K_S] / ring[:, M_S]))
    black = np.sqrt((P[:, P_K_B] + ring[:, K_S]) / (m1 + ring[:, M_S]))

    def f(nu):
        a, b = _whip_stiffnesses(nu, *(x[:, None] if nu.ndim == 2 else x for x in args))
        g = 1.0 / a + 1.0 / b  # the two compliances in series
        m = mu[:, None] if nu.ndim == 2 else mu
        return g.imag + m * g.real

    grid = entry(geomspace_rows)(lower, black, WHIP_SCAN_POINTS)  # the same scan on every machine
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


def dry_whip_state(P: np.ndarray, omega: np.ndarray, base: int, terms) -> dict[str, np.ndarray]:
    """The steady slipping backward whirl of rotor and flexible ring (dry whip), per row, at spin
    ``omega`` (rad/s; NaN for a run-up, which makes the slip NaN and leaves the rest); ``base``: where
    its fields start in the rows, ``terms``: the rows' contact (``engine.metrics.predict.ContactTerms``).

    Rotor and ring whirl together at psi' = -nu on circles, the contact closed at relative radius
    gap + p, friction mu F_n driving the whirl (the disk's surface outruns the whirl: it slips).  In
    the turning frame, with n the contact's normal, A z_r = -F_n (1 + i mu) n and B z_s = F_n (1 + i
    mu) n, so z_r - z_s = -F_n (1 + i mu) G n must be (gap + p) n: (1 + i mu) G is real and negative
    (the frequency, ``_whip_root``), and F_n (|G| sqrt(1 + mu^2) - 1/K_c) = gap gives the force.
    The unbalance (a forcing at the spin, not the whirl) is left out: docs/closed_forms.md, section 6.
    """
    k_c = terms.k_c
    ring = P[:, base:base + len(FIELDS)]
    gap = P[:, P_GAP_M]
    r_d = P[:, P_R_D_M]
    mu = terms.friction(P, r_d * omega)  # the slip speed is nearly the disk's surface speed R_d Omega
    nu = _whip_root(P, ring, mu)
    if (P[:, P_FRICTION] == FRICTION_STRIBECK).any():
        for _ in range(2):  # a Stribeck mu depends on the slip, which depends on the whirl: settle both
            mu = terms.friction(P, r_d * omega - gap * nu)
            nu = _whip_root(P, ring, mu)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        a, b = _whip_stiffnesses(nu, *_whip_bodies(P, ring))
        lever = modulus(1.0 / a + 1.0 / b) * np.sqrt(1.0 + mu**2)  # relative radius per newton
        f_n = gap / (lever - 1.0 / k_c)
        f_n = np.where(np.isfinite(f_n) & (f_n > 0.0), f_n, np.nan)
        pen = f_n / k_c
        slip = 1.0 - (gap + pen) * nu / (r_d * omega)
        # The fixed point in the turning frame, its contact normal along +x (z_rotor - z_ring > 0).
        z_rotor, z_ring = -f_n * (1.0 + 1j * mu) / a, f_n * (1.0 + 1j * mu) / b
    return {
        "whirl_hz": -nu / (2.0 * math.pi),
        "fn": f_n,
        "orbit": modulus(z_rotor),
        "ring_orbit": modulus(z_ring),
        "pen_ratio": pen / gap,
        "slip": np.where(slip > 0.0, slip, np.nan),
        "nu": nu,
        "mu": mu,
        "z_rotor": z_rotor,
        "z_ring": z_ring,
    }


def _whip_acceleration(z, v, nu, omega, P, ring, k_c, c_c, mu):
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
    a_s = (-force - ring[:, K_S] * z_s - ring[:, C_S] * u_s) / ring[:, M_S]
    # d/dt in the turning frame: a = Z'' + 2 turn Z' + turn^2 Z.
    return a_r - 2.0 * turn * v_r - turn**2 * z_r, a_s - 2.0 * turn * v_s - turn**2 * z_s


def dry_whip_growth(P: np.ndarray, omega: np.ndarray, state: dict, base: int, terms) -> np.ndarray:
    """Per row, the largest real part (1/s) of the eigenvalues of rotor and ring linearised about the
    dry whip (``dry_whip_state``), from central differences in the frame turning with it.  Turning
    the whole state is a motion too (the eigenvalue 0 of the rotational symmetry): it is left out.
    The slope of a Stribeck mu(v) is left out too, zero at slip speeds well above v_stribeck.
    NaN where the state does not exist or the contact's law has no linear coefficients."""
    k_c, c_c = terms.k_c, terms.c_c
    usable = np.isfinite(state["fn"]) & np.isfinite(c_c) & np.isfinite(omega)
    growth = np.full(len(P), np.nan)
    if not usable.any():
        return growth
    Q, k_c, c_c, w = P[usable], k_c[usable], c_c[usable], omega[usable]
    ring = Q[:, base:base + len(FIELDS)]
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
        ahead = _whip_acceleration((x0[0] + shift[0], x0[1] + shift[1]), (shift[2], shift[3]), nu, w, Q, ring, k_c, c_c,
                                   mu)
        back = _whip_acceleration((x0[0] - shift[0], x0[1] - shift[1]), (-shift[2], -shift[3]), nu, w, Q, ring,
                                  k_c, c_c, mu)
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


#: The dry whip's columns, from ``dry_whip_state``'s keys (and its growth rate, ``dry_whip_growth``).
WHIP_COLUMNS = {"pred_whip_hz": "whirl_hz", "pred_whip_fn_n": "fn", "pred_whip_orbit_m": "orbit",
                "pred_whip_ring_orbit_m": "ring_orbit", "pred_whip_pen_ratio": "pen_ratio", "pred_whip_slip": "slip"}
