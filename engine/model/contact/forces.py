"""The contact loads on the disk: geometry, the chosen normal-force law, and friction.

The normal force F_n(p, p') comes from the law ``p[P_CONTACT_LAW]`` names (``registry``); an
unknown code gives NaN, which ends the case as non-finite: it never falls back to another law.
Friction and its coupling follow one of two models, chosen per case by ``p[P_CONTACT_MODEL]``
(paper, section 2.2; notes, section 4), written here for the paper's Kelvin-Voigt law:

``paper`` (code 1), exactly as printed:
    F_n = (K_c p + C_c p') H(p),  F = -F_n n - mu F_n t,  torque -mu F_n R_d on phi only.
    Friction always opposes spin, F_n may pull (negative), and the motor never feels friction.

``consistent`` (code 0, the default):
    F_n = max(0, K_c p + C_c p') for p > 0; friction -mu F_n sgn_eps(v_s) t (with
    ``friction = "stribeck"``, mu(v_s) of ``stribeck_mu`` in place of mu), opposing the
    slip speed v_s = R psi' + R_d (theta' + phi') of the disk's contact point, with
    sgn_eps(v) = v / sqrt(v^2 + v_eps^2); its torque -mu F_n sgn_eps(v_s) R_d enters both
    Q_theta and Q_phi, because the disk angle is theta + phi (virtual work).

With (x, y) the disk centre relative to the ring's (the ring's centre is the origin when it is
fixed; ``engine.model.state``): R = |(x, y)|, p = R - gap, n = (x, y)/R, t = (-y, x)/R.
"""
from __future__ import annotations

import functools
import math
from typing import NamedTuple

from ..._jit import hot, jit, kept_options, python_of, specialise
from ..params import LAW_BASES, LAW_MEMORY
from ..same_math import exp
from ..rotor import (
    CONTACT_PAPER,
    FRICTION_STRIBECK,
    P_CONTACT_LAW,
    P_CONTACT_MODEL,
    P_FRICTION,
    P_GAP_M,
    P_MU,
    P_MU_STATIC,
    P_M_D,
    P_M_E,
    P_RING,
    P_R_D_M,
    P_V_EPS_M_S,
    P_V_STRIBECK_M_S,
)
from ..state import I_OMEGA, I_PHIDOT, I_VX, I_VY, I_X, I_Y
from .registry import LAWS


class Contact(NamedTuple):
    """The contact's loads on the disk and its kinematics, at one state."""

    f_n: float  #: normal force (N); 0 out of contact (the ``paper`` law can make it < 0 in contact)
    f_x: float  #: force on the disk (N)
    f_y: float
    q_theta: float  #: generalised torque on theta (N m)
    q_phi: float  #: generalised torque on phi (N m)
    v_slip: float  #: slip speed of the disk's contact point (m/s)
    pen: float  #: penetration R - gap (m), <= 0 out of contact
    power: float  #: power friction takes out of the rotor (W; the ``paper`` law can make it < 0)


#: The case's law.  The kernels below are written for Kelvin-Voigt's (code 0), the first registered;
#: ``law_kernels`` compiles another law's copies of them, and ``engine._jit.rebind`` carries those
#: into the contact, the right-hand side, the metrics and the case loop, so a loop holds one law and
#: no branch over laws.  Each checks the case's code: a kernel of another law gives NaN, which ends
#: the case as non-finite, never another law's force.
_FIRST = LAWS[0]
law_prepare = _FIRST.prepare
law_normal_force = _FIRST.normal_force
law_normal_force_partials = _FIRST.normal_force_partials
law_contact_time = _FIRST.contact_time
law_touch_down = _FIRST.touch_down
law_lift_off = _FIRST.lift_off
LAW_CODE = 0
LAW_BASE = LAW_BASES[0]
LAW_MEM = LAW_MEMORY[0]


@hot
def normal_force(pen, pen_rate, p):
    """F_n (N) of the case's law at penetration ``pen`` > 0 and its rate, before any clip."""
    if p[P_CONTACT_LAW] != LAW_CODE:
        return math.nan
    return law_normal_force(pen, pen_rate, p, LAW_BASE, LAW_MEM)


@hot
def normal_force_partials(pen, pen_rate, p):
    """(dF_n/dpen, dF_n/dpen_rate) of the case's law."""
    if p[P_CONTACT_LAW] != LAW_CODE:
        return math.nan, math.nan
    return law_normal_force_partials(pen, pen_rate, p, LAW_BASE, LAW_MEM)


#: A typical approach speed, for the contact time of a law whose contact time depends on it
#: (Hertzian) where a step threshold needs one before any impact is known: the disk's orbit speed
#: near the gap at the critical speed, about 1 mm x 14 rad/s.  The metrics' Simpson threshold and
#: DOP853's landing tolerance are fractions of the contact time at this speed.
TYPICAL_APPROACH_SPEED_M_S = 0.01


