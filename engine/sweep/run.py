"""Run a sweep: pending blocks as dask tasks, each becoming one Parquet part, resumable.

The default scheduler is dask's local threads, one worker per core: the kernels release
the GIL, so threads run cases side by side, and each thread commits its own part into the
folder this process holds.  ``scheduler`` may instead be the address of a dask.distributed
scheduler (or a ``distributed.Client``).  Its workers then only compute: each returns its
block as an Arrow table, and this process (the client) checks it (engine, block digest) and
writes it.  So a cluster needs no file system shared with the client, a relative output
path means the client's folder, and no block counts as done before its part is on disk.
"""
from __future__ import annotations

import contextlib
import os
import threading
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core import compile_loops, loops_cached, run_block, run_case
from ..integrator.status import FAILED, status_counts
from ..io.config import ConfigError, SweepConfig
from ..io.folder import OutputFolder, check_output_path
from ..io.identity import engine_identity, identity_mismatch
from ..io.ledger import check_entry
from ..io.parquet import block_table, empty_table, header, part_name
from ..io.parts import part_metadata
from ..metrics.classify import stopped_beyond_model
from ..metrics.online import N_METRICS
from ..model.state import N_STATE
from .estimate import CostModel, Estimate, interleaved, sample_costs, spread_rows
from .grid import Plan, block_digest
from .progress import Progress

#: Seconds to wait for a dask scheduler to answer before giving up on it.
CONNECT_TIMEOUT_S = 10.0


class SchedulerError(RuntimeError):
    """The dask scheduler given cannot be used: malformed, unreachable, or its workers run
    another engine."""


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
    n_beyond_model: int = 0  # cases computed here that stopped beyond the model's range (stop_beyond_model_s)

    @property
    def rate(self) -> float:
        return self.n_computed / self.wall_s if self.wall_s > 0 else 0.0

    def summary(self, name: str) -> str:
        failed = {k: v for k, v in self.status_counts.items() if k != "ok" and v}
        failures = ", ".join(f"{v} {k}" for k, v in sorted(failed.items())) if failed else "none"
        resumed = f", {self.n_blocks_resumed} blocks resumed" if self.n_blocks_resumed else ""
        if self.n_beyond_model:
            resumed += f", {self.n_beyond_model} stopped beyond the model's range"
        return (f"{name}: {self.n_cases} cases ({self.n_computed} computed{resumed}), failed: {failures}; "
                f"wall {self.wall_s:.1f} s, {self.rate:.1f} cases/s -> {self.out_dir}")


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def output_dir(config: SweepConfig, out: str | Path | None) -> Path:
    """The absolute output folder: ``out``, else the config's ``output``, else ``results/<name>``.

    Raises
    ------
    FolderError
        If no results can live there (a file, under a file, in /proc ...), naming where the
        path came from.
    """
    if out is not None:
        return check_output_path(out, "--out")
    if config.output is not None:
        return check_output_path(config.output, f"{config.path}: output")
    return check_output_path(Path("results") / config.name, f"{config.path}: name")


#: TLS needs these of dask's config on the client (distributed.comm.tls.*), as on the cluster.
TLS_SETTINGS = ("distributed.comm.tls.ca-file", "distributed.comm.tls.client.cert", "distributed.comm.tls.client.key")


