"""The parameter vector of one case: an ordered field list and the index constants made from it.

A case is one float64 vector ``p`` of length ``N_PARAMS``; a sweep block is an
``(n_cases, N_PARAMS)`` array.  ``P_<NAME>`` is the index of field ``<name>``
(upper-cased).  Every value is SI; a name carries its unit where the unit could be
guessed wrong (``gap_m``, ``speed_hz``).  Defaults are the paper's (Table 1,
read as in ``shared/physics-notes.md``, section 2).

Enumerated fields (``drive``, ``contact_model``) are stored as the float of their
code; ``DRIVES`` and ``CONTACT_MODELS`` map names to codes.
"""
from __future__ import annotations

from typing import NamedTuple


class Field(NamedTuple):
    name: str
    default: float
    unit: str
    doc: str


#: The motor-rotor inertia J_m is not in the paper.  This value is calibrated so that
#: the 100 % run-up without the ring peaks at 3.10 x omega_c (the model's own
#: omega_c), see ``engine/calibration.py`` and the README.
J_M_CALIBRATED = 2.4e-4

FIELDS: tuple[Field, ...] = (
    Field("m_d", 2.5, "kg", "disk mass"),
    Field("R_d_m", 0.050, "m", "disk radius"),
    Field("gap_m", 0.9e-3, "m", "radial gap between disk and ring, delta"),
    Field("k_b", 506.1, "N/m", "flexural stiffness of the shaft"),
    Field("k_t", 51.8, "N m/rad", "torsional stiffness of the shaft"),
    Field("c_b", 0.01, "N s/m", "flexural damping coefficient (or give zeta_b)"),
    Field("c_t", 0.01, "N m s/rad", "torsional damping coefficient (or give zeta_t)"),
    Field("K_c", 1.0e6, "N/m", "contact stiffness"),
    Field("C_c", 0.1, "N s/m", "contact damping"),
    Field("m_e", 0.03, "kg", "unbalance mass"),
    Field("ex_m", 0.0282, "m", "unbalance position along the disk x_d axis"),
    Field("ey_m", 0.0282, "m", "unbalance position along the disk y_d axis"),
    Field("J", 3.125e-3, "kg m^2", "disk polar inertia (solid disk, m_d R_d^2 / 2)"),
    Field("J_m", J_M_CALIBRATED, "kg m^2", "motor-rotor inertia (not in the paper; calibrated)"),
    Field("mu", 0.1, "-", "Coulomb friction coefficient between disk and ring"),
    Field("speed_hz", 2.29, "Hz", "spin speed in constant_speed mode (the paper's omega_c)"),
    Field("torque_scale", 1.0, "-", "scale s of the motor torque polynomial (1.0 = 100 %)"),
    Field("drive", 1.0, "code", "0 = motor (run-up from rest), 1 = constant_speed"),
    Field("contact_model", 0.0, "code", "0 = consistent (default), 1 = paper (as printed)"),
    Field("ring", 1.0, "0/1", "1 = the ring is there, 0 = free rotor (no contact at all)"),
    Field("v_eps_m_s", 0.01, "m/s", "slip speed that regularises sign(v_s) in the consistent model"),
    Field("diverge_radius_m", 0.05, "m", "R beyond this ends the case as diverged"),
    Field("x0_m", 0.0, "m", "initial disk-centre x"),
    Field("y0_m", 0.0, "m", "initial disk-centre y"),
    Field("vx0_m_s", 0.0, "m/s", "initial disk-centre x velocity"),
    Field("vy0_m_s", 0.0, "m/s", "initial disk-centre y velocity"),
    Field("theta0_rad", 0.0, "rad", "initial motor angle (the unbalance's phase)"),
    Field("phi0_rad", 0.0, "rad", "initial shaft torsion"),
    Field("phidot0_rad_s", 0.0, "rad/s", "initial torsion rate"),
)

NAMES: tuple[str, ...] = tuple(f.name for f in FIELDS)
N_PARAMS = len(FIELDS)
DEFAULTS = {f.name: f.default for f in FIELDS}

DRIVES = {"motor": 0, "constant_speed": 1}
CONTACT_MODELS = {"consistent": 0, "paper": 1}
ENUMS = {"drive": DRIVES, "contact_model": CONTACT_MODELS}

# Index constants P_M_D, P_R_D_M, P_GAP_M, ...: module globals, so numba folds them.
for _i, _f in enumerate(FIELDS):
    globals()["P_" + _f.name.upper()] = _i
del _i, _f

DRIVE_MOTOR = DRIVES["motor"]
DRIVE_CONSTANT_SPEED = DRIVES["constant_speed"]
CONTACT_CONSISTENT = CONTACT_MODELS["consistent"]
CONTACT_PAPER = CONTACT_MODELS["paper"]

# State layout y = [x, y, theta, phi, x', y', theta', phi'].
N_STATE = 8
I_X, I_Y, I_THETA, I_PHI, I_VX, I_VY, I_OMEGA, I_PHIDOT = range(N_STATE)
