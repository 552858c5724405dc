"""The sweep engine end to end: the smoke sweep, determinism, resume, kill-and-resume, failures."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

import engine
from engine.io.config import load_config
from engine.io.folder import FolderError
from engine.io.identity import engine_identity
from engine.io.ledger import read_manifest
from engine.io.names import MANIFEST
from engine.sweep.run import run_sweep

SMALL = """
name = "small"
block_size = 3
[solver]
t_end_s = 0.5
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
mu = [0.0, 0.3]
gap_mm = [0.9, 1.5]
speed_hz = [2.29, 5.0]
[[grid]]
name = "ru"
drive = "motor"
[grid.solver]
t_end_s = 0.4
[grid.axes]
mu = [0.05, 0.3]
torque_scale = [0.5, 1.0]
"""


def config_file(tmp_path, text=SMALL, name="small.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return load_config(path)


def comparable(df):
    return df.drop(columns=["_runtime_s"]).sort_values("_case_id").reset_index(drop=True)


def test_smoke_sweep_output(tmp_path):
    config = load_config("sweeps/smoke.toml")
    result = run_sweep(config, out=tmp_path / "smoke", workers=2, progress=False)
    df = pd.read_parquet(tmp_path / "smoke")
    assert len(df) == config.n_cases == result.n_cases
    assert (df["_status"] == "ok").all(), df.loc[df["_status"] != "ok", ["_case_id", "_status"]]
    assert df["_case_id"].is_unique
    for col in ("grid", "regime", "whirl_direction", "contact_regime", "_status", "drive", "contact_model"):
        assert isinstance(df[col].dtype, pd.CategoricalDtype), col
    for col in ("mu", "gap_m", "speed_hz", "torque_scale", "amp_max_m", "whirl_ratio", "fn_max_n", "_runtime_s"):
        assert df[col].dtype == "float64", col
    for col in ("n_impacts", "_n_steps", "_n_rhs"):
        assert df[col].dtype == "int64", col
    assert set(df["grid"]) == {"constant_speed", "runup_slow", "runup"}
    manifest = read_manifest(tmp_path / "smoke")
    assert manifest["n_cases"] == config.n_cases and manifest["fingerprint"] == config.fingerprint
    assert "mu" in manifest["config_text"] and manifest["status_counts"] == {"ok": config.n_cases}
    import json

    meta = json.loads(pq.read_metadata(next((tmp_path / "smoke").glob("part-*.parquet"))).metadata[b"rubmap"])
    assert meta["fingerprint"] == config.fingerprint and meta["config_sha256"] == config.text_sha256
    assert "config_text" not in meta  # the text is in the manifest, once
    assert meta["engine"] == engine_identity() == manifest["engine"]
    assert meta["written_utc"] and meta["sweep_cases"] == config.n_cases


def test_results_do_not_depend_on_the_worker_count_or_scheduler(tmp_path):
    from distributed import LocalCluster

    config = config_file(tmp_path)
    one = run_sweep(config, out=tmp_path / "w1", workers=1, progress=False)
    two = run_sweep(config, out=tmp_path / "w2", workers=2, progress=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        # The address string, as --scheduler tcp://host:port passes it.
        dist = run_sweep(config, out=tmp_path / "dist", scheduler=cluster.scheduler_address, progress=False)
    assert one.n_computed == two.n_computed == dist.n_computed == config.n_cases
    a, b, c = (comparable(pd.read_parquet(tmp_path / d)) for d in ("w1", "w2", "dist"))
    pd.testing.assert_frame_equal(a, b)
    pd.testing.assert_frame_equal(a, c)


def test_resume_recomputes_only_missing_or_torn_parts(tmp_path):
    config = config_file(tmp_path)
    out = tmp_path / "out"
    run_sweep(config, out=out, workers=2, progress=False)
    reference = comparable(pd.read_parquet(out))
    parts = sorted(out.glob("part-*.parquet"))
    parts[0].unlink()  # missing
    parts[1].write_bytes(parts[1].read_bytes()[:200])  # torn
    (out / ".part-00002.parquet.0123456789abcdef.tmp").write_bytes(b"half")  # a killed write
    again = run_sweep(config, out=out, workers=2, progress=False)
    assert again.n_computed == 6  # two blocks of 3
    assert again.n_blocks_resumed == len(parts) - 2
    assert not list(out.glob(".*.tmp"))
    pd.testing.assert_frame_equal(comparable(pd.read_parquet(out)), reference)
    third = run_sweep(config, out=out, workers=2, progress=False)
    assert third.n_computed == 0


def test_a_changed_config_refuses_to_mix_results(tmp_path):
    config = config_file(tmp_path)
    out = tmp_path / "out"
    run_sweep(config, out=out, workers=2, progress=False)
    changed = config_file(tmp_path, SMALL.replace("mu = [0.0, 0.3]", "mu = [0.0, 0.2]"), "changed.toml")
    with pytest.raises(FolderError, match="--force"):
        run_sweep(changed, out=out, workers=2, progress=False)
    assert read_manifest(out)["fingerprint"] == config.fingerprint  # nothing touched
    forced = run_sweep(changed, out=out, workers=2, progress=False, force=True)
    assert forced.n_computed == changed.n_cases
    df = pd.read_parquet(out)
    assert sorted(df["mu"].unique()) == [0.0, 0.05, 0.2, 0.3]


def test_failed_and_diverged_cases_are_rows(tmp_path):
    text = SMALL.replace('name = "small"', 'name = "bad"').replace(
        "[solver]\nt_end_s = 0.5", '[fixed]\ncontact_model = "paper"\n[solver]\nt_end_s = 3.0\nmax_steps = 20000')
    config = config_file(tmp_path, text)
    result = run_sweep(config, out=tmp_path / "bad", workers=2, progress=False)
    df = pd.read_parquet(tmp_path / "bad")
    assert len(df) == config.n_cases
    assert result.status_counts.get("diverged", 0) > 0
    assert (df.loc[df["_status"] == "diverged", "regime"] == "diverged").all()


SLOW = """
name = "slow"
block_size = 2
[solver]
t_end_s = 3.0
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
mu = [0.2, 0.25, 0.3, 0.35]
gap_mm = [0.9, 1.2]
speed_hz = [2.29, 3.0, 4.0]
"""


def _sweep_cmd(path, out):
    return [sys.executable, "-m", "engine", "sweep", str(path), "--out", str(out), "--workers", "1", "--quiet"]


def test_kill_and_resume_gives_the_same_dataset(tmp_path):
    path = tmp_path / "slow.toml"
    path.write_text(textwrap.dedent(SLOW))
    killed = tmp_path / "killed"
    proc = subprocess.Popen(_sweep_cmd(path, killed), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(killed.glob("part-*.parquet"))) < 2:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    n_before = len(list(killed.glob("part-*.parquet")))
    assert 2 <= n_before < 12, "the sweep must be killed part-way"
    subprocess.run(_sweep_cmd(path, killed), check=True, capture_output=True)
    clean = tmp_path / "clean"
    subprocess.run(_sweep_cmd(path, clean), check=True, capture_output=True)
    pd.testing.assert_frame_equal(comparable(pd.read_parquet(killed)), comparable(pd.read_parquet(clean)))


def test_dry_run_writes_nothing(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(textwrap.dedent(SMALL))
    out = tmp_path / "never"
    proc = subprocess.run([sys.executable, "-m", "engine", "sweep", str(path), "--out", str(out), "--dry-run"],
                          capture_output=True, text=True, check=True)
    assert "cases: 12" in proc.stdout and str(out) in proc.stdout and "estimated run time" in proc.stdout
    assert not out.exists()
    assert not (out / MANIFEST).exists()


def test_the_pandas_example_runs_on_the_smoke_map(tmp_path):
    run_sweep(load_config("sweeps/smoke.toml"), out=tmp_path / "smoke", workers=2, progress=False)
    proc = subprocess.run([sys.executable, "examples/analyse_friction.py", str(tmp_path / "smoke")],
                          capture_output=True, text=True, check=True)
    assert "regime counts per mu" in proc.stdout
    assert "smallest mu with backward whirl" in proc.stdout
    assert "share of cases in contact" in proc.stdout
    # The README's analysis example, on the same map: its onset table is the one onset() computes.
    from test_docs import _blocks

    code = next(b for b in _blocks("python") if "from engine.analysis import onset" in b)
    namespace = {}
    exec(code.replace('"results/friction"', repr(str(tmp_path / "smoke"))), namespace)
    first = namespace["first"]
    assert len(first) == 4 and set(first.columns) >= {"onset", "below", "trusted", "monotonic"}
    cs = namespace["cs"]
    for _, row in first.iterrows():
        line = cs[(cs.gap_m == row.gap_m) & (cs.speed_hz == row.speed_hz)].sort_values("mu")
        backward = line[line.whirl_direction == "backward"]
        assert (np.isnan(row.onset) and backward.empty) or row.onset == backward.mu.min()


MULTISTABLE = """
name = "multistable"
block_size = 4
[solver]
t_end_s = 4.0
[initial.rolling_back]
radius_mm = 1.7
rolling = true
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
mu = [0.02, 0.3]
speed_hz = [2.29]
initial = ["rest", "rolling_back"]
"""


def test_the_initial_state_decides_the_whirl_where_the_rotor_is_multistable(tmp_path):
    config = config_file(tmp_path, MULTISTABLE, "multistable.toml")
    run_sweep(config, out=tmp_path / "m", workers=2, progress=False)
    df = pd.read_parquet(tmp_path / "m").set_index(["mu", "initial"])
    # Low friction: from rest the disk bounces forward; started rolling backward it keeps rolling.
    assert df.loc[(0.02, "rest"), "whirl_direction"] == "forward"
    assert df.loc[(0.02, "rolling_back"), "regime"] == "backward_rolling"
    # High friction: backward rolling either way.
    assert df.loc[(0.3, "rest"), "regime"] == df.loc[(0.3, "rolling_back"), "regime"] == "backward_rolling"


def test_the_progress_rate_starts_at_the_first_block_and_follows_the_recent_pace():
    import io

    from engine.sweep.progress import Progress

    now = [100.0]  # a start-up of any length before the first block finishes is not in the rate

    def advance(seconds, n_blocks, cases):
        for _ in range(n_blocks):
            now[0] += seconds
            bar.update(cases)

    bar = Progress(100_000, stream=io.StringIO(), clock=lambda: now[0], window_s=60.0)
    bar.update(10)
    assert bar.rate == 0.0 and "-- cases/s" in bar.line() and "ETA --:--" in bar.line()
    advance(10.0, 4, 100)
    assert bar.rate == pytest.approx(10.0)  # from the first block on, not from the start
    advance(10.0, 8, 0)  # a stall longer than the window
    assert bar.rate == 0.0
    advance(1.0, 120, 20)  # then 20 cases/s for longer than the window: the rate is that pace alone
    assert bar.rate == pytest.approx(20.0)
    assert "20.0 cases/s" in bar.line() and "ETA 1:21:00" in bar.line()  # (100000 - 2810) / 20 s


def test_a_fresh_cache_holds_no_compiled_loop(tmp_path):
    """What decides whether a sweep says "compiling kernels (the first run ...)" before its bar."""
    env = dict(os.environ, RUBMAP_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("NUMBA_CACHE_DIR", None)
    code = ("from engine.io.config import load_config; from engine.sweep.grid import Plan; "
            "from engine.core import loops_cached; import sys; rows = Plan(load_config('sweeps/smoke.toml')).model_rows(); "
            "print([loops_cached(P, s) for P, s in rows])")
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert first.stdout.strip() == "[False, False, False]"


def test_a_map_row_holds_only_what_its_case_reads_and_the_axis_values_as_written(tmp_path):
    from engine.figures import case_from_sweep

    out = tmp_path / "smoke"
    run_sweep(load_config("sweeps/smoke.toml"), out=out, workers=2, progress=False)
    df = pd.read_parquet(out)
    runup = df["grid"] != "constant_speed"
    # A run-up's drive ignores speed_hz, a constant-speed one torque_scale and J_m, a fixed ring m_s.
    assert df.loc[runup, "speed_hz"].isna().all() and df.loc[~runup, "speed_hz"].notna().all()
    assert df.loc[~runup, ["torque_scale", "J_m"]].isna().all().all() and df.loc[runup, "torque_scale"].notna().all()
    assert df["m_s"].isna().all() and df["ring"].notna().all()
    assert (df["speed_hz"] == 2.29).sum() == (~runup).sum() / 2  # the constant-speed cells at 2.29 Hz, no run-up
    # gap_mm = 0.9 is stored as 0.0009 exactly, so the filter the plot's hint gives finds it.
    assert (df["gap_m"] == 0.0009).sum() == (df["gap_m"] < 1e-3).sum() > 0
    # A row still reruns as its case: the missing parameters are the ones it never read.
    row = df[runup].iloc[0]
    params, settings = case_from_sweep(out, row["_case_id"])
    assert "speed_hz" not in params and params["torque_scale"] == row["torque_scale"]
    again = engine.simulate(**params, **{k: v for k, v in settings.items() if not k.startswith("_")})
    assert again["regime"] == row["regime"] and again["peak_amp_m"] == row["peak_amp_m"]


def test_the_dry_run_estimate_samples_every_grid():
    from engine.integrator.settings import S_T_END_S
    from engine.sweep import run as R

    config = load_config("sweeps/smoke.toml")
    timed, vectors = [], []
    real = R.run_block
    try:
        def timing(P, s, *rest):
            vectors.extend(p.copy() for p in P)
            timed.extend([float(s[S_T_END_S])] * len(P))
            return real(P, s, *rest)

        R.run_block = timing
        estimated = R.estimate(config, workers=2)
    finally:
        R.run_block = real
    assert estimated.timed == len(timed) and estimated.low <= estimated.seconds <= estimated.high
    assert "estimated run time" in estimated.sentence("2 local worker thread(s)")
    # Each timed case is one the sweep runs: its vector is a row of a block, as the block makes it.
    plan = R.Plan(config)
    rows = np.concatenate([plan.block_cases(b)[0] for b in plan.blocks])
    assert all((rows == v).all(axis=1).any() for v in vectors)
    ends = [g.solver["t_end_s"] for g in config.grids]
    assert len(set(ends)) == len(ends)  # the smoke grids' run lengths tell their cases apart
    for grid in config.grids:  # each grid timed at least twice (its spread is needed to say how sure)
        assert timed.count(grid.solver["t_end_s"]) >= min(2, grid.n_cases)

