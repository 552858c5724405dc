"""Who computed a result: the engine (its version, source fingerprint and schema), the software
around it and the run, as a manifest and every part record them."""
from __future__ import annotations

import functools
import hashlib
import os
import socket
import sys
import time
from pathlib import Path

from .parquet import RESULT_SOURCES, schema_fingerprint


def utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


@functools.cache
def engine_identity() -> dict:
    """The engine a result comes from: version, source fingerprint and output schema.

    ``fingerprint`` hashes every source file that decides a row (kernels, parameter
    resolution, config, grid and ids, the Parquet writer, the run loops) and the Numba and
    NumPy versions that compile and run them; ``schema`` hashes the columns and types.
    """
    import numba
    import numpy

    from .. import __version__
    from .._jit import plugin_fingerprint, source_fingerprint

    digest = hashlib.sha256(source_fingerprint(RESULT_SOURCES).encode())
    digest.update(plugin_fingerprint().encode())  # a plugin's source (a stator, an integrator) is the engine's too
    digest.update(f"numba {numba.__version__} numpy {numpy.__version__}".encode())
    return {"version": __version__, "fingerprint": digest.hexdigest()[:16], "schema": schema_fingerprint()}


#: The CPU features that choose which code a C library's math (glibc picks its FMA or AVX2 variants of
#: sin, exp, atan2 ...) and NumPy's SIMD loops (AVX-512) run.  The engine computes a row without either
#: (``engine.model.same_math``), so its bits do not depend on them; a part records them to show it.
MATH_FEATURES = ("fma", "avx2", "avx512f")


@functools.cache
def numeric_platform() -> dict:
    """What could decide a result's last bits beyond the engine itself, on this machine: which of
    ``MATH_FEATURES`` the CPU has, the C library, and NumPy's SIMD extensions in use (``label``, what
    two platforms are compared by), with the CPU's name and the target the kernels are compiled for
    (``NUMBA_CPU_NAME``, else the host's) for the reader.

    The kernels' own arithmetic is the same on every x86-64 CPU target (no fast-math: LLVM neither
    fuses nor reorders it, and the host's code and ``generic`` code give equal rows), and the
    functions the C library would give differently are the engine's own (``engine.model.same_math``):
    a map computed on two platforms is the same bits."""
    import platform

    import llvmlite.binding as llvm
    import numba
    import numpy

    host = set(llvm.get_host_cpu_features().flatten().split(","))
    features = [name for name in MATH_FEATURES if f"+{name}" in host]
    libc = " ".join(part for part in platform.libc_ver() if part) or platform.system()
    try:
        simd = list(numpy.show_config(mode="dicts").get("SIMD Extensions", {}).get("found", []))
    except Exception:  # an older NumPy without the dicts mode: say nothing rather than guess
        simd = []
    label = (f"{platform.machine()} with {', '.join(features) or 'none of ' + ', '.join(MATH_FEATURES)}, {libc}"
             + (f", NumPy SIMD {' '.join(simd)}" if simd else ""))
    return {"label": label, "cpu": llvm.get_host_cpu_name(), "kernels_for": numba.config.CPU_NAME or "host"}


@functools.cache
def software() -> dict:
    """The versions a run's results depend on, and the engine's git commit where its source is a
    checkout (``git_dirty``: with uncommitted changes): what a reader needs to reproduce it."""
    import importlib.metadata
    import platform
    import subprocess

    versions = {"python": platform.python_version()}
    for package in ("rubmap", "numba", "numpy", "pandas", "pyarrow", "dask", "distributed"):
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = None
    source = Path(__file__).resolve().parents[2]
    commit = dirty = None
    try:
        found = subprocess.run(["git", "-C", str(source), "rev-parse", "HEAD"], capture_output=True, text=True,
                               timeout=10, check=False)
        if found.returncode == 0:
            commit = found.stdout.strip()
            status = subprocess.run(["git", "-C", str(source), "status", "--porcelain", "--untracked-files=no"],
                                    capture_output=True, text=True, timeout=10, check=False)
            dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):  # no git on this machine
        pass
    return {**versions, "git_commit": commit, "git_dirty": dirty}


def this_run(**fields) -> dict:
    """One run's record in a manifest's ``runs``: when it started, where, by which command line,
    and ``fields`` (its workers or scheduler)."""
    argv = ["rubmap", *sys.argv[1:]] if sys.argv and sys.argv[0].endswith(("rubmap", "__main__.py")) else sys.argv
    return {"started_utc": utc_now(), "host": socket.gethostname(), "pid": os.getpid(), "command_line": argv,
            **fields, "software": software(), "platform": numeric_platform()}


def identity_mismatch(recorded: dict | None, current: dict | None = None) -> str | None:
    """Why results recorded as ``recorded`` are another engine's; None if they are this one's."""
    current = current or engine_identity()
    recorded = recorded if isinstance(recorded, dict) else {}
    for key, what in (("version", "version"), ("fingerprint", "source fingerprint"), ("schema", "output schema")):
        if recorded.get(key) != current[key]:
            return f"another engine ({what} {recorded.get(key)} there, {current[key]} here)"
    return None
