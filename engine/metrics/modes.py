"""The shaft and disk's coupled mode: the first frequency the planar model does not represent.

The model keeps one bending mode, the disk's translation on the shaft's stiffness k_b.  The shaft that
carries the disk is a beam clamped at the motor with the disk's mass, tilt inertia and (spinning) polar
inertia at its end; its second mode, bending and tilt together, is the limit (docs/closed_forms.md,
section 5).  Scalar kernels: ``engine.metrics.limits`` solves a block's rows with them after a run, and
the case loop solves its own case with them while it runs (``stop_beyond_model_s``), from the same
parameters by the same arithmetic, so both give the same limit.
"""
from __future__ import annotations

import math

from .._jit import jit
from ..model.same_math import sincos, sinh_cosh
from ..model.rotor import P_J, P_J_D, P_K_B, P_M_D, P_M_E, P_SHAFT_LENGTH_M, P_SHAFT_MASS_KG

#: Points of the scan in beta L that brackets the modes before bisection refines them (a step of 0.08: the
#: roots lie a unit or more apart, the paper's rig's first two at 0.55 and 2.53), and its end: past the
#: bare clamped-free beam's second and third modes (4.694, 7.855).  A row whose second root lies beyond
#: the scan gets NaN.
MODE_SCAN_POINTS = 100
MODE_SCAN_MAX = 8.0


@jit
def _frequency_determinant(lam, ei, rho_a, length, tip_mass, tilt_inertia, spin, direction):
    """The frequency equation of the clamped shaft with the disk at its end, at beta L = ``lam``: the
    determinant of the two end conditions, EI w''(L) = J_eff w^2 w'(L) and EI w'''(L) = -M w^2 w(L), on
    w = A (cosh - cos) + B (sinh - sin) (clamped at the motor).  ``direction`` +1 forward, -1
    backward: J_eff w^2 = J_d w^2 - direction J_p Omega w (``spin`` is J_p Omega).  Divided by cosh^2 so
    it stays of order one."""
    beta = lam / length
    w = beta * beta * math.sqrt(ei / rho_a)
    sh, ch = sinh_cosh(lam)
    s, c = sincos(lam)
    rotary = tilt_inertia * w * w - direction * spin * w  # J_eff w^2, the gyroscopic share J_p Omega w
    translational = tip_mass * w * w
    a11 = ei * beta**2 * (ch + c) - rotary * beta * (sh + s)
    a12 = ei * beta**2 * (sh + s) - rotary * beta * (ch - c)
    a21 = ei * beta**3 * (sh - s) + translational * (ch - c)
    a22 = ei * beta**3 * (ch + c) + translational * (sh - s)
    return (a11 * a22 - a12 * a21) / (ch * ch)



@jit
def second_mode_hz(ei, rho_a, length, tip, tilt, spin, direction):
    """The second root of ``_frequency_determinant`` (Hz), bracketed on a scan of ``MODE_SCAN_POINTS``
    up to ``MODE_SCAN_MAX`` in beta L and bisected; NaN where the scan holds fewer than two roots, or
    for a shaft of no stiffness, mass or length."""
    if not (ei > 0.0 and rho_a > 0.0 and length > 0.0):
        return math.nan
    step = MODE_SCAN_MAX / MODE_SCAN_POINTS
    roots = 0
    lo = step
    f_lo = _frequency_determinant(lo, ei, rho_a, length, tip, tilt, spin, direction)
    for k in range(2, MODE_SCAN_POINTS + 1):
        hi = k * step
        f_hi = _frequency_determinant(hi, ei, rho_a, length, tip, tilt, spin, direction)
        if (f_lo < 0.0) != (f_hi < 0.0):
            roots += 1
            if roots == 2:
                for _ in range(40):  # the bracket's 0.08 to below 1e-13
                    mid = 0.5 * (lo + hi)
                    f_mid = _frequency_determinant(mid, ei, rho_a, length, tip, tilt, spin, direction)
                    if (f_mid < 0.0) == (f_lo < 0.0):
                        lo, f_lo = mid, f_mid
                    else:
                        hi = mid
                lam = 0.5 * (lo + hi)
                return (lam / length) ** 2 * math.sqrt(ei / rho_a) / (2.0 * math.pi)
        lo, f_lo = hi, f_hi
    return math.nan


@jit
def case_mode_hz(p, spin_hz, backward):
    """The coupled mode (Hz) of the case ``p`` at spin ``spin_hz`` (Hz) for backward (``backward``) or
    forward whirl: ``engine.metrics.limits.coupled_mode_hz``'s row, term for term (EI = k_b L^3 / 3, L^3
    as two products, as there)."""
    length = p[P_SHAFT_LENGTH_M]
    return second_mode_hz(p[P_K_B] * (length * length * length) / 3.0, p[P_SHAFT_MASS_KG] / length, length,
                          p[P_M_D] + p[P_M_E], p[P_J_D], p[P_J] * 2.0 * math.pi * spin_hz,
                          -1.0 if backward else 1.0)
