"""Regime boundaries found adaptively: a coarse scan along one axis, then bisection.

For every point of the outer axes (the ``[[grid]]``'s axes, say speed x gap) the search
walks the inner axis (``[boundary] axis``, mu by default) over a coarse scan, brackets
every change of the predicate, and bisects each bracket until it is narrower than the
tolerance.  All brackets of all outer points are refined together, one batch of midpoints
per round, on dask, so every worker stays busy.  A predicate that changes more than once
along the axis gives every crossing.

Every case simulated is kept (``<out>/_cases/``, the sweep schema), one part per round;
a rerun reads them back and recomputes nothing it has, so an interrupted search resumes
and ends with the same crossings.  ``<out>/crossings.parquet`` has one row per crossing.
"""
from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..core import run_block
from ..integrator.status import STATUS_NAMES
from ..io.config import REPLICA, BoundarySpec, ConfigError, SweepConfig
from ..io.folder import OutputFolder
from ..io.parquet import METADATA_KEY, block_table, part_name
from ..io.parts import part_metadata
from ..metrics.classify import classify, derived_columns
from ..metrics.online import M_BEYOND_MODEL_STOP_S, N_METRICS
from .grid import Plan, case_id
from .run import (
    as_completed_checked,
    default_workers,
    output_dir,
    refuse_other_tables,
    run_folder,
    warm_up,
)
CASES_DIR = "_cases"
#: The labels a predicate reads, as the boundary's parts store them.
LABELS_READ = ("regime", "whirl_direction", "contact_regime", "backward_censored", "valid", "beyond_model_stop_s")
CROSSINGS = "crossings.parquet"


# --------------------------------------------------------------------------- the search itself


@dataclass
class Bracket:
    outer: int
    lo: float
    hi: float
    p_lo: str
    p_hi: str


def coarse_brackets(outer: int, xs, preds) -> list[Bracket]:
    """A bracket for every neighbouring pair of the scan whose predicates differ."""
    return [Bracket(outer, xs[i], xs[i + 1], preds[i], preds[i + 1])
            for i in range(len(xs) - 1) if preds[i] != preds[i + 1]]


def bisect_round(brackets: list[Bracket], tolerance: float, evaluate) -> list[Bracket]:
    """Halve every bracket wider than ``tolerance``; a midpoint unlike both ends splits it in two."""
    wide = [b for b in brackets if b.hi - b.lo > tolerance]
    if not wide:
        return brackets
    mids = [0.5 * (b.lo + b.hi) for b in wide]
    preds = evaluate([(b.outer, m) for b, m in zip(wide, mids)])
    out = [b for b in brackets if b.hi - b.lo <= tolerance]
    for b, m, p in zip(wide, mids, preds):
        if p == b.p_lo:
            out.append(Bracket(b.outer, m, b.hi, p, b.p_hi))
        elif p == b.p_hi:
            out.append(Bracket(b.outer, b.lo, m, b.p_lo, p))
        else:  # a third value inside: two crossings, both kept
            out += [Bracket(b.outer, b.lo, m, b.p_lo, p), Bracket(b.outer, m, b.hi, p, b.p_hi)]
    return sorted(out, key=lambda b: (b.outer, b.lo))


def search(n_outer: int, xs, tolerance: float, evaluate) -> tuple[list[Bracket], list[int]]:
    """Find every crossing along ``xs`` for each outer point.

    Parameters
    ----------
    n_outer : int
    xs : sequence of float
        The coarse scan, increasing.
    tolerance : float
        Bisect until a bracket is at most this wide.
    evaluate : callable
        ``evaluate([(outer, x), ...]) -> [predicate value, ...]``, one batch per call.

    Returns
    -------
    (brackets, cases_per_outer)
    """
    counts = [0] * n_outer

    def counted(points):
        for o, _ in points:
            counts[o] += 1
        return evaluate(points)

    preds = counted([(o, x) for o in range(n_outer) for x in xs])
    brackets = []
    for o in range(n_outer):
        brackets += coarse_brackets(o, list(xs), preds[o * len(xs):(o + 1) * len(xs)])
    while any(b.hi - b.lo > tolerance for b in brackets):
        brackets = bisect_round(brackets, tolerance, counted)
    return brackets, counts


# --------------------------------------------------------------------------- the physics around it


def boundary_spec(config: SweepConfig) -> BoundarySpec:
    """The config's (validated) ``[boundary]`` table."""
    if config.boundary is None:
        raise ConfigError(f"{config.path}: boundary: a boundary search needs a [boundary] table")
    return config.boundary


#: The predicate's value of a case outside the model's validity, in a search that counts valid cases only.
INVALID = "invalid"


