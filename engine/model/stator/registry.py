"""The registered stators, in ring-code order after ``none`` (0): the ``ring`` parameter's values.

To add a stator, write its module (see the package's docstring) and add it here, or register it
from another distribution under the entry-point group ``rubmap.stators``.
"""
from __future__ import annotations

import importlib

from ..._jit import plugin_modules
from . import fixed, flexible

#: The entry-point group a stator of another distribution registers under.
PLUGIN_GROUP = "rubmap.stators"

STATORS = (fixed, flexible) + tuple(importlib.import_module(name) for name in plugin_modules(PLUGIN_GROUP))
#: ``ring = "none"`` is code 0, a free rotor: no stator, no contact.
RING_NONE = 0
RINGS = {"none": RING_NONE, **{stator.NAME: code for code, stator in enumerate(STATORS, start=1)}}
if len(RINGS) != len(STATORS) + 1:
    raise ImportError(f"two stators share a name: {[stator.NAME for stator in STATORS]}")
#: The paper's stator, whose loop a case without a ring (``none``) runs in, its contact off.
RING_FIXED = RINGS["fixed"]

#: What a stator module defines (the package's docstring says what each is).
PROTOCOL = ("NAME", "DESCRIPTION", "FIELDS", "STATE", "CENTRE", "LANDS", "JACOBIAN_WORK_SHAPE", "LIMITS",
            "PREDICTED", "DEVIATIONS", "kernels", "predictions")


def check_stator(stator) -> None:
    """An ImportError naming the stator module and what it lacks or misnames: every name of
    ``PROTOCOL``, its centre the first two coordinates of its state (where the case loop's metrics
    read it) or none for a stator without a state, each limit on a field of its own, each deviation
    of a column it predicts."""
    missing = [name for name in PROTOCOL if not hasattr(stator, name)]
    if missing:
        raise ImportError(f"stator module {stator.__name__} does not define {', '.join(missing)} "
                          f"(engine.model.stator lists what a stator defines)")
    centre = tuple(name for name, _ in stator.STATE[:2])
    if tuple(stator.CENTRE) != centre:
        raise ImportError(f"stator module {stator.__name__}: its CENTRE {tuple(stator.CENTRE)} must be the first two "
                          f"coordinates of its STATE, {centre} (the ring_* metrics and the frequency range read them "
                          f"there)")
    own = {field.name for field in stator.FIELDS}
    for reason, _metric, field in stator.LIMITS:
        if field not in own:
            raise ImportError(f"stator module {stator.__name__}: its limit {reason!r} is on {field!r}, not one of "
                              f"its FIELDS ({sorted(own)})")
    predicted = {column[0] for column in stator.PREDICTED}
    for deviation in stator.DEVIATIONS:
        if deviation[4] not in predicted:
            raise ImportError(f"stator module {stator.__name__}: its deviation {deviation[0]!r} compares with "
                              f"{deviation[4]!r}, not one of its PREDICTED columns")


for _stator in STATORS:
    check_stator(_stator)
del _stator


def stator_of(code: int):
    """The stator module of a ring code: ``none`` runs in the fixed ring's loop, with the contact off."""
    return STATORS[max(int(code), 1) - 1]
