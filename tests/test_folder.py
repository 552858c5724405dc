"""Output folders: where parts land, what may be deleted, who may write, and when results are stale.

Every test here drives the real commands (``engine.cli.main`` in process, or ``python -m engine``
as a subprocess where a second process or a kill is the point) and checks the folder afterwards.
"""
import errno
import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import engine
from engine._jit import source_fingerprint
from engine.io import folder as F
from engine.io import identity, ledger, parts
from engine.io.identity import engine_identity
from engine.io.ledger import read_manifest
from engine.io.lock import lock_holder
from engine.io.names import LEDGER, LOCK, MANIFEST
from engine.io.safedir import Dir, FolderError, check_output_path
from engine.io.report import inspect_folder
from engine.io.config import load_config
from engine.io.parquet import RESULT_SOURCES
from engine.sweep.run import run_sweep

from folders import SMALL, error_line, frame, run_cli, write

from bad_configs import BOUNDARY, HYSTERESIS as HYST  # valid configs for the other two commands

ENGINE = Path(engine.__file__).parent






def listing(folder: Path) -> dict:
    """Every file below ``folder`` with its bytes: a snapshot to compare."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}






# --------------------------------------------------------------------------- files it does not own


@pytest.mark.parametrize("intruder", ["part-00007.parquet", "part-00000.parquet", "notes.txt", ".hidden.tmp",
                                      "_SUCCESS", "sub/part-0.parquet"])
def test_a_folder_with_foreign_files_is_refused_and_left_alone(tmp_path, capsys, intruder):
    config = write(tmp_path)
    out = tmp_path / "out"
    assert run_cli("sweep", config, "--out", out, "--quiet") == 0
    (out / intruder).parent.mkdir(exist_ok=True)
    (out / intruder).write_bytes(b"someone else's")
    if intruder == "part-00000.parquet":  # ours replaced by another tool's file of the same name
        (out / LEDGER).write_text("")
    before = listing(out)
    for extra in ([], ["--force"]):
        capsys.readouterr()
        assert run_cli("sweep", config, "--out", out, "--quiet", *extra) == 2
        err = capsys.readouterr().err
        assert "not this engine's output" in err and intruder.split("/")[0] in err and "Traceback" not in err
        assert listing(out) == before  # nothing deleted, nothing written


def test_only_the_engines_own_temp_files_are_cleaned_and_only_in_its_folder(tmp_path):
    config = load_config(write(tmp_path))
    out = tmp_path / "out"
    run_sweep(config, out=out, workers=1, progress=False)
    ours = out / ".part-00001.parquet.0123456789abcdef.tmp"
    ours.write_bytes(b"a killed write")
    figures = out / "_figures"
    figures.mkdir()
    (figures / ".draft.tmp").write_bytes(b"a user's")
    (figures / ".part-00001.parquet.0123456789abcdef.tmp").write_bytes(b"not in a data folder")
    run_sweep(config, out=out, workers=1, progress=False)
    assert not ours.exists()
    assert sorted(p.name for p in figures.iterdir()) == [".draft.tmp", ".part-00001.parquet.0123456789abcdef.tmp"]


def test_force_removes_only_what_the_manifest_lists(tmp_path):
    out = tmp_path / "out"
    run_sweep(load_config(write(tmp_path)), out=out, workers=1, progress=False)
    figure = out / "_figures" / "map.png"
    figure.parent.mkdir()
    figure.write_bytes(b"png")
    changed = load_config(write(tmp_path, SMALL.replace("mu = [0.0, 0.3]", "mu = [0.1]"), "changed.toml"))
    with pytest.raises(FolderError, match="another config"):
        run_sweep(changed, out=out, workers=1, progress=False)
    run_sweep(changed, out=out, workers=1, progress=False, force=True)
    assert sorted(pd.read_parquet(out)["mu"].unique()) == [0.1]
    assert figure.read_bytes() == b"png"  # figures are not listed results: left alone
    assert sorted(p.name for p in out.glob("part-*")) == ["part-00000.parquet"]


# --------------------------------------------------------------------------- one folder, one kind of run


def test_each_command_refuses_another_commands_folder(tmp_path, capsys):
    out = tmp_path / "out"
    assert run_cli("hysteresis", write(tmp_path, HYST, "h.toml"), "--out", out, "--quiet") == 0
    before = listing(out)
    assert run_cli("sweep", write(tmp_path), "--out", out, "--quiet") == 2
    assert "`hysteresis` run" in capsys.readouterr().err
    assert run_cli("boundary", write(tmp_path, BOUNDARY, "b.toml"), "--out", out, "--quiet") == 2
    assert listing(out) == before  # the hysteresis results are intact

    swept = tmp_path / "swept"
    assert run_cli("sweep", write(tmp_path), "--out", swept, "--quiet") == 0
    before = listing(swept)
    assert run_cli("boundary", write(tmp_path, BOUNDARY, "b.toml"), "--out", swept, "--quiet") == 2
    assert "`sweep` run" in capsys.readouterr().err
    assert listing(swept) == before
    assert len(pd.read_parquet(swept).columns) == len(pd.read_parquet(tmp_path / "out").columns) - 2  # no mix


def test_a_config_for_another_command_is_refused(tmp_path, capsys):
    for text, other in ((HYST, "hysteresis"), (BOUNDARY, "boundary")):
        assert run_cli("sweep", write(tmp_path, text, "x.toml"), "--out", tmp_path / "out") == 2
        assert f"rubmap {other}" in capsys.readouterr().err
    assert run_cli("boundary", write(tmp_path, HYST, "x.toml"), "--out", tmp_path / "out") == 2
    assert "this config is for `rubmap hysteresis`, not `boundary`" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- two runs at once

SLOW = """
name = "slow"
block_size = 1
[solver]
t_end_s = 20.0
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
mu = [0.2, 0.22, 0.24, 0.26, 0.28, 0.3]
speed_hz = [2.29, 2.5, 3.0, 3.5, 4.0]
"""  # about 8 s on one worker: long enough for two more processes to start and be refused


def test_a_second_run_is_refused_while_the_first_holds_the_folder(tmp_path):
    config = write(tmp_path, SLOW, "slow.toml")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "engine", "sweep", str(config), "--out", str(out), "--workers", "1", "--quiet"]
    first = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not list(out.glob("part-*.parquet")):
            time.sleep(0.05)
        assert lock_holder(out)["pid"] == first.pid
        for extra in ([], ["--force"]):
            second = subprocess.run(cmd + extra, capture_output=True, text=True, timeout=120)
            assert second.returncode == 2, second.stderr
            assert f"pid {first.pid} on {socket.gethostname()}" in second.stderr and "in use" in second.stderr
            assert "Traceback" not in second.stderr
        report = inspect_folder(out, verify=False)
        assert report.holder["pid"] == first.pid and "running: held by" in "\n".join(report.lines())
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    # The killed run's lock file is left behind, but no process holds it: taken over, and said so.
    assert json.loads((out / LOCK).read_text())["pid"] == first.pid
    resumed = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"took over the lock left in {out} by pid {first.pid}" in resumed.stderr
    assert not (out / LOCK).exists() and inspect_folder(out).complete


def test_the_lock_is_exclusive_within_one_process_too(tmp_path):
    header = {"fingerprint": "x"}
    with F.OutputFolder(tmp_path / "out", "sweep", header):
        with pytest.raises(FolderError, match=f"pid {os.getpid()}"):
            F.OutputFolder(tmp_path / "out", "sweep", header).open()
    with F.OutputFolder(tmp_path / "out", "sweep", header):  # released on exit
        pass


# --------------------------------------------------------------------------- stale or corrupt results


def test_results_of_another_engine_are_refused_until_forced(tmp_path, monkeypatch):
    config = load_config(write(tmp_path))
    out = tmp_path / "out"
    run_sweep(config, out=out, workers=1, progress=False)
    before = listing(out)
    other = {**engine_identity(), "fingerprint": "feedfacefeedface"}
    for module in (identity, ledger, parts):  # every module that records or compares the engine
        monkeypatch.setattr(module, "engine_identity", lambda: other)
    with pytest.raises(FolderError, match="another engine .source fingerprint"):
        run_sweep(config, out=out, workers=1, progress=False)
    assert listing(out) == before
    forced = run_sweep(config, out=out, workers=1, progress=False, force=True)
    assert forced.n_computed == config.n_cases and read_manifest(out)["engine"] == other


def test_the_engine_fingerprint_follows_the_physics_sources_only(tmp_path):
    copy = tmp_path / "engine"
    shutil.copytree(ENGINE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    base = source_fingerprint(RESULT_SOURCES, copy)
    assert base == source_fingerprint(RESULT_SOURCES)
    contact = copy / "model" / "contact" / "hunt_crossley.py"  # a law's own file counts too
    text = contact.read_text()
    assert "return p[base + K_HC] * " in text
    contact.write_text(text.replace("return p[base + K_HC] * ", "return 2.0 * p[base + K_HC] * ", 1))  # a doubled force
    assert source_fingerprint(RESULT_SOURCES, copy) != base
    contact.write_text(text)
    (copy / "plots.py").write_text("# a figure change does not change a result\n")
    assert source_fingerprint(RESULT_SOURCES, copy) == base


def test_every_bit_flip_inside_a_part_is_caught_and_recomputed(tmp_path, capsys):
    config = load_config(write(tmp_path))
    out = tmp_path / "out"
    run_sweep(config, out=out, workers=1, progress=False)
    reference = frame(out)
    part = out / "part-00001.parquet"
    pristine = part.read_bytes()
    rng = random.Random(7)
    for _ in range(40):  # anywhere in the data pages, the footer left intact
        data = bytearray(pristine)
        bit = rng.randrange(8 * 4, 8 * (len(data) - 2000))
        data[bit // 8] ^= 1 << (bit % 8)
        part.write_bytes(bytes(data))
        report = inspect_folder(out)
        assert not report.complete and any("SHA-256" in p for p in report.problems), report.lines()
    assert run_cli("verify", out) == 1
    assert "part-00001.parquet: its SHA-256 differs" in capsys.readouterr().out
    again = run_sweep(config, out=out, workers=1, progress=False, stream=sys.stdout)
    assert again.n_computed == 2 and "part-00001.parquet: its SHA-256 differs" in capsys.readouterr().out
    pd.testing.assert_frame_equal(frame(out), reference)
    assert run_cli("verify", out) == 0


def test_a_truncated_manifest_is_named_and_force_starts_over(tmp_path, capsys):
    config = write(tmp_path)
    out = tmp_path / "out"
    assert run_cli("sweep", config, "--out", out, "--quiet") == 0
    manifest = out / MANIFEST
    manifest.write_text(manifest.read_text()[:100])
    assert run_cli("sweep", config, "--out", out, "--quiet") == 2
    err = capsys.readouterr().err
    assert "_manifest.json: truncated or not JSON" in err and "--force" in err and "Traceback" not in err
    assert f"rubmap repair {out} --config {config}" in err
    assert run_cli("status", out) == 1  # damaged: the engine's own folder, not another's
    assert "damaged: _manifest.json: truncated" in capsys.readouterr().out
    assert run_cli("sweep", config, "--out", out, "--quiet", "--force") == 0
    assert inspect_folder(out).complete


def test_status_says_partial_until_the_sweep_is_whole(tmp_path, capsys):
    config = write(tmp_path)
    out = tmp_path / "out"
    assert run_cli("sweep", config, "--out", out, "--quiet") == 0
    assert run_cli("status", out) == 0
    assert "complete: 4 of 4 cases in 2 files" in capsys.readouterr().out
    (out / "part-00000.parquet").unlink()  # as a sweep still running, or killed, leaves it
    assert len(pd.read_parquet(out)) == 2  # pandas reads what is there ...
    assert run_cli("status", out) == 1
    text = capsys.readouterr().out
    assert "partial: 2 of 4 cases in 1 whole files" in text and "part-00000.parquet: missing" in text
    assert f"pandas.read_parquet('{out}') reads 1 file(s) here, all whole listed parts (2 cases)" in text
    assert run_cli("sweep", config, "--out", out, "--quiet") == 0  # ... and a rerun completes it
    assert run_cli("status", out) == 0


def test_a_line_cut_short_in_the_part_list_is_dropped(tmp_path):
    config = load_config(write(tmp_path))
    out = tmp_path / "out"
    run_sweep(config, out=out, workers=1, progress=False)
    ledger = out / LEDGER
    lines = ledger.read_bytes().splitlines(keepends=True)
    ledger.write_bytes(b"".join(lines[:-1]) + lines[-1][:30])  # killed while appending the last entry
    (out / json.loads(lines[-1])["file"]).unlink()  # so its rename never happened
    again = run_sweep(config, out=out, workers=1, progress=False)
    assert again.n_computed == 2 and inspect_folder(out).complete
    assert all(json.loads(line) for line in ledger.read_text().splitlines())


# --------------------------------------------------------------------------- I/O failures and modes


def test_a_full_disk_is_one_line_and_the_rerun_resumes(tmp_path, capsys, monkeypatch):
    config = write(tmp_path, SMALL.replace("block_size = 2", "block_size = 1"))
    out = tmp_path / "out"
    real = Dir.write_new
    writes = []

    def filling(self, name, data):
        if name.startswith(".part-"):
            if len(writes) == 2:
                raise OSError(errno.ENOSPC, "No space left on device")
            writes.append(name)
        real(self, name, data)

    monkeypatch.setattr(Dir, "write_new", filling)
    assert run_cli("sweep", config, "--out", out, "--quiet", "--workers", "1") == 2
    err = error_line(capsys.readouterr().err)
    assert "the disk is full" in err
    assert not list(out.glob(".*.tmp")) and not (out / LOCK).exists()
    assert inspect_folder(out).n_rows == 2  # the parts written stay valid
    monkeypatch.setattr(Dir, "write_new", real)
    assert run_cli("sweep", config, "--out", out, "--quiet") == 0
    assert inspect_folder(out).complete


def test_a_folder_that_cannot_be_created_is_one_line(tmp_path, capsys, monkeypatch):
    def refuse(self, *args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(Path, "mkdir", refuse)  # as root, chmod cannot make a folder read-only
    assert run_cli("sweep", write(tmp_path), "--out", tmp_path / "ro" / "out", "--quiet") == 2
    err = error_line(capsys.readouterr().err)
    assert "Permission denied" in err and "no permission" in err


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_files_follow_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        run_sweep(load_config(write(tmp_path)), out=tmp_path / "out", workers=1, progress=False)
    finally:
        os.umask(old)
    files = [p for p in (tmp_path / "out").iterdir() if p.is_file()]
    assert {p.name for p in files} == {MANIFEST, LEDGER, "part-00000.parquet", "part-00001.parquet"}
    assert {oct(p.stat().st_mode & 0o777) for p in files} == {oct(mode)}


def test_a_folder_of_the_engine_before_part_lists_is_left_alone(tmp_path, capsys):
    out = tmp_path / "old"
    out.mkdir()
    (out / MANIFEST).write_text(json.dumps({"name": "small", "engine_version": "0.1.0", "fingerprint": "x"}))
    (out / "part-00000.parquet").write_bytes(b"old results")
    before = listing(out)
    for extra in ([], ["--force"]):
        assert run_cli("sweep", write(tmp_path), "--out", out, "--quiet", *extra) == 2
        assert "rubmap 0.1.0, written before output folders listed their parts" in error_line(capsys.readouterr().err)
    assert listing(out) == before


def test_output_paths_in_kernel_file_systems_are_refused_but_a_ram_disk_is_not():
    for path in ("/proc/self/x", "/sys/rubmap", "/dev/rubmap"):
        with pytest.raises(FolderError, match="kernel file system"):
            check_output_path(path, "--out")
    assert check_output_path("/dev/shm/rubmap-results", "--out") == Path("/dev/shm/rubmap-results")


def test_the_manifest_records_every_run_that_worked_on_the_folder(tmp_path):
    import numba
    import pyarrow

    config = write(tmp_path)
    out = tmp_path / "out"
    subprocess.run([sys.executable, "-m", "engine", "sweep", str(config), "--out", str(out), "--workers", "1",
                    "--quiet"], capture_output=True, text=True, check=True)
    run_sweep(load_config(config), out=out, workers=2, progress=False)  # a rerun: resumes, computes nothing
    runs = json.loads((out / MANIFEST).read_text())["runs"]
    assert len(runs) == 2 and [r["workers"] for r in runs] == [1, 2]
    first = runs[0]
    assert first["command_line"] == ["rubmap", "sweep", str(config), "--out", str(out), "--workers", "1", "--quiet"]
    assert first["host"] == socket.gethostname() and first["started_utc"] <= first["finished_utc"]
    software = runs[1]["software"]
    assert software["numba"] == numba.__version__ and software["pyarrow"] == pyarrow.__version__
    assert software["rubmap"] == engine.__version__ and software["python"] == sys.version.split()[0]
    head = subprocess.run(["git", "-C", str(Path(engine.__file__).parents[1]), "rev-parse", "HEAD"],
                          capture_output=True, text=True, check=False)
    assert software["git_commit"] == (head.stdout.strip() if head.returncode == 0 else None)
