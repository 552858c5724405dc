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

from .contact.registry import LAW_CODES, LAWS
from .field import Field as Field  # re-exported: the settings' fields are declared with it too
from .rotor import CONTACT_MODELS, DRIVES, FRICTIONS, MATERIALS, N_CORE, ROTOR_FIELDS
from .stator.registry import RINGS, STATORS


#: The rotor's fields, the two enumerations of the registries completed with their codes.
_CODES = {"contact_law": ", ".join(f"{c} = {n}" for n, c in LAW_CODES.items()),
          "ring": ", ".join(f"{code} = {stator.NAME} ({stator.DESCRIPTION})" for code, stator in enumerate(STATORS, 1))}
CORE_FIELDS: tuple[Field, ...] = tuple(f._replace(doc=f.doc + _CODES[f.name]) if f.name in _CODES else f
                                       for f in ROTOR_FIELDS)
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

ENUMS = {"drive": DRIVES, "contact_model": CONTACT_MODELS, "contact_law": LAW_CODES, "ring": RINGS,
         "friction": FRICTIONS, "material": MATERIALS}
for _law in LAWS:
    ENUMS.update(_law.ENUMS)
del _law


RING_NONE = RINGS["none"]
