"""The paper's linear Kelvin-Voigt contact: F_n = K_c p + C_c p' (paper, Eq. 7).

Its restitution follows from C_c and the mass, and it is nearly 1 at the paper's values
(K_c 1e6 N/m, C_c 0.1 N s/m).  The force does not vanish at first touch, because C_c p' is
not zero at p = 0.
"""
from __future__ import annotations

import math

from ..._jit import hot
from ...layout import check_indices
from ..field import Field

NAME = "kelvin_voigt"
FIELDS = (
    Field("K_c", 1.0e6, "N/m", "contact stiffness", "> 0"),
    Field("C_c", 0.1, "N s/m", "contact damping", ">= 0"),
)
MEMORY = ()
ENUMS = {}
K_C, C_C = range(len(FIELDS))
check_indices(globals(), "", [f.name for f in FIELDS])


def check(params) -> str | None:
    """Why this law cannot represent the case's fields, or None: any K_c > 0, C_c >= 0 will do."""
    return None


@hot
def prepare(p, base, mem):
    pass


@hot
def normal_force(pen, pen_rate, p, base, mem):
    return p[base + K_C] * pen + p[base + C_C] * pen_rate


@hot
def normal_force_partials(pen, pen_rate, p, base, mem):
    """(dF_n/dpen, dF_n/dpen_rate)."""
    return p[base + K_C], p[base + C_C]


@hot
def contact_time(m, v, p, base):
    """Half the period of the undamped contact oscillation, pi sqrt(m / K_c)."""
    return math.pi * math.sqrt(m / p[base + K_C])


@hot
def touch_down(pen_rate, p, base, mem):
    pass


@hot
def lift_off(p, base, mem):
    pass


def linear_coefficients(P, base):
    return P[:, base + K_C], P[:, base + C_C]
