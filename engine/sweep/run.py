"""Run a sweep: pending blocks as dask tasks, each writing one Parquet part, resumable.

The default scheduler is dask's local threads, one worker per core: the kernels release
the GIL, so threads run cases side by side.  ``scheduler`` may instead be the address of a
dask.distributed scheduler (or a ``distributed.Client``); the workers then need this
package installed and the output folder on a file system they share with this process.
"""
from __future__ import annotations

import os
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..core import run_block, run_case
from ..integrator.status import FAILED, STATUS_NAMES
from ..io.config import SweepConfig
from ..io.parquet import (
    MANIFEST,
    PART_GLOB,
    block_table,
    new_manifest,
    part_metadata,
    part_name,
    read_manifest,
    write_atomic,
    write_json_atomic,
)
from ..metrics.online import N_METRICS
from ..model.params import N_STATE
from .grid import Plan, block_digest
from .progress import Progress


class SweepConflict(RuntimeError):
    """The output folder holds results of another config or engine version."""


@dataclass
class SweepResult:
    out_dir: Path
    n_cases: int
    n_computed: int
    n_blocks_resumed: int
    status_counts: dict = field(default_factory=dict)
    wall_s: float = 0.0
    kernel_s: float = 0.0
    load_s: float = 0.0  # start-up (kernels compiled or loaded, libraries started), before the clock

    @property
    def rate(self) -> float:
        return self.n_computed / self.wall_s if self.wall_s > 0 else 0.0

    def summary(self, name: str) -> str:
        failed = {k: v for k, v in self.status_counts.items() if k != "ok" and v}
        failures = ", ".join(f"{v} {k}" for k, v in sorted(failed.items())) if failed else "none"
        resumed = f", {self.n_blocks_resumed} blocks resumed" if self.n_blocks_resumed else ""
        return (f"{name}: {self.n_cases} cases ({self.n_computed} computed{resumed}), failed: {failures}; "
                f"wall {self.wall_s:.1f} s, {self.rate:.1f} cases/s -> {self.out_dir}")


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def output_dir(config: SweepConfig, out: str | Path | None) -> Path:
    return Path(out or config.output or Path("results") / config.name)


def compute_block(config: SweepConfig, block, out_dir):
    """Run one block in the jitted loop and write its part; return a small summary.

    The block's cases are made here, from the config, so a task carries only the config
    and the block.  A case the kernel cannot finish comes back with its status code.
    Should the block loop itself fail (it is not expected to), every case is retried
    alone, and a case that still raises becomes a row with status ``failed``.
    """
    plan = Plan(config)
    P, case_ids, initial = plan.block_cases(block, with_initial=True)
    s = plan.settings[block.grid]
    grid_names = [g.name for g in config.grids]
    grid_name = grid_names[block.grid]
    digest = block_digest(case_ids)
    fingerprint = config.fingerprint
    n = len(case_ids)
    OUT = np.zeros((n, N_METRICS))
    status = np.zeros(n, dtype=np.int64)
    runtime = np.zeros(n)
    try:
        run_block(P, s, OUT, status, runtime)
    except Exception:
        empty_t, empty_y = np.zeros(0), np.zeros((0, N_STATE))
        for i in range(n):
            t0 = time.perf_counter()
            try:
                status[i] = run_case(P[i], s, OUT[i], 0.0, empty_t, empty_y)[0]
            except Exception:
                OUT[i] = np.nan
                status[i] = FAILED
            runtime[i] = time.perf_counter() - t0
    counts = np.bincount(status, minlength=len(STATUS_NAMES))
    status_counts = {STATUS_NAMES[i]: int(c) for i, c in enumerate(counts) if c}
    # Each part describes itself as the manifest does the dataset, so a part copied out alone
    # still says which sweep, config and engine it came from.
    metadata = {"fingerprint": fingerprint, "block": block.index, "digest": digest, "engine_version": __version__,
                "sweep": config.name, "grid": grid_name, "n_cases": n, "sweep_cases": plan.n_cases,
                "status_counts": status_counts, "config_text": config.text,
                "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    table = block_table(P, OUT, status, runtime, case_ids, block.index, grid_name, grid_names, config.classify, metadata,
                        initial=initial, initial_names=list(config.initial))
    write_atomic(table, Path(out_dir) / part_name(block.index))
    return {"block": block.index, "n": n, "failed": int(n - counts[0]), "kernel_s": float(runtime.sum()),
            "status_counts": status_counts}


