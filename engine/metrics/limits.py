"""What the model represents and what the rig can bear, per row of a block.

Vectorised like ``classify``: each function takes a parameter block ``P`` (n, N_PARAMS) and, where
the case's own motion decides, its metrics ``OUT`` (n, N_METRICS).

* **The planar model's frequency range** (``model_frequency_limit_hz``).  The model keeps one
  bending mode: the disk's translation on the shaft's stiffness k_b.  The shaft that carries the disk
  is one system, a beam clamped at the motor with the disk's mass and tilt inertia at its end; its
  next mode, bending and tilt together, is the first the model does not have (46.5 Hz for the
  paper's rig at rest).  Gyroscopics split it with spin: the disk's tilt meets J_d - J_p Omega / w at
  a whirl w (negative backward), lower for backward whirl (41.1 Hz at 12 Hz), higher forward.
  docs/closed_forms.md, section 5, derives it.
* **The rig's strength** (``strength_ratios``): the shaft's torsional shear and bending stresses and
  the contact's peak (Hertz) pressure, each at its largest over the run, over the stress at which the
  rig's material first yields.
* **The drive** (``drive_torque_ratio``): the torque a set-speed drive took, over what the paper's
  motor curve gives at that speed.
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import entry, jit
from ..model.motor import motor_torque_array
from ..model.rotor import (
    DRIVE_CONSTANT_SPEED,
    DRIVE_CONTROLLED,
    DRIVE_MOTOR,
    MATERIAL_NONE,
    P_CONTACT_WIDTH_M,
    P_DRIVE,
    P_GAP_M,
    P_J,
    P_J_D,
    P_K_B,
    P_K_T,
    P_MATERIAL,
    P_M_D,
    P_M_E,
    P_POISSON_RATIO,
    P_R_D_M,
    P_SHAFT_DIAMETER_M,
    P_SHAFT_LENGTH_M,
    P_SHAFT_MASS_KG,
    P_SPEED_HZ,
    P_TORQUE_SCALE,
    P_YIELD_STRENGTH_PA,
    P_YOUNGS_MODULUS_PA,
)
from .modes import second_mode_hz
from .online import (
    M_FN_MAX_N,
    M_HOLD_START_S,
    M_SHAFT_AMP_MAX_M,
    M_SPEED_FINAL_HZ,
    M_SPEED_MEAN_HZ,
    M_TORQUE_MAX_NM,
    M_TORSION_MAX_RAD,
    M_WHIRL_FREQ_HZ,
)

#: The von Mises shear yield: tau_y = sigma_y / sqrt(3).
SHEAR_YIELD_FRACTION = 1.0 / math.sqrt(3.0)
#: The peak Hertz pressure at which a line contact first yields beneath its surface, over the yield
#: strength (von Mises, nu = 0.3: Johnson, Contact Mechanics, 1985, section 6.2, p0 = 1.79 sigma_y).
CONTACT_YIELD_PRESSURE = 1.79


@jit
def _coupled_mode_rows(rows, out):
    """``coupled_mode_hz``'s compiled pass: per row of ``rows`` (EI, rho A, L, M, J_d, J_p Omega, direction),
    the mode ``second_mode_hz`` finds.  Compiled: a map's block has a few dozen rows and a case one, and
    NumPy's call per operation cost the scan and its bisection a few milliseconds a row."""
    for i in range(rows.shape[0]):
        ei, rho_a, length, tip, tilt, spin, direction = rows[i]
        out[i] = second_mode_hz(ei, rho_a, length, tip, tilt, spin, direction)