@hot
def contact_time(m, v, p):
    """Length (s) of a head-on contact of mass ``m`` at approach speed ``v`` under the case's law."""
    if p[P_CONTACT_LAW] != LAW_CODE:
        return math.nan
    return law_contact_time(m, v, p, LAW_BASE)


@jit
def prepare(p):
    """Set the case's law's memory as a case starts (constants it derives from its fields, and no
    contact yet)."""
    law_prepare(p, LAW_BASE, LAW_MEM)


@hot
def touch_down(pen_rate, p):
    """Tell the case's law that a contact began at approach speed ``pen_rate`` (its memory)."""
    law_touch_down(pen_rate, p, LAW_BASE, LAW_MEM)


@hot
def lift_off(p):
    """Tell the case's law that the contact ended."""
    law_lift_off(p, LAW_BASE, LAW_MEM)


@hot
def contact_mass(p):
    """The mass a head-on impact moves: the disk's m1 = m_d + m_e against the stator
    (``impact_mass``)."""
    return impact_mass(p[P_M_D] + p[P_M_E], p)


@hot
def impact_mass(m1, p):
    """The mass a head-on impact of the disk (mass ``m1``) moves: ``m1`` itself against a fixed
    ring.  A stator that moves replaces it (``engine.model.stator``: a flexible ring's is the reduced
    mass of the pair)."""
    return m1


@hot
def stribeck_mu(v_slip, p):
    """The Stribeck friction coefficient at slip speed ``v_slip`` and its derivative along it:
    mu(v) = mu + (mu_static - mu) exp(-(v / v_stribeck)^2), the static value at rest falling to
    the kinetic ``mu`` above a few v_stribeck."""
    u = v_slip / p[P_V_STRIBECK_M_S]
    bump = (p[P_MU_STATIC] - p[P_MU]) * exp(-u * u)
    return p[P_MU] + bump, -2.0 * u / p[P_V_STRIBECK_M_S] * bump


# Inlined at Numba's level: with the laws' dispatch in it, LLVM no longer inlined it into the RHS
# by itself, and the call cost the RHS in contact 25 % (24.3 -> 30.3 ns; make bench).
@hot(inline="always")
def contact(s, p):
    """The contact loads on the disk at state ``s`` (``Contact``)."""
    x = s[I_X]
    y = s[I_Y]
    gap = p[P_GAP_M]
    r_sq = x * x + y * y
    if p[P_RING] == 0.0 or r_sq <= gap * gap:
        return Contact(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.sqrt(r_sq) - gap, 0.0)
    r = math.sqrt(r_sq)
    inv_r = 1.0 / r
    nx = x * inv_r
    ny = y * inv_r
    vx = s[I_VX]
    vy = s[I_VY]
    phi_dot = s[I_PHIDOT]
    pen = r - gap
    pen_rate = nx * vx + ny * vy
    tangential_speed = nx * vy - ny * vx  # R psi', the centre's speed along t
    r_d = p[P_R_D_M]
    v_slip = tangential_speed + r_d * (s[I_OMEGA] + phi_dot)
    f_n = normal_force(pen, pen_rate, p)
    mu = p[P_MU]
    if p[P_CONTACT_MODEL] == CONTACT_PAPER:
        f_t = mu * f_n  # fixed direction: always against spin
        f_x = -f_n * nx + f_t * ny
        f_y = -f_n * ny - f_t * nx
        return Contact(f_n, f_x, f_y, 0.0, -f_t * r_d, v_slip, pen, f_t * (tangential_speed + r_d * phi_dot))
    if f_n < 0.0:
        f_n = 0.0  # a ring cannot pull the disk back on separation
    v_eps = p[P_V_EPS_M_S]
    if p[P_FRICTION] == FRICTION_STRIBECK:
        mu = stribeck_mu(v_slip, p)[0]
    f_t = mu * f_n * v_slip / math.sqrt(v_slip * v_slip + v_eps * v_eps)
    f_x = -f_n * nx + f_t * ny
    f_y = -f_n * ny - f_t * nx
    q = -f_t * r_d
    return Contact(f_n, f_x, f_y, q, q, v_slip, pen, f_t * v_slip)


#: Rows of ``contact_partials``' output: the loads, and its columns: the variables they depend on.
DL_FX, DL_FY, DL_Q_THETA, DL_Q_PHI = range(4)
DV_X, DV_Y, DV_VX, DV_VY, DV_ALPHA_DOT = range(5)