def connect(scheduler):
    """A ``distributed.Client`` for ``scheduler`` (an address or a client) and whether we own it.
    Every worker's engine is checked (``check_workers``) before this returns.

    Raises
    ------
    SchedulerError
        For a malformed address, a scheduler that does not answer, a ``tls://`` address without
        the client's certificates, or a worker that runs another engine: before anything is
        written.
    """
    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import backends

    if isinstance(scheduler, Client):
        check_workers(scheduler, set())
        return scheduler, False
    where = f"--scheduler {scheduler!r}"
    try:
        scheme, location = parse_address(str(scheduler))
        host, port = parse_host_port(location)
        if scheme not in backends:
            raise ValueError(f"unknown scheme {scheme!r}, known: {', '.join(sorted(backends))}")
    except (ValueError, TypeError) as exc:
        raise SchedulerError(f"{where}: not a scheduler address like tcp://127.0.0.1:8786 ({exc})") from None
    if scheme == "tls":
        from distributed.security import Security

        if Security().get_connection_args("client").get("ssl_context") is None:
            raise SchedulerError(
                f"{where}: a tls:// scheduler needs this client's certificates, and dask's config has none: set "
                f"{', '.join(TLS_SETTINGS)} (in ~/.config/dask/distributed.yaml, or as DASK_DISTRIBUTED__COMM__TLS__"
                f"CA_FILE, ..._CLIENT__CERT and ..._CLIENT__KEY), from the same CA as the cluster's")
    if scheme in ("tcp", "tls"):  # answer fast, and without a half-made Client to tear down
        try:
            socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
        except OSError as exc:
            raise SchedulerError(f"{where}: no scheduler answers there ({exc.strerror or exc})") from None
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, ValueError, TimeoutError, TypeError) as exc:
        raise SchedulerError(f"{where}: cannot connect ({exc})") from None
    try:
        check_workers(client, set())
    except BaseException:
        client.close()
        raise
    return client, True


def check_workers(client, checked: set, joined: bool = False) -> None:
    """Check the engine of every worker of ``client`` not in ``checked`` (addresses), and add
    them to it: a worker that runs another engine, or none, is refused by name before any of
    its blocks is taken.

    Raises
    ------
    SchedulerError
        Naming the worker and how its engine differs.
    """
    workers = [w for w in client.scheduler_info(n_workers=-1)["workers"] if w not in checked]
    if not workers:
        return
    when = "joined during the run and " if joined else ""
    kept = " (the parts written so far are kept, and a rerun resumes)" if joined else ""
    try:
        identities = client.run(engine_identity, workers=workers, on_error="return")
    except OSError as exc:  # a worker gone between the list and the call: the next check sees the rest
        raise SchedulerError(f"cannot ask the workers which engine they run ({exc})") from None
    for worker, identity in sorted(identities.items()):
        if isinstance(identity, BaseException):
            raise SchedulerError(f"worker {worker} {when}cannot run rubmap ({type(identity).__name__}: {identity}): "
                                 f"install the same rubmap on every worker{kept}")
        reason = identity_mismatch(identity)
        if reason:
            raise SchedulerError(f"worker {worker} {when}runs {reason}: install the same rubmap on every "
                                 f"worker{kept}")
        checked.add(worker)


#: How often a distributed run looks for workers that joined since the last check.
WORKER_CHECK_S = 1.0


def as_completed_checked(client, futures, checked: set):
    """The ``futures`` as they complete, checking the engine of any worker that joins meanwhile
    (``check_workers``) at least every ``WORKER_CHECK_S`` seconds."""
    from distributed import wait

    pending = set(futures)
    while pending:
        check_workers(client, checked, joined=True)
        try:
            done, pending = wait(pending, timeout=WORKER_CHECK_S, return_when="FIRST_COMPLETED")
        except TimeoutError:  # nothing finished: look for new workers again
            continue
        yield from done


def compute_block(config: SweepConfig, block):
    """Run one block in the jitted loop; return its rows as an Arrow table and a summary.

    The block's cases are made here, from the config, so a task carries only the config
    and the block.  A case the kernel cannot finish comes back with its status code.
    Should the block loop itself fail (it is not expected to), every case is retried
    alone, and a case that still raises becomes a row with status ``failed``.  Nothing is
    written here: the process that holds the output folder commits the table.
    """
    plan = Plan(config)
    P, case_ids, labels = plan.block_cases(block, with_labels=True)
    s = plan.settings[block.grid]
    grid_names = [g.name for g in config.grids]
    grid_name = grid_names[block.grid]
    digest = block_digest(case_ids)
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
    counts = status_counts(status)
    engine = engine_identity()
    metadata = part_metadata(config, "sweep", block.index, n, digest=digest, grid=grid_name,
                             sweep_cases=plan.n_cases, status_counts=counts)
    table = block_table(P, OUT, status, runtime, case_ids, block.index, grid_name, grid_names, config.classify, metadata,
                        initial=labels["initial"], initial_names=list(config.initial), replica=labels["replica"])
    summary = {"block": block.index, "grid": block.grid, "n": n, "failed": n - counts.get("ok", 0),
               "kernel_s": float(runtime.sum()), "beyond_model": int(stopped_beyond_model(OUT).sum()),
               "status_counts": counts, "digest": digest, "engine": engine}
    return table, summary


