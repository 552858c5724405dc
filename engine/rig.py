"""The paper's test rig as built: its ring, the contact between disk and ring, its steel, and the
support of the ring identified from the dry measurement.

The paper's section 3 gives the rig: a steel shaft of 8 mm, a steel disk of 100 mm and 40 mm
thickness, a steel ring of bore 101.8 mm and outside diameter 113.8 mm on "a base structure which
supports the ring", an electric motor with a frequency inverter.  Table 1 adds the ring's mass,
0.38 kg, which its equations never use.  This module turns that into the model's parameters
(``parameters``, what ``engine.simulate(rig="paper")`` and a config's ``rig = "paper"`` use):

* **the ring's width**: the paper gives none.  Table 1's ring mass is the one datum: a steel ring
  of that bore and outside diameter weighs 0.38 kg at 23.8 mm of width (``ring_width_for_mass``),
  so the ring is taken that wide, narrower than the 40 mm disk, and the contact's width is the
  ring's.  A 40 mm ring would weigh 0.64 kg;
* **the ring's mass** m_s, from its width (Table 1's, by construction);
* **the contact stiffness** K_c: the steel line contact of the disk in the bore (Johnson,
  *Contact Mechanics*, 1985, ch. 4: two cylinders of radii R_d and R_d + gap, the bore's curvature
  subtracting) in series with the ring's own local compliance, its wall bent by the load as a
  thin ring pinched across a diameter (Roark's *Formulas for Stress and Strain*, 7th ed., table
  9.2, case 1: the diameter along the load shortens by 0.1488 W R^3 / (E I), I = b h^3 / 12).
  The line contact stiffens with its load (a secant of about 7e8 N/m at 100 N over the 23.8 mm
  ring, 1.2e9 at 10 kN) but is two orders of magnitude stiffer than the ring's wall (3.7e6 N/m), so
  the series value changes by well under 1 % over any force the maps reach; ``K_c`` is taken at
  ``REFERENCE_FORCE_N``;
* **the support** (k_s, c_s): identified by ``python -m engine.calibration support`` from the
  measured dry whip (backward, slipping, 23 Hz at 12 Hz): ``SUPPORT_K_S``, ``SUPPORT_C_S``;
* **the experiment's unbalance**, 9.3 g (section 4.3; Table 1's 30 g is the simulations').

It also holds the paper's two measurements (section 4.3), which the calibration, the map's summary and
``make paper`` hold the model to.  Every function takes SI values and returns SI values; none runs a
simulation.
"""
from __future__ import annotations

import math

from .metrics.limits import contact_modulus, contact_relative_radius
from .model.same_math import same

#: The disk (paper, section 3): 100 mm across, 40 mm thick.
DISK_RADIUS_M = 0.050
DISK_THICKNESS_M = 0.040
#: The ring (paper, section 3): bore 101.8 mm, outside 113.8 mm, so a 6 mm wall and a 0.9 mm gap.
RING_BORE_M = 0.1018
RING_OUTSIDE_M = 0.1138
#: The shaft (paper, section 3 and Table 1): 8 mm of steel.
SHAFT_DIAMETER_M = 0.008

#: The rig's steel.  E = 200 GPa is what Table 1's k_b = 506.1 N/m gives as 3 E I / L^3 for the
#: 8 mm x 620 mm shaft (506.1 N/m to four figures); nu = 0.3 and rho = 7850 kg/m^3 are carbon
#: steel's.  The paper names no grade: 350 MPa is the yield strength of a common shaft and structural
#: steel (AISI 1020 cold drawn, 350 MPa; EN 10025 S355, 355 MPa).
YOUNGS_MODULUS_PA = 200.0e9
POISSON_RATIO = 0.3
DENSITY_KG_M3 = 7850.0
YIELD_STRENGTH_PA = 350.0e6

