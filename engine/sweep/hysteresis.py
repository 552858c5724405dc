"""Hysteresis in speed: step the spin speed up and then down, carrying each end state on.

A slow run-up (or run-down) does not start every speed from rest: it arrives in whatever
state the previous speed left it.  For every point of the grid's axes (a *chain*, say one
(mu, gap)), this runs the ``[hysteresis] speed_hz`` steps upwards and then the same steps
downwards, each case starting from the previous case's end state (position, velocity,
torsion and the unbalance phase), and keeps both branches.  Where the branches settle in
different regimes at the same speed, the rotor is multistable there.

Chains are independent and run in parallel (one dask task each); each writes one Parquet
part (the sweep schema plus ``branch`` and ``step``), so an interrupted run resumes chain
by chain.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
import pyarrow as pa

from ..core import run_case
from ..integrator.settings import SETTING_NAMES
from ..integrator.status import OK, status_counts
from ..io.config import ConfigError, SweepConfig
from ..io.identity import engine_identity
from ..io.parquet import block_table, part_name, part_schema_metadata, with_column_metadata
from ..io.parts import part_metadata
from ..metrics.online import N_METRICS
from ..model.params import NAMES
from ..model.state import N_STATE
from .grid import Plan, case_id
from .progress import Progress
from .run import (
    as_completed_checked,
    check_engine,
    default_workers,
    on_summary,
    output_dir,
    refuse_other_tables,
    run_folder,
    warm_up,
)

CARRIED = ("x0_m", "y0_m", "theta0_rad", "phi0_rad", "vx0_m_s", "vy0_m_s", "phidot0_rad_s")
_STATE_INDEX = (0, 1, 2, 3, 4, 5, 7)  # the state components the CARRIED parameters start


def hysteresis_speeds(config: SweepConfig) -> np.ndarray:
    """The upward speed steps of the config's (validated) ``[hysteresis]`` table."""
    if config.hysteresis is None:
        raise ConfigError(f"{config.path}: hysteresis: a hysteresis run needs a [hysteresis] table (speed_hz)")
    return np.array(config.hysteresis)


def run_chain(config: SweepConfig, chain: int, speeds):
    """One chain, up then down, each case starting from the previous one's end state: its rows
    as an Arrow table (the sweep schema plus ``branch`` and ``step``) and a summary."""
    plan = Plan(config)
    s = plan.settings[0]
    t_end = float(s[SETTING_NAMES.index("t_end_s")])
    base = plan.grid_case(0, chain)
    steps = [("up", float(v)) for v in speeds] + [("down", float(v)) for v in speeds[::-1]]
    rows, ids, branch, step, initial, statuses, runtimes, outs = [], [], [], [], [], [], [], []
    carried = None
    rec_t = np.zeros(2)
    rec_y = np.zeros((2, N_STATE))
    for k, (direction, speed) in enumerate(steps):
        given = {**base, "speed_hz": speed}
        if carried is not None:
            given.pop("initial", None)
            given.update(carried)
        p, name = plan.resolve_case(given)  # a flexible ring is refused by the config: its state is not carried
        out = np.zeros(N_METRICS)
        t0 = time.perf_counter()
        status, n_rec = run_case(p, s, out, t_end, rec_t, rec_y)  # samples t = 0 and t = t_end
        runtimes.append(time.perf_counter() - t0)
        rows.append(p)
        ids.append(case_id(p, s))
        branch.append(direction)
        step.append(k)
        initial.append(name if carried is None else "carried")
        statuses.append(status)
        outs.append(out)
        if status != OK or n_rec < 2:
            carried = None  # a failed step cannot hand on a state: the next starts as the chain did
            continue
        end = rec_y[1]
        carried = {name: float(end[i]) for name, i in zip(CARRIED, _STATE_INDEX)}
        carried["theta0_rad"] = math.fmod(carried["theta0_rad"], 2.0 * math.pi)  # the phase is what matters
    P, OUT = np.array(rows), np.array(outs)
    status_arr = np.array(statuses, dtype=np.int64)
    counts = status_counts(status_arr)
    meta = part_metadata(config, "hysteresis", chain, len(steps), status_counts=counts)
    table = block_table(P, OUT, status_arr, np.array(runtimes), ids, chain, config.grids[0].name,
                        [config.grids[0].name], config.classify, meta, initial=initial,
                        initial_names=[*config.initial, "carried"])
    table = table.append_column("branch", pa.array(branch).dictionary_encode())
    table = with_column_metadata(table.append_column("step", pa.array(step, type=pa.int32())))
    table = table.replace_schema_metadata(part_schema_metadata(meta))
    return table, {"chain": chain, "n": len(steps), "failed": len(steps) - counts.get("ok", 0),
                   "status_counts": counts, "engine": engine_identity()}


