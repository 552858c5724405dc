"""The registered normal-force laws, in code order: the ``contact_law`` parameter's values.

To add a law, write its module in this package (see the package's docstring) and add it here: the
case loop of each law is compiled with that law's kernels the first time a case uses it
(``forces.law_kernels``, ``engine.core.model``).
"""
from __future__ import annotations

from . import hunt_crossley, kelvin_voigt

LAWS = (
    kelvin_voigt,
    hunt_crossley,
)
LAW_CODES = {law.NAME: code for code, law in enumerate(LAWS)}
KELVIN_VOIGT = LAW_CODES["kelvin_voigt"]
HUNT_CROSSLEY = LAW_CODES["hunt_crossley"]