def coupled_mode_hz(P: np.ndarray, spin_hz, backward) -> np.ndarray:
    """Per row, the shaft's second mode (Hz) with the disk at its end, at spin ``spin_hz``, of the
    backward (``backward`` True) or forward whirl: the first mode above the one the model keeps.

    The shaft is an Euler-Bernoulli beam clamped at the motor, EI = k_b L^3 / 3 (the model's k_b is the
    cantilever's), mass m_shaft; at its end the disk's mass m_d + m_e, tilt inertia J_d and polar
    inertia J (gyroscopics).  The roots of ``_frequency_determinant`` are bracketed on a scan of beta L
    and refined by bisection (``_coupled_mode_rows``); the second root is the limit.  NaN where fewer
    than two are found."""
    P = np.atleast_2d(P)
    n = len(P)
    length = P[:, P_SHAFT_LENGTH_M]
    spin = P[:, P_J] * 2.0 * math.pi * np.broadcast_to(np.asarray(spin_hz, dtype=float), (n,))
    direction = np.where(np.broadcast_to(np.asarray(backward, dtype=bool), (n,)), -1.0, 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):  # zero sizes are refused by their bounds: NaN here
        rows = np.column_stack([P[:, P_K_B] * (length * length * length) / 3.0, P[:, P_SHAFT_MASS_KG] / length, length,
                                P[:, P_M_D] + P[:, P_M_E], P[:, P_J_D], spin, direction]).astype(np.float64)
    # A block's rows share their shaft and disk, and many their spin: each distinct row is solved once.
    distinct, back = np.unique(rows, axis=0, return_inverse=True) if n > 1 else (rows, np.zeros(n, dtype=np.int64))
    out = np.empty(len(distinct))
    entry(_coupled_mode_rows)(np.ascontiguousarray(distinct), out)
    return out[back.reshape(-1)]


def case_spin_hz(P: np.ndarray, OUT: np.ndarray) -> np.ndarray:
    """The spin (Hz) a case's frequency range is taken at: its window's mean spin, else (no window) its
    set speed or, for a run-up, its final one."""
    P, OUT = np.atleast_2d(P), np.atleast_2d(OUT)
    fallback = np.where(P[:, P_DRIVE] == DRIVE_MOTOR, OUT[:, M_SPEED_FINAL_HZ], P[:, P_SPEED_HZ])
    mean = OUT[:, M_SPEED_MEAN_HZ]
    return np.where(np.isfinite(mean), mean, fallback)


def model_frequency_limit_hz(P: np.ndarray, OUT: np.ndarray) -> np.ndarray:
    """The highest frequency (Hz) the planar model represents for each case: the coupled mode of the
    shaft and disk (``coupled_mode_hz``) at the case's spin, for its whirl's direction (backward, the
    lower, where the window whirls backward or not at all)."""
    P, OUT = np.atleast_2d(P), np.atleast_2d(OUT)
    backward = ~(OUT[:, M_WHIRL_FREQ_HZ] > 0.0)
    return coupled_mode_hz(P, np.abs(case_spin_hz(P, OUT)), backward)


def strength_ratios(P: np.ndarray, OUT: np.ndarray) -> dict[str, np.ndarray]:
    """Per row, the rig's largest stresses over the stress at which its material first yields (1 = at
    yield); NaN where the material is ``none``:

    * ``shaft_shear_ratio``: the shaft's torsional shear 16 k_t |phi|max / (pi d^3) over sigma_y / sqrt(3);
    * ``shaft_bending_ratio``: its bending stress at the motor, 32 (k_b R_max L) / (pi d^3), R_max its end's
      largest deflection (``shaft_amp_max_m``; k_b R is the force that bends it), over sigma_y;
    * ``contact_pressure_ratio``: the line contact's peak pressure sqrt(F_max E* / (pi R' b)) at the
      largest normal force (R' = R_d (R_d + gap) / gap, b the contact's width, E* = E / (2 (1 - nu^2)))
      over 1.79 sigma_y, where the contact first yields beneath its surface (0 without contact).
    """
    with np.errstate(invalid="ignore", divide="ignore"):  # zero sizes are refused by their bounds: NaN here
        return _strength_ratios(np.atleast_2d(P), np.atleast_2d(OUT))


def _strength_ratios(P, OUT):
    d = P[:, P_SHAFT_DIAMETER_M]
    sigma_y = np.where(P[:, P_MATERIAL] == MATERIAL_NONE, np.nan, P[:, P_YIELD_STRENGTH_PA])
    shear = 16.0 * P[:, P_K_T] * OUT[:, M_TORSION_MAX_RAD] / (math.pi * d**3)
    bending = 32.0 * P[:, P_K_B] * OUT[:, M_SHAFT_AMP_MAX_M] * P[:, P_SHAFT_LENGTH_M] / (math.pi * d**3)
    force = np.where(OUT[:, M_FN_MAX_N] > 0.0, OUT[:, M_FN_MAX_N], 0.0)
    pressure = hertz_peak_pressure(force, P[:, P_CONTACT_WIDTH_M], P[:, P_GAP_M], P[:, P_YOUNGS_MODULUS_PA],
                                   P[:, P_POISSON_RATIO], P[:, P_R_D_M])
    return {
        "shaft_shear_ratio": shear / (SHEAR_YIELD_FRACTION * sigma_y),
        "shaft_bending_ratio": bending / sigma_y,
        "contact_pressure_ratio": pressure / (CONTACT_YIELD_PRESSURE * sigma_y),
    }