def _run_and_commit(config, chain, speeds, folder):
    table, summary = run_chain(config, chain, speeds)
    folder.commit(table, part_name(chain))
    return summary


def run_hysteresis(config: SweepConfig, out=None, workers=None, force=False, progress=True, stream=None,
                   scheduler=None):
    """Run (or resume) every chain; return the folder and the differences between the branches.
    A chain is one task: on local threads, or on a dask.distributed ``scheduler`` (an address or
    a client, as ``run_sweep`` takes), the parts written here by the client.

    Raises
    ------
    ConfigError, FolderError, SchedulerError
        As ``run_sweep`` does, before anything is written.
    """
    stream = stream or sys.stderr
    refuse_other_tables(config, "hysteresis")
    speeds = hysteresis_speeds(config)
    grid = config.grids[0]
    n_steps = 2 * len(speeds)
    Plan(config).digests()  # every case of the first step checked before anything is written
    out_dir = output_dir(config, out)
    with run_folder(config, "hysteresis", out_dir, workers, scheduler, force, stream) as (folder, client):
        done = {e["unit"] for e in folder.committed(
            lambda e: e["file"] == part_name(e["unit"]) and e["unit"] < grid.n_cases and e["rows"] == n_steps
        ).values()}
        pending = [c for c in range(grid.n_cases) if c not in done]
        bar = Progress(grid.n_cases * n_steps, already=len(done) * n_steps, stream=stream, enabled=progress)
        try:
            if client is not None:
                _chains_distributed(config, pending, speeds, folder, client, bar)
            else:
                _chains_threads(config, pending, speeds, folder, workers or default_workers(), bar)
        finally:
            bar.close()
        folder.finish(status_counts=folder.status_counts())
    return out_dir, branch_differences(out_dir)


def _chains_threads(config, pending, speeds, folder, workers, bar):
    import dask

    warm_up()
    cfg, fld = dask.delayed(config, traverse=False), dask.delayed(folder, traverse=False)
    tasks = [dask.delayed(_run_and_commit, pure=False)(cfg, c, dask.delayed(speeds, traverse=False), fld)
             for c in pending]
    with on_summary("chain", lambda summary: bar.update(summary["n"], summary["failed"])):
        dask.compute(*tasks, scheduler="threads", num_workers=workers)


def _chains_distributed(config, pending, speeds, folder, client, bar):
    futures = [client.submit(run_chain, config, c, speeds, pure=False) for c in pending]
    for future in as_completed_checked(client, futures, set()):
        table, summary = future.result()
        future.release()
        check_engine(summary)
        folder.commit(table, part_name(summary["chain"]))
        bar.update(summary["n"], summary["failed"])


def branch_differences(out_dir):
    """Speeds where the up and the down branch of a chain end in different regimes."""
    from ..io.report import read_map

    df = read_map(out_dir)
    keys = [k for k in NAMES if k not in ("speed_hz", *CARRIED) and df[k].nunique() > 1]
    up = df[df["branch"] == "up"].set_index([*keys, "speed_hz"])
    down = df[df["branch"] == "down"].set_index([*keys, "speed_hz"])
    both = up[["regime", "whirl_ratio"]].add_suffix("_up").join(down[["regime", "whirl_ratio"]].add_suffix("_down"))
    differ = both[both["regime_up"].astype(str) != both["regime_down"].astype(str)]
    return differ.reset_index()
