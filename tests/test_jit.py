"""The kernels' compiled forms: what Python calls (``_jit.entry``) and what only compiled code
calls (``_jit.inner``, without the wrappers that let Python call it)."""
import numpy as np

from engine._jit import _is_kernel, entry, inner, python_of
from engine.cases import param_vector, resolve_params
from engine.core import RING_FIXED, case_loop
from engine.integrator.settings import INTEGRATORS
from engine.model.rhs import rhs
from engine.model.rotor import P_GAP_M
from engine.model.state import I_OMEGA, I_X, N_STATE


def _called_kernels(kernel):
    fn = python_of(kernel)
    return {name: fn.__globals__[name] for name in fn.__code__.co_names
            if name in fn.__globals__ and _is_kernel(fn.__globals__[name])}


def _wrapperless(kernel) -> bool:
    return bool(kernel.targetoptions.get("no_cpython_wrapper")) and bool(kernel.targetoptions.get("no_cfunc_wrapper"))


def test_an_entry_is_the_kernel_python_calls_and_everything_below_it_is_an_inner_twin():
    p = param_vector(resolve_params({"mu": 0.3}))
    y = np.zeros(N_STATE)
    y[I_X] = 1.02 * p[P_GAP_M]  # in contact: the law and friction run
    y[I_OMEGA] = 2 * np.pi * 2.29
    expected, got = np.empty(N_STATE), np.empty(N_STATE)
    rhs(0.0, y, p, expected)
    called = entry(rhs)
    called(0.0, y, p, got)
    assert np.array_equal(got, expected) and np.all(np.isfinite(got))
    assert not _wrapperless(called) and entry(rhs) is called  # one entry per kernel, with its Python entry
    below, seen = list(_called_kernels(called).values()), set()
    assert below  # the right-hand side calls the contact and the motor
    while below:
        kernel = below.pop()
        if id(kernel) in seen:
            continue
        seen.add(id(kernel))
        assert _wrapperless(kernel), python_of(kernel).__qualname__
        assert python_of(kernel).__qualname__.endswith("__inner") and inner(kernel) is kernel
        below.extend(_called_kernels(kernel).values())


def _twins(kernel, found=None):
    """Every kernel ``kernel`` reaches, by id."""
    found = {} if found is None else found
    for twin in _called_kernels(kernel).values():
        if id(twin) not in found:
            found[id(twin)] = twin
            _twins(twin, found)
    return found


def test_loops_share_the_twins_of_the_kernels_they_share():
    """Two loops of one model (rkf45 and dop853 on the fixed ring) compile the metrics and the
    right-hand side once between them, and their own integrators' kernels each."""
    rkf45, dop853 = case_loop(RING_FIXED, 0, INTEGRATORS["rkf45"]), case_loop(RING_FIXED, 0, INTEGRATORS["dop853"])
    a, b = _twins(rkf45.run_block), _twins(dop853.run_block)
    shared = {python_of(a[key]).__qualname__ for key in a.keys() & b.keys()}
    own = {python_of(a[key]).__qualname__ for key in a.keys() - b.keys()}
    assert {"metrics_update__inner", "rhs__inner", "contact__inner"} <= shared
    assert {"rkf45_step__fixed__inner", "_integrate__fixed_rkf45__inner"} <= own
    assert all(_wrapperless(kernel) for kernel in (*a.values(), *b.values()))
