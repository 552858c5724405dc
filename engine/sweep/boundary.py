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

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import run_block
from ..integrator.status import STATUS_NAMES
from ..io.config import ConfigError, SweepConfig, canonical_name
from ..io.parquet import METADATA_KEY, block_table, read_manifest, write_atomic, write_json_atomic
from ..metrics.classify import classify
from ..metrics.online import N_METRICS
from .grid import Plan, case_id
from .run import claim_output, default_workers, output_dir, warm_up

PREDICATES = ("backward", "contact", "regime")
BOUNDARY_KEYS = {"axis", "start", "stop", "coarse", "tolerance", "predicate"}
CASES_DIR = "_cases"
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


@dataclass(frozen=True)
class BoundarySpec:
    key: str  # as written, e.g. "mu" or "gap_mm"
    field: str
    start: float
    stop: float
    coarse: int
    tolerance: float
    predicate: str

    @property
    def scan(self) -> np.ndarray:
        return np.linspace(self.start, self.stop, self.coarse)

    @property
    def dense_equivalent(self) -> int:
        """Points of an evenly spaced grid as fine as the tolerance."""
        return int(math.floor((self.stop - self.start) / self.tolerance + 1e-9)) + 1


def boundary_spec(config: SweepConfig) -> BoundarySpec:
    """The validated ``[boundary]`` table of a config."""
    path = config.path
    raw = config.boundary
    if raw is None:
        raise ConfigError(f"{path}: boundary: a boundary search needs a [boundary] table")
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: boundary: must be a table, got {raw!r}")
    for key in raw:
        if key not in BOUNDARY_KEYS:
            raise ConfigError(f"{path}: boundary.{key}: unknown key (known: {', '.join(sorted(BOUNDARY_KEYS))})")
    if len(config.grids) != 1:
        raise ConfigError(f"{path}: grid: a boundary search takes exactly one [[grid]] (its axes are the outer axes)")
    grid = config.grids[0]
    key = raw.get("axis", "mu")
    try:
        field, _ = canonical_name(key)
    except ValueError as exc:
        raise ConfigError(f"{path}: boundary.axis: {exc}") from None
    taken = {a.field for a in grid.axes} | {canonical_name(k)[0] for k in grid.fixed}
    if field in taken:
        raise ConfigError(f"{path}: boundary.axis: {key!r} is also a grid axis or fixed parameter; give it once")
    values = {}
    for name, default in (("start", None), ("stop", None), ("tolerance", None)):
        v = raw.get(name, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"{path}: boundary.{name}: must be a finite number, got {v!r}")
        values[name] = float(v)
    coarse = raw.get("coarse", 9)
    if isinstance(coarse, bool) or not isinstance(coarse, int) or coarse < 2:
        raise ConfigError(f"{path}: boundary.coarse: must be a whole number >= 2, got {coarse!r}")
    if not values["stop"] > values["start"]:
        raise ConfigError(f"{path}: boundary: stop must exceed start, got {values['start']!r} and {values['stop']!r}")
    step = (values["stop"] - values["start"]) / (coarse - 1)
    if not 0 < values["tolerance"] < step:
        raise ConfigError(f"{path}: boundary.tolerance: must be > 0 and below the coarse step {step:g}, "
                          f"got {values['tolerance']!r}")
    predicate = raw.get("predicate", "backward")
    if predicate not in PREDICATES:
        raise ConfigError(f"{path}: boundary.predicate: must be one of {list(PREDICATES)}, got {predicate!r}")
    plan = Plan(config)
    for v in (values["start"], values["stop"]):
        try:
            plan.resolve_case({**plan.grid_case(0, 0), key: v})
        except ValueError as exc:
            raise ConfigError(f"{path}: boundary: {exc}") from None
    return BoundarySpec(key, field, values["start"], values["stop"], coarse, values["tolerance"], predicate)