def predicate_value(predicate: str, labels: dict, status: int, i: int, valid_only: bool = False) -> str:
    """The predicate's value for case ``i``; for ``p_backward`` the one start's share of it:
    ``backward`` if its whirl turned backward to stay (not censored).  With ``valid_only`` a case
    that is not ``valid`` is ``INVALID`` whatever it did: the search brackets where validity ends
    as a crossing of its own, and no crossing of the predicate rests on an invalid case."""
    if STATUS_NAMES[status] != "ok":
        return labels["regime"][i]  # diverged / failed: a value of its own, so it is bracketed too
    if valid_only and not labels["valid"][i]:
        return INVALID
    stopped = labels["beyond_model_stop_s"][i]
    if predicate == "p_backward" and not (stopped is not None and stopped > 0.0):
        return "not_backward" if labels["backward_censored"][i] else "backward"
    if predicate == "p_backward":  # stopped beyond the model's range: what its stretch's label says
        return "backward" if labels["whirl_direction"][i] == "backward" else "not_backward"
    if predicate == "backward":
        return "backward" if labels["whirl_direction"][i] == "backward" else "not_backward"
    if predicate == "contact":
        return "no_contact" if labels["contact_regime"][i] == "no_contact" else "contact"
    return labels["regime"][i]


class BoundarySearch:
    """One boundary search: its cases, its cache of computed cases, and its output folder."""

    def __init__(self, config: SweepConfig, out=None, workers=None, scheduler=None, force=False,
                 progress=True, stream=None):
        self.config = config
        refuse_other_tables(config, "boundary")
        self.spec = boundary_spec(config)
        self.plan = Plan(config)
        self.grid = config.grids[0]
        self.n_outer = self.grid.n_cases
        self.settings = self.plan.settings[0]
        self.out = output_dir(config, out)
        self.workers = workers or default_workers()
        self.scheduler = scheduler
        self.client = None
        self.force = force
        self.progress = progress
        self.stream = stream or sys.stderr
        self.folder: OutputFolder | None = None
        self.known: dict[str, tuple[str, str, bool]] = {}  # case id -> (predicate value, regime, valid)
        self.replicas = config.ensemble.replicas if self.spec.predicate == "p_backward" else 1
        self.n_computed = 0
        self.round = 0

    def outer_points(self):
        """The search's outer points, one row each, in the crossings' columns (its grid's axes)."""
        import pandas as pd

        keys = [a.key for a in self.grid.axes]
        return pd.DataFrame([{k: case[k] for k in keys} for case in self.plan.grid_cases(0, range(self.n_outer))],
                            columns=keys)

    # -- the output folder and the cache of cases computed before
    def _load_cache(self) -> None:
        rounds = self.folder.committed(lambda e: e["file"] == CROSSINGS or e["file"] == _round_name(e["unit"]))
        for name, entry in sorted(rounds.items()):
            if name == CROSSINGS:
                continue
            table = self.folder.read_table(name, columns=["_case_id", *LABELS_READ, "_status"]).to_pydict()
            self.round = max(self.round, int(entry["unit"]) + 1)
            labels = {k: table[k] for k in LABELS_READ}
            for i, cid in enumerate(table["_case_id"]):
                status = STATUS_NAMES.index(table["_status"][i])
                self.known[cid] = (self._value(labels, status, i), table["regime"][i], bool(table["valid"][i]))

    def _value(self, labels: dict, status: int, i: int) -> str:
        return predicate_value(self.spec.predicate, labels, status, i, self.spec.valid_only)

    # -- evaluating a batch
    def case_params(self, outer: int, x: float, replica: int = 0) -> tuple[np.ndarray, str]:
        return self.plan.resolve_case({**self.plan.grid_case(0, outer), self.spec.key: x, REPLICA: replica})

    def evaluate(self, points) -> list[str]:
        """The predicate at each (outer, x); for ``p_backward``, whether the share of the point's
        replicas whose whirl turned backward to stay reaches ``level``."""
        k = self.replicas
        rows = [self.case_params(o, x, r) for o, x in points for r in range(k)]
        ids = [case_id(p, self.settings) for p, _ in rows]
        todo = sorted({i: t for t, i in enumerate(ids) if i not in self.known}.values())
        if todo:
            P = np.array([rows[t][0] for t in todo])
            OUT, status, runtime = self._run(P)
            derived = derived_columns(P, OUT)
            labels = {**classify(P, OUT, status, self.config.classify, derived),
                      "backward_censored": derived["backward_censored"],
                      "beyond_model_stop_s": OUT[:, M_BEYOND_MODEL_STOP_S]}
            metadata = part_metadata(self.config, "boundary", self.round, len(todo))
            table = block_table(P, OUT, status, runtime, [ids[t] for t in todo], self.round, self.grid.name,
                                [self.grid.name], self.config.classify, metadata,
                                initial=[rows[t][1] for t in todo], initial_names=list(self.config.initial),
                                replica=[t % k for t in todo])
            self.folder.commit(table, _round_name(self.round))
            for j, t in enumerate(todo):
                self.known[ids[t]] = (self._value(labels, int(status[j]), j), labels["regime"][j],
                                      bool(labels["valid"][j]))
            self.n_computed += len(todo)
            self.round += 1
        values = [self.known[i][0] for i in ids]
        if k == 1:
            return values
        level = self.spec.level
        out = []
        for j in range(len(points)):
            starts = [v for v in values[j * k:(j + 1) * k] if v != INVALID]  # the valid ones, with valid_only
            if not starts:
                out.append(INVALID)
                continue
            share = sum(v == "backward" for v in starts) / len(starts)
            out.append(f"p_backward >= {level:g}" if share >= level else f"p_backward < {level:g}")
        return out

    def _run(self, P):
        n = len(P)
        chunks = np.array_split(np.arange(n), min(n, 4 * self.workers))
        if self.client is not None:
            futures = [self.client.submit(_run_chunk, P[c], self.settings, pure=False) for c in chunks]
            for _ in as_completed_checked(self.client, futures, set()):
                pass  # each worker that joins is checked before its results are used
            results = self.client.gather(futures)
        else:
            import dask

            tasks = [dask.delayed(_run_chunk, pure=False)(P[c], self.settings) for c in chunks]
            results = dask.compute(*tasks, scheduler="threads", num_workers=self.workers)
        OUT = np.concatenate([r[0] for r in results])
        status = np.concatenate([r[1] for r in results])
        runtime = np.concatenate([r[2] for r in results])
        if self.progress:
            self.stream.write(f"  round {self.round}: {n} cases, {runtime.sum():.1f} s in kernels\n")
        return OUT, status, runtime

    # -- the whole search
    def run(self):
        """Search (or resume); return the crossings and a summary.

        Raises
        ------
        ConfigError, FolderError, SchedulerError
            As ``run_sweep`` does, before anything is written.
        """
        self.plan.digests()  # every outer point checked before anything is written
        try:
            with run_folder(self.config, "boundary", self.out, self.workers, self.scheduler, self.force,
                            self.stream) as (self.folder, self.client):
                self._load_cache()
                return self._search()
        finally:
            self.client = None

    def _search(self):
        import pandas as pd
        import pyarrow as pa

        warm_up()
        t0 = time.perf_counter()
        brackets, counts = search(self.n_outer, list(self.spec.scan), self.spec.tolerance, self.evaluate)
        wall = time.perf_counter() - t0
        rows = []
        per_outer: dict[int, int] = {}
        for b in brackets:
            per_outer[b.outer] = per_outer.get(b.outer, -1) + 1
            point = self.plan.grid_case(0, b.outer)
            lo_id = case_id(self.case_params(b.outer, b.lo)[0], self.settings)
            hi_id = case_id(self.case_params(b.outer, b.hi)[0], self.settings)
            row = {a.key: point[a.key] for a in self.grid.axes}
            row.update({"crossing": per_outer[b.outer], "axis": self.spec.key, "lower": b.lo, "upper": b.hi,
                        "estimate": 0.5 * (b.lo + b.hi), "predicate": self.spec.predicate,
                        "below": b.p_lo, "above": b.p_hi, "regime_below": self.known[lo_id][1],
                        "regime_above": self.known[hi_id][1], "valid_below": self.known[lo_id][2],
                        "valid_above": self.known[hi_id][2], "n_cases": counts[b.outer] * self.replicas})
            row["trusted"] = row["valid_below"] and row["valid_above"]  # the bracket's both ends are valid physics
            rows.append(row)
        columns = [a.key for a in self.grid.axes] + ["crossing", "axis", "lower", "upper", "estimate", "predicate",
                                                     "below", "above", "regime_below", "regime_above", "valid_below",
                                                     "valid_above", "trusted", "n_cases"]
        frame = pd.DataFrame(rows, columns=columns)
        table = pa.Table.from_pandas(frame, preserve_index=False)
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), METADATA_KEY: json.dumps(
            part_metadata(self.config, "boundary", 0, len(frame))).encode()})
        self.folder.commit(table, CROSSINGS)
        self.folder.finish(n_cases=sum(counts) * self.replicas, n_crossings=len(rows),
                           dense_equivalent_cases=self.n_outer * self.spec.dense_equivalent * self.replicas)
        return frame, {"cases": sum(counts) * self.replicas, "computed": self.n_computed, "wall_s": wall,
                       "dense_equivalent": self.n_outer * self.spec.dense_equivalent * self.replicas}


def _round_name(round_index: int) -> str:
    return f"{CASES_DIR}/{part_name(round_index)}"


def _run_chunk(P, s):
    n = len(P)
    OUT = np.zeros((n, N_METRICS))
    status = np.zeros(n, dtype=np.int64)
    runtime = np.zeros(n)
    run_block(P, s, OUT, status, runtime)
    return OUT, status, runtime