#: Table 1's ring mass (kg), which sets the ring's width.
TABLE1_RING_MASS_KG = 0.38
#: The experiment's unbalance (paper, section 4.3), kg.
EXPERIMENT_M_E = 0.0093
#: The force at which the contact stiffness is taken (N): the dry whip's contact presses about that.
REFERENCE_FORCE_N = 100.0
#: The dry measurement (paper, section 4.3): at 12 Hz with the 0.9 mm gap, dry, the rig whirled backward
#: at 23 Hz, slipping; the paper's simulations give a dry ring mu = 0.3.  A simulated whirl within
#: ``WHIP_BAND_HZ`` of it is the measured one.
DRY_SPEED_HZ = 12.0
DRY_GAP_M = 0.9e-3
DRY_MU = 0.3
DRY_WHIP_HZ = 23.0
WHIP_BAND_HZ = 2.0
#: The greased measurement (section 4.3): forward whirl at 12.5 Hz, the motor at 7 Hz.
GREASED_WHIRL_HZ = 12.5
GREASED_SPEED_HZ = 7.0
#: Roark, table 9.2, case 1: a thin ring under two equal and opposite radial loads W shortens along
#: them by this times W R^3 / (E I).
ROARK_PINCH = 0.1488


def near_the_dry_whip(whirl_hz):
    """Whether a whirl frequency (Hz, either sign; a float or an array) is the measured 23 Hz, within
    ``WHIP_BAND_HZ``."""
    return abs(abs(whirl_hz) - DRY_WHIP_HZ) <= WHIP_BAND_HZ


def ring_section_area(bore_m: float = RING_BORE_M, outside_m: float = RING_OUTSIDE_M) -> float:
    """The ring's annulus (m^2) between its bore and outside diameters."""
    return math.pi / 4.0 * (outside_m**2 - bore_m**2)


def ring_mass(width_m: float, density: float = DENSITY_KG_M3) -> float:
    """The ring's mass (kg) at width ``width_m``."""
    return density * ring_section_area() * width_m


def ring_width_for_mass(mass_kg: float, density: float = DENSITY_KG_M3) -> float:
    """The width (m) at which the ring weighs ``mass_kg``."""
    return mass_kg / (density * ring_section_area())


#: The ring's width: Table 1's mass, 23.8 mm (module docstring).
RING_WIDTH_M = ring_width_for_mass(TABLE1_RING_MASS_KG)


def contact_width(ring_width_m: float) -> float:
    """The length of the line contact (m): the narrower of the ring and the disk."""
    return min(ring_width_m, DISK_THICKNESS_M)


def _wall(bore_m: float, outside_m: float) -> tuple[float, float]:
    """The ring's wall thickness h and its mean radius R (m)."""
    return 0.5 * (outside_m - bore_m), 0.25 * (outside_m + bore_m)


def ring_pinch_stiffness(width_m: float, youngs_modulus: float = YOUNGS_MODULUS_PA,
                         bore_m: float = RING_BORE_M, outside_m: float = RING_OUTSIDE_M) -> float:
    """The ring's local radial stiffness (N/m) under the contact's load: Roark's thin ring pinched
    across a diameter, W / dD = E I / (0.1488 R^3), R the wall's mean radius, I = b h^3 / 12."""
    wall, radius = _wall(bore_m, outside_m)
    inertia = width_m * wall**3 / 12.0
    return youngs_modulus * inertia / (ROARK_PINCH * radius**3)


def ring_ovalisation_hz(youngs_modulus: float = YOUNGS_MODULUS_PA, density: float = DENSITY_KG_M3,
                        bore_m: float = RING_BORE_M, outside_m: float = RING_OUTSIDE_M) -> float:
    """The ring's lowest in-plane flexural mode (Hz), its ovalisation (n = 2): f = n (n^2 - 1) / sqrt(n^2 + 1)
    sqrt(E I / (rho A R^4)) / 2 pi for a thin ring (Blevins, Formulas for Natural Frequency and Mode
    Shape, table 9-1), whatever its width.  Far above the maps' motion, so the wall enters the contact as
    a quasi-static compliance."""
    wall, radius = _wall(bore_m, outside_m)
    n = 2.0
    return n * (n * n - 1.0) / math.sqrt(n * n + 1.0) * math.sqrt(youngs_modulus * wall**2 / (12.0 * density
                                                                                              * radius**4)) / (2 * math.pi)