@hot
def contact_partials(s, p, d):
    """Partial derivatives of ``contact``'s loads, for the Jacobian.

    ``d`` (shape (4, 5)) receives d(f_x, f_y, q_theta, q_phi) / d(x, y, x', y', alpha'),
    rows ``DL_*``, columns ``DV_*``; zero out of contact.  The kinks (touch-down, and the
    consistent law's F_n >= 0 clip) take the one-sided derivative of the branch in force.

    With n = (x, y)/R: dn_x/dx = n_y^2/R, dn_x/dy = dn_y/dx = -n_x n_y/R, dn_y/dy = n_x^2/R;
    the penetration rate w = n.v and the tangential speed u = n_x y' - n_y x' then have
    dw/dx = -n_y u/R, dw/dy = n_x u/R, du/dx = n_y w/R, du/dy = -n_x w/R; F_n(pen, w) enters
    through its partials k_p = dF_n/dpen and k_w = dF_n/dw.
    """
    for i in range(4):
        for j in range(5):
            d[i, j] = 0.0
    x = s[I_X]
    y = s[I_Y]
    gap = p[P_GAP_M]
    r_sq = x * x + y * y
    if p[P_RING] == 0.0 or r_sq <= gap * gap:
        return
    r = math.sqrt(r_sq)
    inv_r = 1.0 / r
    nx = x * inv_r
    ny = y * inv_r
    vx = s[I_VX]
    vy = s[I_VY]
    pen = r - gap
    w = nx * vx + ny * vy
    u = nx * vy - ny * vx
    r_d = p[P_R_D_M]
    v_slip = u + r_d * (s[I_OMEGA] + s[I_PHIDOT])
    f_n = normal_force(pen, w, p)
    k_p, k_w = normal_force_partials(pen, w, p)
    mu = p[P_MU]
    # Derivatives of n_x, n_y, F_n and v_slip along (x, y, x', y', alpha').
    dnx = (ny * ny * inv_r, -nx * ny * inv_r, 0.0, 0.0, 0.0)
    dny = (-nx * ny * inv_r, nx * nx * inv_r, 0.0, 0.0, 0.0)
    dfn = (k_p * nx - k_w * ny * u * inv_r, k_p * ny + k_w * nx * u * inv_r, k_w * nx, k_w * ny, 0.0)
    dvs = (ny * w * inv_r, -nx * w * inv_r, -ny, nx, r_d)
    paper = p[P_CONTACT_MODEL] == CONTACT_PAPER
    if paper:
        f_t = mu * f_n
    elif f_n < 0.0:  # separating: the clipped force is zero, and so are its derivatives
        return
    else:
        v_eps = p[P_V_EPS_M_S]
        root = math.sqrt(v_slip * v_slip + v_eps * v_eps)
        sgn = v_slip / root
        dsgn = v_eps * v_eps / (root * root * root)
        dmu = 0.0
        if p[P_FRICTION] == FRICTION_STRIBECK:
            mu, dmu = stribeck_mu(v_slip, p)
        f_t = mu * f_n * sgn
    for j in range(5):
        if paper:
            dft = mu * dfn[j]
        else:
            dft = mu * (dfn[j] * sgn + f_n * dsgn * dvs[j]) + dmu * f_n * sgn * dvs[j]
        d[DL_FX, j] = -dfn[j] * nx - f_n * dnx[j] + dft * ny + f_t * dny[j]
        d[DL_FY, j] = -dfn[j] * ny - f_n * dny[j] - dft * nx - f_t * dnx[j]
        d[DL_Q_PHI, j] = -dft * r_d
        d[DL_Q_THETA, j] = 0.0 if paper else -dft * r_d


#: The kernels a law's copy replaces (``law_kernels``).
LAW_KERNELS = (prepare, normal_force, normal_force_partials, contact_time, touch_down, lift_off)


@functools.cache
def law_kernels(code: int) -> dict:
    """``{kernel: its copy for the law of this code}`` for the kernels in ``LAW_KERNELS``, for
    ``engine._jit.rebind``; empty for the law they are written for."""
    if code == LAW_CODE:
        return {}
    if not 0 <= code < len(LAWS):
        raise ValueError(f"contact_law code {code} is not a registered law (0-{len(LAWS) - 1})")
    law = LAWS[code]
    bindings = {"law_prepare": law.prepare, "law_normal_force": law.normal_force,
                "law_normal_force_partials": law.normal_force_partials, "law_contact_time": law.contact_time,
                "law_touch_down": law.touch_down, "law_lift_off": law.lift_off, "LAW_CODE": code,
                "LAW_BASE": LAW_BASES[code], "LAW_MEM": LAW_MEMORY[code]}
    return {kernel: specialise(python_of(kernel), law.NAME, bindings, **kept_options(kernel))
            for kernel in LAW_KERNELS}


def for_law(kernel, code: int):
    """``kernel`` (one of ``LAW_KERNELS``) compiled for the law of this code."""
    return law_kernels(code).get(kernel, kernel)
