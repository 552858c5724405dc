"""The paper's stator: a rigid ring that does not move.  It adds no state and no parameter, and
the rotor's own right-hand side and Jacobian (``engine.model.rhs``) are its model."""
from __future__ import annotations

NAME = "fixed"
DESCRIPTION = "the paper's: a rigid ring that does not move"
FIELDS = ()
STATE = ()
LANDS = True
JACOBIAN_WORK_SHAPE = None


def kernels(base: int) -> dict:
    """Nothing replaced: the rotor's kernels are the fixed ring's."""
    return {}
