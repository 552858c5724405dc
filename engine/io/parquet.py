"""The Parquet dataset of a sweep: one part per block, written atomically, and a manifest.

Layout of ``results/<sweep>/``::

    _manifest.json        config text, fingerprint, engine version, start time, case count
    part-00000.parquet    one block of cases; key-value metadata says which block it holds
    part-00001.parquet
    ...

``pandas.read_parquet("results/<sweep>")`` reads every part: pyarrow skips names that
start with ``_`` or ``.``, which is why the manifest, temporary files and ``_figures/``
are named so.  A part is first written under a temporary name and then renamed, so a
killed sweep leaves whole parts or none.
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .. import __version__
from ..integrator.status import STATUS_NAMES
from ..metrics.classify import CONTACT_REGIMES, DERIVED, REGIMES, WHIRL_DIRECTIONS, classify, derived_columns
from ..metrics.online import METRIC_NAMES
from ..model.params import CONTACT_MODELS, DRIVES, NAMES

MANIFEST = "_manifest.json"
METADATA_KEY = b"rubmap"
PART_GLOB = "part-*.parquet"

# Kernel counters that become bookkeeping columns rather than metrics.
_BOOKKEEPING_METRICS = {"n_accepted": "_n_steps", "n_rejected": "_n_rejected", "n_rhs": "_n_rhs"}
_COUNT_METRICS = {"n_impacts", "win_n_impacts"}
_ENUM_COLUMNS = {"drive": DRIVES, "contact_model": CONTACT_MODELS}
LABELS = {"whirl_direction": WHIRL_DIRECTIONS, "contact_regime": CONTACT_REGIMES, "regime": REGIMES}


def part_name(index: int) -> str:
    return f"part-{index:05d}.parquet"


def _categorical(values, categories) -> pa.DictionaryArray:
    lookup = {c: i for i, c in enumerate(categories)}
    indices = pa.array([lookup[v] for v in values], type=pa.int8())
    return pa.DictionaryArray.from_arrays(indices, pa.array(list(categories), type=pa.string()))


def block_table(P, OUT, status, runtime, case_ids, block, grid_name, grid_names, thresholds, metadata,
                initial=None, initial_names=("rest",)) -> pa.Table:
    """One block's rows as an Arrow table with the dataset's schema.

    Parameters
    ----------
    P : ndarray, shape (n, N_PARAMS)
    OUT : ndarray, shape (n, N_METRICS)
    status : ndarray, shape (n,), int
    runtime : ndarray, shape (n,), s
    case_ids : sequence of str
    block : int
    grid_name : str
        The sub-grid of every row of this block.
    grid_names : sequence of str
        All sub-grid names, the categories of the ``grid`` column.
    thresholds : dict
        Classification thresholds.
    metadata : dict
        Key-value metadata for the part (JSON-encoded under ``rubmap``).
    initial : sequence of str, optional
        The initial-state name of each row (default: all ``rest``).
    initial_names : sequence of str
        Every initial-state name of the sweep, the categories of the ``initial`` column.
    """
    n = len(case_ids)
    cols: dict[str, pa.Array] = {
        "_case_id": pa.array(list(case_ids), type=pa.string()),
        "_block": pa.array(np.full(n, block, dtype=np.int32)),
        "grid": _categorical([grid_name] * n, grid_names),
        "initial": _categorical(list(initial) if initial is not None else ["rest"] * n, initial_names),
    }
    for j, name in enumerate(NAMES):
        if name in _ENUM_COLUMNS:
            codes = _ENUM_COLUMNS[name]
            names = {v: k for k, v in codes.items()}
            cols[name] = _categorical([names[int(c)] for c in P[:, j]], list(codes))
        else:
            cols[name] = pa.array(P[:, j])
    for j, name in enumerate(METRIC_NAMES):
        if name in _BOOKKEEPING_METRICS:
            continue
        cols[name] = pa.array(OUT[:, j].astype(np.int64) if name in _COUNT_METRICS else OUT[:, j])
    for name, values in derived_columns(P, OUT).items():
        cols[name] = pa.array(values)
    labels = classify(P, OUT, status, thresholds)
    for name, categories in LABELS.items():
        cols[name] = _categorical(labels[name], categories)
    cols["pen_exceeded"] = pa.array(labels["pen_exceeded"])
    cols["_status"] = _categorical([STATUS_NAMES[int(s)] for s in status], STATUS_NAMES)
    for name, column in _BOOKKEEPING_METRICS.items():
        cols[column] = pa.array(OUT[:, METRIC_NAMES.index(name)].astype(np.int64))
    cols["_runtime_s"] = pa.array(np.asarray(runtime, dtype=np.float64))
    table = pa.table(cols)
    return table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata).encode()})


def write_atomic(table: pa.Table, path: Path) -> None:
    """Write a Parquet file under a temporary name in the same folder, then rename it."""
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def part_metadata(path: Path) -> dict | None:
    """The rubmap metadata of a whole, readable part; None for a torn or foreign file."""
    try:
        meta = pq.read_metadata(path)
        raw = (meta.metadata or {}).get(METADATA_KEY)
        if raw is None:
            return None
        info = json.loads(raw)
        info["_num_rows"] = meta.num_rows
        return info
    except Exception:  # a torn or foreign file is simply not a valid part
        return None


def write_json_atomic(data: dict, path: Path) -> None:
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "w") as fh:
        json.dump(data, fh, indent=2)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def read_manifest(out_dir: Path) -> dict | None:
    path = Path(out_dir) / MANIFEST
    if not path.exists():
        return None
    return json.loads(path.read_text())


def new_manifest(config, n_cases: int, n_blocks: int) -> dict:
    return {
        "name": config.name,
        "config_path": config.path,
        "config_text": config.text,
        "fingerprint": config.fingerprint,
        "engine_version": __version__,
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "n_cases": n_cases,
        "n_blocks": n_blocks,
        "block_size": config.block_size,
        "grids": [g.name for g in config.grids],
        "columns": {
            "parameters": list(NAMES),
            "metrics": [m for m in METRIC_NAMES if m not in _BOOKKEEPING_METRICS],
            "derived": [d[0] for d in DERIVED],
            "labels": [*LABELS, "pen_exceeded"],
        },
    }
