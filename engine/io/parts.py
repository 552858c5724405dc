"""A part says what it is and proves it: its own metadata (command, unit, config, engine, the hash
of its rows), its bytes with a CRC on every page, and its list entry made from the file alone."""
from __future__ import annotations

import hashlib
import json

from .identity import engine_identity, identity_mismatch, numeric_platform, utc_now
from .names import located, unit_of
from .parquet import METADATA_KEY
from .safedir import Dir, FolderError


def part_metadata(config, command: str, unit: int, n_rows: int, **extra) -> dict:
    """What a part says of itself (JSON under ``METADATA_KEY``): the command and unit it belongs
    to, its row count, the config (fingerprint and the SHA-256 of its text, which the manifest
    holds once), the engine, and the numeric platform its rows were computed on (``numeric_platform``:
    it is made where they were, a cluster's worker).  A part copied out alone still says where it came
    from, and a folder's list can be rebuilt from its parts (``prove_part``)."""
    return {"command": command, "unit": int(unit), "n_cases": int(n_rows), "sweep": config.name,
            "fingerprint": config.fingerprint, "config_sha256": config.text_sha256, "engine": engine_identity(),
            "platform": numeric_platform(), **extra, "written_utc": utc_now()}


def metadata_of(table) -> dict | None:
    """The JSON under ``METADATA_KEY`` in a table's schema; None where there is none."""
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        return None
    try:
        meta = json.loads(raw)
    except ValueError:
        return None
    return meta if isinstance(meta, dict) else None


def table_bytes(table) -> bytes:
    """A table as the bytes of a Parquet file, with a CRC on every page, so that a part can prove
    its own data whole even where its list entry is lost (``repair``)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    # Dictionary pages only for the categorical columns: trying them on each float column costs
    # a tenth of a small part's write and saves nothing on columns of distinct values.
    categorical = [field.name for field in table.schema if pa.types.is_dictionary(field.type)]
    pq.write_table(table, sink, write_page_checksum=True, use_dictionary=categorical)
    return sink.getvalue().to_pybytes()


def content_sha256(table) -> str:
    """A hash of a table's column names, types, values and descriptions, and of pandas' reading of
    them, the same for a table and its Parquet file read back: what a part's metadata records of
    its own rows, since a page's CRC leaves its header (and so the values it decodes to), and the
    footer's key-value metadata, unchecked."""
    import numpy as np
    import pyarrow as pa

    digest = hashlib.sha256()
    # pandas' reading of the columns (which are its nullable booleans) and each column's unit and
    # meaning: a flipped bit there gives the same values and another DataFrame, or another unit.
    digest.update((table.schema.metadata or {}).get(b"pandas", b""))
    for name, column, described in zip(table.column_names, table.columns, table.schema):
        # The type as stored, dictionary and all: a flipped bit that turns a categorical column into
        # a plain one gives the same values and another DataFrame.
        digest.update(f"{name}\0{column.type}\0".encode())
        for key, value in sorted((described.metadata or {}).items()):
            digest.update(key + b"\0" + value + b"\0")
        if pa.types.is_dictionary(column.type):
            column = column.cast(column.type.value_type)
        values = column.to_numpy(zero_copy_only=False) if column.null_count == 0 else None
        if values is not None and values.dtype != object:
            digest.update(np.ascontiguousarray(values).tobytes())
        else:
            digest.update(json.dumps(column.to_pylist(), default=str).encode())
    return digest.hexdigest()


def sealed(table):
    """``table`` with the hash of its rows (``content_sha256``) added to its own metadata."""
    meta = metadata_of(table)
    if meta is None:
        return table
    meta["content_sha256"] = content_sha256(table)
    return table.replace_schema_metadata({**(table.schema.metadata or {}), METADATA_KEY: json.dumps(meta).encode()})


def entry_for(name: str, data: bytes, table) -> dict:
    """A part's list entry, from its bytes and its own metadata: the same entry whether it is
    written now (``commit``) or rebuilt later from the file alone (``repair``)."""
    meta = metadata_of(table) or {}
    entry = {"file": name, "unit": int(meta.get("unit", unit_of(name))), "rows": table.num_rows,
             "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    for key in ("digest", "status_counts", "platform"):
        if key in meta:
            entry[key] = meta[key]
    entry["written_utc"] = meta.get("written_utc") or utc_now()
    return entry


def prove_part(folder: Dir, name: str, manifest: dict) -> tuple[dict | None, str]:
    """(its list entry, "") if the unlisted data file ``name`` proves itself this folder's part,
    else (None, why not).

    A part proves itself when it is a regular file, reads whole (every page's CRC checks), its
    rows hash to what its own metadata recorded when it was written, and that metadata names the
    folder's command, config (fingerprint and text SHA-256) and engine, and the unit and row
    count its name and table say.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        with located(folder, name) as (where, base):
            data = where.read(base)
    except FolderError:
        return None, "not a regular file"
    try:
        table = pq.read_table(pa.BufferReader(data), page_checksum_verification=True)
        meta = metadata_of(table)
        rows_hash = content_sha256(table) if meta is not None else None
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds for a damaged file
        return None, f"does not read whole as Parquet ({type(exc).__name__})"
    if meta is None:
        return None, "has no rubmap metadata"
    wanted = {"command": manifest.get("kind"), "fingerprint": manifest.get("fingerprint"),
              "config_sha256": manifest.get("config_sha256")}
    for key, value in wanted.items():
        if meta.get(key) != value:
            return None, f"its metadata says {key} {meta.get(key)!r}, the folder {value!r}"
    reason = identity_mismatch(meta.get("engine"), manifest.get("engine"))
    if reason:
        return None, f"written by {reason}"
    if meta.get("unit") != unit_of(name) or meta.get("n_cases") != table.num_rows:
        return None, f"its metadata's unit {meta.get('unit')!r} or row count does not fit its name and table"
    if meta.get("content_sha256") != rows_hash:
        return None, "has rows that differ from the ones it was written with (their hash in its metadata)"
    return entry_for(name, data, table), ""
