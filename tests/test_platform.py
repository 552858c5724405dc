"""The same map on every machine: the rows' bits do not depend on the C library's or NumPy's
CPU-specific code, each part records the numeric platform its rows were computed on, and ``status``
says where a folder's parts came from."""
from pathlib import Path

from folders import run_cli, write

from engine.io import identity, parts


def test_each_part_records_its_platform_and_status_names_it(tmp_path, capsys):
    config = write(tmp_path)
    assert run_cli("sweep", config, "--out", tmp_path / "out", "--workers", "1") == 0
    capsys.readouterr()
    assert run_cli("status", tmp_path / "out") == 0
    here = identity.numeric_platform()["label"]
    assert f"computed on: {here} (2 files)" in capsys.readouterr().out.splitlines()


def test_status_names_each_platform_a_folders_parts_came_from(tmp_path, capsys, monkeypatch):
    """A resume on another machine (here: this one, said to be another) adds a part that records its
    platform: status names both, and what it means."""
    config = write(tmp_path)
    out = tmp_path / "out"
    assert run_cli("sweep", config, "--out", out, "--workers", "1") == 0
    sorted(out.glob("part-*.parquet"))[0].unlink()
    here = identity.numeric_platform()
    other = {**here, "label": "x86_64 with none of fma, avx2, avx512f, glibc 2.17"}
    monkeypatch.setattr(parts, "numeric_platform", lambda: other)
    assert run_cli("sweep", config, "--out", out, "--workers", "1") == 0
    capsys.readouterr()
    assert run_cli("status", out) == 0
    (line,) = [line for line in capsys.readouterr().out.splitlines() if line.startswith("computed on")]
    assert line.startswith("computed on 2 numeric platforms:") and f"{here['label']} (1 file)" in line
    assert f"{other['label']} (1 file)" in line and "the same bits on each" in line


#: One case of each integrator, ring, contact law and friction law, short: what a row's bits depend on.
CROSS_CASES = [
    dict(mu=0.3, gap_mm=0.9, speed_hz=6.0, t_end_s=0.3),
    dict(mu=0.1, gap_mm=0.9, speed_hz=2.29, t_end_s=0.3, integrator="dop853"),
    dict(drive="motor", torque_scale=0.3, t_end_s=0.3, integrator="auto"),
    dict(ring="flexible", mu=0.3, gap_mm=0.5, speed_hz=5.0, t_end_s=0.2, integrator="bdf"),
    dict(contact_law="hunt_crossley", mu=0.2, gap_mm=0.9, speed_hz=4.0, t_end_s=0.2, integrator="rodas4"),
    dict(mu=0.2, gap_mm=0.7, speed_hz=8.0, t_end_s=0.3, friction="stribeck"),
]
ROWS_SCRIPT = """
import hashlib, json, math, random, sys
import engine
from engine.model.same_math import geomspace
from engine.sweep.grid import perturbation
rows = [{k: repr(v) for k, v in engine.simulate(**case).items() if k != "runtime_s"} for case in json.loads(sys.argv[1])]
# What the C library itself gives here: its variant's own bits, which the masks change.
r = random.Random(1)
canary = hashlib.sha256(repr([(math.sin(x), math.exp(-x / 1e3)) for x in (r.uniform(0, 1e4) for _ in range(20000))]
                             ).encode()).hexdigest()
import numpy
print(json.dumps({"rows": rows, "canary": canary, "numpy_simd": numpy.show_config(mode="dicts")["SIMD Extensions"],
                  "grid": repr(geomspace(1.0, 12.0, 16)),
                  "replica": repr(perturbation(numpy.ones(3), 1, 1e-4).tolist())}))
"""
#: What an x86-64 CPU without FMA, AVX or AVX2 gets: glibc's other variants of sin, exp, atan2 ..., and NumPy's
#: baseline SIMD loops.
OLDER_CPU = {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX,-FMA4", "NPY_DISABLE_CPU_FEATURES": "X86_V3"}


def _rows_in_a_process(extra_env: dict) -> dict:
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, **extra_env}
    done = subprocess.run([sys.executable, "-c", ROWS_SCRIPT, json.dumps(CROSS_CASES)], capture_output=True, text=True,
                          env=env, timeout=600, cwd=Path(__file__).resolve().parents[1])
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def test_the_same_rows_where_the_c_library_and_numpy_take_their_other_variants():
    """The same map on every machine: with glibc's and NumPy's CPU-specific code masked, as an older
    CPU runs them, every number of every row, a log grid's values and a replica's start are the same
    bits.  (Before ``engine.model.same_math``, 7 of 10 such cases moved, and the flagship 2051 rows:
    docs/reliability.md.)  The kernels' code for the ``generic`` CPU target gives the host's bits too,
    measured there; compiling it here would take a minute."""
    here, older = _rows_in_a_process({}), _rows_in_a_process(OLDER_CPU)
    if "fma" in identity.numeric_platform()["label"]:  # the masks change the C library's own answers here
        assert here["canary"] != older["canary"]
        assert "X86_V3" in here["numpy_simd"].get("found", []) and "X86_V3" not in older["numpy_simd"].get("found", [])
    for case, a, b in zip(CROSS_CASES, here["rows"], older["rows"]):
        assert a == b, (case, {k: (a[k], b[k]) for k in a if a[k] != b[k]})
    assert here["grid"] == older["grid"] and here["replica"] == older["replica"]
