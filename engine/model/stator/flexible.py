"""A flexible stator: a rigid ring of mass m_s on an isotropic support (k_s, c_s).

The ring takes the contact force's reaction, m_s x_s'' = -k_s x_s - c_s x_s' - F_x, and the
rotor moves as it does against a fixed ring at its absolute position (relative + ring), under a
contact force of the relative state.  The state is the rotor's 8, with x and y the disk's
displacement relative to the ring, then the ring's [x_s, y_s, x_s', y_s'].
"""
from __future__ import annotations

from ..._jit import HOT_OPTIONS, specialise, unbound
from ...layout import check_indices
from ..field import Field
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
LANDS = False  # the contact is on the relative orbit, where DOP853's landing is not written
#: The Jacobian's scratch: the contact's partials in its first rows, the shaft's block after them.
JACOBIAN_WORK_SHAPE = (4 + N_STATE, N_STATE)

# Bound by ``kernels``: the rotor's and the contact's kernels import the parameter layout, which
# this module's FIELDS are part of, so this module cannot import them; and where m_s sits in it.
BASE = unbound("BASE")
contact = unbound("contact")
contact_partials = unbound("contact_partials")
contact_force_partials = unbound("contact_force_partials")
rotor_accelerations = unbound("rotor_accelerations")
rotor_jacobian = unbound("rotor_jacobian")


def kernels(base: int) -> dict:
    """The rotor's right-hand side, Jacobian and impact mass, replaced by the ring's, compiled for
    its fields at ``base``."""
    from ..contact import forces
    from .. import rhs

    bound = {"BASE": base, "contact": forces.contact, "contact_partials": forces.contact_partials,
             "contact_force_partials": rhs.contact_force_partials, "rotor_accelerations": rhs.rotor_accelerations,
             "rotor_jacobian": rhs.rotor_jacobian}
    return {rhs.rhs: specialise(ring_rhs, NAME, bound, **HOT_OPTIONS),
            rhs.jacobian: specialise(ring_jacobian, NAME, bound, **HOT_OPTIONS),
            forces.impact_mass: specialise(impact_mass, NAME, bound, **HOT_OPTIONS)}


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
