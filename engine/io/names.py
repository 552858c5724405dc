"""What the engine calls its files in an output folder, and where a data file of a name lives.

``pandas.read_parquet`` skips names that start with ``_`` or ``.``, which is why the bookkeeping
files, the temporary files of writes and ``_figures/`` are named so.
"""
from __future__ import annotations

import contextlib
import re

from .safedir import Dir

MANIFEST = "_manifest.json"
LEDGER = "_parts.jsonl"
LOCK = "_lock"
FIGURES = "_figures"
BOOKKEEPING = (MANIFEST, LEDGER, LOCK)
#: Sub-folders that hold data files of some kind of run (the boundary search's cases).
DATA_DIRS = ("_cases",)
_OWN_NAME = r"(?:part-\d{5,}\.parquet|crossings\.parquet|_manifest\.json)"
TEMP_PATTERN = re.compile(rf"\.{_OWN_NAME}\.[0-9a-f]{{16}}\.tmp")
_UNIT_IN_NAME = re.compile(r"part-(\d{5,})\.parquet")


def is_data_name(name: str) -> bool:
    parts = name.split("/")
    if len(parts) == 2 and parts[0] not in DATA_DIRS:
        return False
    return len(parts) <= 2 and re.fullmatch(_OWN_NAME, parts[-1]) is not None and parts[-1] != MANIFEST


def unit_of(name: str) -> int:
    """The unit a data file's name says it holds: N of ``part-0000N.parquet``, 0 of crossings."""
    match = _UNIT_IN_NAME.fullmatch(name.rsplit("/", 1)[-1])
    return int(match.group(1)) if match else 0


@contextlib.contextmanager
def located(folder: Dir, name: str):
    """(the folder that holds data file ``name``, its base name): ``folder`` itself, or its
    sub-folder, opened here and closed after; (None, None) where that sub-folder is not there
    as a folder."""
    if "/" not in name:
        yield folder, name
        return
    sub, base = name.split("/", 1)
    if folder.kind(sub) != "folder":
        yield None, None
        return
    with folder.sub(sub) as opened:
        yield opened, base