def claim_output(out_dir: Path, config: SweepConfig, force: bool, results: list[str], n_cases: int,
                 n_blocks: int, kind: str = "sweep") -> None:
    """Make ``out_dir`` the home of this config's results, the same way for every command.

    A folder whose manifest names another config fingerprint or engine version is refused
    (``SweepConflict``) unless ``force``, which deletes the files matching ``results`` (globs
    under ``out_dir``) and the manifest.  Temporary files of killed writes are removed, and a
    manifest is written where there is none.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = read_manifest(out_dir)
    if manifest is not None and not force:
        clash = []
        if manifest.get("fingerprint") != config.fingerprint:
            clash.append(f"config fingerprint {manifest.get('fingerprint')} (from {manifest.get('config_path')})"
                         f" != {config.fingerprint}")
        if manifest.get("engine_version") != __version__:
            clash.append(f"engine version {manifest.get('engine_version')} != {__version__}")
        if clash:
            raise SweepConflict(
                f"{out_dir} holds results of a different {kind} ({'; '.join(clash)}). Refusing to mix them: "
                f"rerun with --force to start over there, or give another --out."
            )
    if force:
        for pattern in results:
            for path in out_dir.glob(pattern):
                path.unlink()
        (out_dir / MANIFEST).unlink(missing_ok=True)
        manifest = None
    for tmp in out_dir.rglob(".*.tmp"):  # a write that was killed before its rename
        tmp.unlink()
    if manifest is None:
        manifest = new_manifest(config, n_cases, n_blocks)
        manifest["kind"] = kind
        write_json_atomic(manifest, out_dir / MANIFEST)


def prepare_output(config: SweepConfig, plan: Plan, out_dir: Path, force: bool) -> dict[int, dict]:
    """Check every case, make the output folder ready, and return the blocks already done.

    Returns
    -------
    dict
        Block index -> status counts of its valid part.

    Raises
    ------
    SweepConflict
        If the folder holds another config's (or engine version's) results and not ``force``.
    """
    digests = plan.digests()  # raises ConfigError before anything is written
    claim_output(out_dir, config, force, [PART_GLOB], plan.n_cases, len(plan.blocks))
    done = {}
    by_index = {b.index: b for b in plan.blocks}
    for path in out_dir.glob(PART_GLOB):
        meta = part_metadata(path)
        block = by_index.get(meta.get("block")) if meta else None
        valid = (
            block is not None
            and meta.get("fingerprint") == config.fingerprint
            and meta.get("digest") == digests[block.index]
            and meta.get("_num_rows") == block.n_cases
            and path.name == part_name(block.index)
        )
        if valid:
            done[block.index] = meta.get("status_counts", {})
        else:
            path.unlink()  # torn, foreign or stale: recomputed below
    return done


def _run_threads(args_list, workers, progress, results):
    import dask
    from dask.callbacks import Callback

    class _Report(Callback):
        def _posttask(self, key, result, dsk, state, worker_id):
            if isinstance(result, dict) and "block" in result:
                results.append(result)
                progress.update(result["n"], result["failed"])

    # traverse=False: dask would otherwise unpack the dataclasses field by field.
    tasks = [
        dask.delayed(compute_block, pure=False)(*(dask.delayed(a, traverse=False) for a in args))
        for args in args_list
    ]
    with _Report():
        dask.compute(*tasks, scheduler="threads", num_workers=workers)


def _run_distributed(args_list, scheduler, progress, results):
    from distributed import Client, as_completed

    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        futures = [client.submit(compute_block, *args, pure=False) for args in args_list]
        for future in as_completed(futures):
            result = future.result()
            results.append(result)
            progress.update(result["n"], result["failed"])
    finally:
        if not isinstance(scheduler, Client):
            client.close()


def run_sweep(config: SweepConfig, out=None, workers=None, scheduler=None, force=False,
              progress=True, stream=None) -> SweepResult:
    """Run (or resume) a sweep and return its summary.

    Parameters
    ----------
    config : SweepConfig
    out : path, optional
        Output folder; default ``config.output`` or ``results/<name>``.
    workers : int, optional
        Local worker threads; default one per core.  Ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        A dask.distributed scheduler address (``tcp://host:port``) or client.
    force : bool
        Start over in a folder that holds other results.
    """
    stream = stream or sys.stderr
    plan = Plan(config)
    out_dir = output_dir(config, out)
    done = prepare_output(config, plan, out_dir, force)
    pending = [b for b in plan.blocks if b.index not in done]
    already = sum(b.n_cases for b in plan.blocks if b.index in done)
    bar = Progress(plan.n_cases, already=already, stream=stream, enabled=progress)
    args_list = [(config, b, str(out_dir)) for b in pending]
    load_s = warm_up(workers or default_workers())
    results: list[dict] = []
    start = time.perf_counter()
    try:
        if not pending:
            pass
        elif scheduler is not None:
            _run_distributed(args_list, scheduler, bar, results)
        else:
            _run_threads(args_list, workers or default_workers(), bar, results)
    finally:
        bar.close()
    wall = time.perf_counter() - start
    # Counted from the parts' own summaries, not by reading the dataset back: that would
    # make the memory a sweep needs grow with its size.
    counts = Counter()
    for part_counts in [*done.values(), *(r["status_counts"] for r in results)]:
        counts.update(part_counts)
    if len(done) + len(results) != len(plan.blocks) or sum(counts.values()) != plan.n_cases:
        raise RuntimeError(f"{out_dir}: {len(done) + len(results)} of {len(plan.blocks)} blocks written")
    counts = dict(counts)
    manifest = read_manifest(out_dir)
    manifest["finished_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    manifest["status_counts"] = counts
    write_json_atomic(manifest, out_dir / MANIFEST)
    return SweepResult(out_dir, plan.n_cases, sum(r["n"] for r in results), len(done), counts, wall,
                       sum(r["kernel_s"] for r in results), load_s)


def warm_up(workers: int = 1) -> float:
    """Start-up work done once per process; return the seconds it took.

    Compiles (or loads from the cache) the block kernel, builds and writes one empty part in
    memory (which imports and initialises pyarrow's writer), and runs one empty dask compute
    on ``workers`` threads (dask's first compute imports its scheduler and starts the pool:
    0.2-0.4 s).  The sweep's clock starts after this, so its wall time is the sweep's own.
    """
    t0 = time.perf_counter()
    import dask
    import pyarrow as pa
    import pyarrow.parquet as pq
    from dask.callbacks import Callback  # noqa: F401  (imported for its start-up cost)

    from ..integrator.settings import N_SETTINGS
    from ..model.params import N_PARAMS

    P, OUT = np.zeros((0, N_PARAMS)), np.zeros((0, N_METRICS))
    status, runtime = np.zeros(0, dtype=np.int64), np.zeros(0)
    run_block(P, np.zeros(N_SETTINGS), OUT, status, runtime)
    table = block_table(P, OUT, status, runtime, [], 0, "warm-up", ["warm-up"], {}, {})
    pq.write_table(table, pa.BufferOutputStream())
    dask.compute(dask.delayed(abs)(-1), scheduler="threads", num_workers=workers)
    return time.perf_counter() - t0


def estimate(config: SweepConfig, workers: int, samples: int = 12) -> tuple[float, int]:
    """Seconds the sweep should take on ``workers`` workers, from a few timed cases.

    The cases are spread evenly over the sweep, so every grid and axis range is sampled;
    the figure is rough where a few cases (rolling contact) cost far more than the rest.
    """
    plan = Plan(config)
    picks = np.unique(np.linspace(0, plan.n_cases - 1, min(samples, plan.n_cases)).astype(int))
    out = np.zeros(N_METRICS)
    empty_t, empty_y = np.zeros(0), np.zeros((0, N_STATE))
    rows = []
    for i in picks:
        block = next(b for b in plan.blocks if b.start <= i < b.stop)
        P, _ = plan.block_cases(block)
        rows.append((P[i - block.start], plan.settings[block.grid]))
    run_case(rows[0][0], rows[0][1], out, 0.0, empty_t, empty_y)  # compile or load first
    t0 = time.perf_counter()
    for p, s in rows:
        run_case(p, s, out, 0.0, empty_t, empty_y)
    per_case = (time.perf_counter() - t0) / len(rows)
    return per_case * plan.n_cases / max(1, workers), len(rows)
