"""The rotor's own parameters: its fields, their index constants and the codes of its enumerations.

The first ``N_CORE`` entries of a case's parameter vector (``engine.model.params`` appends each
stator's and each contact law's after them).  This module imports no stator and no law, so a stator
or a law can read the rotor's fields from it (``P_M_D``, ``P_GAP_M``...) without a circle.
"""
from __future__ import annotations

import numpy as np

from ..layout import check_indices
from .field import Field


#: The motor-rotor inertia J_m is not in the paper.  This value is calibrated so that
#: the 100 % run-up without the ring peaks at 3.10 x omega_c (the model's own
#: omega_c), see ``engine/calibration.py`` and docs/model.md.
J_M_CALIBRATED = 2.4e-4

ROTOR_FIELDS: tuple[Field, ...] = (
    Field("m_d", 2.5, "kg", "disk mass", "> 0"),
    Field("R_d_m", 0.050, "m", "disk radius", "> 0"),
    Field("gap_m", 0.9e-3, "m", "radial gap between disk and ring, delta", "> 0"),
    Field("k_b", 506.1, "N/m", "flexural stiffness of the shaft", "> 0"),
    Field("k_t", 51.8, "N m/rad", "torsional stiffness of the shaft", "> 0"),
    Field("c_b", 0.01, "N s/m", "flexural damping coefficient (or give zeta_b)", ">= 0"),
    Field("c_t", 0.01, "N m s/rad", "torsional damping coefficient (or give zeta_t)", ">= 0"),
    Field("m_e", 0.03, "kg", "unbalance mass", ">= 0"),
    Field("ex_m", 0.0282, "m", "unbalance position along the disk x_d axis"),
    Field("ey_m", 0.0282, "m", "unbalance position along the disk y_d axis"),
    Field("J", 3.125e-3, "kg m^2", "disk polar inertia (solid disk, m_d R_d^2 / 2)", "> 0"),
    Field("J_m", J_M_CALIBRATED, "kg m^2", "motor-rotor inertia (not in the paper; calibrated)", "> 0"),
    Field("mu", 0.1, "-", "Coulomb friction coefficient between disk and ring (at most 10: no dry contact's is "
          "larger)", "in [0, 10]"),
    Field("speed_hz", 2.29, "Hz", "spin speed in constant_speed mode (the paper's omega_c)"),
    Field("torque_scale", 1.0, "-", "scale s of the motor torque polynomial (1.0 = 100 %)", ">= 0"),
    Field("drive", 1.0, "code", "0 = motor (run-up from rest), 1 = constant_speed (an ideal speed source), 2 = "
          "controlled (the set speed held within the motor's torque curve: where rub asks for more, the speed drops)"),
    Field("contact_model", 0.0, "code", "0 = consistent (default), 1 = paper (as printed)"),
    # The codes of the laws and stators are the registries' (``engine.model.params`` lists them here).
    Field("contact_law", 0.0, "code", "the normal-force law (its own parameters below); by code: "),
    Field("ring", 1.0, "code", "the stator (its own parameters below); by code: 0 = none (a free rotor, no contact "
          "at all), "),
    Field("v_eps_m_s", 0.01, "m/s", "slip speed that regularises sign(v_s) in the consistent model", "> 0"),
    Field("friction", 0.0, "code", "the friction coefficient under contact_model = consistent: 0 = coulomb (mu at "
          "any slip speed), 1 = stribeck (mu_static at rest, falling to mu above v_stribeck_m_s)"),
    Field("mu_static", 0.15, "-", "stribeck: the friction coefficient at zero slip (at most 10)", "in [0, 10]"),
    Field("v_stribeck_m_s", 0.01, "m/s", "stribeck: the slip speed over which mu_static falls to mu", "> 0"),
    Field("diverge_radius_m", 0.05, "m", "R beyond this ends the case as diverged", "> 0"),
    Field("x0_m", 0.0, "m", "initial disk-centre x"),
    Field("y0_m", 0.0, "m", "initial disk-centre y"),
    Field("vx0_m_s", 0.0, "m/s", "initial disk-centre x velocity"),
    Field("vy0_m_s", 0.0, "m/s", "initial disk-centre y velocity"),
    Field("theta0_rad", 0.0, "rad", "initial motor angle (the unbalance's phase; within 1e4 rad, where float64 "
          "still resolves the turning angle to 2e-12 rad)", "in [-1e4, 1e4]"),
    Field("phi0_rad", 0.0, "rad", "initial shaft torsion"),
    Field("phidot0_rad_s", 0.0, "rad/s", "initial torsion rate"),
    Field("drive_response_s", 0.02, "s", "controlled drive: the time constant at which its speed loop brings the "
          "speed back to speed_hz once the load is within the motor's torque again", "in (0, 10]"),
    # Read by the validity flags only: the shaft and disk whose coupled bending and tilt mode bounds the
    # frequencies the planar model represents, and what the rig's steel can bear.
    Field("shaft_length_m", 0.620, "m", "shaft length L (Table 1; k_b = 3EI/L^3 gives its EI)", "> 0"),
    Field("shaft_mass_kg", 0.2447, "kg", "shaft mass (steel, 8 mm x 620 mm)", "> 0"),
    Field("J_d", 1.896e-3, "kg m^2", "disk's diametral (tilt) inertia, m_d (3 R_d^2 + h^2) / 12 for the 40 mm disk",
          "> 0"),
    Field("shaft_diameter_m", 0.008, "m", "shaft diameter d (Table 1), for its torsional and bending stresses",
          "in (0, 1]"),
    Field("contact_width_m", 0.040, "m", "length of the line contact between disk and ring (the disk's 40 mm; the "
          "rig's ring is narrower, engine.rig), for the contact's peak pressure", "in (0, 1]"),
    Field("material", 0.0, "code", "what the rig is made of, for its strength limits (within_rig_limits): 0 = steel "
          "(the constants below), 1 = none (the limits are not judged)"),
    Field("youngs_modulus_pa", 200.0e9, "Pa", "material: Young's modulus E (steel; Table 1's k_b = 3EI/L^3 for the "
          "8 x 620 mm shaft gives 200 GPa), for the contact's peak pressure", "in [1e8, 2e12]"),
    Field("poisson_ratio", 0.3, "-", "material: Poisson's ratio (steel)", "in [0, 0.5)"),
    Field("yield_strength_pa", 350.0e6, "Pa", "material: yield strength (the paper names no grade; a common shaft "
          "steel's, AISI 1020 cold drawn: 350 MPa); shear yield is taken as sigma_y / sqrt(3) (von Mises)",
          "in (0, 1e10]"),
)

