"""The rows of a results dataset: one Arrow table per block, with the dataset's schema.

``pandas.read_parquet("results/<sweep>")`` reads every part: pyarrow skips names that
start with ``_`` or ``.``, which is why the manifest, its part list, the lock, temporary
files and ``_figures/`` are named so.  How the parts are written, listed and checked is
``engine.io.folder``'s job (``engine.io.parts``: what a part says of itself).
"""
from __future__ import annotations

import functools
import hashlib
import json

import numpy as np
import pyarrow as pa

from ..cases import STRUCTURAL, ignored_parameters
from ..integrator.status import STATUS_NAMES
from ..metrics.classify import (
    CONTACT_REGIMES,
    DERIVED,
    INVALID_REASONS,
    NULLABLE_LABELS,
    REGIMES,
    RIG_LIMIT_REASONS,
    RUNUP_OUTCOMES,
    WHIRL_DIRECTIONS,
    classify,
    derived_columns,
)
from ..metrics.online import FLAG_METRICS, METRIC_NAMES
from ..metrics.predict import PREDICTED_NAMES, predicted_columns
from ..model.params import ENUMS, NAMES


#: The key of a part's own metadata (JSON): its command, unit, config and engine (``engine.io.parts``).
METADATA_KEY = b"rubmap"

#: The engine sources that decide a row (values, labels, ids, schema), relative to ``engine/``;
#: ``engine.io.identity.engine_identity`` hashes them, so editing any makes results another engine's.
RESULT_SOURCES = ("_jit.py", "layout.py", "core.py", "cases.py", "rig.py", "model/*.py", "model/contact/*.py",
                  "model/stator/*.py", "integrator/*.py", "metrics/*.py", "io/*.py", "sweep/grid.py", "sweep/run.py",
                  "sweep/boundary.py", "sweep/hysteresis.py")

# Kernel counters that become bookkeeping columns rather than metrics (integers, but for times in s).
BOOKKEEPING_METRICS = {"n_accepted": "_n_steps", "n_rejected": "_n_rejected", "n_rhs": "_n_rhs",
                        "n_jacobians": "_n_jacobians", "implicit_steps": "_implicit_steps",
                        "implicit_time_s": "_implicit_time_s", "n_switches": "_n_switches"}
_COUNT_METRICS = {"n_impacts", "win_n_impacts"}
#: Labels whose categories have an order a reader can sort and compare by.
_ORDERED_LABELS = {"regime"}
_ENUM_COLUMNS = ENUMS
LABELS = {"whirl_direction": WHIRL_DIRECTIONS, "contact_regime": CONTACT_REGIMES, "regime": REGIMES,
          "invalid_reason": INVALID_REASONS, "runup_outcome": RUNUP_OUTCOMES, "rig_limit": RIG_LIMIT_REASONS}


#: The columns that are neither parameters nor metrics: (name, unit, meaning).
OTHER_COLUMNS = (
    ("_case_id", "-", "the case's id: a hash of its parameter and settings vectors, the same case in any sweep"),
    ("_block", "-", "the block (part) the case was computed in"),
    ("grid", "-", "the config's sub-grid of the case"),
    ("initial", "-", "the initial state the case starts from (rest, or a name from the config's [initial] tables)"),
    ("replica", "-", "the [ensemble] replica (0: the start as configured)"),
    ("whirl_direction", "-", "the whirl in the analysis window: " + ", ".join(WHIRL_DIRECTIONS)),
    ("contact_regime", "-", "the contact in the analysis window: " + ", ".join(CONTACT_REGIMES)),
    ("regime", "-", "the map's label (docs/output.md): " + ", ".join(REGIMES)),
    ("invalid_reason", "-", "why the cell is not valid physics, the last that applies: " + ", ".join(INVALID_REASONS)),
    ("runup_outcome", "-", "how a run-up ended (none at constant speed): " + ", ".join(RUNUP_OUTCOMES)),
    ("pen_exceeded", "-", "the penetration exceeded the penalty model's validity (pen_max_m > pen_max_ratio gap)"),
    ("valid", "-", "the cell is valid physics of the model (invalid_reason = none)"),
    ("in_model_range", "-", "its frequencies (range_freq_hz) lie at or below model_max_hz, the highest the planar "
     "model represents"),
    ("within_rig_limits", "-", "the rig's steel bears the case: shaft_shear_ratio, shaft_bending_ratio and "
     "contact_pressure_ratio all at most 1; null where not judged (material = none, or the solver failed)"),
    ("rig_limit", "-", "which of the rig's strength limits the case breaks, the furthest beyond: "
     + ", ".join(RIG_LIMIT_REASONS)),
    ("_status", "-", "how the integration ended: " + ", ".join(STATUS_NAMES)),
    ("_n_steps", "-", "accepted steps"),
    ("_n_rejected", "-", "rejected steps"),
    ("_n_rhs", "-", "right-hand side evaluations"),
    ("_n_jacobians", "-", "Jacobian evaluations (rodas4, bdf, auto)"),
    ("_implicit_steps", "-", "accepted Rodas4 or BDF steps"),
    ("_implicit_time_s", "s", "simulated time the implicit steps covered"),
    ("_n_switches", "-", "switches between DOP853 and BDF under auto"),
    ("_runtime_s", "s", "wall time of the case's integration"),
    ("branch", "-", "hysteresis: the chain's up or down branch"),
    ("step", "-", "hysteresis: the case's step along its chain, from 0"),
)