def check_engine(summary: dict) -> None:
    """Refuse a part computed by another engine than this process's (a worker of a cluster)."""
    if summary["engine"] != engine_identity():
        raise SchedulerError(f"a worker runs another engine ({summary['engine']}, this client "
                             f"{engine_identity()}): install the same rubmap on every worker")


def commit_block(folder: OutputFolder, table, summary: dict, digest: str) -> dict:
    """Check a computed block against the plan and this engine, then write its part."""
    check_engine(summary)
    if summary["digest"] != digest or table.num_rows != summary["n"]:
        raise RuntimeError(f"block {summary['block']} came back with other cases than planned")
    folder.commit(table, part_name(summary["block"]))
    return summary


def _compute_and_commit(config, block, folder, digest):
    return commit_block(folder, *compute_block(config, block), digest)


def on_summary(marker: str, handle):
    """A dask callback that passes each finished task's summary (a dict holding ``marker``) to
    ``handle``, as the local scheduler reports it, in this thread."""
    from dask.callbacks import Callback

    class _Report(Callback):
        def _posttask(self, key, result, dsk, state, worker_id):
            if isinstance(result, dict) and marker in result:
                handle(result)

    return _Report()


def _run_threads(config, pending, digests, folder, workers, progress, results):
    import dask

    def report(summary):
        results.append(summary)
        progress.update(summary["n"], summary["failed"], summary["grid"], summary["kernel_s"])

    # traverse=False: dask would otherwise unpack the dataclasses field by field.  The keys count down
    # along ``pending``: among tasks that wait on nothing, dask's local scheduler starts from the last key
    # (seen on dask 2026.11), so the blocks run in ``pending``'s order (in reverse, the order would still
    # sample the map).
    cfg, fld = dask.delayed(config, traverse=False), dask.delayed(folder, traverse=False)
    tasks = [dask.delayed(_compute_and_commit, pure=False)(cfg, dask.delayed(b, traverse=False), fld,
                                                            digests[b.index],
                                                            dask_key_name=f"block-{len(pending) - rank:07d}")
             for rank, b in enumerate(pending)]
    with on_summary("block", report):
        dask.compute(*tasks, scheduler="threads", num_workers=workers)


def _run_distributed(config, pending, digests, folder, client, progress, results):
    futures = [client.submit(compute_block, config, b, pure=False) for b in pending]
    for future in as_completed_checked(client, futures, set()):
        table, summary = future.result()
        future.release()
        results.append(commit_block(folder, table, summary, digests[summary["block"]]))
        progress.update(summary["n"], summary["failed"], summary["grid"], summary["kernel_s"])


def where_it_runs(workers, client) -> dict:
    """What a manifest's run record says of where the cases ran: the scheduler's address and its
    workers, or the number of local worker threads."""
    if client is None:
        return {"workers": workers or default_workers()}
    try:
        n_workers = len(client.scheduler_info().get("workers", {}))
    except Exception:  # the record is for the reader: a scheduler that will not say is not an error
        n_workers = None
    return {"scheduler": str(client.scheduler.address), "workers": n_workers}


