"""The project's one jit decorator, and where its compiled code is cached.

Every kernel is ``njit(cache=True, nogil=True)``: ``nogil`` lets dask threads run
cases side by side, and ``cache`` makes a second process start warm.  Kernels get
no ``parallel=True``; dask owns the parallelism.

A kernel that only compiled code calls is compiled as an inner twin (``inner``): without the
wrappers that let Python call it, which took about half the compile time of a small kernel.
Python calls a kernel through ``entry``, a copy whose own kernels are the twins.

Numba invalidates a cached function only when *its own* source file changes, not
when a constant it reads from another module does (the parameter index constants,
for example).  So the cache directory is keyed by a fingerprint of every kernel
source file: edit any of them and the whole engine recompiles, never a stale mix.
"""
from __future__ import annotations

import functools
import hashlib
import os
import threading
import time
import types
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

#: The kernels' sources, relative to ``engine/``: they key the compiled-code cache.
KERNEL_SOURCES = ("_jit.py", "layout.py", "core.py", "model/*.py", "model/contact/*.py", "model/stator/*.py",
                  "integrator/*.py", "metrics/*.py")


def source_fingerprint(patterns, root=None) -> str:
    """A hash of the files ``patterns`` (globs relative to ``root``, default ``engine/``) name."""
    root = Path(root) if root is not None else Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for pattern in patterns:
        for path in sorted(root.glob(pattern)):
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


@functools.cache
def plugin_points(group: str) -> tuple[tuple[str, str], ...]:
    """(entry-point name, module) of what other distributions register under the entry-point group
    ``group`` (a stator: ``engine.model.stator``; an integrator: ``engine.integrator.settings``), by name."""
    from importlib.metadata import entry_points

    return tuple((point.name, point.value) for point in sorted(entry_points(group=group), key=lambda point: point.name))


def plugin_modules(group: str) -> tuple[str, ...]:
    """The modules of ``plugin_points``, in its order."""
    return tuple(module for _, module in plugin_points(group))


#: The entry-point groups whose modules hold kernels: their sources key the cache with the engine's.
PLUGIN_GROUPS = ("rubmap.stators", "rubmap.integrators")


def plugin_fingerprint() -> str:
    """A hash of the plugin modules' sources (``PLUGIN_GROUPS``)."""
    import importlib.util

    digest = hashlib.sha256()
    for group in PLUGIN_GROUPS:
        for name in plugin_modules(group):
            spec = importlib.util.find_spec(name)
            digest.update(name.encode())
            if spec is not None and spec.origin and os.path.isfile(spec.origin):
                digest.update(Path(spec.origin).read_bytes())
    return digest.hexdigest()[:16]


def _kernel_fingerprint() -> str:
    fingerprint = source_fingerprint(KERNEL_SOURCES)
    plugins = [name for group in PLUGIN_GROUPS for name in plugin_modules(group)]
    return f"{fingerprint}-{plugin_fingerprint()}" if plugins else fingerprint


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

if hasattr(time, "CLOCK_MONOTONIC"):
    # The C library's clock, linked by name (so a cached kernel finds it again in a new process):
    # reading it needs no GIL, where an object-mode call to time.perf_counter waits for the GIL,
    # up to Python's 5-ms switch interval whenever another thread runs Python.  On Linux it is
    # the clock time.perf_counter reads.
    _clock_gettime = numba.types.ExternalFunction("clock_gettime", numba.types.int32(numba.types.int32,
                                                                                     numba.types.voidptr))
    _MONOTONIC = time.CLOCK_MONOTONIC

    @jit
    def monotonic_s():
        """Seconds on the system's monotonic clock, read in compiled code without the GIL."""
        spec = np.zeros(2, dtype=np.int64)  # struct timespec: seconds, nanoseconds
        _clock_gettime(_MONOTONIC, spec.ctypes)
        return spec[0] + 1e-9 * spec[1]
