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


def stator_of(code: int):
    """The stator module of a ring code: ``none`` runs in the fixed ring's loop, with the contact off."""
    return STATORS[max(int(code), 1) - 1]
