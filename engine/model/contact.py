"""Contact between the disk and the fixed annular ring (paper, section 2.2; notes, section 4).

Two models, chosen per case by ``p[P_CONTACT_MODEL]``:

``paper`` (code 1), exactly as printed:
    F_n = (K_c p + C_c p') H(p),  F = -F_n n - mu F_n t,  torque -mu F_n R_d on phi only.
    Friction always opposes spin, F_n may pull (negative), and the motor never feels friction.

``consistent`` (code 0, the default):
    F_n = max(0, K_c p + C_c p') for p > 0; friction -mu F_n sgn_eps(v_s) t, opposing the
    slip speed v_s = R psi' + R_d (theta' + phi') of the disk's contact point, with
    sgn_eps(v) = v / sqrt(v^2 + v_eps^2); its torque -mu F_n sgn_eps(v_s) R_d enters both
    Q_theta and Q_phi, because the disk angle is theta + phi (virtual work).

With the ring at the origin: R = |(x, y)|, p = R - gap, n = (x, y)/R, t = (-y, x)/R.
"""
from __future__ import annotations

import math

from .._jit import hot
from .params import (
    CONTACT_PAPER,
    P_C_C,
    P_CONTACT_MODEL,
    P_GAP_M,
    P_K_C,
    P_MU,
    P_R_D_M,
    P_RING,
    P_V_EPS_M_S,
)


@hot
def contact_forces(x, y, vx, vy, alpha_dot, phi_dot, p):
    """Contact loads on the disk for the state given.

    Parameters
    ----------
    x, y : float
        Disk-centre position (m).
    vx, vy : float
        Disk-centre velocity (m/s).
    alpha_dot, phi_dot : float
        Disk spin speed theta' + phi' and torsion rate phi' (rad/s).
    p : ndarray, shape (N_PARAMS,)
        Case parameters.

    Returns
    -------
    tuple of float
        ``(f_n, f_x, f_y, q_theta, q_phi, v_slip, penetration, friction_power)``: normal
        force (N), force on the disk (N), generalised torques on theta and phi (N m),
        contact-point slip speed (m/s), penetration R - gap (m, <= 0 out of contact) and
        the power friction takes out of the rotor (W; the ``paper`` law can make it < 0).
    """
    gap = p[P_GAP_M]
    r_sq = x * x + y * y
    if p[P_RING] == 0.0 or r_sq <= gap * gap:
        r = math.sqrt(r_sq)
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, r - gap, 0.0
    r = math.sqrt(r_sq)
    inv_r = 1.0 / r
    nx = x * inv_r
    ny = y * inv_r
    pen = r - gap
    pen_rate = nx * vx + ny * vy
    tangential_speed = nx * vy - ny * vx  # R psi', the centre's speed along t
    r_d = p[P_R_D_M]
    v_slip = tangential_speed + r_d * alpha_dot
    f_n = p[P_K_C] * pen + p[P_C_C] * pen_rate
    mu = p[P_MU]
    if p[P_CONTACT_MODEL] == CONTACT_PAPER:
        f_t = mu * f_n  # fixed direction: always against spin
        f_x = -f_n * nx + f_t * ny
        f_y = -f_n * ny - f_t * nx
        q_phi = -f_t * r_d
        power = f_t * (tangential_speed + r_d * phi_dot)
        return f_n, f_x, f_y, 0.0, q_phi, v_slip, pen, power
    if f_n < 0.0:
        f_n = 0.0  # a ring cannot pull the disk back on separation
    v_eps = p[P_V_EPS_M_S]
    f_t = mu * f_n * v_slip / math.sqrt(v_slip * v_slip + v_eps * v_eps)
    f_x = -f_n * nx + f_t * ny
    f_y = -f_n * ny - f_t * nx
    q = -f_t * r_d
    return f_n, f_x, f_y, q, q, v_slip, pen, f_t * v_slip


#: Rows of ``contact_partials``' output: the loads, and its columns: the variables they depend on.
DL_FX, DL_FY, DL_Q_THETA, DL_Q_PHI = range(4)
DV_X, DV_Y, DV_VX, DV_VY, DV_ALPHA_DOT = range(5)


@hot
def contact_partials(x, y, vx, vy, alpha_dot, p, d):
    """Partial derivatives of ``contact_forces``' loads, for the Jacobian.

    ``d`` (shape (4, 5)) receives d(f_x, f_y, q_theta, q_phi) / d(x, y, x', y', alpha'),
    rows ``DL_*``, columns ``DV_*``; zero out of contact.  The kinks (touch-down, and the
    consistent law's F_n >= 0 clip) take the one-sided derivative of the branch in force.

    With n = (x, y)/R: dn_x/dx = n_y^2/R, dn_x/dy = dn_y/dx = -n_x n_y/R, dn_y/dy = n_x^2/R;
    the penetration rate w = n.v and the tangential speed u = n_x y' - n_y x' then have
    dw/dx = -n_y u/R, dw/dy = n_x u/R, du/dx = n_y w/R, du/dy = -n_x w/R.
    """
    for i in range(4):
        for j in range(5):
            d[i, j] = 0.0
    gap = p[P_GAP_M]
    r_sq = x * x + y * y
    if p[P_RING] == 0.0 or r_sq <= gap * gap:
        return
    r = math.sqrt(r_sq)
    inv_r = 1.0 / r
    nx = x * inv_r
    ny = y * inv_r
    pen = r - gap
    w = nx * vx + ny * vy
    u = nx * vy - ny * vx
    r_d = p[P_R_D_M]
    v_slip = u + r_d * alpha_dot
    k_c = p[P_K_C]
    c_c = p[P_C_C]
    f_n = k_c * pen + c_c * w
    mu = p[P_MU]
    # Derivatives of n_x, n_y, F_n and v_slip along (x, y, x', y', alpha').
    dnx = (ny * ny * inv_r, -nx * ny * inv_r, 0.0, 0.0, 0.0)
    dny = (-nx * ny * inv_r, nx * nx * inv_r, 0.0, 0.0, 0.0)
    dfn = (k_c * nx - c_c * ny * u * inv_r, k_c * ny + c_c * nx * u * inv_r, c_c * nx, c_c * ny, 0.0)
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
        f_t = mu * f_n * sgn
    for j in range(5):
        if paper:
            dft = mu * dfn[j]
        else:
            dft = mu * (dfn[j] * sgn + f_n * dsgn * dvs[j])
        d[DL_FX, j] = -dfn[j] * nx - f_n * dnx[j] + dft * ny + f_t * dny[j]
        d[DL_FY, j] = -dfn[j] * ny - f_n * dny[j] - dft * nx - f_t * dnx[j]
        d[DL_Q_PHI, j] = -dft * r_d
        d[DL_Q_THETA, j] = 0.0 if paper else -dft * r_d