def predicate_value(predicate: str, labels: dict, status: int, i: int) -> str:
    if STATUS_NAMES[status] != "ok":
        return labels["regime"][i]  # diverged / failed: a value of its own, so it is bracketed too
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
        self.spec = boundary_spec(config)
        self.plan = Plan(config)
        self.grid = config.grids[0]
        self.n_outer = self.grid.n_cases
        self.settings = self.plan.settings[0]
        self.out = output_dir(config, out)
        self.workers = workers or default_workers()
        self.scheduler = scheduler
        self.force = force
        self.progress = progress
        self.stream = stream or sys.stderr
        self.known: dict[str, tuple[str, str]] = {}  # case id -> (predicate value, regime)
        self.n_computed = 0
        self.round = 0

    # -- output folder, manifest and cache
    def prepare(self) -> None:
        claim_output(self.out, self.config, self.force, [f"{CASES_DIR}/part-*.parquet", CROSSINGS], 0, 0, "boundary")
        cases_dir = self.out / CASES_DIR
        cases_dir.mkdir(exist_ok=True)
        self._load_cache(cases_dir)

    def _load_cache(self, cases_dir: Path) -> None:
        import json

        import pyarrow.parquet as pq

        for path in sorted(cases_dir.glob("part-*.parquet")):
            try:
                meta = json.loads(pq.read_metadata(path).metadata[METADATA_KEY])
                if meta.get("fingerprint") != self.config.fingerprint:
                    path.unlink()
                    continue
                table = pq.read_table(path, columns=["_case_id", "regime", "whirl_direction", "contact_regime",
                                                     "_status"]).to_pydict()
            except Exception:  # a torn part is recomputed
                path.unlink()
                continue
            self.round = max(self.round, int(meta["block"]) + 1)
            for i, cid in enumerate(table["_case_id"]):
                labels = {k: table[k] for k in ("regime", "whirl_direction", "contact_regime")}
                status = STATUS_NAMES.index(table["_status"][i])
                self.known[cid] = (predicate_value(self.spec.predicate, labels, status, i), table["regime"][i])

    # -- evaluating a batch
    def case_params(self, outer: int, x: float) -> tuple[np.ndarray, str]:
        return self.plan.resolve_case({**self.plan.grid_case(0, outer), self.spec.key: x})

    def evaluate(self, points) -> list[str]:
        rows = [self.case_params(o, x) for o, x in points]
        ids = [case_id(p, self.settings) for p, _ in rows]
        todo = sorted({i: k for k, i in enumerate(ids) if i not in self.known}.values())
        if todo:
            P = np.array([rows[k][0] for k in todo])
            OUT, status, runtime = self._run(P)
            labels = classify(P, OUT, status, self.config.classify)
            metadata = {"fingerprint": self.config.fingerprint, "block": self.round, "kind": "boundary-round",
                        "n_cases": len(todo)}
            table = block_table(P, OUT, status, runtime, [ids[k] for k in todo], self.round, self.grid.name,
                                [self.grid.name], self.config.classify, metadata,
                                initial=[rows[k][1] for k in todo], initial_names=list(self.config.initial))
            write_atomic(table, self.out / CASES_DIR / f"part-{self.round:05d}.parquet")
            for j, k in enumerate(todo):
                self.known[ids[k]] = (predicate_value(self.spec.predicate, labels, int(status[j]), j), labels["regime"][j])
            self.n_computed += len(todo)
            self.round += 1
        return [self.known[i][0] for i in ids]

    def _run(self, P):
        n = len(P)
        chunks = np.array_split(np.arange(n), min(n, 4 * self.workers))
        results = []
        if self.scheduler is not None:
            from distributed import Client

            client = self.scheduler if isinstance(self.scheduler, Client) else Client(self.scheduler)
            try:
                futures = [client.submit(_run_chunk, P[c], self.settings, pure=False) for c in chunks]
                results = client.gather(futures)
            finally:
                if not isinstance(self.scheduler, Client):
                    client.close()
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
        import pandas as pd

        self.prepare()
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
                        "regime_above": self.known[hi_id][1], "n_cases": counts[b.outer]})
            rows.append(row)
        columns = [a.key for a in self.grid.axes] + ["crossing", "axis", "lower", "upper", "estimate", "predicate",
                                                     "below", "above", "regime_below", "regime_above", "n_cases"]
        frame = pd.DataFrame(rows, columns=columns)
        import pyarrow as pa

        table = pa.Table.from_pandas(frame, preserve_index=False)
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), METADATA_KEY: (
            '{"fingerprint": "%s", "kind": "crossings"}' % self.config.fingerprint).encode()})
        write_atomic(table, self.out / CROSSINGS)
        manifest = read_manifest(self.out)
        manifest.update({"finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                         "n_cases": sum(counts), "n_crossings": len(rows),
                         "dense_equivalent_cases": self.n_outer * self.spec.dense_equivalent})
        write_json_atomic(manifest, self.out / "_manifest.json")
        return frame, {"cases": sum(counts), "computed": self.n_computed, "wall_s": wall,
                       "dense_equivalent": self.n_outer * self.spec.dense_equivalent}


def _run_chunk(P, s):
    n = len(P)
    OUT = np.zeros((n, N_METRICS))
    status = np.zeros(n, dtype=np.int64)
    runtime = np.zeros(n)
    run_block(P, s, OUT, status, runtime)
    return OUT, status, runtime
