"""Index constants of the engine's vectors, checked against the field lists they index.

The kernels address the parameter, settings, metrics and state vectors by named integer
constants (``P_GAP_M``, ``S_RTOL``, ``M_PEAK_AMP_M``, ``I_VX``) that are written out as
plain assignments, so that a reader and a linter can find each one.  The field lists
(``FIELDS``, ``SETTINGS``, ``METRICS``) stay the one place a name, default, unit and doc
are written; ``check_indices`` runs at import and refuses a constant that does not sit at
its field's position, so the two cannot drift.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence


def check_indices(namespace: Mapping[str, object], prefix: str, names: Sequence[str], offset: int = 0) -> None:
    """Raise ``ImportError`` unless ``namespace[prefix + NAME]`` is ``offset + i`` for the i-th name.

    A constant left behind by a removed field is not caught here; pyflakes (the tests' ruff run)
    reports it once nothing uses it.
    """
    expected = {prefix + name.upper(): offset + i for i, name in enumerate(names)}
    wrong = [f"{key} = {namespace.get(key)!r}, should be {index}" for key, index in expected.items()
             if namespace.get(key) != index]
    module = namespace.get("__name__", "?")
    if wrong:
        raise ImportError(f"{module}: index constants out of step with their field list: " + "; ".join(wrong)
                          + f" (engine.layout.constants_source({prefix!r}, names, ...) writes the assignment afresh)")


def constants_source(prefix: str, names: Sequence[str], count: str, width: int = 100) -> str:
    """The assignment that defines ``prefix + NAME`` for each name, for pasting into a module."""
    body, line = [], "   "
    for name in names:
        item = f" {prefix}{name.upper()},"
        if len(line) + len(item) > width:
            body.append(line)
            line = "   "
        line += item
    body.append(line)
    return "(\n" + "\n".join(body) + f"\n) = range({count})\n"