else:  # no clock_gettime (Windows): the Python clock, in object mode
    # The object-mode block takes the GIL for well under a microsecond; numba warns about any
    # object-mode block in a nogil function all the same.
    warnings.filterwarnings("ignore", message="Code running in object mode won't allow parallel execution")

    def _perf_counter() -> float:
        return time.perf_counter()

    @jit
    def monotonic_s():
        """Seconds on Python's performance counter, read from compiled code in object mode."""
        with numba.objmode(now="float64"):
            now = _perf_counter()
        return now



def python_of(kernel):
    """The plain Python function of a kernel, to run at import without compiling it; the kernel
    itself under ``NUMBA_DISABLE_JIT=1``, where the decorators return plain functions."""
    return getattr(kernel, "py_func", kernel)


def nrt_option_available() -> bool:
    """Whether this Numba still takes the private ``_nrt`` option that ``hot`` relies on."""
    try:
        from numba.core.options import DefaultOptions
    except ImportError:
        return False
    return hasattr(DefaultOptions, "_nrt")


def hot_decorator(nrt_available: bool):
    """``jit`` without the NRT where Numba allows it; plain ``jit``, with a warning, where not."""
    if nrt_available:
        return functools.partial(jit, _nrt=False)
    warnings.warn(f"numba {numba.__version__} no longer takes the private _nrt option: the hot kernels are "
                  f"compiled with reference counting, correct but about 1.4x slower per step", RuntimeWarning,
                  stacklevel=2)
    return jit


#: ``jit`` for the hot kernels that allocate nothing (the RHS, the RKF45 step, the contact, the
#: metrics update): without the NRT, Numba emits no reference counting for their array arguments.
#: Each array passed on to another kernel otherwise costs an atomic increment and decrement, and
#: ``perf`` showed those two instructions taking 40 % of a run (per step: 0.42 -> 0.35 us).
#: Such a kernel cannot create arrays; Numba refuses to compile one that tries.  ``_nrt`` is a
#: private Numba option, so its presence is checked here rather than assumed.
HOT_OPTIONS = {"_nrt": False} if nrt_option_available() else {}
hot = hot_decorator(bool(HOT_OPTIONS))
"""``numba.njit(cache=True, nogil=True, error_model="numpy")``: the decorator for every kernel.

``error_model="numpy"``: a division by zero gives inf or nan, which the integrator turns into
a status, instead of a Python exception check on every division of the hot path."""


def unbound(name: str):
    """A placeholder for a global that ``specialise`` rebinds: it names the global for readers and
    linters, and fails loudly if a template is ever called without being specialised."""

    def placeholder(*args):
        raise RuntimeError(f"{name} is a template placeholder: compile the template with specialise()")

    placeholder.__name__ = name
    return placeholder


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


#: The options a kernel was compiled with that a rebound copy keeps (the rest are ``jit``'s own).
_KEPT_OPTIONS = ("_nrt", "inline")


def _is_kernel(value) -> bool:
    """A jitted function of the engine's (or, under ``NUMBA_DISABLE_JIT=1``, a plain one)."""
    fn = python_of(value)
    return isinstance(fn, types.FunctionType) and (fn.__module__ or "").startswith("engine")


def called_kernels(fn) -> dict:
    """The kernels the plain function ``fn`` calls by a global name: name -> kernel."""
    return {name: value for name in fn.__code__.co_names
            if (value := fn.__globals__.get(name)) is not None and _is_kernel(value)}