@functools.cache
def column_info() -> dict[str, tuple[str, str]]:
    """Every column of a map: its unit and meaning, from the field lists the columns are made from
    (the parameters', the metrics', the derived and predicted columns') and ``OTHER_COLUMNS``."""
    from ..metrics.online import METRICS
    from ..metrics.predict import PREDICTED
    from ..model.params import FIELDS

    info = {f.name: (f.unit, f.doc) for f in FIELDS}
    info.update({name: (unit, doc) for name, unit, doc in (*METRICS, *DERIVED, *PREDICTED)})
    info.update({name: (unit, doc) for name, unit, doc in OTHER_COLUMNS})
    return info


def with_column_metadata(table: pa.Table) -> pa.Table:
    """``table`` with each column's unit and meaning in its schema field's metadata (``unit``,
    ``description``): what a reader of the Parquet file alone can learn of the column."""
    key = tuple((name, column.type) for name, column in zip(table.column_names, table.columns))
    schema = _described_schema(key)
    if table.schema.metadata:
        schema = schema.with_metadata(table.schema.metadata)
    return pa.Table.from_arrays(table.columns, schema=schema)


@functools.lru_cache(maxsize=16)  # every part of a run has the same columns: built once, not per block
def _described_schema(columns: tuple) -> pa.Schema:
    info = column_info()
    return pa.schema([pa.field(name, kind).with_metadata(dict(zip(("unit", "description"), info.get(name, ("", "")))))
                      for name, kind in columns])


def data_dictionary() -> str:
    """Markdown: every column of a map, in the order of its Parquet schema, with unit and meaning
    (``docs/columns.md``, written by ``python -m engine.reference --write docs``)."""
    lines = ["# The columns of a map", "",
             "Generated by `python -m engine.reference --write docs` (`make docs`) from the lists the columns are made from; "
             "the same unit and meaning are in each Parquet file's schema (`pyarrow.parquet.read_schema(part)"
             ".field(name).metadata`).", "", "| column | unit | meaning |", "|---|---|---|"]
    for field in empty_table().schema:
        meta = field.metadata or {}
        unit, doc = meta.get(b"unit", b"").decode(), meta.get(b"description", b"").decode()
        lines.append(f"| `{field.name}` | {unit} | {doc.replace('|', '/')} |")
    return "\n".join(lines) + "\n"


def part_name(index: int) -> str:
    return f"part-{index:05d}.parquet"


def _categorical(values, categories, ordered: bool = False) -> pa.DictionaryArray:
    lookup = {c: i for i, c in enumerate(categories)}
    return _dictionary(np.array([lookup[v] for v in values], dtype=np.int8), categories, ordered)


def _categorical_codes(codes, names: dict, missing=None) -> pa.DictionaryArray:
    """A categorical column from an enumeration's codes (floats, as a parameter row holds them);
    ``names`` maps each category to its code; null where ``missing``."""
    position = np.zeros(max(names.values()) + 1, dtype=np.int8)
    position[list(names.values())] = np.arange(len(names))
    return _dictionary(position[np.asarray(codes).astype(np.int64)], list(names), missing=missing)


def _dictionary(indices: np.ndarray, categories, ordered: bool = False, missing=None) -> pa.DictionaryArray:
    return pa.DictionaryArray.from_arrays(pa.array(indices, type=pa.int8(), mask=missing),
                                          pa.array(list(categories), type=pa.string()), ordered=ordered)


def _nullable_bool(flag) -> pa.Array:
    """A flag kept as 1.0 / 0.0 / NaN (not judged) as a nullable boolean column: true / false / null."""
    return pa.array(flag == 1.0, mask=np.isnan(flag), type=pa.bool_())


def unread_parameters(P) -> dict[str, np.ndarray]:
    """Per parameter, the rows of ``P`` whose case never reads it (``engine.cases.ignored_parameters``:
    a run-up's ``speed_hz``, a fixed ring's ``m_s``, another law's fields): those are missing
    (null) in a map, so that a filter on the parameter finds only the cases it applies to."""
    choices = P[:, [NAMES.index(name) for name in STRUCTURAL]]
    unread: dict[str, np.ndarray] = {}
    for combination in np.unique(choices, axis=0):
        rows = (choices == combination).all(axis=1)
        for name in ignored_parameters(dict(zip(STRUCTURAL, combination))):
            unread.setdefault(name, np.zeros(len(P), dtype=bool))[rows] = True
    return unread