@contextlib.contextmanager
def run_folder(config: SweepConfig, command: str, out_dir, workers, scheduler, force, stream):
    """The client of ``scheduler`` (None for local threads) and the output folder a command's run
    writes into, held for the run: ``with run_folder(...) as (folder, client):``.  The folder is
    locked and checked on entry and released on exit, and a client made here is closed, however
    the run ends.

    Raises
    ------
    SchedulerError, FolderError
        For an unusable scheduler or folder, before anything is written.
    """
    client, own_client = connect(scheduler) if scheduler is not None else (None, False)
    try:
        folder = OutputFolder(out_dir, command, folder_header(config)[1], force,
                              command=f"{command} {config.path}", log=lambda line: print(line, file=stream),
                              run=where_it_runs(workers, client))
        with folder:
            yield folder, client
    finally:
        if own_client:
            client.close()


def command_of(config: SweepConfig) -> str:
    """The command a config is for: a [boundary] or [hysteresis] table makes it that command's."""
    return "boundary" if config.boundary is not None else "hysteresis" if config.hysteresis is not None else "sweep"


def folder_header(config: SweepConfig) -> tuple[str, dict]:
    """(the command, what its manifest says of the run): the same for a run and for ``repair``."""
    command = command_of(config)
    if command == "sweep":
        plan = Plan(config)
        return command, header(config, plan.n_cases, len(plan.blocks))
    if command == "hysteresis":
        grid = config.grids[0]
        return command, header(config, grid.n_cases * 2 * len(config.hysteresis), grid.n_cases)
    return command, header(config, 0, 0)


def refuse_other_tables(config: SweepConfig, command: str) -> None:
    """A config with a table meant for another command is not silently run as this one."""
    owner = command_of(config)
    if owner != "sweep" and owner != command:  # the table is named as its command is
        raise ConfigError(f"{config.path}: {owner}: this config is for `rubmap {owner}`, "
                          f"not `{command}` (a [{owner}] table is there)")


def run_sweep(config: SweepConfig, out=None, workers=None, scheduler=None, force=False,
              progress=True, stream=None) -> SweepResult:
    """Run (or resume) a sweep and return its summary.

    Parameters
    ----------
    config : SweepConfig
    out : path, optional
        Output folder; default ``config.output`` or ``results/<name>``, relative to this
        process's working folder.
    workers : int, optional
        Local worker threads; default one per core.  Ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        A dask.distributed scheduler address (``tcp://host:port``) or client.
    force : bool
        Start over in a folder that holds another config's, command's or engine's results.

    Raises
    ------
    ConfigError, FolderError, SchedulerError
        Before anything is written: a bad config, an unusable or busy folder, an unusable
        scheduler.  ``FolderError`` also for a write that fails (a full disk); the parts
        written before it stay valid and a rerun resumes.
    """
    stream = stream or sys.stderr
    refuse_other_tables(config, "sweep")
    plan = Plan(config)
    out_dir = output_dir(config, out)
    digests = plan.digests()  # raises ConfigError before anything is written
    with run_folder(config, "sweep", out_dir, workers, scheduler, force, stream) as (folder, client):
        by_index = {b.index: b for b in plan.blocks}

        def valid(entry):
            block = by_index.get(entry.get("unit"))
            return (block is not None and entry["file"] == part_name(block.index)
                    and entry.get("digest") == digests[block.index] and entry["rows"] == block.n_cases)

        done = {e["unit"]: e for e in folder.committed(valid).values()}
        return _run(config, plan, digests, folder, done, workers, client, progress, stream)