def contact_relative_radius(disk_radius_m, gap_m):
    """R' = R_d (R_d + gap) / gap (m): the relative radius of the disk in a bore of radius R_d + gap, an
    internal contact, the bore's curvature subtracting (Johnson, Contact Mechanics, 1985, ch. 4)."""
    return disk_radius_m * (disk_radius_m + gap_m) / gap_m


def contact_modulus(youngs_modulus, poisson):
    """E* = E / (2 (1 - nu^2)) (Pa): the contact modulus of two bodies of one material."""
    return youngs_modulus / (2.0 * (1.0 - poisson**2))


def hertz_peak_pressure(force_n, width_m, gap_m, youngs_modulus, poisson, disk_radius_m):
    """The peak pressure p0 = sqrt(F E* / (pi R' b)) (Pa) of the line contact of the disk in its bore, both of
    one material (Johnson, Contact Mechanics, 1985, ch. 4); floats or numpy arrays."""
    relative = contact_relative_radius(disk_radius_m, gap_m)
    return np.sqrt(np.maximum(force_n, 0.0) * contact_modulus(youngs_modulus, poisson) / (math.pi * relative * width_m))


#: ``rig_limit``: which of the rig's strength limits a case breaks (the furthest beyond, where several).
RIG_LIMITS = ("none", "shaft_torsion", "shaft_bending", "contact_pressure", "not_judged")
_LIMIT_OF_RATIO = {"shaft_shear_ratio": "shaft_torsion", "shaft_bending_ratio": "shaft_bending",
                   "contact_pressure_ratio": "contact_pressure"}


def rig_limits(ratios: dict[str, np.ndarray], judged: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(within, limit) per row: ``within`` 1.0 / 0.0 / NaN (not judged: no material, or a case whose solver
    failed) whether every ratio of ``strength_ratios`` is at most 1, and ``limit`` the label in
    ``RIG_LIMITS`` of the ratio furthest beyond 1."""
    names = list(_LIMIT_OF_RATIO)
    stacked = np.column_stack([ratios[name] for name in names])
    judged = judged & np.isfinite(stacked).all(axis=1)
    worst = np.argmax(np.where(np.isfinite(stacked), stacked, -np.inf), axis=1)
    beyond = judged & (stacked.max(axis=1, initial=-np.inf) > 1.0)
    limit = np.full(len(stacked), "none", dtype=object)
    limit[beyond] = np.array([_LIMIT_OF_RATIO[names[i]] for i in worst[beyond]], dtype=object)
    limit[~judged] = "not_judged"
    within = np.where(judged, np.where(beyond, 0.0, 1.0), np.nan)
    return within, limit


def drive_torque_ratio(P: np.ndarray, OUT: np.ndarray) -> np.ndarray:
    """Per row, the window's largest drive torque over the paper's motor curve at the set speed (times
    ``torque_scale`` where the drive reads it): a constant-speed case's against T_m(Omega), a controlled
    one's or a run-up held at its target against s T_m there.  Above 1, the paper's motor could not have
    held that speed (at or below it where the controlled drive held it; inf where the curve gives nothing,
    past its no-load speed).  NaN for a run-up that was not held: its torque is the curve's."""
    P, OUT = np.atleast_2d(P), np.atleast_2d(OUT)
    drive = P[:, P_DRIVE]
    held = (drive == DRIVE_MOTOR) & np.isfinite(OUT[:, M_HOLD_START_S])
    set_hz = np.where(drive == DRIVE_MOTOR, OUT[:, M_SPEED_MEAN_HZ], P[:, P_SPEED_HZ])
    scale = np.where(drive == DRIVE_CONSTANT_SPEED, 1.0, P[:, P_TORQUE_SCALE])
    applies = ((drive == DRIVE_CONSTANT_SPEED) | (drive == DRIVE_CONTROLLED) | held) & np.isfinite(set_hz)
    # torque_limit's curve, clipped at zero past the no-load speed (the kernel's own pieces, in NumPy).
    available = np.maximum(motor_torque_array(2.0 * math.pi * np.where(applies, set_hz, 0.0), scale), 0.0)
    torque = OUT[:, M_TORQUE_MAX_NM]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(available > 0.0, torque / available, np.where(torque > 0.0, math.inf, 0.0))
    return np.where(applies, ratio, np.nan)
