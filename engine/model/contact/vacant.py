"""An empty slot of the contact-law dispatch (``forces``): no law has its code, so validation never
lets a case reach it; a vector that bypasses validation gets NaN forces and ends non-finite."""
from __future__ import annotations

import math

from ..._jit import hot

NAME = None
FIELDS = ()
MEMORY = ()
ENUMS = {}


@hot
def prepare(p, base, mem):
    pass


@hot
def normal_force(pen, pen_rate, p, base, mem):
    return math.nan


@hot
def normal_force_partials(pen, pen_rate, p, base, mem):
    return math.nan, math.nan


@hot
def contact_time(m, v, p, base):
    return math.nan


@hot
def touch_down(pen_rate, p, base, mem):
    pass


@hot
def lift_off(p, base, mem):
    pass