def _run(config, plan, digests, folder, done, workers, client, progress, stream) -> SweepResult:
    # In an order that samples the map (every grid in its share, spread over its axes), so the blocks
    # done so far tell the progress line what the rest will cost.
    pending = interleaved([b for b in plan.blocks if b.index not in done])
    already = sum(b.n_cases for b in plan.blocks if b.index in done)
    left = [sum(b.n_cases for b in pending if b.grid == gi) for gi in range(len(config.grids))]
    bar = Progress(plan.n_cases, already=already, stream=stream, enabled=progress, cost=CostModel.of(left))
    models = plan.model_rows() if pending else ()
    if not all(loops_cached(P, s) for P, s in models):
        bar.note("compiling kernels (the first run on this machine only: up to a minute; later runs load them "
                 "in about a second)")
    load_s = warm_up(workers or default_workers(), models)
    results: list[dict] = []
    start = time.perf_counter()
    bar.start()
    try:
        if not pending:
            pass
        elif client is not None:
            _run_distributed(config, pending, digests, folder, client, bar, results)
        else:
            _run_threads(config, pending, digests, folder, workers or default_workers(), bar, results)
    finally:
        bar.close()
    wall = time.perf_counter() - start
    # Counted from the parts' own entries, not by reading the dataset back: that would make
    # the memory a sweep needs grow with its size.  A block counts only once its part is
    # listed and on disk at its listed size.
    entries = {e["unit"]: e for e in folder.entries.values()}
    missing = [b.index for b in plan.blocks
               if b.index not in entries or check_entry(folder.dir, entries[b.index], verify=False)]
    if missing:
        raise RuntimeError(f"{folder.path}: {len(missing)} of {len(plan.blocks)} blocks have no part on disk "
                           f"(first: block {missing[0]}); rerun to compute them")
    counts = folder.status_counts()
    if sum(counts.values()) != plan.n_cases:
        raise RuntimeError(f"{folder.path}: the parts hold {sum(counts.values())} cases, not {plan.n_cases}")
    folder.finish(status_counts=counts)
    return SweepResult(folder.path, plan.n_cases, sum(r["n"] for r in results), len(done), counts, wall,
                       sum(r["kernel_s"] for r in results), load_s, sum(r.get("beyond_model", 0) for r in results))


def warm_up(workers: int = 1, blocks=()) -> float:
    """Start-up work done once per process; return the seconds it took.

    Compiles (or loads from the cache) the case loops the ``blocks`` (pairs of a parameter block
    and its settings) need, builds and writes one empty part in memory (which imports and
    initialises pyarrow's writer), and runs one empty dask compute on ``workers`` threads (dask's
    first compute imports its scheduler and starts the pool: 0.2-0.4 s).  The sweep's clock starts
    after this, so its wall time is the sweep's own.
    """
    t0 = time.perf_counter()
    import dask
    import pyarrow as pa
    import pyarrow.parquet as pq
    from dask.callbacks import Callback  # noqa: F401  (imported for its start-up cost)

    for P, s in blocks:
        compile_loops(P, s)
    pq.write_table(empty_table(), pa.BufferOutputStream())
    engine_identity()
    dask.compute(dask.delayed(abs)(-1), scheduler="threads", num_workers=workers)
    return time.perf_counter() - t0


def estimate(config: SweepConfig, workers: int) -> Estimate:
    """How long the sweep should take on ``workers`` workers, and how sure that is: a sample of its cases,
    ``workers`` at a time on as many threads (``engine.sweep.estimate.sample_costs``: every grid, spread over
    its axes, more from the grids whose cost is least sure, within a tenth of the run).  The sweep's own Python work
    (making and writing each block's rows, which the workers do not share) is taken as twice what making
    every case's vector takes here.

    Raises
    ------
    ConfigError
        For a combination of axis values that is impossible (every case is made, as a run makes them).
    """
    plan = Plan(config)
    t0 = time.perf_counter()
    plan.digests()
    overhead_s = 2.0 * (time.perf_counter() - t0)
    orders = [spread_rows([len(a.values) for a in grid.axes]) for grid in config.grids]
    lock = threading.Lock()

    def run_case_s(gi: int, k: int) -> float:
        P = plan.resolve_case(plan.grid_case(gi, orders[gi][k]))[0][None, :]
        s = plan.settings[gi]
        with lock:  # compiled or loaded before the clock, once
            compile_loops(P, s)
        runtime = np.zeros(1)
        run_block(P, s, np.zeros((1, N_METRICS)), np.zeros(1, dtype=np.int64), runtime)  # the sweep's own loop
        return float(runtime[0])

    return sample_costs([grid.n_cases for grid in config.grids], run_case_s, workers, overhead_s)