def rebind(kernel, replacements: Mapping[Callable, Callable], tag: str, memo: dict | None = None):
    """``kernel`` with each kernel it reaches replaced as ``replacements`` says, all the way down.

    ``replacements`` maps kernels to the kernels that take their place (which get the other
    replacements in turn).  Every kernel that calls one of them, directly or through others, is
    copied (``specialise``, the tag appended to its name) with its globals pointing at the copies;
    the rest are shared.  This is how one contact
    law's kernels reach the contact, the right-hand side, the Jacobian and the metrics without a
    branch in any of them.  Only globals named in the caller are followed: a kernel reached as a
    module's attribute (``module.kernel``) is not, and a replacement reached that way is refused.
    ``memo`` shares the copies between calls of one binding.
    """
    memo = {} if memo is None else memo
    if kernel in replacements and replacements[kernel] is not kernel:
        return rebind(replacements[kernel], replacements, tag, memo)  # a replacement gets the others too
    # Keyed by identity, holding the kernel itself: an id alone could be a collected copy's, reused.
    key = id(kernel)
    if key in memo and memo[key][0] is kernel:
        return memo[key][1]
    memo[key] = (kernel, kernel)  # a recursion back into this kernel keeps it (jitted code has none)
    fn = python_of(kernel)
    bindings = {}
    for name in fn.__code__.co_names:
        value = fn.__globals__.get(name)
        if isinstance(value, types.ModuleType):
            for attr in fn.__code__.co_names:
                if getattr(value, attr, None) in replacements:
                    raise ValueError(f"{fn.__qualname__} reaches {value.__name__}.{attr} as a module attribute: "
                                     f"import it by name so that rebind can follow it")
    for name, value in called_kernels(fn).items():
        bound = rebind(value, replacements, tag, memo)
        if bound is not value:
            bindings[name] = bound
    if bindings:
        memo[key] = (kernel, specialise(fn, tag, bindings, **kept_options(kernel)))
    return memo[key][1]


def kept_options(kernel) -> dict:
    """The options of ``kernel`` beyond ``jit``'s own (no reference counting, inlining), for a copy."""
    options = getattr(kernel, "targetoptions", {})
    return {k: options[k] for k in _KEPT_OPTIONS if k in options}


#: The options of an inner twin: no CPython wrapper (the code that unboxes each argument from a
#: Python object and boxes the result) and no C-callable one.  Compiled code calls a kernel
#: directly, so it needs neither; generating them took half the compile time of a small kernel
#: (30 callees of four array arguments: 3.0 s with, 1.5 s without), and a cold ``simulate`` 17 %
#: less time without.  Python must never call such a kernel (Numba then jumps to a wrapper that
#: is not there and the process crashes), so only ``inner`` makes them, as copies no module
#: exposes.
INNER_OPTIONS = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}

#: id(kernel) -> (kernel, its copy), process-wide: a kernel reached from many loops gets one twin,
#: compiled (or loaded) once.  Keyed by identity and holding the kernel, as ``rebind``'s memo is.
_TWINS: dict[int, tuple] = {}
_ENTRIES: dict[int, tuple] = {}
#: Held while copies are made: dask threads may ask for the same entry at once (re-entrant, as a
#: kernel's copy makes its callees' first).
_COPYING = threading.RLock()


def _copy(kernel, memo: dict, tag: str, options: dict):
    """``specialise``'s copy of ``kernel`` (tag ``tag``, with ``options`` beyond its own) whose
    kernels are their inner twins, memoised in ``memo``."""
    fn = python_of(kernel)
    if fn is kernel:  # NUMBA_DISABLE_JIT=1: plain functions, nothing to twin
        return kernel
    key = id(kernel)
    if key in memo and memo[key][0] is kernel:
        return memo[key][1]
    memo[key] = (kernel, kernel)  # a recursion back into this kernel keeps it (jitted code has none)
    bindings = {name: inner(value) for name, value in called_kernels(fn).items()}
    copy = specialise(fn, tag, bindings, **kept_options(kernel), **options)
    memo[key] = (kernel, copy)
    return copy


def inner(kernel):
    """The twin of ``kernel`` that compiled code calls: no Python entry (``INNER_OPTIONS``), and its
    own kernels' twins wherever it calls them.  Named ``<name>__inner`` in the cache."""
    if getattr(kernel, "targetoptions", {}).get("no_cpython_wrapper"):
        return kernel  # a twin already (or a kernel written without its Python entry)
    with _COPYING:
        return _copy(kernel, _TWINS, "inner", INNER_OPTIONS)


def entry(kernel):
    """``kernel`` as Python calls it: a copy (``<name>__entry``) with its Python entry, whose own
    kernels are their inner twins (``inner``)."""
    made = _ENTRIES.get(id(kernel))  # the common case, a case's every call: no lock
    if made is not None and made[0] is kernel and made[1] is not kernel:
        return made[1]
    with _COPYING:
        return _copy(kernel, _ENTRIES, "entry", {})
