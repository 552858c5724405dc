"""The README's parameter reference, written from the field lists: ``python -m engine.reference``.

The tables are generated, never typed: ``tests/test_docs.py`` fails when the README's copy is not
what this module prints, so a new field, stator or contact law shows up in the README by running it.
"""
from __future__ import annotations

from .model.contact.registry import LAWS
from .model.params import CORE_FIELDS, ENUMS
from .model.stator.registry import STATORS

HEADER = "| parameter | default | unit | allowed | meaning |\n|---|---|---|---|---|\n"


def _row(field) -> str:
    if field.name in ENUMS:
        names = ENUMS[field.name]
        default = next(name for name, code in names.items() if code == field.default)
        return (f"| `{field.name}` | `\"{default}\"` | name | " + ", ".join(f"`\"{n}\"`" for n in names)
                + f" | {field.doc} |")
    return f"| `{field.name}` | {field.default:g} | {field.unit} | {field.bound or 'any'} | {field.doc} |"


def parameter_tables() -> str:
    """Markdown: the rotor's parameters, then each stator's and each contact law's that has any,
    one table each."""
    parts = ["#### The rotor and the run\n\n" + HEADER + "\n".join(_row(f) for f in CORE_FIELDS) + "\n"]
    for stator in STATORS:
        if stator.FIELDS:
            doc = (stator.__doc__ or "").strip().splitlines()[0]
            parts.append(f"#### `ring = \"{stator.NAME}\"`\n\n{doc}\n\n" + HEADER
                         + "\n".join(_row(f) for f in stator.FIELDS) + "\n")
    for law in LAWS:
        doc = (law.__doc__ or "").strip().splitlines()[0]
        parts.append(f"#### `contact_law = \"{law.NAME}\"`\n\n{doc}\n\n" + HEADER
                     + "\n".join(_row(f) for f in law.FIELDS) + "\n")
    return "\n".join(parts)


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m engine.reference", description=__doc__.splitlines()[0])
    parser.add_argument("--columns", action="store_true",
                        help="print the data dictionary of a map's columns (docs/columns.md) instead")
    args = parser.parse_args(argv)
    if args.columns:
        from .io.parquet import data_dictionary

        print(data_dictionary(), end="")
    else:
        print(parameter_tables(), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