def block_table(P, OUT, status, runtime, case_ids, block, grid_name, grid_names, thresholds, metadata,
                initial=None, initial_names=("rest",), replica=None) -> pa.Table:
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
    replica : sequence of int, optional
        The ``[ensemble]`` replica of each row (default: all 0, the case as configured).
    """
    n = len(case_ids)
    cols: dict[str, pa.Array] = {
        "_case_id": pa.array(list(case_ids), type=pa.string()),
        "_block": pa.array(np.full(n, block, dtype=np.int32)),
        "grid": _categorical([grid_name] * n, grid_names),
        "initial": _categorical(list(initial) if initial is not None else ["rest"] * n, initial_names),
        "replica": pa.array(np.asarray(replica if replica is not None else np.zeros(n), dtype=np.int32)),
    }
    unread = unread_parameters(P)
    for j, name in enumerate(NAMES):
        missing = unread.get(name)
        if name in _ENUM_COLUMNS:
            cols[name] = _categorical_codes(P[:, j], _ENUM_COLUMNS[name], missing)
        else:
            cols[name] = pa.array(P[:, j], mask=missing)
    for j, name in enumerate(METRIC_NAMES):
        if name in BOOKKEEPING_METRICS:
            continue
        if name in FLAG_METRICS:  # 1 / 0 / NaN in the kernel: a nullable boolean in the map
            cols[name] = _nullable_bool(OUT[:, j])
        else:
            cols[name] = pa.array(OUT[:, j].astype(np.int64) if name in _COUNT_METRICS else OUT[:, j])
    derived = derived_columns(P, OUT)
    for name, values in derived.items():
        cols[name] = pa.array(values)
    labels = classify(P, OUT, status, thresholds, derived)
    for name, values in predicted_columns(P, OUT, status, labels["regime"]).items():
        cols[name] = pa.array(values)
    for name, categories in LABELS.items():
        cols[name] = _categorical(labels[name], categories, ordered=name in _ORDERED_LABELS)
    cols["pen_exceeded"] = pa.array(labels["pen_exceeded"])
    cols["valid"] = pa.array(labels["valid"])
    cols["in_model_range"] = pa.array(labels["in_model_range"])
    for name in sorted(NULLABLE_LABELS):  # 1 / 0 / NaN, as the flag metrics
        cols[name] = _nullable_bool(labels[name])
    cols["_status"] = _categorical_codes(status, {name: code for code, name in enumerate(STATUS_NAMES)})
    for name, column in BOOKKEEPING_METRICS.items():
        values = OUT[:, METRIC_NAMES.index(name)]
        cols[column] = pa.array(values if name.endswith("_s") else values.astype(np.int64))
    cols["_runtime_s"] = pa.array(np.asarray(runtime, dtype=np.float64))
    table = with_column_metadata(pa.table(cols))
    return table.replace_schema_metadata(part_schema_metadata(metadata))


@functools.cache
def _pandas_metadata() -> bytes:
    """pandas' own schema metadata for the flag columns alone: it tells ``to_pandas`` (and
    ``pandas.read_parquet``) to read them as its nullable ``boolean``, not as objects."""
    import pandas as pd

    flags = pd.DataFrame({name: pd.array([], dtype="boolean") for name in sorted(FLAG_METRICS | NULLABLE_LABELS)})
    return pa.Schema.from_pandas(flags, preserve_index=False).metadata[b"pandas"]


def part_schema_metadata(metadata: dict) -> dict:
    """A part's schema metadata: what it says of itself (JSON under ``METADATA_KEY``) and pandas'
    reading of its flag columns."""
    return {METADATA_KEY: json.dumps(metadata).encode(), b"pandas": _pandas_metadata()}


def empty_table() -> pa.Table:
    """A table of no rows with the dataset's columns and types."""
    P, OUT = np.zeros((0, len(NAMES))), np.zeros((0, len(METRIC_NAMES)))
    status, runtime = np.zeros(0, dtype=np.int64), np.zeros(0)
    return block_table(P, OUT, status, runtime, [], 0, "grid", ["grid"], {}, {})


def schema_fingerprint() -> str:
    """A hash of the dataset's column names and types: a part of another schema is another engine's."""
    schema = empty_table().schema.remove_metadata()
    return hashlib.sha256(str(schema).encode()).hexdigest()[:16]


def header(config, n_cases: int, n_units: int) -> dict:
    """What a manifest says of the run: the config, and how many cases and units it has."""
    return {
        "name": config.name,
        "config_path": config.path,
        "config_text": config.text,
        "config_sha256": config.text_sha256,
        "fingerprint": config.fingerprint,
        "n_cases": n_cases,
        "n_units": n_units,
        "block_size": config.block_size,
        "grids": [g.name for g in config.grids],
        "columns": {
            "parameters": list(NAMES),
            "metrics": [m for m in METRIC_NAMES if m not in BOOKKEEPING_METRICS],
            "derived": [d[0] for d in DERIVED],
            "predicted": list(PREDICTED_NAMES),
            "labels": [*LABELS, "pen_exceeded", "valid", "in_model_range", *sorted(NULLABLE_LABELS)],
        },
    }