def line_contact_half_width(force_n: float, width_m: float, gap_m: float, youngs_modulus: float = YOUNGS_MODULUS_PA,
                            poisson: float = POISSON_RATIO, disk_radius_m: float = DISK_RADIUS_M) -> float:
    """The half-width a (m) of the Hertzian line contact of the disk in the bore: a^2 = 4 F R' / (pi b E*),
    R' and E* of ``engine.metrics.limits`` (internal contact, two steel bodies)."""
    relative = contact_relative_radius(disk_radius_m, gap_m)
    return math.sqrt(4.0 * force_n * relative / (math.pi * width_m * contact_modulus(youngs_modulus, poisson)))


def line_contact_stiffness(force_n: float, width_m: float, gap_m: float, youngs_modulus: float = YOUNGS_MODULUS_PA,
                           poisson: float = POISSON_RATIO, disk_radius_m: float = DISK_RADIUS_M) -> float:
    """The secant stiffness F / delta (N/m) of the line contact at force ``force_n``: the approach of the
    two cylinders' axes, delta = 2 F (1 - nu^2) / (pi b E) [ln(4 R1 / a) + ln(4 R2 / a) - 1] (Johnson,
    1985, ch. 4), with R1 = R_d and R2 = R_d + gap."""
    a = line_contact_half_width(force_n, width_m, gap_m, youngs_modulus, poisson, disk_radius_m)
    bore = disk_radius_m + gap_m
    approach = (2.0 * force_n * (1.0 - poisson**2) / (math.pi * width_m * youngs_modulus)
                * (same.log(4.0 * disk_radius_m / a) + same.log(4.0 * bore / a) - 1.0))
    return force_n / approach


def contact_stiffness(force_n: float = REFERENCE_FORCE_N, ring_width_m: float = RING_WIDTH_M,
                      gap_m: float = RING_BORE_M / 2.0 - DISK_RADIUS_M,
                      youngs_modulus: float = YOUNGS_MODULUS_PA, poisson: float = POISSON_RATIO) -> float:
    """The rig's contact stiffness (N/m) at ``force_n``: the line contact and the ring's pinch in series."""
    width = contact_width(ring_width_m)
    line = line_contact_stiffness(force_n, width, gap_m, youngs_modulus, poisson)
    pinch = ring_pinch_stiffness(ring_width_m, youngs_modulus)
    return 1.0 / (1.0 / line + 1.0 / pinch)


#: The support of the ring, identified from the dry measurement by ``python -m engine.calibration
#: support`` (a test holds these to what it prints): the stiffness that puts the dry whip at 23 Hz,
#: and twice the least damping at which that whip is stable.  One measurement fixes a curve in
#: (k_s, c_s), not a point: docs/model.md, "The rig as built".
SUPPORT_K_S = 8.4e4
SUPPORT_C_S = 81.0


def parameters(ring_width_m: float = RING_WIDTH_M, k_s: float = SUPPORT_K_S, c_s: float = SUPPORT_C_S) -> dict:
    """The model parameters of the rig as built (engine parameter names, SI), for ``engine.simulate`` or
    a config: its unbalance, its ring on its support, the contact's stiffness and width."""
    if not (isinstance(ring_width_m, (int, float)) and math.isfinite(ring_width_m) and ring_width_m > 0.0):
        raise ValueError(f"the ring's width must be a length > 0 in metres, got {ring_width_m!r}")
    return {
        "m_e": EXPERIMENT_M_E,
        "ring": "flexible",
        "m_s": ring_mass(ring_width_m),
        "k_s": k_s,
        "c_s": c_s,
        "K_c": contact_stiffness(ring_width_m=ring_width_m),
        "contact_width_m": contact_width(ring_width_m),
    }
