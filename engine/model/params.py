"""The parameter vector of one case: an ordered field list and the index constants made from it.

A case is one float64 vector ``p`` of length ``N_PARAMS``; a sweep block is an
``(n_cases, N_PARAMS)`` array.  ``P_<NAME>`` is the index of the rotor's field ``<name>``
(upper-cased).  Every value is SI; a name carries its unit where the unit could be
guessed wrong (``gap_m``, ``speed_hz``).  Defaults are the paper's (Table 1,
read as in ``shared/physics-notes.md``, section 2).

The vector is the rotor's fields (``CORE_FIELDS``), then each registered stator's own
(``engine.model.stator``: the stator at ring code c starts at ``STATOR_BASES[c]``), then each
registered contact law's own (``engine.model.contact``: the law at code c starts at
``LAW_BASES[c]``), then the laws' memory
slots (``LAW_MEMORY[c]``), which are not parameters: the case loop resets and updates them, and
they are not columns of a map.  ``NAMES`` are the parameters, the first ``N_FIELDS`` entries.

Enumerated fields (``drive``, ``contact_model``, ``contact_law``, a law's own) are stored as the
float of their code; ``ENUMS`` maps each to its names and codes.
"""
from __future__ import annotations

from ..layout import check_indices
from .contact.registry import LAW_CODES, LAWS
from .stator import flexible
from .stator.registry import RINGS, STATORS
from .field import Field as Field  # re-exported: the settings' fields are declared with it too


#: The motor-rotor inertia J_m is not in the paper.  This value is calibrated so that
#: the 100 % run-up without the ring peaks at 3.10 x omega_c (the model's own
#: omega_c), see ``engine/calibration.py`` and docs/model.md.
J_M_CALIBRATED = 2.4e-4

CORE_FIELDS: tuple[Field, ...] = (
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
    Field("contact_law", 0.0, "code", "the normal-force law (its own parameters below); by code: "
          + ", ".join(f"{c} = {n}" for n, c in LAW_CODES.items())),
    Field("ring", 1.0, "code", "the stator (its own parameters below); by code: 0 = none (a free rotor, no contact "
          "at all), " + ", ".join(f"{code} = {stator.NAME} ({stator.DESCRIPTION})"
                                  for code, stator in enumerate(STATORS, start=1))),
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

N_CORE = len(CORE_FIELDS)
#: Where each stator's fields start, by ring code (``none``, code 0, has the fixed ring's: none).
STATOR_BASES = tuple(N_CORE + sum(len(stator.FIELDS) for stator in STATORS[:max(code, 1) - 1])
                     for code in range(len(STATORS) + 1))
N_STATOR_FIELDS = sum(len(stator.FIELDS) for stator in STATORS)
#: Where each registered law's fields start, by law code, and where its memory slots start.
LAW_BASES = tuple(N_CORE + N_STATOR_FIELDS + sum(len(law.FIELDS) for law in LAWS[:code]) for code in range(len(LAWS)))
FIELDS: tuple[Field, ...] = (CORE_FIELDS + tuple(field for stator in STATORS for field in stator.FIELDS)
                             + tuple(field for law in LAWS for field in law.FIELDS))
N_FIELDS = len(FIELDS)
LAW_MEMORY = tuple(N_FIELDS + sum(len(law.MEMORY) for law in LAWS[:code]) for code in range(len(LAWS)))
N_MEMORY = sum(len(law.MEMORY) for law in LAWS)
N_PARAMS = N_FIELDS + N_MEMORY
MEMORY_NAMES = tuple(name for law in LAWS for name in law.MEMORY)
#: What a memory slot holds at the start of a case, "no contact yet".  Zero, not NaN, so that two
#: equal cases have equal vectors.
MEMORY_START = 0.0

NAMES: tuple[str, ...] = tuple(f.name for f in FIELDS)
DEFAULTS = {f.name: f.default for f in FIELDS}
BOUNDS = {f.name: f.bound for f in FIELDS if f.bound}

DRIVES = {"motor": 0, "constant_speed": 1, "controlled": 2}
MATERIALS = {"steel": 0, "none": 1}
CONTACT_MODELS = {"consistent": 0, "paper": 1}
FRICTIONS = {"coulomb": 0, "stribeck": 1}
ENUMS = {"drive": DRIVES, "contact_model": CONTACT_MODELS, "contact_law": LAW_CODES, "ring": RINGS,
         "friction": FRICTIONS, "material": MATERIALS}
for _law in LAWS:
    ENUMS.update(_law.ENUMS)
del _law

# Index constants of the rotor's own fields: module globals, so numba folds them.
(
    P_M_D, P_R_D_M, P_GAP_M, P_K_B, P_K_T, P_C_B, P_C_T, P_M_E, P_EX_M, P_EY_M, P_J, P_J_M, P_MU,
    P_SPEED_HZ, P_TORQUE_SCALE, P_DRIVE, P_CONTACT_MODEL, P_CONTACT_LAW, P_RING,
    P_V_EPS_M_S, P_FRICTION, P_MU_STATIC, P_V_STRIBECK_M_S,
    P_DIVERGE_RADIUS_M, P_X0_M, P_Y0_M, P_VX0_M_S, P_VY0_M_S, P_THETA0_RAD, P_PHI0_RAD,
    P_PHIDOT0_RAD_S, P_DRIVE_RESPONSE_S, P_SHAFT_LENGTH_M, P_SHAFT_MASS_KG, P_J_D, P_SHAFT_DIAMETER_M,
    P_CONTACT_WIDTH_M, P_MATERIAL, P_YOUNGS_MODULUS_PA, P_POISSON_RATIO, P_YIELD_STRENGTH_PA,
) = range(N_CORE)
check_indices(globals(), "P_", NAMES[:N_CORE])

DRIVE_MOTOR = DRIVES["motor"]
DRIVE_CONSTANT_SPEED = DRIVES["constant_speed"]
DRIVE_CONTROLLED = DRIVES["controlled"]
MATERIAL_STEEL = MATERIALS["steel"]
MATERIAL_NONE = MATERIALS["none"]
CONTACT_CONSISTENT = CONTACT_MODELS["consistent"]
CONTACT_PAPER = CONTACT_MODELS["paper"]
RING_NONE = RINGS["none"]
RING_FIXED = RINGS["fixed"]
RING_FLEXIBLE = RINGS["flexible"]
#: The flexible ring's fields in the vector, where its closed forms and its validity flag read them.
P_M_S = STATOR_BASES[RING_FLEXIBLE] + flexible.M_S
P_K_S = STATOR_BASES[RING_FLEXIBLE] + flexible.K_S
P_C_S = STATOR_BASES[RING_FLEXIBLE] + flexible.C_S
P_RING_TRAVEL_M = STATOR_BASES[RING_FLEXIBLE] + flexible.RING_TRAVEL_M
FRICTION_COULOMB = FRICTIONS["coulomb"]
FRICTION_STRIBECK = FRICTIONS["stribeck"]
