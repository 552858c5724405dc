"""One named, documented entry of a parameter or settings vector, with the range it must lie in."""
from __future__ import annotations

import math
import re
from typing import NamedTuple

_INTERVAL = re.compile(r"in ([\[(])([-+0-9.e]+|-inf), ([-+0-9.e]+|inf)([\])])$")


class Field(NamedTuple):
    name: str
    default: float
    unit: str
    doc: str
    #: The values allowed: "" (any finite number), "> 0", ">= 0", "0 or 1", or an interval such as
    #: "in (0, 1]".  ``cases.resolve_params`` enforces it, and docs/parameters.md shows it.
    bound: str = ""


def bound_check(bound: str):
    """The predicate of a ``Field.bound``; a ValueError for a bound this module cannot read."""
    if bound == "":
        return lambda v: True
    if bound == "> 0":
        return lambda v: v > 0.0
    if bound == ">= 0":
        return lambda v: v >= 0.0
    if bound == "0 or 1":
        return lambda v: v in (0.0, 1.0)
    match = _INTERVAL.fullmatch(bound)
    if match is None:
        raise ValueError(f"unreadable field bound {bound!r}")
    left, lo, hi, right = match.group(1), float(match.group(2)), float(match.group(3)), match.group(4)
    if not lo < hi or math.isnan(lo) or math.isnan(hi):
        raise ValueError(f"empty field bound {bound!r}")

    def inside(v):
        above = v >= lo if left == "[" else v > lo
        below = v <= hi if right == "]" else v < hi
        return above and below

    return inside
