"""Run a sweep: pending blocks as dask tasks, each writing one Parquet part, resumable.

The default scheduler is dask's local threads, one worker per core: the kernels release
the GIL, so threads run cases side by side.  ``scheduler`` may instead be the address of a
dask.distributed scheduler (or a ``distributed.Client``); the workers then need this
package installed and the output folder on a file system they share with this process.
"""
from __future__ import annotations

import os
import shutil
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
from .grid import CaseSet, expand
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


def compute_block(P, s, case_ids, block, digest, grid_name, grid_names, thresholds, out_dir, fingerprint):
    """Run one block in the jitted loop and write its part; return a small summary.

    A case the kernel cannot finish comes back with its status code.  Should the block
    loop itself fail (it is not expected to), every case is retried alone and a case that
    still raises becomes a row with status ``failed``.
    """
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
    metadata = {"fingerprint": fingerprint, "block": block, "digest": digest, "engine_version": __version__,
                "grid": grid_name, "n_cases": n, "written_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    table = block_table(P, OUT, status, runtime, case_ids, block, grid_name, grid_names, thresholds, metadata)
    write_atomic(table, Path(out_dir) / part_name(block))
    counts = np.bincount(status, minlength=len(STATUS_NAMES))
    return {"block": block, "n": n, "failed": int(n - counts[0]), "kernel_s": float(runtime.sum())}


def prepare_output(config: SweepConfig, cases: CaseSet, out_dir: Path, force: bool) -> set[int]:
    """Make the output folder ready and return the indices of blocks already done.

    Raises
    ------
    SweepConflict
        If the folder holds another config's (or engine version's) results and not ``force``.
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
                f"{out_dir} holds results of a different sweep ({'; '.join(clash)}). Refusing to mix them: "
                f"rerun with --force to start over there, or give another --out."
            )
    if force:
        for path in out_dir.glob(PART_GLOB):
            path.unlink()
        (out_dir / MANIFEST).unlink(missing_ok=True)
        manifest = None
    for tmp in out_dir.glob(".*.tmp"):  # a write that was killed before its rename
        tmp.unlink()
    done = set()
    by_index = {b.index: b for b in cases.blocks}
    for path in out_dir.glob(PART_GLOB):
        meta = part_metadata(path)
        block = by_index.get(meta.get("block")) if meta else None
        valid = (
            block is not None
            and meta.get("fingerprint") == config.fingerprint
            and meta.get("digest") == block.digest
            and meta.get("_num_rows") == block.n_cases
            and path.name == part_name(block.index)
        )
        if valid:
            done.add(block.index)
        else:
            path.unlink()  # torn, foreign or stale: recomputed below
    if manifest is None:
        write_json_atomic(new_manifest(config, cases.n_cases, len(cases.blocks)), out_dir / MANIFEST)
    return done


def _block_args(config: SweepConfig, cases: CaseSet, block, out_dir: Path):
    rows = slice(block.start, block.stop)
    return (
        np.ascontiguousarray(cases.P[rows]), cases.settings[block.grid], list(cases.case_ids[rows]), block.index,
        block.digest, cases.grid_names[block.grid], list(cases.grid_names), dict(config.classify), str(out_dir),
        config.fingerprint,
    )


def _run_threads(args_list, workers, progress, results):
    import dask
    from dask.callbacks import Callback

    class _Report(Callback):
        def _posttask(self, key, result, dsk, state, worker_id):
            if isinstance(result, dict) and "block" in result:
                results.append(result)
                progress.update(result["n"], result["failed"])

    tasks = [dask.delayed(compute_block, pure=False)(*args) for args in args_list]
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


def dataset_status_counts(out_dir: Path) -> tuple[int, dict]:
    import pyarrow.parquet as pq

    table = pq.read_table(out_dir, columns=["_status"])
    values = table.column("_status").to_pylist()
    return len(values), dict(Counter(values))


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
    cases = expand(config)
    out_dir = output_dir(config, out)
    done = prepare_output(config, cases, out_dir, force)
    pending = [b for b in cases.blocks if b.index not in done]
    already = sum(b.n_cases for b in cases.blocks if b.index in done)
    bar = Progress(cases.n_cases, already=already, stream=stream, enabled=progress)
    args_list = [_block_args(config, cases, b, out_dir) for b in pending]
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
    n_rows, counts = dataset_status_counts(out_dir)
    if n_rows != cases.n_cases:
        raise RuntimeError(f"{out_dir} holds {n_rows} rows after the sweep, expected {cases.n_cases}")
    manifest = read_manifest(out_dir)
    manifest["finished_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    manifest["status_counts"] = counts
    write_json_atomic(manifest, out_dir / MANIFEST)
    return SweepResult(out_dir, cases.n_cases, sum(r["n"] for r in results), len(done), counts, wall,
                       sum(r["kernel_s"] for r in results))


def estimate(config: SweepConfig, workers: int, samples: int = 8) -> tuple[float, int]:
    """Seconds the sweep should take on ``workers`` workers, from a few timed cases."""
    cases = expand(config)
    picks = np.unique(np.linspace(0, cases.n_cases - 1, min(samples, cases.n_cases)).astype(int))
    out = np.zeros(N_METRICS)
    empty_t, empty_y = np.zeros(0), np.zeros((0, N_STATE))
    run_case(cases.P[picks[0]], cases.settings[cases.grid_of_case[picks[0]]], out, 0.0, empty_t, empty_y)  # compile/load
    t0 = time.perf_counter()
    for i in picks:
        run_case(cases.P[i], cases.settings[cases.grid_of_case[i]], out, 0.0, empty_t, empty_y)
    per_case = (time.perf_counter() - t0) / len(picks)
    return per_case * cases.n_cases / max(1, workers), len(picks)


def remove_results(out_dir: Path) -> None:
    shutil.rmtree(out_dir, ignore_errors=True)