N_CORE = len(ROTOR_FIELDS)

# Index constants of the rotor's own fields: module globals, so numba folds them.
(
    P_M_D, P_R_D_M, P_GAP_M, P_K_B, P_K_T, P_C_B, P_C_T, P_M_E, P_EX_M, P_EY_M, P_J, P_J_M, P_MU,
    P_SPEED_HZ, P_TORQUE_SCALE, P_DRIVE, P_CONTACT_MODEL, P_CONTACT_LAW, P_RING,
    P_V_EPS_M_S, P_FRICTION, P_MU_STATIC, P_V_STRIBECK_M_S,
    P_DIVERGE_RADIUS_M, P_X0_M, P_Y0_M, P_VX0_M_S, P_VY0_M_S, P_THETA0_RAD, P_PHI0_RAD,
    P_PHIDOT0_RAD_S, P_DRIVE_RESPONSE_S, P_SHAFT_LENGTH_M, P_SHAFT_MASS_KG, P_J_D, P_SHAFT_DIAMETER_M,
    P_CONTACT_WIDTH_M, P_MATERIAL, P_YOUNGS_MODULUS_PA, P_POISSON_RATIO, P_YIELD_STRENGTH_PA,
) = range(N_CORE)
check_indices(globals(), "P_", [f.name for f in ROTOR_FIELDS])

DRIVES = {"motor": 0, "constant_speed": 1, "controlled": 2}
MATERIALS = {"steel": 0, "none": 1}
CONTACT_MODELS = {"consistent": 0, "paper": 1}
FRICTIONS = {"coulomb": 0, "stribeck": 1}
DRIVE_MOTOR = DRIVES["motor"]
DRIVE_CONSTANT_SPEED = DRIVES["constant_speed"]
DRIVE_CONTROLLED = DRIVES["controlled"]
MATERIAL_STEEL = MATERIALS["steel"]
MATERIAL_NONE = MATERIALS["none"]
CONTACT_CONSISTENT = CONTACT_MODELS["consistent"]
CONTACT_PAPER = CONTACT_MODELS["paper"]
FRICTION_COULOMB = FRICTIONS["coulomb"]
FRICTION_STRIBECK = FRICTIONS["stribeck"]


def unbalance_moment(P: np.ndarray) -> np.ndarray:
    """m_e e (kg m) of each row of a parameter block."""
    return P[:, P_M_E] * np.sqrt(P[:, P_EX_M] * P[:, P_EX_M] + P[:, P_EY_M] * P[:, P_EY_M])  # as same_math.hypot
