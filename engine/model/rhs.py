"""The equations of motion, Eq. (11): M(alpha) q'' + C q' + K q + P(alpha, alpha') = Q.

The 4x4 mass matrix is solved in closed form.  Subtracting row 4 from row 3 leaves
J_m theta'' = r3 - r4, because m4 - m5 = J_m.  Rows 1, 2 and 4 hold only the disk angle's
acceleration alpha'' = theta'' + phi'', and eliminating x'' and y'' from them gives

    alpha'' = (r4 - (m2 r1 + m3 r2) / m1) / (m5 - (m2^2 + m3^2) / m1),

whose denominator is J + m_e e^2 - m_e^2 e^2 / m1 > 0 for any configuration.  In
``constant_speed`` mode theta'' = 0 and the same rows give x'', y'' and phi''; the theta row
then says what torque the drive must supply (``drive_torque``).  The ``controlled`` drive gives that
torque while the motor's curve allows it (theta'' = (Omega - theta') / tau, which keeps a speed that
starts at Omega there), and the curve's torque beyond (``engine.model.motor.controlled_torque``).
"""
from __future__ import annotations

import math
from types import SimpleNamespace

from .._jit import hot
from .contact.forces import (
    DL_FX,
    DL_FY,
    DL_Q_PHI,
    DL_Q_THETA,
    DV_ALPHA_DOT,
    DV_VX,
    DV_VY,
    DV_X,
    DV_Y,
    contact,
    contact_partials,
    impact_mass,
)
from .same_math import sincos
from .motor import controlled_torque, controlled_torque_slope, motor_torque, motor_torque_slope
from .rotor import (
    DRIVE_CONTROLLED,
    DRIVE_MOTOR,
    P_C_B,
    P_C_T,
    P_DRIVE,
    P_DRIVE_RESPONSE_S,
    P_EX_M,
    P_EY_M,
    P_J,
    P_J_M,
    P_K_B,
    P_K_T,
    P_M_D,
    P_M_E,
    P_SPEED_HZ,
    P_TORQUE_SCALE,
)
from .state import (
    I_OMEGA,
    I_PHI,
    I_PHIDOT,
    I_THETA,
    I_VX,
    I_VY,
    I_X,
    I_Y,
    N_COORDS,
    N_STATE,
)


@hot(inline="always")
def _rotor_terms(x, y, theta, phi, vx, vy, omega, phi_dot, load, p):
    """The closed-form solve's terms at disk-centre position (x, y) and velocity (vx, vy),
    absolute (the shaft's restoring force is -k_b (x, y)), under the contact ``load``: the
    unbalance's mass-matrix entries m2, m3, 1/m1, 1/pivot, alpha', the right-hand sides r1, r2,
    r4 and alpha''.  The accelerations and the Jacobian both start from them."""
    alpha = theta + phi
    alpha_dot = omega + phi_dot
    sin_a, cos_a = sincos(alpha)
    m_e = p[P_M_E]
    ex = p[P_EX_M]
    ey = p[P_EY_M]
    inv_m1 = 1.0 / (p[P_M_D] + m_e)
    m_e_e2 = m_e * (ex * ex + ey * ey)
    # m2^2 + m3^2 = m_e^2 e^2 whatever alpha is, so the pivot below is a constant; with
    # reciprocals taken off the sin/cos path, no division waits on another.
    inv_pivot = 1.0 / (m_e_e2 + p[P_J] - m_e * m_e_e2 * inv_m1)
    m2 = -m_e * (ex * sin_a + ey * cos_a)
    m3 = m_e * (ex * cos_a - ey * sin_a)
    # Centrifugal terms of the unbalance: P_x = -alpha'^2 m3, P_y = alpha'^2 m2.
    ad2 = alpha_dot * alpha_dot
    r1 = load.f_x - p[P_C_B] * vx - p[P_K_B] * x + ad2 * m3
    r2 = load.f_y - p[P_C_B] * vy - p[P_K_B] * y - ad2 * m2
    r4 = load.q_phi - p[P_C_T] * phi_dot - p[P_K_T] * phi
    alpha_dd = (r4 - (m2 * r1 + m3 * r2) * inv_m1) * inv_pivot
    return m2, m3, inv_m1, inv_pivot, alpha_dot, r1, r2, r4, alpha_dd


@hot(inline="always")
def rotor_accelerations(x, y, theta, phi, vx, vy, omega, phi_dot, load, p):
    """(x'', y'', theta'', phi'') of the rotor at absolute disk state (x, y, ...) under the contact
    ``load`` (``_rotor_terms``).

    Inlined into each right-hand side, so the rotor's costs what it did before the ring existed.
    """
    m2, m3, inv_m1, _, _, r1, r2, r4, alpha_dd = _rotor_terms(x, y, theta, phi, vx, vy, omega, phi_dot, load, p)
    drive = p[P_DRIVE]
    if drive == DRIVE_MOTOR:
        theta_dd = (motor_torque(omega, p[P_TORQUE_SCALE]) + load.q_theta - r4) / p[P_J_M]
    elif drive == DRIVE_CONTROLLED:
        theta_dd = (_controlled(omega, r4 - load.q_theta, p) + load.q_theta - r4) / p[P_J_M]
    else:
        theta_dd = 0.0
    return (r1 - m2 * alpha_dd) * inv_m1, (r2 - m3 * alpha_dd) * inv_m1, theta_dd, alpha_dd - theta_dd


