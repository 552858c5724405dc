"""The project's one jit decorator, and where its compiled code is cached.

Every kernel is ``njit(cache=True, nogil=True)``: ``nogil`` lets dask threads run
cases side by side, and ``cache`` makes a second process start warm.  Kernels get
no ``parallel=True``; dask owns the parallelism.

Numba invalidates a cached function only when *its own* source file changes, not
when a constant it reads from another module does (the parameter index constants,
for example).  So the cache directory is keyed by a fingerprint of every kernel
source file: edit any of them and the whole engine recompiles, never a stale mix.
"""
from __future__ import annotations

import functools
import hashlib
import os
import types
from pathlib import Path

_KERNEL_DIRS = ("model", "integrator", "metrics")


def _kernel_fingerprint() -> str:
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    files = [root / "_jit.py", root / "core.py"]
    for sub in _KERNEL_DIRS:
        files.extend(sorted((root / sub).glob("*.py")))
    for path in files:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _cache_dir() -> str:
    base = os.environ.get("RUBMAP_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "rubmap"
    )
    return os.path.join(base, "numba-" + _kernel_fingerprint())


if "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = _cache_dir()

import numba  # noqa: E402  (the cache directory must be set before numba reads its config)

numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]

jit = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy")

#: ``jit`` for the hot kernels that allocate nothing (the RHS, the RKF45 step, the contact, the
#: metrics update): without the NRT, Numba emits no reference counting for their array arguments.
#: Each array passed on to another kernel otherwise costs an atomic increment and decrement, and
#: ``perf`` showed those two instructions taking 40 % of a run (per step: 0.42 -> 0.35 us).
#: Such a kernel cannot create arrays; Numba refuses to compile one that tries.
hot = functools.partial(jit, _nrt=False)
"""``numba.njit(cache=True, nogil=True, error_model="numpy")``: the decorator for every kernel.

``error_model="numpy"``: a division by zero gives inf or nan, which the integrator turns into
a status, instead of a Python exception check on every division of the hot path."""


def specialise(template, tag: str, bindings: dict, **options):
    """Jit a copy of the plain function ``template`` with some of its globals rebound.

    Numba freezes a global it calls at compile time, so a template that calls ``rhs``
    becomes a kernel for whatever ``rhs`` is bound here.  The copy's qualified name gets
    ``__<tag>`` appended, because Numba's cache files are named by it.
    """
    namespace = dict(template.__globals__)
    namespace.update(bindings)
    fn = types.FunctionType(
        template.__code__, namespace, template.__name__, template.__defaults__, template.__closure__
    )
    fn.__qualname__ = f"{template.__qualname__}__{tag}"
    fn.__module__ = template.__module__
    fn.__doc__ = template.__doc__
    return jit(**options)(fn)