@hot(inline="always")
def _controlled(omega, hold, p):
    """The controlled drive's torque at motor speed ``omega`` when ``hold`` would keep the speed."""
    return controlled_torque(omega, hold, 2.0 * math.pi * p[P_SPEED_HZ], p[P_TORQUE_SCALE], p[P_J_M],
                             p[P_DRIVE_RESPONSE_S])


@hot
def rhs(t, s, p, dsdt):
    """Write ds/dt for state ``s`` = [x, y, theta, phi, x', y', theta', phi'] into ``dsdt``.

    Parameters
    ----------
    t : float
        Time (s); the system is autonomous, ``t`` is there for the integrator's signature.
    s : ndarray, shape (N_STATE,)
        State (``engine.model.state``), SI units (m, rad, m/s, rad/s).
    p : ndarray, shape (N_PARAMS,)
        Case parameters.
    dsdt : ndarray, shape (N_STATE,)
        Output.
    """
    vx = s[I_VX]
    vy = s[I_VY]
    omega = s[I_OMEGA]
    phi_dot = s[I_PHIDOT]
    load = contact(s, p)
    ax, ay, theta_dd, phi_dd = rotor_accelerations(s[I_X], s[I_Y], s[I_THETA], s[I_PHI], vx, vy, omega, phi_dot,
                                                   load, p)
    dsdt[I_X] = vx
    dsdt[I_Y] = vy
    dsdt[I_THETA] = omega
    dsdt[I_PHI] = phi_dot
    dsdt[I_VX] = ax
    dsdt[I_VY] = ay
    dsdt[I_OMEGA] = theta_dd
    dsdt[I_PHIDOT] = phi_dd


#: The partials ``jacobian`` needs from the contact: rows of ``contact_partials``' output.
JACOBIAN_WORK_SHAPE = (4, 5)


@hot
def jacobian(t, s, p, jac, work):
    """Write the Jacobian d(ds/dt)/ds of ``rhs`` at state ``s`` into ``jac`` (shape (N_STATE, N_STATE)).

    ``work`` is scratch of shape ``JACOBIAN_WORK_SHAPE``.  Rows 0-3 are [0 | I] (the
    positions' derivatives are the velocities); rows 4-7 differentiate the closed-form
    solve of ``rhs`` term by term: with dm2/dalpha = -m3 and dm3/dalpha = m2,

        d alpha'' = (d r4 - (d m2 r1 + m2 d r1 + d m3 r2 + m3 d r2) / m1) / pivot,
        d x'' = (d r1 - d m2 alpha'' - m2 d alpha'') / m1,   (y'' alike with m3, r2)
        d theta'' = (T'(theta') d theta' + d q_theta - d r4) / J_m   (motor; 0 at constant speed),
        d phi'' = d alpha'' - d theta''.
    """
    load = contact(s, p)
    contact_partials(s, p, work)
    rotor_jacobian(s[I_X], s[I_Y], s[I_THETA], s[I_PHI], s[I_VX], s[I_VY], s[I_OMEGA], s[I_PHIDOT], load, work, True,
                   p, jac, 0)


@hot(inline="always")
def _contact_column(j):
    """The column of ``contact_partials``' output that the rotor's state variable j moves (-1: none)."""
    if j == I_X:
        return DV_X
    if j == I_Y:
        return DV_Y
    if j == I_VX:
        return DV_VX
    if j == I_VY:
        return DV_VY
    if j == I_OMEGA or j == I_PHIDOT:
        return DV_ALPHA_DOT
    return -1


@hot(inline="always")
def contact_force_partials(work, j):
    """(dF_x, dF_y) along the rotor's state variable j, from ``contact_partials``' output ``work``."""
    col = _contact_column(j)
    if col < 0:
        return 0.0, 0.0
    return work[DL_FX, col], work[DL_FY, col]


@hot
def rotor_jacobian(x, y, theta, phi, vx, vy, omega, phi_dot, load, work, with_contact, p, jac, row0):
    """The rotor's block of the Jacobian, into ``jac[row0:row0 + 8, :8]``, at absolute disk state
    (x, y, ...) under the contact ``load``, whose partials along the contact variables are in
    ``work`` (``contact_partials``); ``with_contact`` False leaves them out: the shaft's share alone,
    which is what the ring's own coordinates move."""
    m2, m3, inv_m1, inv_pivot, alpha_dot, r1, r2, r4, alpha_dd = _rotor_terms(x, y, theta, phi, vx, vy, omega,
                                                                               phi_dot, load, p)
    ad2 = alpha_dot * alpha_dot
    c_b = p[P_C_B]
    k_b = p[P_K_B]
    motor = p[P_DRIVE] == DRIVE_MOTOR
    inv_j_m = 1.0 / p[P_J_M]
    torque_slope = motor_torque_slope(omega, p[P_TORQUE_SCALE]) if motor else 0.0
    # The controlled drive: the motor's curve where its limit is in force (as the motor drive), else
    # the speed loop alone, theta'' = (Omega - theta') / tau.
    loop_only = False
    if p[P_DRIVE] == DRIVE_CONTROLLED:
        torque_slope, limited = controlled_torque_slope(omega, r4 - load.q_theta, 2.0 * math.pi * p[P_SPEED_HZ],
                                                        p[P_TORQUE_SCALE], p[P_J_M], p[P_DRIVE_RESPONSE_S])
        motor = limited != 0
        loop_only = not motor
    for i in range(N_COORDS):
        for j in range(N_STATE):
            jac[row0 + i, j] = 1.0 if j == i + N_COORDS else 0.0
    for j in range(N_STATE):
        # The state variable j's effect on the contact variables (x, y, x', y', alpha') and on alpha.
        col = _contact_column(j)
        if not with_contact:
            col = -1
        d_alpha = 1.0 if j == I_THETA or j == I_PHI else 0.0
        d_alpha_dot = 1.0 if j == I_OMEGA or j == I_PHIDOT else 0.0
        dfx = work[DL_FX, col] if col >= 0 else 0.0
        dfy = work[DL_FY, col] if col >= 0 else 0.0
        dq_theta = work[DL_Q_THETA, col] if col >= 0 else 0.0
        dq_phi = work[DL_Q_PHI, col] if col >= 0 else 0.0
        dm2 = -m3 * d_alpha
        dm3 = m2 * d_alpha
        dr1 = dfx + ad2 * dm3 + 2.0 * alpha_dot * d_alpha_dot * m3
        dr2 = dfy - ad2 * dm2 - 2.0 * alpha_dot * d_alpha_dot * m2
        dr4 = dq_phi
        if j == I_X:
            dr1 -= k_b
        elif j == I_Y:
            dr2 -= k_b
        elif j == I_PHI:
            dr4 -= p[P_K_T]
        elif j == I_VX:
            dr1 -= c_b
        elif j == I_VY:
            dr2 -= c_b
        elif j == I_PHIDOT:
            dr4 -= p[P_C_T]
        d_alpha_dd = (dr4 - (dm2 * r1 + m2 * dr1 + dm3 * r2 + m3 * dr2) * inv_m1) * inv_pivot
        if motor:
            d_theta_dd = ((torque_slope if j == I_OMEGA else 0.0) + dq_theta - dr4) * inv_j_m
        elif loop_only:
            d_theta_dd = -1.0 / p[P_DRIVE_RESPONSE_S] if j == I_OMEGA else 0.0
        else:
            d_theta_dd = 0.0
        jac[row0 + I_VX, j] = (dr1 - dm2 * alpha_dd - m2 * d_alpha_dd) * inv_m1
        jac[row0 + I_VY, j] = (dr2 - dm3 * alpha_dd - m3 * d_alpha_dd) * inv_m1
        jac[row0 + I_OMEGA, j] = d_theta_dd
        jac[row0 + I_PHIDOT, j] = d_alpha_dd - d_theta_dd


@hot
def drive_torque_from_contact(s, p, q_theta, q_phi):
    """Torque (N m) the drive puts into the motor shaft, given the contact torques at ``s``.

    ``motor``: the motor curve at the current speed.  ``constant_speed``: the torque that
    holds theta'' = 0.  Row 3 minus row 4 of Eq. (11) reads J_m theta'' = T + q_theta - r4,
    so T = r4 - q_theta = q_phi - c_t phi' - k_t phi - q_theta.  ``controlled``: that torque
    within the motor's curve (``engine.model.motor.controlled_torque``).
    """
    if p[P_DRIVE] == DRIVE_MOTOR:
        return motor_torque(s[I_OMEGA], p[P_TORQUE_SCALE])
    hold = q_phi - p[P_C_T] * s[I_PHIDOT] - p[P_K_T] * s[I_PHI] - q_theta
    if p[P_DRIVE] == DRIVE_CONTROLLED:
        return _controlled(s[I_OMEGA], hold, p)
    return hold


@hot
def drive_torque(s, p):
    """Torque (N m) the drive puts into the motor shaft at state ``s``."""
    load = contact(s, p)
    return drive_torque_from_contact(s, p, load.q_theta, load.q_phi)


#: The rotor's kernels a stator's own are written around and replace (``engine.model.stator``:
#: its ``kernels(base, rotor)`` is given these), by name.
ROTOR_KERNELS = SimpleNamespace(rhs=rhs, jacobian=jacobian, rotor_accelerations=rotor_accelerations,
                                rotor_jacobian=rotor_jacobian, contact_force_partials=contact_force_partials,
                                contact=contact, contact_partials=contact_partials, impact_mass=impact_mass)
